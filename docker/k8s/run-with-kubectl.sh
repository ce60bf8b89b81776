#!/bin/sh
# Written by btf-k8s-manifests: the fit's Jobs in order, each after the one before succeeded (the
# barrier between levels), with kubectl alone. Run from this folder; stops at the first failure.
set -eu
cd "$(dirname "$0")"
NS=''
wait_job() {  # JOB: until it is Complete (exit 0) or Failed (its pods' logs, exit 1)
  while :; do
    s=$(kubectl $NS get job "$1" -o jsonpath='{range .status.conditions[*]}{.type}={.status} {end}')
    case "$s" in
      *Complete=True*) echo "job $1 complete"; return 0 ;;
      *Failed=True*) echo "job $1 failed:" >&2; kubectl $NS logs --tail=20 -l job-name="$1" >&2 || true; exit 1 ;;
    esac
    sleep 5
  done
}
kubectl $NS apply -f 00-level-8-shards.yaml
wait_job btf-l8-shards
kubectl $NS apply -f 01-level-8-merge.yaml
wait_job btf-l8-merge
kubectl $NS apply -f 02-level-3-shards.yaml
wait_job btf-l3-shards
kubectl $NS apply -f 03-level-3-merge.yaml
wait_job btf-l3-merge
kubectl $NS apply -f 04-level-2-shards.yaml
wait_job btf-l2-shards
kubectl $NS apply -f 05-level-2-merge.yaml
wait_job btf-l2-merge
kubectl $NS apply -f 06-level-1-shards.yaml
wait_job btf-l1-shards
kubectl $NS apply -f 07-level-1-merge.yaml
wait_job btf-l1-merge
kubectl $NS apply -f 08-level-0-shards.yaml
wait_job btf-l0-shards
kubectl $NS apply -f 09-level-0-merge.yaml
wait_job btf-l0-merge
kubectl $NS apply -f 10-finish.yaml
wait_job btf-finish
echo 'model written: /var/lib/btf/models/wool.btfm'
