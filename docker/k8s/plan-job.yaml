# btf-shard plan: reads the dataset, builds the level store and writes plan.json in the work folder.
# Written by scripts/btf-k8s-manifests; see docs/CLUSTER.md.
apiVersion: batch/v1
kind: Job
metadata:
  labels:
    app.kubernetes.io/name: btf-shard
    app.kubernetes.io/part-of: btf
    btf/fit: btf
    btf/step: plan
  name: btf-plan
spec:
  backoffLimit: 2
  template:
    metadata:
      labels:
        app.kubernetes.io/name: btf-shard
        app.kubernetes.io/part-of: btf
        btf/fit: btf
        btf/step: plan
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
        - plan
        - /var/lib/btf/datasets/wool
        - "--work"
        - /var/lib/btf/work/wool
        - "--shards"
        - "16"
        - "--lobes"
        - "20"
        volumeMounts:
        - name: work
          mountPath: /var/lib/btf
      volumes:
      - name: work
        persistentVolumeClaim:
          claimName: btf-work
