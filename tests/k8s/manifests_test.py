#!/usr/bin/env python3
"""Kubernetes.Manifests: scripts/btf-k8s-manifests on a sample plan.json writes manifests that parse
(PyYAML, Debian's python3-yaml) and say what the sharded fit needs: an Indexed Job per level with
completions = parallelism = the level's shards, backoffLimitPerIndex, the shard from
$JOB_COMPLETION_INDEX, the shared claim, the GPU limit; merge and finish Jobs; an Argo DAG whose
levels run coarsest first, each after the previous level's merge, built from the same Job template.

    manifests_test.py      (exit 77, saying why, when PyYAML is not installed)
"""

import json
import os
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
GENERATOR = os.path.join(HERE, "..", "..", "scripts", "btf-k8s-manifests")

try:
    import yaml
except ImportError:
    print("SKIPPED: PyYAML is not installed (python3-yaml; scripts/install-deps.sh installs it)")
    sys.exit(77)

PLAN = {"levels": [{"level": 6, "tiles": 1, "shards": 1}, {"level": 5, "tiles": 1, "shards": 1},
                   {"level": 1, "tiles": 16, "shards": 8}, {"level": 0, "tiles": 64, "shards": 8}],
        "shards": 8}
WORK = "/var/lib/btf/work/wool"
failures = []


def expect(ok, what):
    if not ok:
        failures.append(what)
        print(f"FAILED: {what}", flush=True)


def load(path):
    with open(path) as f:
        docs = [d for d in yaml.safe_load_all(f) if d is not None]
    expect(len(docs) == 1, f"{path}: one object, not {len(docs)}")
    return docs[0]


def generate(out, *args):
    r = subprocess.run([sys.executable, GENERATOR, *args, "-o", out], capture_output=True, text=True)
    if r.returncode != 0:
        print(r.stdout, r.stderr)
        raise SystemExit(f"FAILED: btf-k8s-manifests {' '.join(args)} exited {r.returncode}")
    return r.stdout.split()


def pod(job):
    return job["spec"]["template"]["spec"]


def check_pod(name, spec, command, gpus):
    expect(spec["restartPolicy"] == "Never", f"{name}: restartPolicy Never (backoffLimitPerIndex needs it)")
    c = spec["containers"][0]
    expect(c["command"] == command, f"{name}: command {c['command']} != {command}")
    expect(c["image"] == "registry.example/btf-server-gpu:1", f"{name}: image")
    expect({"name": "work", "mountPath": "/var/lib/btf"} in c["volumeMounts"], f"{name}: the claim mounted at /var/lib/btf")
    expect(spec["volumes"] == [{"name": "work", "persistentVolumeClaim": {"claimName": "fits-rwx"}}],
           f"{name}: the shared claim fits-rwx")
    expect(spec["securityContext"]["runAsNonRoot"] is True, f"{name}: runs as non-root")
    limits = c.get("resources", {}).get("limits", {})
    if gpus:
        expect(limits.get("nvidia.com/gpu") == gpus, f"{name}: nvidia.com/gpu limit {gpus}")
        expect(limits.get("memory") == "8Gi" and c["resources"]["requests"].get("cpu") == "4", f"{name}: cpu/memory")
    else:
        expect("nvidia.com/gpu" not in limits, f"{name}: no GPU")


