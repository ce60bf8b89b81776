#!/usr/bin/env python3
"""The Python package (python/) as a user installs it: makes (once, in the build folder) a virtual
environment with pinned numpy, xxhash, pytest and Mitsuba 3 from PyPI, installs the package from the checkout
with pip, and runs its tests (python/tests) against the built programs: the reader and evaluator
against the C++ reader and CPU twin, the client against a real btf-server on loopback, the Mitsuba
BSDF against the viewer's renders. Exits with
pytest's status; 77 (ctest: skipped) when PyPI cannot be reached to make the environment."""
import argparse
import os
import pathlib
import shutil
import subprocess
import sys

from python_venv import ensure_venv

PINS = ["numpy==1.26.4", "xxhash==3.5.0", "pytest==8.3.4", "setuptools==75.6.0", "mitsuba==3.5.2", "drjit==0.4.6"]


def log(message):
    print(f"python_package_check: {message}", flush=True)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--package", required=True, type=pathlib.Path, help="the python/ folder of the checkout")
    parser.add_argument("--venv", required=True, type=pathlib.Path)
    parser.add_argument("--cli-dir", required=True, help="where btf-synth and btf-fit are")
    parser.add_argument("--server", required=True, help="btf-server")
    parser.add_argument("--model-eval", required=True, help="btf_test_model_eval (the C++ twin's values)")
    parser.add_argument("--client", required=True, help="btf-client (its texel-space renders, against Mitsuba's)")
    args = parser.parse_args()
    python = ensure_venv(args.venv, PINS, log)
    # The package itself as a user installs it from the checkout (its dependencies are the pins above),
    # built from a copy so that setuptools' build folders stay out of the checkout.
    source = args.venv / "package-source"
    shutil.rmtree(source, ignore_errors=True)
    shutil.copytree(args.package, source, ignore=shutil.ignore_patterns("build", "*.egg-info", "__pycache__"))
    subprocess.run([str(python), "-m", "pip", "install", "--quiet", "--disable-pip-version-check", "--no-deps", "--no-build-isolation",
                    "--force-reinstall", str(source)], check=True)
    env = dict(os.environ, BTF_CLI_DIR=args.cli_dir, BTF_SERVER_BINARY=args.server, BTF_MODEL_EVAL=args.model_eval,
               BTF_CLIENT_BINARY=args.client,
               PYTHONDONTWRITEBYTECODE="1")
    for variable in ("BTF_SERVER", "BTF_TOKEN"):
        env.pop(variable, None)
    return subprocess.run([str(python), "-m", "pytest", "-q", "-p", "no:cacheprovider", str(args.package / "tests")], env=env,
                          cwd=args.venv).returncode


if __name__ == "__main__":
    sys.exit(main())
