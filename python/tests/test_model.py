"""read_model and Model.evaluate against the project's C++ reader and CPU twin."""
import pathlib
import shutil
import subprocess

import numpy as np
import pytest

from btf_srbf import ModelError, read_model
from conftest import program


def twin_values(model_file: pathlib.Path, queries: list[tuple]) -> np.ndarray:
    text = "".join(" ".join(repr(float(v)) if i >= 3 else str(int(v)) for i, v in enumerate(q)) + "\n" for q in queries)
    done = subprocess.run([str(program("BTF_MODEL_EVAL")), str(model_file)], input=text, capture_output=True, text=True, check=True)
    return np.array([[float(v) for v in line.split()] for line in done.stdout.splitlines()])


def random_directions(rng: np.random.Generator, n: int) -> np.ndarray:
    theta = np.radians(rng.uniform(0, 85, n))
    phi = np.radians(rng.uniform(0, 360, n))
    return np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], axis=-1)


@pytest.mark.parametrize("name", ["optimal", "mirror"])
def test_evaluate_equals_the_cpu_twin_on_random_texels_and_directions(fitted_models, name):
    model_file = fitted_models[name]
    model = read_model(model_file)
    assert model.reparam == name and len(model.levels) == 4  # 8x8 .. 1x1
    rng = np.random.default_rng(3)
    for level in range(len(model.levels)):
        lv = model.levels[level]
        n = 200
        x, y = rng.integers(0, lv.width, n), rng.integers(0, lv.height, n)
        wi, wo = random_directions(rng, n), random_directions(rng, n)
        got = model.evaluate(level, x, y, wi, wo)
        want = twin_values(model_file, [(level, x[i], y[i], *wi[i], *wo[i]) for i in range(n)])
        scale = np.max(np.abs(want))
        assert scale > 1e-3, "the points see the model"
        np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-9 * scale)
    # One texel, one pair, as scalars; clamping as renderers show it.
    one = model.evaluate(0, 3, 5, wi[0], wo[0])
    assert one.shape == (1, 3)
    assert np.all(model.evaluate(0, 3, 5, wi[0], wo[0], clamp=True) >= 0)
    with pytest.raises(IndexError):
        model.evaluate(0, 8, 0, wi[0], wo[0])


def test_the_reader_refuses_what_the_cpp_reader_refuses(fitted_models, tmp_path):
    good = fitted_models["optimal"].read_bytes()
    model = read_model(fitted_models["optimal"])
    assert model.lobes == 4 and model.modes == 3 and model.plane_count == 17
    assert model.levels[0].planes.shape == (17, 8, 8, 4)
    cases = {
        "magic": (b"XTFSRBF\0" + good[8:], "bad magic"),
        "flipped": (good[:200] + bytes([good[200] ^ 1]) + good[201:], "checksum mismatch"),
        "truncated": (good[:-100], "checksum mismatch"),
        "short": (good[:10], "truncated"),
    }
    for name, (data, message) in cases.items():
        path = tmp_path / f"{name}.btfm"
        path.write_bytes(data)
        with pytest.raises(ModelError, match=message):
            read_model(path)
    with pytest.raises(FileNotFoundError):
        read_model(tmp_path / "absent.btfm")
    shutil.copy(fitted_models["optimal"], tmp_path / "copy.btfm")
    assert read_model(tmp_path / "copy.btfm").levels[1].width == 4


