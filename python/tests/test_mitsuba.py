"""The Mitsuba 3 BSDF (btf_srbf.mitsuba) renders what the viewer renders: the flat sample seen from
above under a directional light, 4 x 4 pixels per texel, against `btf-client render --texel-space
--magnify 4` of the same model, light and view. Each Mitsuba pixel averages its box, the viewer
samples the box's centre; texel filtering is bilinear within a box that never straddles two texels'
cells, so the two agree up to Monte Carlo noise. A mirrored light (a frame or v flipped) differs by
27% here; the same light by 0.2%."""
import math
import subprocess

import numpy as np
import pytest

from btf_srbf import read_model
from conftest import program

mi = pytest.importorskip("mitsuba")
mi.set_variant("scalar_rgb")
import btf_srbf.mitsuba  # noqa: E402

btf_srbf.mitsuba.register()


def direction(theta_deg: float, phi_deg: float) -> list[float]:
    t, p = math.radians(theta_deg), math.radians(phi_deg)
    return [math.sin(t) * math.cos(p), math.sin(t) * math.sin(p), math.cos(t)]


def test_a_plane_from_above_equals_the_viewers_texel_space_render(fitted_models, tmp_path):
    model_file = fitted_models["optimal"]
    model = read_model(model_file)
    magnify = 4
    width, height = model.levels[0].width * magnify, model.levels[0].height * magnify
    viewer_image = tmp_path / "viewer.exr"
    subprocess.run([str(program("BTF_CLIENT_BINARY")), "render", str(model_file), "--texel-space", "--light", "40,60", "--view", "0,0",
                    "--magnify", str(magnify), "--filter", "texels", "-o", str(viewer_image)], check=True, capture_output=True)
    viewer = np.array(mi.Bitmap(str(viewer_image)))[..., :3]
    scene = mi.load_dict({
        "type": "scene",
        "integrator": {"type": "direct"},
        # Orthographic from above: the film covers the rectangle [-1, 1]^2 exactly, image row 0 at v = 1.
        "sensor": {"type": "orthographic", "to_world": mi.ScalarTransform4f.look_at(origin=[0, 0, 5], target=[0, 0, 0], up=[0, 1, 0]),
                   "film": {"type": "hdrfilm", "width": width, "height": height, "rfilter": {"type": "box"}, "pixel_format": "rgb"},
                   "sampler": {"type": "stratified", "sample_count": 9}},
        "plane": {"type": "rectangle", "bsdf": {"type": "btf_srbf", "filename": str(model_file), "filter": "texels", "values": "as-stored"}},
        "light": {"type": "directional", "direction": [-x for x in direction(40, 60)], "irradiance": {"type": "rgb", "value": 1.0}},
    })
    image = np.array(mi.render(scene))
    assert image.shape == viewer.shape and viewer.mean() > 0.05
    relative = np.abs(image - viewer) / np.maximum(viewer, 1e-3)
    print(f"Mitsuba against the viewer: mean relative difference {relative.mean():.5f}, largest {relative.max():.4f}")
    assert relative.mean() < 0.01  # 0.002-0.003 measured at 9-16 samples per pixel


def test_values_linear_decodes_a_stored_model_and_filters_are_checked(fitted_models):
    model_file = fitted_models["optimal"]
    model = read_model(model_file)
    assert model.color == "stored"
    linear = mi.load_dict({"type": "btf_srbf", "filename": str(model_file), "filter": "texels"})
    stored = mi.load_dict({"type": "btf_srbf", "filename": str(model_file), "filter": "texels", "values": "as-stored"})
    si = mi.SurfaceInteraction3f()
    si.uv = mi.Point2f(0.3, 0.6)
    si.wi = mi.Vector3f(*direction(20, 100))
    light = mi.Vector3f(*direction(35, 10))
    ctx = mi.BSDFContext()
    raw = np.array(stored.eval(ctx, si, light))
    want = model.filtered(0.3, 1 - 0.6, 0.0, np.array(light), np.array(si.wi), "texels")[0]
    np.testing.assert_allclose(raw, want, rtol=1e-5)
    np.testing.assert_allclose(np.array(linear.eval(ctx, si, light)), btf_srbf.mitsuba.srgb_to_linear(want), rtol=1e-5)
    below = mi.Vector3f(0.0, 0.6, -0.8)
    assert np.all(np.array(stored.eval(ctx, si, below)) == 0)
    with pytest.raises(Exception, match="filter must be"):
        mi.load_dict({"type": "btf_srbf", "filename": str(model_file), "filter": "bilinear"})
