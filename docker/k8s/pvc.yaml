# An example claim for the work folder: every pod of the fit mounts it (ReadWriteMany).
# Written by scripts/btf-k8s-manifests; see docs/CLUSTER.md.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: btf-work
spec:
  accessModes:
  - ReadWriteMany
  resources:
    requests:
      storage: "100Gi"
