# The learner's run dir: checkpoints (a restarted learner resumes from the newest valid one),
# TensorBoard logs, the exported policy. One learner writes it: ReadWriteOnce.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: wbc-runs
  namespace: wbc
  labels:
    app.kubernetes.io/part-of: wbc
    app.kubernetes.io/component: learner
spec:
  accessModes: ["ReadWriteOnce"]
  # storageClassName: unset = the cluster's default class.
  resources:
    requests:
      storage: 10Gi