def test_btf_export_npz_holds_the_models_planes_as_numpy_reads_them(fitted_models, tmp_path):
    """btf-export --format npz, read with numpy as its users would: every level's layers are the model's
    planes in the layout model.json gives (float, and half as rounded)."""
    import json

    from conftest import run

    model = read_model(fitted_models["mirror"])
    for values in ("float", "half"):
        out = tmp_path / values
        run(program("BTF_CLI_DIR", "btf-export"), fitted_models["mirror"], "-o", out, "--format", "npz", "--values", values)
        description = json.loads((out / "model.json").read_text())
        planes = [layer["plane"] for layer in description["layers"]]
        assert description["values"] == values and description["layers"][0]["file"] == "planes.npz"
        with np.load(out / "planes.npz") as archive:
            assert sorted(archive.files) == [f"level{i}" for i in range(len(model.levels))]
            for i, level in enumerate(model.levels):
                got = archive[f"level{i}"]
                assert got.shape == (len(planes), level.height, level.width, 4)
                assert got.dtype == (np.float16 if values == "half" else np.float32)
                want = level.planes[planes]
                np.testing.assert_array_equal(got, want.astype(np.float16) if values == "half" else want)


@pytest.mark.parametrize("name", ["optimal", "mirror"])
@pytest.mark.parametrize("filter", ["texels", "parameters"])
def test_filtered_equals_the_viewers_filtering_twin_between_texels_and_levels(fitted_models, name, filter):
    model_file = fitted_models[name]
    model = read_model(model_file)
    rng = np.random.default_rng(7)
    n = 300
    u, v = rng.uniform(-0.5, 1.5, n), rng.uniform(-0.5, 1.5, n)  # REPEAT beyond [0, 1) too
    lod = np.where(rng.uniform(0, 1, n) < 0.2, 0.0, rng.uniform(-0.5, 4.5, n))  # clamped below 0 and above the coarsest
    wi, wo = random_directions(rng, n), random_directions(rng, n)
    got = model.filtered(u, v, lod, wi, wo, filter)
    text = "".join(f"{filter} {u[i]!r} {v[i]!r} {lod[i]!r} " + " ".join(repr(x) for x in (*wi[i], *wo[i])) + "\n" for i in range(n))
    done = subprocess.run([str(program("BTF_MODEL_EVAL")), str(model_file)], input=text, capture_output=True, text=True, check=True)
    want = np.array([[float(x) for x in line.split()] for line in done.stdout.splitlines()])
    assert np.max(want) > 1e-3
    np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-9 * np.max(np.abs(want)))
    with pytest.raises(ValueError):
        model.filtered(0.5, 0.5, 0.0, wi[0], wo[0], "bilinear")


def test_texel_filtering_clamps_each_tap_and_parameter_filtering_blends_the_planes():
    """Two texels with opposite amplitudes: halfway between them texel filtering shows the mean of the
    texels' clamped values, parameter filtering the blended planes' value (0 here): the difference the
    viewer's two paths make (what the fitted models above, positive almost everywhere, cannot show)."""
    from btf_srbf import Level, Model

    planes = np.zeros((3, 1, 2, 4), dtype=np.float32)  # J=1, K=1, one row of two texels
    planes[0, :, :, 0] = np.pi / 4  # the halfway angle
    planes[1, 0, 0, :3], planes[1, 0, 1, :3] = 0.5, -0.5  # amplitudes
    planes[2, :, :, :] = (0, 0, 1, 2.0)  # centre along the normal, bandwidth 2
    model = Model(1, 1, "optimal", "fp32", "stored", 0, [Level(2, 1, 0.0, planes), Level(1, 1, 0.0, planes[:, :, :1].copy())])
    wi = wo = np.array([0.0, 0.0, 1.0])
    left = model.evaluate(0, 0, 0, wi, wo)[0, 0]
    assert left > 0.4 and model.evaluate(0, 1, 0, wi, wo)[0, 0] == pytest.approx(-left)
    u_between = 0.5  # between the two texel centres (0.25 and 0.75)
    assert model.filtered(u_between, 0.5, 0.0, wi, wo, "texels")[0, 0] == pytest.approx(0.5 * left)
    assert model.filtered(u_between, 0.5, 0.0, wi, wo, "parameters")[0, 0] == pytest.approx(0.0, abs=1e-12)
    assert model.filtered(0.25, 0.5, 0.0, wi, wo, "texels")[0, 0] == pytest.approx(left)  # at a centre: the texel itself
