# The merge of the shards campaign-indexed-job.yaml wrote: /out/shard-* into /out/merged
# (campaign.json, runs/, runs.csv, summary.csv, summary.json, figures/, timings.csv). Apply it
# once that Job is complete (see the commands at the top of campaign-indexed-job.yaml); a shard
# missing or incomplete makes the merge fail rather than summarize part of the campaign. Not
# tested here (no cluster).
apiVersion: batch/v1
kind: Job
metadata:
  name: tubeguard-campaign-merge
spec:
  backoffLimit: 2
  template:
    spec:
      restartPolicy: Never
      securityContext:
        fsGroup: 2000   # as in campaign-indexed-job.yaml
      containers:
        - name: merge
          image: tubeguard:latest   # deploy/Dockerfile's image, in a registry the nodes pull from
          imagePullPolicy: IfNotPresent
          # A shell for the glob: the image's entrypoint is tubeguard itself.
          command: ["/bin/sh", "-c"]
          args:
            - exec /usr/bin/tubeguard campaign merge /out/shard-* --out /out/merged
          resources:
            requests:
              cpu: "1"
              memory: 256Mi
          volumeMounts:
            - name: out
              mountPath: /out
      volumes:
        - name: out
          persistentVolumeClaim:
            claimName: tubeguard-campaign-out
