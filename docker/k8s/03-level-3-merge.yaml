# Level 3: merge its shards, once every shard Job index has succeeded.
# Written by scripts/btf-k8s-manifests; see docs/CLUSTER.md.
apiVersion: batch/v1
kind: Job
metadata:
  labels:
    app.kubernetes.io/name: btf-shard
    app.kubernetes.io/part-of: btf
    btf/fit: btf
    btf/step: merge
    btf/level: "3"
  name: btf-l3-merge
spec:
  backoffLimit: 2
  template:
    metadata:
      labels:
        app.kubernetes.io/name: btf-shard
        app.kubernetes.io/part-of: btf
        btf/fit: btf
        btf/step: merge
        btf/level: "3"
    spec:
      restartPolicy: Never
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
      containers:
      - name: btf-shard
        image: registry.example/btf-server-gpu:1
        command:
        - btf-shard
        - merge
        - "--work"
        - /var/lib/btf/work/wool
        - "--level"
        - "3"
        volumeMounts:
        - name: work
          mountPath: /var/lib/btf
      volumes:
      - name: work
        persistentVolumeClaim:
          claimName: btf-work
