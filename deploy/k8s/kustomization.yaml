# kubectl apply -k deploy/k8s   (after creating the wbc-token Secret: see README.md)
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
namespace: wbc
resources:
  - namespace.yaml
  - configmap.yaml
  - pvc.yaml
  - learner.yaml
  - actor.yaml
# The token Secret is deliberately not listed (token-secret.example.yaml says why).
#
# With your own registry, point the images at it here instead of editing the manifests:
# images:
#   - name: wbc-learner
#     newName: registry.example.org/wbc/wbc-learner
#     newTag: "2026-12-14"
#   - name: wbc-actor
#     newName: registry.example.org/wbc/wbc-actor
#     newTag: "2026-12-14"
