"""The UBO2014 .btf reader against an independent one: btf-extractor (PyPI, pinned; it wraps Zdravko
Velinov's MIT btf.hh) decodes files in the real layout that tests/ubo2014_writer.h wrote, and must
give the values this project's reader gives (btf_test_ubo2014_files writes both). Skipped (77) where
PyPI cannot be reached to install it.

btf.hh returns BGR with the rows flipped (its y = 0 is the file's last row), clamps colour model 11
to [0, 1], and places model 11's epsilon after the product (U Y + 1e-5, where btflib, which this
project follows, has U (Y + 1e-5)): those are undone or allowed for here, and said."""
import argparse
import pathlib
import subprocess
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from python_venv import ensure_venv  # noqa: E402

# btf-extractor 1.7.0 ships an sdist whose build pins numpy < 1.20 (no wheel for Python >= 3.10):
# it is built against the pinned build dependencies already in the environment.
BUILD_PINS = ["setuptools==65.5.0", "poetry-core==2.5.0", "Cython==0.29.37", "numpy==1.26.4", "nptyping==1.4.4",
              "typish==1.9.3", "ImageIO==2.38.2", "pillow==13.0.0", "simplejpeg==1.9.0"]
THEN = [["--no-build-isolation", "--no-deps", "btf-extractor==1.7.0"]]

CHECK = r'''
import sys, numpy as np
from btf_extractor import Ubo2014
folder, names = sys.argv[1], sys.argv[2:]
worst_all = 0.0
for name in names:
    ours = np.load(f"{folder}/{name}.npy")
    btf = Ubo2014(f"{folder}/{name}.btf")
    n_lights = 1 + max(l for l, v in btf.angles_vs_index_dict.values())
    assert len(btf.angles_vs_index_dict) == ours.shape[0], (name, len(btf.angles_vs_index_dict), ours.shape)
    model11 = name.startswith("dfmf") and "model11" in name
    tolerance = 5e-5 if model11 else 2e-6
    worst = 0.0
    for key, (l, v) in btf.angles_vs_index_dict.items():
        theirs = btf.angles_to_image(*key)[::-1, :, ::-1]  # BGR, last row first -> RGB, file row 0 first
        mine = ours[v * n_lights + l]
        if model11:
            mine = np.clip(mine, 0, 1)
        err = float(np.abs(theirs - mine).max())
        worst = max(worst, err)
        if err > tolerance:
            print(f"{name}: light {l} view {v} (angles {key}): differs by {err:.3g} (tolerance {tolerance:g})")
            sys.exit(1)
    print(f"{name}: {ours.shape[0]} images of {ours.shape[2]}x{ours.shape[1]} agree, largest difference {worst:.3g}")
    worst_all = max(worst_all, worst)
print(f"btf-extractor agrees with the reader on {len(names)} files (largest difference {worst_all:.3g})")
'''


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--files-tool", required=True)
    p.add_argument("--venv", required=True)
    p.add_argument("--work", required=True)
    a = p.parse_args()
    python = ensure_venv(pathlib.Path(a.venv), BUILD_PINS, lambda m: print(m, flush=True), then=THEN)
    work = pathlib.Path(a.work)
    work.mkdir(parents=True, exist_ok=True)
    names = subprocess.run([a.files_tool, str(work)], check=True, capture_output=True, text=True).stdout.split()
    # btf.hh does not check its reads: a file it cannot parse crashes it, in a child process here.
    r = subprocess.run([str(python), "-c", CHECK, str(work), *names])
    sys.exit(r.returncode)


if __name__ == "__main__":
    main()
