#!/usr/bin/env python3
"""Slurm.ShardedFit: a tile-sharded fit through scripts/btf-slurm-fit on a real single-node Slurm
cluster (tests/slurm/cluster.py) equals btf-fit's, byte for byte, and still does when a shard is
killed in the middle of its run (the driver requeues it).

    sharded_fit_test.py --cli-dir BUILD/cli [--btf-shard PATH] [--keep]

Exits 77 (ctest: skipped), saying why, when Slurm or munge is not installed, when not root, or
when btf-synth, btf-fit or btf-shard is not built. Standard library only.
"""

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import cluster as slurm_cluster  # noqa: E402

DRIVER = os.path.join(HERE, "..", "..", "scripts", "btf-slurm-fit")
SKIP = 77

# A small dataset: 64x64 texels under 7 light x 7 view directions. With 8-texel tiles its levels
# have 64, 16, 4, 1, 1, 1, 1 tiles, so 4 shards split levels 0, 1 and 2 four ways; a shard of level 0
# (16 tiles) fits for about a second, long enough to be killed in the middle.
SIZE = "64"
DIRECTIONS = "0 0\n30 0\n30 90\n30 180\n30 270\n60 45\n60 225\n"
FIT_OPTIONS = ["--lobes", "3", "--iterations", "20", "--subsample-iterations", "10", "--tile", "8"]
SHARDS = 4
KILLED_LEVEL, KILLED_SHARD = 0, 1


def skip(why):
    print(f"SKIPPED: {why}")
    sys.exit(SKIP)


def log(msg):
    print(f"[{time.strftime('%H:%M:%S')}] {msg}", flush=True)


def check(ok, msg):
    if not ok:
        print(f"FAILED: {msg}", flush=True)
        raise SystemExit(1)


def same_bytes(a, b):
    with open(a, "rb") as fa, open(b, "rb") as fb:
        return fa.read() == fb.read()


def shard_process(work, level, shard):
    """The pid of `btf-shard run --work WORK --level L --shard K` (matched on its exact argv)."""
    want = ["run", "--work", work, "--level", str(level), "--shard", str(shard)]
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/cmdline", "rb") as f:
                argv = f.read().decode(errors="replace").split("\0")[:-1]
        except OSError:
            continue
        for i, word in enumerate(argv[:2]):  # the program, or a script's interpreter and the script
            if os.path.basename(word) == "btf-shard" and argv[i + 1:i + 8] == want:
                return int(entry)
    return None


