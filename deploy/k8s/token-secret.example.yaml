# NOT part of kustomization.yaml on purpose: `kubectl apply -k` would otherwise reset a real token
# to this placeholder on every apply. Create the real Secret once, out of band:
#
#   head -c 24 /dev/urandom | od -An -tx1 | tr -d ' \n' > wbc_token      # >= 16 printable chars
#   kubectl create namespace wbc --dry-run=client -o yaml | kubectl apply -f -
#   kubectl -n wbc create secret generic wbc-token --from-file=token=wbc_token
#   shred -u wbc_token
#
# (or fill in stringData below and `kubectl apply -f` this file). The placeholder contains spaces,
# which wbc rejects ("characters other than printable ASCII without spaces"), so a cluster
# started with it fails loudly instead of running with a known token.
apiVersion: v1
kind: Secret
metadata:
  name: wbc-token
  namespace: wbc
  labels:
    app.kubernetes.io/part-of: wbc
type: Opaque
stringData:
  token: "REPLACE ME with a random token of at least 16 characters"
