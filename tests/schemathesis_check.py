#!/usr/bin/env python3
"""Schemathesis against proto/openapi.yaml and the real btf-server.

Makes (once, in the build folder) a virtual environment with a pinned Schemathesis from PyPI,
starts btf-server on a free loopback port with a fresh data folder, uploads a small synthetic
dataset and fits it (so that the generated requests can reach real datasets, jobs, models and
report files), then runs every Schemathesis check on every operation of the document. Exits with
Schemathesis's status; 77 (ctest: skipped) when PyPI cannot be reached to make the environment.
"""
import argparse
import json
import os
import pathlib
import signal
import subprocess
import sys
import tempfile
import time
import urllib.request
import zipfile

from python_venv import ensure_venv

SCHEMATHESIS = "schemathesis==4.32.5"
# Every check of that version, enabled in the configuration (on the command line, --checks all would
# override the per-operation settings below).
ALL_CHECKS = ["not_a_server_error", "status_code_conformance", "content_type_conformance", "response_headers_conformance",
              "response_schema_conformance", "negative_data_rejection", "positive_data_acceptance", "missing_required_header",
              "unsupported_method", "allow_header_conformance", "use_after_free", "ensure_resource_availability", "ignored_auth",
              "object_level_authorization"]


def log(message):
    print(f"schemathesis_check: {message}", flush=True)


def request(base, token, method, path, body=None, content_type=None):
    req = urllib.request.Request(base + path, data=body, method=method)
    req.add_header("Authorization", f"Bearer {token}")
    if content_type:
        req.add_header("Content-Type", content_type)
    with urllib.request.urlopen(req, timeout=60) as response:
        return json.loads(response.read())


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--server", required=True, help="the btf-server binary")
    parser.add_argument("--synth", required=True, help="the btf-synth binary (makes the dataset)")
    parser.add_argument("--schema", required=True, help="proto/openapi.yaml")
    parser.add_argument("--venv", required=True, help="where the virtual environment lives (reused)")
    parser.add_argument("--max-examples", type=int, default=100)
    # A fixed seed makes the suite's runs reproducible (CI must not fail by chance); explore with
    # --seed random, and fix what it finds.
    parser.add_argument("--seed", default="20261213", help="Schemathesis's seed, or 'random'")
    args = parser.parse_args()
    args.schema = str(pathlib.Path(args.schema).resolve())
    tool = ensure_venv(pathlib.Path(args.venv), [SCHEMATHESIS], log).parent / "schemathesis"

    with tempfile.TemporaryDirectory(prefix="btf-schemathesis-") as tmp:
        tmp = pathlib.Path(tmp)
        (tmp / "dirs.txt").write_text("0 0\n45 0\n45 180\n")
        subprocess.run([args.synth, "--size", "4", "--lights", str(tmp / "dirs.txt"), "--views", str(tmp / "dirs.txt"),
                        "-o", str(tmp / "sample")], check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        with zipfile.ZipFile(tmp / "sample.zip", "w") as z:
            for f in sorted((tmp / "sample").rglob("*")):
                if f.is_file():
                    z.write(f, f.relative_to(tmp / "sample"))

        server_log = open(tmp / "server.log", "w")
        server = subprocess.Popen([args.server, "--data-dir", str(tmp / "data"), "--listen", "127.0.0.1:0"],
                                  stdout=subprocess.PIPE, stderr=server_log, text=True)
        try:
            line = server.stdout.readline()  # "btf-server: listening on http://127.0.0.1:PORT (data ...)"
            if "listening on " not in line:
                log(f"the server did not start: {line!r}; its log: {(tmp / 'server.log').read_text()}")
                return 1
            base = line.split("listening on ")[1].split()[0]
            token = (tmp / "data" / "token").read_text().strip()
            for _ in range(600):
                try:
                    with urllib.request.urlopen(base + "/health", timeout=5) as r:
                        if r.status == 200:
                            break
                except OSError:
                    pass
                time.sleep(0.1)
            dataset = request(base, token, "POST", "/v1/datasets", (tmp / "sample.zip").read_bytes(), "application/zip")["id"]
            job = request(base, token, "POST", "/v1/jobs",
                          json.dumps({"dataset": dataset, "options": {"lobes": 2, "iterations": 5}}).encode(),
                          "application/json")["id"]
            for _ in range(1200):
                if request(base, token, "GET", f"/v1/jobs/{job}")["done"]:
                    break
                time.sleep(0.1)

            # Real ids for the path parameters (Schemathesis varies them too); an upload of random
            # bytes is not a dataset, so that operation is not expected to accept schema-valid bodies,
            # and a schema-valid Range may lie beyond the model's end (416).
            checks = "\n".join(f"checks.{name}.enabled = true" for name in ALL_CHECKS)
            (tmp / "schemathesis.toml").write_text(f"""{checks}

[[operations]]
include-path-regex = "^/v1/datasets/"
parameters = {{ "path.id" = "{dataset}" }}

[[operations]]
include-path-regex = "^/v1/jobs/"
parameters = {{ "path.id" = "{job}", "path.name" = "convergence.svg" }}

[[operations]]
include-path = "/v1/datasets"
include-method = "POST"
checks.positive_data_acceptance.enabled = false

[[operations]]
include-path = "/v1/jobs/{{id}}/model"
checks.positive_data_acceptance.expected-statuses = ["2XX", "3XX", 401, 403, 404, 409, 416]
""")
            log(f"server {base}, dataset {dataset}, job {job}")
            run = subprocess.run([str(tool), "--no-color", "--config-file", str(tmp / "schemathesis.toml"), "run", args.schema,
                                  "--url", base, "--header", f"Authorization: Bearer {token}",
                                  "--max-examples", str(args.max_examples), "--workers", "1", "--request-timeout", "30"] +
                                 ([] if args.seed == "random" else ["--seed", args.seed]),
                                 cwd=tmp)
            with urllib.request.urlopen(base + "/health", timeout=5) as r:
                healthy = r.status == 200
            if not healthy:
                log("the server is not healthy after the run")
                return 1
            return run.returncode
        finally:
            server.send_signal(signal.SIGTERM)
            try:
                status = server.wait(timeout=60)
            except subprocess.TimeoutExpired:
                server.kill()
                status = -1
            if status != 0:
                log(f"the server ended with status {status}; its log's end:\n" +
                    "".join((tmp / "server.log").read_text().splitlines(True)[-30:]))


if __name__ == "__main__":
    sys.exit(main())
