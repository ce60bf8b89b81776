# Write /var/lib/btf/models/wool.btfm from the merged levels.
# Written by scripts/btf-k8s-manifests; see docs/CLUSTER.md.
apiVersion: batch/v1
kind: Job
metadata:
  labels:
    app.kubernetes.io/name: btf-shard
    app.kubernetes.io/part-of: btf
    btf/fit: btf
    btf/step: finish
  name: btf-finish
spec:
  backoffLimit: 2
  template:
    metadata:
      labels:
        app.kubernetes.io/name: btf-shard
        app.kubernetes.io/part-of: btf
        btf/fit: btf
        btf/step: finish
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
        - finish
        - "--work"
        - /var/lib/btf/work/wool
        - "-o"
        - /var/lib/btf/models/wool.btfm
        volumeMounts:
        - name: work
          mountPath: /var/lib/btf
      volumes:
      - name: work
        persistentVolumeClaim:
          claimName: btf-work
