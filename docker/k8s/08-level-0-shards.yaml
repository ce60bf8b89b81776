# Level 0: 64 tiles in 16 shards, one pod per shard ($JOB_COMPLETION_INDEX).
# Written by scripts/btf-k8s-manifests; see docs/CLUSTER.md.
apiVersion: batch/v1
kind: Job
metadata:
  labels:
    app.kubernetes.io/name: btf-shard
    app.kubernetes.io/part-of: btf
    btf/fit: btf
    btf/step: shards
    btf/level: "0"
  name: btf-l0-shards
spec:
  completionMode: Indexed
  completions: 16
  parallelism: 16
  backoffLimitPerIndex: 2
  maxFailedIndexes: 0
  template:
    metadata:
      labels:
        app.kubernetes.io/name: btf-shard
        app.kubernetes.io/part-of: btf
        btf/fit: btf
        btf/step: shards
        btf/level: "0"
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
        - run
        - "--work"
        - /var/lib/btf/work/wool
        - "--level"
        - "0"
        volumeMounts:
        - name: work
          mountPath: /var/lib/btf
        env:
        - name: NVIDIA_DRIVER_CAPABILITIES
          value: "graphics,compute,utility"
        resources:
          limits:
            nvidia.com/gpu: 1
      volumes:
      - name: work
        persistentVolumeClaim:
          claimName: btf-work