def main():
    tmp = tempfile.mkdtemp(prefix="btf-k8s-test-")
    plan_path = os.path.join(tmp, "plan.json")
    with open(plan_path, "w") as f:
        json.dump(PLAN, f)
    out = os.path.join(tmp, "out")
    common = ["--work", WORK, "--image", "registry.example/btf-server-gpu:1", "--pvc", "fits-rwx",
              "--namespace", "fits", "--name", "wool", "--retries", "3"]

    # The plan Job: btf-shard plan with the fit options.
    generate(out, "plan", "/var/lib/btf/data/wool.zip", "--shards", "8", *common, "--lobes", "8", "--tile", "16")
    plan_job = load(os.path.join(out, "plan-job.yaml"))
    expect(plan_job["kind"] == "Job" and plan_job["metadata"]["name"] == "wool-plan", "plan Job named wool-plan")
    check_pod("plan", pod(plan_job), ["btf-shard", "plan", "/var/lib/btf/data/wool.zip", "--work", WORK,
                                      "--shards", "8", "--lobes", "8", "--tile", "16"], 0)
    claim = load(os.path.join(out, "pvc.yaml"))
    expect(claim["kind"] == "PersistentVolumeClaim" and claim["spec"]["accessModes"] == ["ReadWriteMany"],
           "pvc.yaml: a ReadWriteMany claim")

    # The level Jobs, merges, finish.
    written = generate(out, "fit", plan_path, *common, "--gpus", "1", "--cpu", "4", "--memory", "8Gi",
                       "--model", "/var/lib/btf/models/wool.btfm")
    steps = [p for p in written if os.path.basename(p)[:2].isdigit()]
    expect(len(steps) == 2 * len(PLAN["levels"]) + 1, f"one file per step: {steps}")
    standalone = {}
    for i, level in enumerate(PLAN["levels"]):
        L, S = level["level"], level["shards"]
        shards = load(steps[2 * i])
        expect(os.path.basename(steps[2 * i]) == f"{2 * i:02d}-level-{L}-shards.yaml", f"order of {steps[2 * i]}")
        name = f"wool-l{L}-shards"
        expect(shards["kind"] == "Job" and shards["apiVersion"] == "batch/v1", f"{name}: a batch/v1 Job")
        expect(shards["metadata"]["name"] == name and shards["metadata"]["namespace"] == "fits", f"{name}: name, namespace")
        spec = shards["spec"]
        expect(spec["completionMode"] == "Indexed", f"{name}: completionMode Indexed")
        expect(spec["completions"] == S and spec["parallelism"] == S, f"{name}: completions = parallelism = {S}")
        expect(spec["backoffLimitPerIndex"] == 3, f"{name}: backoffLimitPerIndex 3")
        expect("backoffLimit" not in spec, f"{name}: no job-wide backoffLimit beside the per-index one")
        expect(shards["metadata"]["labels"]["btf/level"] == str(L), f"{name}: level label")
        command = ["btf-shard", "run", "--work", WORK, "--level", str(L)]
        check_pod(name, pod(shards), command, 1)  # the shard comes from $JOB_COMPLETION_INDEX: no --shard
        env = {e["name"]: e["value"] for e in pod(shards)["containers"][0].get("env", [])}
        expect(env.get("NVIDIA_DRIVER_CAPABILITIES") == "graphics,compute,utility", f"{name}: NVIDIA capabilities")
        standalone[L] = shards
        merge = load(steps[2 * i + 1])
        expect(merge["metadata"]["name"] == f"wool-l{L}-merge" and "completionMode" not in merge["spec"],
               f"level {L}: a plain merge Job")
        expect(merge["spec"]["backoffLimit"] == 3, f"level {L} merge: backoffLimit 3")
        check_pod(f"wool-l{L}-merge", pod(merge), ["btf-shard", "merge", "--work", WORK, "--level", str(L)], 0)
    finish = load(steps[-1])
    check_pod("finish", pod(finish), ["btf-shard", "finish", "--work", WORK, "-o", "/var/lib/btf/models/wool.btfm"], 0)

    # The Argo DAG: levels coarsest first, each after the previous merge; its Jobs are the same
    # template as the standalone ones (only generateName differs).
    wf = load(os.path.join(out, "workflow.yaml"))
    expect(wf["apiVersion"] == "argoproj.io/v1alpha1" and wf["kind"] == "Workflow", "workflow.yaml: an Argo Workflow")
    templates = {t["name"]: t for t in wf["spec"]["templates"]}
    tasks = {t["name"]: t for t in templates[wf["spec"]["entrypoint"]]["dag"]["tasks"]}
    prev = None
    for level in PLAN["levels"]:
        L, S = level["level"], level["shards"]
        t = tasks[f"l{L}-shards"]
        expect(t.get("dependencies", []) == ([prev] if prev else []), f"l{L}-shards waits on {prev}")
        res = templates[t["template"]]["resource"]
        expect(res["action"] == "create" and res["successCondition"] == f"status.succeeded > {S - 1}",
               f"l{L}-shards: success when {S} indexes succeeded")
        expect(res["failureCondition"] == "status.failedIndexes", f"l{L}-shards: failure on a failed index")
        embedded = yaml.safe_load(res["manifest"])
        expect(embedded["metadata"].pop("generateName") == f"wool-l{L}-shards-", f"l{L}: generateName")
        reference = json.loads(json.dumps(standalone[L]))
        reference["metadata"].pop("name")
        expect(embedded == reference, f"l{L}: the workflow's Job is the standalone Job")
        m = tasks[f"l{L}-merge"]
        expect(m["dependencies"] == [f"l{L}-shards"], f"l{L}-merge waits on l{L}-shards")
        expect(m["arguments"]["parameters"] == [{"name": "level", "value": str(L)}], f"l{L}-merge: level parameter")
        prev = f"l{L}-merge"
    expect(tasks["finish"]["dependencies"] == [prev], "finish waits on the last merge")
    expect(len(tasks) == 2 * len(PLAN["levels"]) + 1, "no other tasks")
    expect(templates["merge"]["container"]["command"][-1] == "{{inputs.parameters.level}}", "merge takes its level")
    expect(wf["spec"]["volumes"][0]["persistentVolumeClaim"]["claimName"] == "fits-rwx", "workflow mounts the claim")

    # The kubectl driver script is valid sh and applies the files in order.
    script = os.path.join(out, "run-with-kubectl.sh")
    expect(subprocess.run(["sh", "-n", script]).returncode == 0, "run-with-kubectl.sh parses")
    with open(script) as f:
        applied = [l.split()[-1] for l in f if l.startswith("kubectl $NS apply")]
    expect(applied == [os.path.basename(p) for p in steps], "run-with-kubectl.sh applies every step in order")

    # Bad input is refused with a message.
    bad = os.path.join(tmp, "bad.json")
    with open(bad, "w") as f:
        f.write('{"levels": []}')
    r = subprocess.run([sys.executable, GENERATOR, "fit", bad, "--work", WORK, "-o", out], capture_output=True, text=True)
    expect(r.returncode != 0 and "no levels" in r.stderr, "an empty plan is refused")

    subprocess.run(["rm", "-rf", tmp])
    if failures:
        print(f"{len(failures)} check(s) failed")
        return 1
    print("all manifest checks passed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
