# A campaign as a Kubernetes Indexed Job of 16 shards, then a merge Job
# (docs/campaigns.md, "Clusters").
#
# NEVER RUN: this file has not been applied to a Kubernetes cluster, nor has the image of
# docs/jobs/Containerfile been built by any check of this repository. It is written from
# the Kubernetes documentation and parses as the three objects below (PyYAML); the same
# shards and merge were run on a real Slurm (scripts/slurm-campaign.sh). Expect to fix it
# on first use, and say what you fixed.
#
# Kubernetes has no dependency between Jobs, so the
# objects carry a label `step` and are applied in two steps:
#
#   kubectl apply -f docs/jobs/campaign-job.yaml -l step=run
#   kubectl wait --for=condition=complete job/formation-campaign --timeout=48h
#   kubectl apply -f docs/jobs/campaign-job.yaml -l step=merge
#   kubectl wait --for=condition=complete job/formation-campaign-merge --timeout=1h
#   kubectl logs job/formation-campaign-merge     # the agreement table
#
# Set CAMPAIGN (in the shard Job) to the campaign file, a path inside the image's
# working directory, and both `image:` lines to an image with formation-sim and
# formation-figures on its PATH and the repository's scenarios/ in its working directory
# (docs/jobs/Containerfile builds one). The shard count, 16, is written three times:
# `completions`, `--shard .../16` and the merge's `results-*-of-16.csv`; change all three.

# The out folder, shared by every shard and the merge: it needs a storage class that
# offers ReadWriteMany (NFS, CephFS, EFS, Azure Files, ...).
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: formation-campaign
  labels: {app: formation-campaign, step: run}
spec:
  accessModes: [ReadWriteMany]
  resources:
    requests:
      storage: 1Gi
---
apiVersion: batch/v1
kind: Job
metadata:
  name: formation-campaign
  labels: {app: formation-campaign, step: run}
spec:
  # Pod i gets JOB_COMPLETION_INDEX=i (0 ≤ i < completions) and runs shard i of 16: the
  # runs with id mod 16 = i, into /campaign/results-i-of-16.csv.
  completionMode: Indexed
  completions: 16
  # How many shards run at once; each pod uses the cores of its CPU request below.
  parallelism: 4
  # A failed pod is retried for its own index (Kubernetes >= 1.29); the rerun resumes
  # its shard where it stopped. On older clusters use `backoffLimit: 48` instead.
  backoffLimitPerIndex: 3
  template:
    metadata:
      labels: {app: formation-campaign}
    spec:
      restartPolicy: Never
      containers:
        - name: shard
          image: auv-formation:latest
          env:
            - name: CAMPAIGN
              value: scenarios/campaigns/paper-gains.toml
          # Exit status 3: the shard is complete, but the certificate accepted a run that
          # did not converge. The results are whole, so the pod has succeeded (a retry
          # would only exit 3 again); the merge's agreement table shows those runs.
          command: ["sh", "-c"]
          args:
            - |
              formation-sim campaign "$CAMPAIGN" --out /campaign --shard "$JOB_COMPLETION_INDEX/16" --threads 4
              status=$?
              if [ "$status" -eq 3 ]; then
                echo "note: shard $JOB_COMPLETION_INDEX/16 holds certified runs that did not converge" >&2
                exit 0
              fi
              exit "$status"
          # --threads 4 above is this CPU request.
          resources:
            requests: {cpu: "4", memory: 2Gi}
            limits: {cpu: "4", memory: 4Gi}
          volumeMounts:
            - {name: out, mountPath: /campaign}
      volumes:
        - name: out
          persistentVolumeClaim: {claimName: formation-campaign}
---
# The merge: joins the 16 shards (refused if any run is missing) into merged.csv, draws
# the figures into /campaign/figures/ and prints the agreement table (kubectl logs).
apiVersion: batch/v1
kind: Job
metadata:
  name: formation-campaign-merge
  labels: {app: formation-campaign, step: merge}
spec:
  backoffLimit: 0
  template:
    metadata:
      labels: {app: formation-campaign}
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: auv-formation:latest
          command: ["sh", "-c"]
          args:
            - >-
              set -e;
              formation-sim campaign-merge /campaign/results-*-of-16.csv --out /campaign/merged.csv;
              formation-figures campaign /campaign/merged.csv > /campaign/agreement.md;
              cat /campaign/agreement.md
          volumeMounts:
            - {name: out, mountPath: /campaign}
      volumes:
        - name: out
          persistentVolumeClaim: {claimName: formation-campaign}
