#!/usr/bin/env bash
# Validates deploy/k8s without a Kubernetes cluster (none is reachable here). Stages, each
# reported as PASS, SKIP (a tool is missing: said why) or FAIL; the exit status is non-zero on
# any FAIL, and WBC_K8S_STRICT=1 turns SKIPs into failures too.
#
#   1. yamllint                  syntax and style of every YAML file
#   2. render                    `kubectl kustomize` (offline) of kustomization.yaml
#   3. schema                    kubernetes-validate --strict against the Kubernetes 1.28 and 1.33
#                                OpenAPI schemas (unknown or mistyped fields fail)
#   4. references                check_manifests.py: selectors vs labels, Service ports vs
#                                container ports, probes, resources, every ConfigMap/Secret/PVC
#                                referenced exists, --config/--token paths lie on their mounts
#   5. run config                the ConfigMap's run.toml parsed and validated by the real `wbc`
#                                (`wbc learner --iterations 0`, in the wbc-learner image)
#   6. pods in docker            the learner and actor containers started with the manifests'
#                                args, mounts, uid 10001, read-only root filesystem and no
#                                capabilities, on a private network with the Service's name, the
#                                small compose config in place of run.toml; passes when the
#                                learner logs 3 iterations with the actor's data
#
# What this does NOT exercise: an API server (admission, defaulting, quotas, RBAC), a scheduler
# (whether the requests fit your nodes), the kubelet (the probes' timing, fsGroup handling of the
# Secret and PVC on your storage class), Service DNS/kube-proxy, and the full default run.toml
# beyond parsing and building the learner.
#
# Tools: kubectl (stage 2; without it the kustomization's resources are concatenated by hand),
# yamllint and kubernetes-validate from PyPI in a cached venv (WBC_K8S_TOOLS_VENV, default
# ~/.cache/wbc-k8s-tools; created on first use), docker and the images (stages 5-6).
set -euo pipefail

HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
ROOT="$(cd "$HERE/../.." && pwd)"
VENV="${WBC_K8S_TOOLS_VENV:-${XDG_CACHE_HOME:-$HOME/.cache}/wbc-k8s-tools}"
TAG="${WBC_IMAGE_TAG:-latest}"
WORK="$(mktemp -d "${TMPDIR:-/tmp}/wbc-k8s.XXXXXX")"
NET="wbc-k8s-check-$$"
cleanup() {
  docker rm -f "$NET-learner" "$NET-actor" >/dev/null 2>&1 || true
  docker network rm "$NET" >/dev/null 2>&1 || true
  docker volume rm "$NET-runs" >/dev/null 2>&1 || true
  rm -rf "$WORK"
}
trap cleanup EXIT

declare -a RESULTS=()
FAILED=0
pass() { RESULTS+=("PASS  $1"); echo "[validate] PASS $1" >&2; }
skip() { RESULTS+=("SKIP  $1: $2"); echo "[validate] SKIP $1: $2" >&2; [ "${WBC_K8S_STRICT:-0}" != "1" ] || FAILED=1; }
failed() { RESULTS+=("FAIL  $1"); echo "[validate] FAIL $1" >&2; FAILED=1; }

# --- tools --------------------------------------------------------------------------------------
# Pinned, so that a new schema or lint rule does not change the verdict under us.
if [ ! -x "$VENV/bin/kubernetes-validate" ] || [ ! -x "$VENV/bin/yamllint" ]; then
  echo "[validate] installing yamllint and kubernetes-validate into $VENV" >&2
  { python3 -m venv "$VENV" && "$VENV/bin/pip" install -q "yamllint==1.38.0" "kubernetes-validate==1.37.0"; } \
    >"$WORK/pip.log" 2>&1 || { tail -n 5 "$WORK/pip.log" >&2; echo "[validate] could not install the tools" >&2; }
fi
PY="$VENV/bin/python"
[ -x "$PY" ] && "$PY" -c 'import yaml' 2>/dev/null || PY=python3

