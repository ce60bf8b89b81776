"""A virtual environment with pinned packages from PyPI, made once in the build folder, for the test
drivers that need Python tools (schemathesis_check.py, python_package_check.py). Exits with 77 (ctest:
skipped) when PyPI cannot be reached to make it."""
import pathlib
import subprocess
import sys


def ensure_venv(venv: pathlib.Path, pins: list[str], log, then: list[list[str]] = ()) -> pathlib.Path:
    """The environment's python, made with `pins`, then each of the pip argument lists in `then` (a
    package built against the pinned ones: --no-build-isolation), unless it holds exactly those already."""
    python = venv / "bin" / "python"
    stamp = venv / "installed.txt"
    wanted = pins + [word for step in then for word in step]
    if python.exists() and stamp.exists() and stamp.read_text().split() == wanted:
        return python
    log(f"making {venv} with {' '.join(wanted)}")
    subprocess.run([sys.executable, "-m", "venv", "--clear", str(venv)], check=True)
    for step in [pins, *then]:
        pip = subprocess.run([str(python), "-m", "pip", "install", "--quiet", "--disable-pip-version-check", *step])
        if pip.returncode != 0:
            log(f"SKIPPED: cannot install {' '.join(step)} from PyPI (no network?)")
            sys.exit(77)
    stamp.write_text(" ".join(wanted) + "\n")
    return python