def run_driver(cluster, dataset, model, work, btf_shard, background=False):
    argv = [sys.executable, DRIVER, dataset, "-o", model, "--work", work, "--shards", str(SHARDS),
            "--btf-shard", btf_shard, "--poll", "0.5", "--retries", "2"] + FIT_OPTIONS
    log("$ " + " ".join(argv[1:]))
    p = subprocess.Popen(argv, env=cluster.env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines = []

    def pump():
        for line in p.stdout:
            lines.append(line)
            print("    " + line, end="", flush=True)

    t = threading.Thread(target=pump, daemon=True)
    t.start()

    def wait(timeout):
        try:
            rc = p.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            p.send_signal(signal.SIGINT)  # the driver cancels its jobs
            p.wait(timeout=30)
            check(False, f"btf-slurm-fit did not finish in {timeout} s")
        t.join(timeout=10)
        return rc, "".join(lines)

    if background:
        return p, wait
    return wait(240)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--cli-dir", required=True, help="the build's cli/ folder (btf-synth, btf-fit, btf-shard)")
    ap.add_argument("--btf-shard", help="btf-shard (default: CLI_DIR/btf-shard)")
    ap.add_argument("--keep", action="store_true", help="keep the temporary folder")
    a = ap.parse_args()

    missing = slurm_cluster.missing_programs()
    if missing:
        skip("Slurm/munge not installed (" + ", ".join(missing) + "; scripts/install-deps.sh installs slurm-wlm and munge)")
    if os.geteuid() != 0:
        skip("the test cluster's daemons run as root (SlurmUser=root): run as root")
    synth, fit = os.path.join(a.cli_dir, "btf-synth"), os.path.join(a.cli_dir, "btf-fit")
    btf_shard = os.path.abspath(a.btf_shard or os.path.join(a.cli_dir, "btf-shard"))
    for prog in (synth, fit, btf_shard):
        if not os.access(prog, os.X_OK):
            skip(f"{prog} is not built")

    tmp = tempfile.mkdtemp(prefix="btf-slurm-test-")
    os.chmod(tmp, 0o711)  # munged wants the folders above its socket searchable
    log(f"folder {tmp}")
    ok = False
    cluster = None
    try:
        with open(os.path.join(tmp, "dirs.txt"), "w") as f:
            f.write(DIRECTIONS)
        dataset = os.path.join(tmp, "dataset")
        subprocess.run([synth, "--size", SIZE, "--lights", os.path.join(tmp, "dirs.txt"), "--views",
                        os.path.join(tmp, "dirs.txt"), "-o", dataset], check=True, stdout=subprocess.DEVNULL)
        reference = os.path.join(tmp, "reference.btfm")
        t0 = time.monotonic()
        subprocess.run([fit, dataset, "-o", reference, "--cache", os.path.join(tmp, "cache")] + FIT_OPTIONS,
                       check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        log(f"btf-fit reference in {time.monotonic() - t0:.1f} s")

        cluster = slurm_cluster.SlurmCluster(os.path.join(tmp, "cluster"), requeue_delay=5)
        try:
            cluster.start()
        except slurm_cluster.ClusterError as e:
            check(False, f"the test cluster did not start: {e}")
        log(f"cluster {cluster.cluster_name} up in {cluster.started_in:.1f} s (SLURM_CONF={cluster.conf})")

        # (a) a 4-way sharded fit equals btf-fit's, byte for byte.
        model_a = os.path.join(tmp, "a", "model.btfm")
        t0 = time.monotonic()
        rc, out = run_driver(cluster, dataset, model_a, os.path.join(tmp, "work-a"), btf_shard)
        check(rc == 0, f"btf-slurm-fit exited {rc}")
        check(out.strip().splitlines()[-1] == model_a, "btf-slurm-fit did not print the model's path last")
        check(os.path.exists(model_a), f"{model_a} not written")
        check(same_bytes(model_a, reference), "the sharded model differs from btf-fit's")
        check(os.path.exists(model_a + ".report.json"), "no report beside the sharded model")
        log(f"(a) sharded fit in {time.monotonic() - t0:.1f} s equals btf-fit's, byte for byte")

        # (b) level 0's shard 1 is killed (SIGKILL) in the middle of its run: the driver requeues
        # it and the model is still btf-fit's.
        work_b = os.path.join(tmp, "work-b")
        model_b = os.path.join(tmp, "b", "model.btfm")
        proc, wait = run_driver(cluster, dataset, model_b, work_b, btf_shard, background=True)
        deadline = time.monotonic() + 180
        victim = None
        while victim is None and proc.poll() is None and time.monotonic() < deadline:
            victim = shard_process(work_b, KILLED_LEVEL, KILLED_SHARD)
            if victim is None:
                time.sleep(0.02)
        check(victim is not None, f"never saw level {KILLED_LEVEL} shard {KILLED_SHARD} run")
        # In the middle of its fit, not at its start (0.7 s or more of start-up here): once it has
        # recorded a tile in its shard's checkpoint or reported a tile in its log, or after 5 s.
        seen = time.monotonic()
        partial = os.path.join(work_b, "shards", f"level_{KILLED_LEVEL}", f"shard_{KILLED_SHARD}",
                               f"level_{KILLED_LEVEL}.tiles")
        shard_log = os.path.join(work_b, "logs", f"L{KILLED_LEVEL}-shard-{KILLED_SHARD}.log")

        def fitting():
            if os.path.exists(partial):
                return "tiles recorded"
            try:
                with open(shard_log, errors="replace") as f:
                    return "tiles reported" if ", tile " in f.read() else None
            except OSError:
                return None

        state = None
        while time.monotonic() - seen < 5 and state is None:
            state = fitting()
            if state is None:
                time.sleep(0.005)
        try:
            os.kill(victim, signal.SIGKILL)
        except ProcessLookupError:
            check(False, f"level {KILLED_LEVEL} shard {KILLED_SHARD} ended before it could be killed: "
                         "make the test's fit longer")
        log(f"killed level {KILLED_LEVEL} shard {KILLED_SHARD} (pid {victim}) {time.monotonic() - seen:.2f} s "
            f"after it started ({state or 'no tile seen yet'})")
        rc, out = wait(240)
        check(rc == 0, f"btf-slurm-fit exited {rc} after the kill")
        check("requeued (retry 1 of 2)" in out, "the driver did not requeue the killed shard")
        check(same_bytes(model_b, reference), "the model after the kill differs from btf-fit's")
        log("(b) killed shard requeued; the model still equals btf-fit's, byte for byte")
        ok = True
    except subprocess.CalledProcessError as e:
        check(False, f"{' '.join(map(str, e.cmd))} exited {e.returncode}")
    finally:
        if cluster is not None:
            if not ok:
                print(cluster.logs(20))
            cluster.stop(remove=False)
        if a.keep or not ok:
            log(f"kept {tmp}")
        else:
            subprocess.run(["rm", "-rf", tmp])
    return 0


if __name__ == "__main__":
    sys.exit(main())