# --- 1. yamllint --------------------------------------------------------------------------------
if [ -x "$VENV/bin/yamllint" ]; then
  # Long lines are allowed (comments and command lines read better unwrapped); no `---` required
  # at the top of a file; octal `0440` file modes are what Kubernetes expects.
  if "$VENV/bin/yamllint" -s -d '{extends: default, rules: {line-length: {max: 120}, document-start: disable, octal-values: disable, comments: {min-spaces-from-content: 1}}}' \
      "$HERE"/*.yaml "$ROOT/deploy/docker-compose.yml"; then
    pass "yamllint ($(ls "$HERE"/*.yaml | wc -l) manifests + docker-compose.yml)"
  else
    failed "yamllint"
  fi
else
  skip "yamllint" "not installed (pip install failed?)"
fi

# --- 2. render ----------------------------------------------------------------------------------
RENDERED="$WORK/rendered.yaml"
if command -v kubectl >/dev/null; then
  if kubectl kustomize "$HERE" >"$RENDERED" 2>"$WORK/kustomize.err"; then
    pass "render: kubectl kustomize ($(grep -c '^kind:' "$RENDERED") objects)"
  else
    cat "$WORK/kustomize.err" >&2
    failed "render: kubectl kustomize"
  fi
else
  # Same objects, without kustomize's transformations (there are none but the namespace, which
  # every manifest states itself).
  "$PY" - "$HERE" >"$RENDERED" <<'EOF'
import sys, yaml, os
d = sys.argv[1]
k = yaml.safe_load(open(os.path.join(d, "kustomization.yaml")))
print("\n---\n".join(open(os.path.join(d, r)).read() for r in k["resources"]))
EOF
  skip "render: kubectl kustomize" "kubectl not installed; concatenated the kustomization's resources instead"
fi

# --- 3. schema ----------------------------------------------------------------------------------
if [ -x "$VENV/bin/kubernetes-validate" ]; then
  ok=1
  for v in 1.28.0 1.33.0; do
    if ! "$VENV/bin/kubernetes-validate" --strict --quiet -k "$v" "$RENDERED" "$HERE/token-secret.example.yaml" >&2; then
      ok=0; echo "[validate] schema errors against Kubernetes $v (above)" >&2
    fi
  done
  if [ "$ok" = 1 ]; then pass "schema: kubernetes-validate --strict, Kubernetes 1.28 and 1.33"; else failed "schema"; fi
else
  skip "schema" "kubernetes-validate not installed"
fi

# --- 4. references ------------------------------------------------------------------------------
if out="$("$PY" "$HERE/check_manifests.py" check "$RENDERED" "$HERE/token-secret.example.yaml" 2>&1)"; then
  pass "references:$out"
else
  echo "$out" >&2
  failed "references"
fi

# --- 5. run config with the real binary -----------------------------------------------------------
"$PY" "$HERE/check_manifests.py" data "$RENDERED" wbc-run-config run.toml >"$WORK/run.toml"
have_images=0
if command -v docker >/dev/null && docker image inspect "wbc-learner:$TAG" "wbc-actor:$TAG" >/dev/null 2>&1; then
  have_images=1
fi
# --iterations 0: parse + validate the config, load the robot, build the PPO model, bind, write a
# checkpoint and export it, then exit; --bind 127.0.0.1:0 so that no token is needed.
check_cmd=(learner --config /check/run.toml --iterations 0 --run-dir /tmp/check --bind 127.0.0.1:0)
if [ "$have_images" = 1 ]; then
  chmod 644 "$WORK/run.toml"
  if docker run --rm --network none --read-only --tmpfs /tmp -v "$WORK/run.toml:/check/run.toml:ro" \
      "wbc-learner:$TAG" wbc "${check_cmd[@]}" >"$WORK/config.log" 2>&1; then
    pass "run config: the ConfigMap's run.toml accepted by wbc (wbc-learner:$TAG)"
  else
    tail -n 20 "$WORK/config.log" >&2; failed "run config"
  fi
elif [ -x "$ROOT/target/release/wbc" ]; then
  sed 's#^\(run_dir *= *\).*#\1"'"$WORK"'/check"#' "$WORK/run.toml" >"$WORK/run-local.toml"
  if "$ROOT/target/release/wbc" learner --config "$WORK/run-local.toml" --iterations 0 \
      --run-dir "$WORK/check" --bind 127.0.0.1:0 >"$WORK/config.log" 2>&1; then
    pass "run config: the ConfigMap's run.toml accepted by target/release/wbc (no images)"
  else
    tail -n 20 "$WORK/config.log" >&2; failed "run config"
  fi
else
  skip "run config" "neither the wbc-learner image nor target/release/wbc exists"
fi

# --- 6. the pods, emulated in docker --------------------------------------------------------------
if [ "$have_images" = 1 ] && [ "${WBC_K8S_SKIP_DOCKER:-0}" != "1" ]; then
  mapfile -t LEARNER_ARGS < <("$PY" "$HERE/check_manifests.py" args "$RENDERED" wbc-learner)
  mapfile -t ACTOR_ARGS < <("$PY" "$HERE/check_manifests.py" args "$RENDERED" wbc-actor)
  # The actor pod's --envs is sized for a real node; 4 keeps this to seconds on 2 cores.
  for i in "${!ACTOR_ARGS[@]}"; do
    [ "${ACTOR_ARGS[$i]}" != "--envs" ] || ACTOR_ARGS[$((i + 1))]=4
  done
  # The files as the kubelet lays them out: the Secret's key `token` mode 0440, group = fsGroup;
  # the ConfigMap's key run.toml (here the small compose config with the pod's run dir).
  mkdir -p "$WORK/secret" "$WORK/config"
  od -An -N24 -tx1 /dev/urandom | tr -d ' \n' >"$WORK/secret/token"
  chmod 0440 "$WORK/secret/token"; chgrp 10001 "$WORK/secret/token" 2>/dev/null || chmod 0444 "$WORK/secret/token"
  sed 's#^run_dir *=.*#run_dir = "/var/lib/wbc/runs/default"#' "$ROOT/deploy/configs/compose.toml" >"$WORK/config/run.toml"
  chmod 0644 "$WORK/config/run.toml"
  # The pod securityContext: uid/gid 10001 with supplementary group 10001 (fsGroup), no
  # capabilities, no privilege escalation, read-only root, emptyDirs for /tmp and the cache.
  # shellcheck disable=SC2054  # the commas are tmpfs mount options, not array separators
  pod=(--user 10001:10001 --group-add 10001 --cap-drop ALL --security-opt no-new-privileges
       --read-only --tmpfs /tmp:rw,mode=1777 --network "$NET"
       -v "$WORK/secret:/var/run/secrets/wbc:ro")
  docker network create "$NET" >/dev/null
  docker run -d --name "$NET-learner" --network-alias wbc-learner "${pod[@]}" \
    -v "$WORK/config:/etc/wbc:ro" -v "$NET-runs:/var/lib/wbc/runs" \
    "wbc-learner:$TAG" "${LEARNER_ARGS[@]}" >/dev/null
  docker run -d --name "$NET-actor" "${pod[@]}" --tmpfs /var/lib/wbc/cache:rw,uid=10001,gid=10001 \
    "wbc-actor:$TAG" "${ACTOR_ARGS[@]}" >/dev/null
  deadline=$(($(date +%s) + 180)); it=0
  while [ "$(date +%s)" -lt "$deadline" ]; do
    it="$(docker logs "$NET-learner" 2>&1 | grep -oE 'it +[0-9]+/[0-9]+ \| .*actors 1' | sed -E 's/it +([0-9]+)\/.*/\1/' | sort -n | tail -n1 || true)"
    [ "${it:-0}" -lt 3 ] || break
    [ "$(docker inspect --format '{{.State.Running}}' "$NET-learner")" = true ] || break
    [ "$(docker inspect --format '{{.State.Running}}' "$NET-actor")" = true ] || break
    sleep 2
  done
  if [ "${it:-0}" -ge 3 ]; then
    pass "pods in docker: learner + actor with the manifests' args and pod security settings, 3 iterations"
  else
    echo "--- learner ---" >&2; docker logs --tail 20 "$NET-learner" >&2 2>&1 || true
    echo "--- actor ---" >&2; docker logs --tail 20 "$NET-actor" >&2 2>&1 || true
    failed "pods in docker (learner at iteration ${it:-0} of the 3 wanted)"
  fi
else
  skip "pods in docker" "$([ "$have_images" = 1 ] && echo 'WBC_K8S_SKIP_DOCKER=1' || echo "no docker or no wbc-learner/wbc-actor:$TAG images (deploy/docker/build-images.sh)")"
fi

echo >&2
echo "[validate] summary:" >&2
printf '  %s\n' "${RESULTS[@]}" >&2
exit "$FAILED"
