#!/usr/bin/env python3
"""Sharded fits on a real single-node Slurm cluster (tests/slurm/cluster.py): wall time against
workers, the overhead of the chain (plan, barriers, merges, finish, scheduling), and a projection of
a large capture on many workers from the per-texel cost measured here.

    bench_sharded.py --cli-dir BUILD/cli [--size 64] [--shards 1,2,4] [--texel-seconds S]

Prints a table; every number is measured in this run, side by side (the machine is shared). Needs
root, slurm-wlm and munge (as the Slurm test does). The workers here share this machine's cores, so
the scaling is bounded by them: the projection says what the measured costs imply for separate
machines.
"""
import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "tests", "slurm"))
import cluster as slurm_cluster  # noqa: E402

DRIVER = os.path.join(HERE, "..", "scripts", "btf-slurm-fit")
DIRECTIONS = "0 0\n30 0\n30 90\n30 180\n30 270\n60 45\n60 225\n"
FIT_OPTIONS = ["--lobes", "3", "--iterations", "20", "--subsample-iterations", "10", "--tile", "8"]


def timed(argv, env=None):
    start = time.monotonic()
    subprocess.run(argv, check=True, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.monotonic() - start


def pyramid(width, height):
    sizes = [(width, height)]
    while sizes[-1] != (1, 1):
        w, h = sizes[-1]
        sizes.append((max(1, w // 2), max(1, h // 2)))
    return sizes


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cli-dir", required=True)
    p.add_argument("--size", type=int, default=64)
    p.add_argument("--shards", default="1,2,4")
    p.add_argument("--texel-seconds", type=float, default=0.0178,
                   help="seconds per texel of a full-settings fit (J=20, K=3, 6561 pairs) on one lavapipe worker "
                        "(default: the 256x256 corduroy level 0 of docs/MEASUREMENTS.md: 1167 s / 65536 texels)")
    p.add_argument("--projection", default="800x800", help="the capture to project, WxH")
    args = p.parse_args()
    cli = os.path.abspath(args.cli_dir)
    missing = slurm_cluster.missing_programs()
    if missing or os.geteuid() != 0:
        print(f"cannot run: {'missing ' + ', '.join(missing) if missing else 'not root'}")
        return 77

    with tempfile.TemporaryDirectory(prefix="btf-bench-sharded-") as tmp:
        with open(os.path.join(tmp, "dirs.txt"), "w") as f:
            f.write(DIRECTIONS)
        data = os.path.join(tmp, "data")
        subprocess.run([os.path.join(cli, "btf-synth"), "--size", str(args.size), "--lights", f.name, "--views", f.name,
                        "-o", data], check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        single_model = os.path.join(tmp, "single.btfm")
        single = timed([os.path.join(cli, "btf-fit"), data, "-o", single_model, "--cache", os.path.join(tmp, "cache")] + FIT_OPTIONS)
        with open(single_model + ".report.json") as r:
            report = json.load(r)
        level0 = next(l for l in report["levels"] if l["level"] == 0)
        fit_seconds = sum(l["seconds"] for l in report["levels"])
        texel_seconds_here = level0["seconds"] / (level0["width"] * level0["height"])

        rows = []
        with slurm_cluster.SlurmCluster(requeue_delay=5) as cluster:
            env = cluster.env()
            for n in [int(s) for s in args.shards.split(",")]:
                work = os.path.join(tmp, f"work{n}")
                model = os.path.join(tmp, f"sharded{n}.btfm")
                wall = timed([sys.executable, DRIVER, data, "-o", model, "--work", work, "--shards", str(n), "--poll", "0.2",
                              "--btf-shard", os.path.join(cli, "btf-shard")] + FIT_OPTIONS, env=env)
                identical = open(model, "rb").read() == open(single_model, "rb").read()
                with open(os.path.join(work, "plan.json")) as pf:
                    levels = len(json.load(pf)["levels"])
                rows.append((n, wall, identical, levels))

    print(f"sharded fit of {args.size}x{args.size} texels, 7x7 directions, {' '.join(FIT_OPTIONS)}, on one node of "
          f"{os.cpu_count()} cores (lavapipe)")
    print(f"  btf-fit alone: {single:.1f} s wall ({fit_seconds:.1f} s fitting)")
    print(f"  {'workers':>7} {'wall s':>8} {'speed-up':>9} {'btf-fit / it':>12}  identical to btf-fit")
    base = rows[0][1]
    for n, wall, identical, levels in rows:
        print(f"  {n:>7} {wall:>8.1f} {base / wall:>8.2f}x {single / wall:>11.2f}x  {identical}")
    barrier = max(0.0, (rows[0][1] - single) / rows[0][3])  # the chain's cost per level, from the 1-worker run
    w, h = (int(x) for x in args.projection.split("x"))
    texels = sum(a * b for a, b in pyramid(w, h))
    print(f"  per-texel cost at level 0 here: {texel_seconds_here * 1e3:.3f} ms; chain overhead per level: {barrier:.1f} s")
    print(f"projection of a {w}x{h} capture ({texels} texels over {len(pyramid(w, h))} levels) at "
          f"{args.texel_seconds * 1e3:.1f} ms per texel and worker (full settings, lavapipe), {barrier:.1f} s per barrier:")
    for workers in (1, 16, 64):
        levels = pyramid(w, h)
        # Each level takes its texels' time spread over the workers (at least one tile's worth), plus a barrier.
        total = sum(max(a * b / workers, 32 * 32 if a * b > 32 * 32 else a * b) * args.texel_seconds + barrier for a, b in levels)
        print(f"  {workers:>3} workers: {total / 3600:.2f} h ({total:.0f} s)")
    print("  (a GPU worker's per-texel cost was not measured here: no GPU was lent; divide by its speed-up over lavapipe)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
