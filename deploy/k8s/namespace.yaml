# Everything of one training cluster lives in this namespace.
apiVersion: v1
kind: Namespace
metadata:
  name: wbc
  labels:
    app.kubernetes.io/part-of: wbc
