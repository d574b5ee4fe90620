# A tubeguard campaign as a Kubernetes Indexed Job: pod i of N runs shard i/N of the campaign
# (the ConfigMap's campaign.json) into /out/shard-i on a shared volume; campaign-merge-job.yaml
# then merges the shards into /out/merged. Not tested here (no cluster): written against the
# batch/v1 Job API (completionMode: Indexed, Kubernetes 1.24 or later).
#
# The image is deploy/Dockerfile's (`docker build -f deploy/Dockerfile -t tubeguard .`, pushed
# where the cluster pulls from); its entrypoint is /usr/bin/tubeguard. To run a campaign:
#   kubectl create configmap tubeguard-campaign --from-file=campaign.json=my-campaign.json \
#     --dry-run=client -o yaml | kubectl apply -f -      # replaces the example below
#   kubectl apply -f deploy/kubernetes/campaign-indexed-job.yaml
#   kubectl wait --for=condition=complete job/tubeguard-campaign --timeout=24h
#   kubectl apply -f deploy/kubernetes/campaign-merge-job.yaml
#   kubectl wait --for=condition=complete job/tubeguard-campaign-merge --timeout=1h
# and read /out/merged from the volume (e.g. kubectl cp from a pod that mounts it).
# The base scenario must be inline in the document (a "base" path would have to be in the
# ConfigMap too). The shard count is written twice below: completions and SHARDS must agree.
# A failed pod is replaced by one of the same index (backoffLimit counts the failures of all
# indexes); with --resume it keeps the runs its shard already recorded and runs the rest.
apiVersion: v1
kind: ConfigMap
metadata:
  name: tubeguard-campaign
data:
  campaign.json: |
    {
      "name": "example",
      "base": {
        "name": "fig5-60s",
        "plant": {"model": "coupled_tanks", "params": {"alpha1": 1.75, "alpha2": 0.1544}, "dt": 0.1, "x0": [0.0, 0.0]},
        "controller": {"horizon": 20, "setpoint": [0.8, 0.8],
                       "tube": {"enabled": true, "radius": 0.01, "norm": "l2", "soft_penalty": 1e4}},
        "detector": {"type": "cusum", "delta": 0.01, "threshold": 0.1},
        "noise": {"sensor_std": [0.002, 0.002], "seed": 11},
        "attacks": [
          {"channel": "actuator", "index": 0, "start": 50.0, "profile": {"type": "ramp", "slope": 0.01}}
        ],
        "duration": 60.0
      },
      "grid": {"controller.tube.radius": [0.01, 0.02]},
      "seeds": {"from": 1, "count": 3},
      "sweeps": {"primary": {"threshold": [0.05, 0.1, 0.2]}}
    }
---
# Every pod writes to it, possibly from different nodes: ReadWriteMany (NFS, CephFS, ...).
# Set storageClassName to such a class of the cluster.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: tubeguard-campaign-out
spec:
  accessModes: ["ReadWriteMany"]
  resources:
    requests:
      storage: 1Gi
---
apiVersion: batch/v1
kind: Job
metadata:
  name: tubeguard-campaign
spec:
  completionMode: Indexed
  completions: 4   # the number of shards: SHARDS below must be the same
  parallelism: 4   # how many shards run at once
  backoffLimit: 8
  template:
    spec:
      restartPolicy: Never
      # The image runs as its tubeguard user, whose uid the package picks at install. fsGroup
      # adds this group to the process and gives it the volume (where the volume type lets
      # Kubernetes set ownership; otherwise make /out writable to the user some other way).
      securityContext:
        fsGroup: 2000
      containers:
        - name: shard
          image: tubeguard:latest   # deploy/Dockerfile's image, in a registry the nodes pull from
          imagePullPolicy: IfNotPresent
          env:
            - name: SHARDS
              value: "4"
            - name: JOBS   # solver threads of a shard: match the CPU request
              value: "1"
          # The Job controller adds JOB_COMPLETION_INDEX to the env of every pod of an Indexed
          # Job; the kubelet expands $(VAR) in args from the env, no shell is involved.
          args:
            - campaign
            - /campaign/campaign.json
            - --shard
            - $(JOB_COMPLETION_INDEX)/$(SHARDS)
            - --out
            - /out/shard-$(JOB_COMPLETION_INDEX)
            - --jobs
            - $(JOBS)
            - --resume
            - --quiet
          resources:
            requests:
              cpu: "1"
              memory: 256Mi
            limits:
              memory: 1Gi
          volumeMounts:
            - name: campaign
              mountPath: /campaign
              readOnly: true
            - name: out
              mountPath: /out
      volumes:
        - name: campaign
          configMap:
            name: tubeguard-campaign
        - name: out
          persistentVolumeClaim:
            claimName: tubeguard-campaign-out
