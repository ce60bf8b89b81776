"""What the tests need from the project's build, found through the environment that
tests/python_package_check.py (ctest PythonPackage.Tests) sets: BTF_CLI_DIR (btf-synth, btf-fit),
BTF_SERVER_BINARY, BTF_MODEL_EVAL (the C++ twin's values). A test whose program is missing fails:
these tests run only from that driver."""
import os
import pathlib
import subprocess

import pytest


def program(variable: str, name: str = "") -> pathlib.Path:
    value = os.environ.get(variable)
    assert value, f"${variable} is not set (run the tests through tests/python_package_check.py)"
    path = pathlib.Path(value) / name if name else pathlib.Path(value)
    assert path.exists(), f"{path} does not exist"
    return path


def run(*args: object) -> str:
    done = subprocess.run([str(a) for a in args], capture_output=True, text=True)
    assert done.returncode == 0, f"{args[0]} failed ({done.returncode}):\n{done.stdout}\n{done.stderr}"
    return done.stdout


@pytest.fixture(scope="session")
def synthetic_dataset(tmp_path_factory) -> pathlib.Path:
    """A small btf-synth weave (8x8 texels, the 81 Bonn lights and views)."""
    out = tmp_path_factory.mktemp("data") / "weave"
    run(program("BTF_CLI_DIR", "btf-synth"), "--preset", "weave", "--size", "8", "-o", out)
    return out


@pytest.fixture(scope="session")
def fitted_models(tmp_path_factory, synthetic_dataset) -> dict[str, pathlib.Path]:
    """btf-fit models of that dataset: optimal K=3 and mirror K=2, a few lobes, a short schedule."""
    work = tmp_path_factory.mktemp("models")
    models = {}
    for name, args in {"optimal": ["--lobes", "4", "--modes", "3"], "mirror": ["--lobes", "3", "--modes", "2", "--reparam", "mirror"]}.items():
        model = work / f"{name}.btfm"
        run(program("BTF_CLI_DIR", "btf-fit"), synthetic_dataset, "-o", model, "--cache", work / "cache", "--iterations", "4",
            "--coarsest-iterations", "60", "--subsample-iterations", "0", *args)
        models[name] = model
    return models
