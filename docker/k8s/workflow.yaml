# The whole fit as one Argo Workflows DAG: argo submit workflow.yaml (its service account must be allowed to create Jobs).
# Written by scripts/btf-k8s-manifests; see docs/CLUSTER.md.
apiVersion: argoproj.io/v1alpha1
kind: Workflow
metadata:
  generateName: btf-fit-
  labels:
    app.kubernetes.io/part-of: btf
    btf/fit: btf
spec:
  entrypoint: fit
  securityContext:
    runAsNonRoot: true
    runAsUser: 10001
    runAsGroup: 10001
    fsGroup: 10001
  volumes:
  - name: work
    persistentVolumeClaim:
      claimName: btf-work
  templates:
  - name: fit
    dag:
      tasks:
      - name: l8-shards
        template: l8-shards
      - name: l8-merge
        template: merge
        dependencies:
        - l8-shards
        arguments:
          parameters:
          - name: level
            value: "8"
      - name: l3-shards
        template: l3-shards
        dependencies:
        - l8-merge
      - name: l3-merge
        template: merge
        dependencies:
        - l3-shards
        arguments:
          parameters:
          - name: level
            value: "3"
      - name: l2-shards
        template: l2-shards
        dependencies:
        - l3-merge
      - name: l2-merge
        template: merge
        dependencies:
        - l2-shards
        arguments:
          parameters:
          - name: level
            value: "2"
      - name: l1-shards
        template: l1-shards
        dependencies:
        - l2-merge
      - name: l1-merge
        template: merge
        dependencies:
        - l1-shards
        arguments:
          parameters:
          - name: level
            value: "1"
      - name: l0-shards
        template: l0-shards
        dependencies:
        - l1-merge
      - name: l0-merge
        template: merge
        dependencies:
        - l0-shards
        arguments:
          parameters:
          - name: level
            value: "0"
      - name: finish
        template: finish
        dependencies:
        - l0-merge
  - name: l8-shards
    resource:
      action: create
      setOwnerReference: true
      successCondition: "status.succeeded > 0"
      failureCondition: status.failedIndexes
      manifest: |
        apiVersion: batch/v1
        kind: Job
        metadata:
          labels:
            app.kubernetes.io/name: btf-shard
            app.kubernetes.io/part-of: btf
            btf/fit: btf
            btf/step: shards
            btf/level: "8"
          generateName: btf-l8-shards-
        spec:
          completionMode: Indexed
          completions: 1
          parallelism: 1
          backoffLimitPerIndex: 2
          maxFailedIndexes: 0
          template:
            metadata:
              labels:
                app.kubernetes.io/name: btf-shard
                app.kubernetes.io/part-of: btf
                btf/fit: btf
                btf/step: shards
                btf/level: "8"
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
                - "8"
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
  - name: l3-shards
    resource:
      action: create
      setOwnerReference: true
      successCondition: "status.succeeded > 0"
      failureCondition: status.failedIndexes
      manifest: |
        apiVersion: batch/v1
        kind: Job
        metadata:
          labels:
            app.kubernetes.io/name: btf-shard
            app.kubernetes.io/part-of: btf
            btf/fit: btf
            btf/step: shards
            btf/level: "3"
          generateName: btf-l3-shards-
        spec:
          completionMode: Indexed
          completions: 1
          parallelism: 1
          backoffLimitPerIndex: 2
          maxFailedIndexes: 0
          template:
            metadata:
              labels:
                app.kubernetes.io/name: btf-shard
                app.kubernetes.io/part-of: btf
                btf/fit: btf
                btf/step: shards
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
                - run
                - "--work"
                - /var/lib/btf/work/wool
                - "--level"
                - "3"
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
  - name: l2-shards
    resource:
      action: create
      setOwnerReference: true
      successCondition: "status.succeeded > 3"
      failureCondition: status.failedIndexes
      manifest: |
        apiVersion: batch/v1
        kind: Job
        metadata:
          labels:
            app.kubernetes.io/name: btf-shard
            app.kubernetes.io/part-of: btf
            btf/fit: btf
            btf/step: shards
            btf/level: "2"
          generateName: btf-l2-shards-
        spec:
          completionMode: Indexed
          completions: 4
          parallelism: 4
          backoffLimitPerIndex: 2
          maxFailedIndexes: 0
          template:
            metadata:
              labels:
                app.kubernetes.io/name: btf-shard
                app.kubernetes.io/part-of: btf
                btf/fit: btf
                btf/step: shards
                btf/level: "2"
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
                - "2"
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
  - name: l1-shards
    resource:
      action: create
      setOwnerReference: true
      successCondition: "status.succeeded > 15"
      failureCondition: status.failedIndexes
      manifest: |
        apiVersion: batch/v1
        kind: Job
        metadata:
          labels:
            app.kubernetes.io/name: btf-shard
            app.kubernetes.io/part-of: btf
            btf/fit: btf
            btf/step: shards
            btf/level: "1"
          generateName: btf-l1-shards-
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
                btf/level: "1"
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
                - "1"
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
  - name: l0-shards
    resource:
      action: create
      setOwnerReference: true
      successCondition: "status.succeeded > 15"
      failureCondition: status.failedIndexes
      manifest: |
        apiVersion: batch/v1
        kind: Job
        metadata:
          labels:
            app.kubernetes.io/name: btf-shard
            app.kubernetes.io/part-of: btf
            btf/fit: btf
            btf/step: shards
            btf/level: "0"
          generateName: btf-l0-shards-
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
  - name: merge
    inputs:
      parameters:
      - name: level
    retryStrategy:
      limit: 2
      retryPolicy: OnFailure
    container:
      image: registry.example/btf-server-gpu:1
      command:
      - btf-shard
      - merge
      - "--work"
      - /var/lib/btf/work/wool
      - "--level"
      - "{{inputs.parameters.level}}"
      volumeMounts:
      - name: work
        mountPath: /var/lib/btf
  - name: finish
    retryStrategy:
      limit: 2
      retryPolicy: OnFailure
    container:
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
