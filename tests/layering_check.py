#!/usr/bin/env python3
"""The library layering of docs/ARCHITECTURE.md, checked on the sources: every #include "folder/x.h"
of compute/'s libraries names a folder that the including folder may use (its own, or one its
library links), and the programs' folders include only what their libraries link (the thin client
neither the fitter nor Vulkan, the viewer never the fitter, the server never the synthetic
generator). Exits 1 listing each include that breaks it, with file and line."""
import pathlib
import re
import sys

# What each compute/ folder may include (besides itself): the libraries its CMake target links,
# transitively (compute/CMakeLists.txt).
MAY_USE = {
    "base": set(),
    "model": {"base"},
    "vk": {"base"},
    "options": {"base"},
    "command_line": {"base", "options"},
    "image": {"base"},
    "export": {"base", "model", "texture_map"},
    "data": {"base", "model", "image"},
    "kernels": {"base", "model", "vk"},
    "fit": {"base", "model", "vk", "options", "image", "data", "kernels"},
    "report": {"base", "model", "vk", "options", "image", "data", "kernels", "fit"},
    "run": {"base", "model", "vk", "options", "image", "data", "kernels", "fit", "report"},
    "synth": {"base", "model", "image", "data"},
    "texture_map": {"base", "model"},
    "texture": {"base", "model", "vk", "image", "data", "kernels", "texture_map"},
}
LIBRARY_FOLDERS = set(MAY_USE)
# The programs' folders: which compute/ folders they may include.
PROGRAMS = {
    "client/jobs": {"base", "options", "command_line"},
    "client/viewer": {"base", "model", "vk", "options", "command_line", "image", "texture_map"},
    "client": {"base", "options", "command_line"},  # btf-client.cpp itself
    "server": LIBRARY_FOLDERS - {"synth"},
    "cli": LIBRARY_FOLDERS,
}
INCLUDE = re.compile(r'^\s*#\s*include\s+"([^"]+)"')


def main() -> int:
    root = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else pathlib.Path(__file__).resolve().parents[1])
    compute = root / "compute"
    problems = []
    strays = [p.name for p in compute.iterdir() if p.is_file() and p.name not in ("CMakeLists.txt", "README.md")]
    problems += [f"compute/{name}: a file outside the libraries' folders" for name in strays]
    folders = {p.name for p in compute.iterdir() if p.is_dir()}
    problems += [f"compute/{name}/: a folder that is no library of docs/ARCHITECTURE.md" for name in sorted(folders - LIBRARY_FOLDERS)]

    def check(source: pathlib.Path, allowed: set, own: str | None) -> None:
        for number, line in enumerate(source.read_text(encoding="utf-8").splitlines(), 1):
            match = INCLUDE.match(line)
            if not match:
                continue
            target = match.group(1)
            folder = target.split("/")[0] if "/" in target else None
            where = f"{source.relative_to(root)}:{number}"
            if own is not None and folder is None and not (compute / own / target).exists() and target not in ("srbf_layout.h", "btf_version.h"):
                problems.append(f'{where}: #include "{target}" names no folder (include compute/ headers as "folder/{target}")')
            if folder in LIBRARY_FOLDERS and folder != own and folder not in allowed:
                problems.append(f'{where}: #include "{target}": {own or source.parent.relative_to(root)} may not use {folder}/')

    for folder in sorted(folders & LIBRARY_FOLDERS):
        for source in sorted((compute / folder).rglob("*")):
            if source.suffix in (".h", ".cpp"):
                check(source, MAY_USE[folder], folder)
    for folder, allowed in PROGRAMS.items():
        base = root / folder
        sources = base.glob("*") if folder == "client" else base.rglob("*")
        for source in sorted(sources):
            if source.is_file() and source.suffix in (".h", ".cpp"):
                check(source, allowed, None)
    for problem in problems:
        print(problem)
    print(f"layering: {len(problems)} problem(s)" if problems else "layering: every include follows docs/ARCHITECTURE.md")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
