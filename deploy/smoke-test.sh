#!/usr/bin/env bash
# CI smoke test of the container deployment (needs root or the docker group, and a Docker engine):
#
#   1. builds the images (deploy/docker/build-images.sh; WBC_SMOKE_SKIP_BUILD=1 to reuse them)
#   2. `compose up -d` with a fresh random token, the learner and 2 actors
#   3. waits until the learner has logged >= 2 iterations
#   4. `docker kill`s one actor, then waits until the learner has logged >= 2 more iterations,
#      at least one of them trained on the surviving actor alone, without the learner restarting
#   5. waits for the run to finish (max_iterations of configs/compose.toml: 100, ~25 s) and
#      checks the checkpoints and the exported policy on the run volume
#   6. `compose down -v`, always (trap), also on failure or Ctrl-C
#
# Bounds: WBC_SMOKE_TIMEOUT (600 s) for steps 2-5 together; the image build has its own bound,
# WBC_SMOKE_BUILD_TIMEOUT (3600 s: a first release build takes several minutes on 2 cores).
# The compose project is named wbc-smoke-<pid> and the learner's port is published on an
# ephemeral loopback port, so runs by several people on one machine do not collide.
set -euo pipefail

HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
SMOKE_TIMEOUT="${WBC_SMOKE_TIMEOUT:-600}"
BUILD_TIMEOUT="${WBC_SMOKE_BUILD_TIMEOUT:-3600}"
# The run config's length; only used for messages and the final check.
MAX_IT="$(sed -n 's/^max_iterations *= *\([0-9]*\).*/\1/p' "$HERE/configs/compose.toml")"

T0="$(date +%s)"
log() { printf '[smoke %4ss] %s\n' "$(($(date +%s) - T0))" "$*" >&2; }
fail() { printf '[smoke %4ss] FAIL: %s\n' "$(($(date +%s) - T0))" "$*" >&2; exit 1; }

# `docker compose` (v2 plugin) when present, else docker-compose v1 (what this machine has).
if docker compose version >/dev/null 2>&1; then
  COMPOSE_BIN=(docker compose)
elif command -v docker-compose >/dev/null; then
  COMPOSE_BIN=(docker-compose)
else
  fail "neither 'docker compose' nor docker-compose is installed"
fi
docker info >/dev/null 2>&1 || fail "cannot talk to the Docker daemon (root or the docker group needed)"

PROJECT="wbc-smoke-$$"
WORK="$(mktemp -d "${TMPDIR:-/tmp}/wbc-smoke.XXXXXX")"
compose() { "${COMPOSE_BIN[@]}" -p "$PROJECT" -f "$HERE/docker-compose.yml" "$@"; }

teardown() {
  local rc=$?
  trap - EXIT INT TERM
  if [ "$rc" -ne 0 ] && [ -f "$WORK/started" ]; then
    log "--- last learner log lines ---"
    compose logs --no-color --tail=40 learner >&2 2>&1 || true
    log "--- last actor log lines ---"
    compose logs --no-color --tail=15 actor >&2 2>&1 || true
  fi
  if [ -f "$WORK/started" ]; then
    log "tearing down (compose down -v)"
    # Bounded too: a hung daemon must not hang CI. (`docker ps -a --filter name=$PROJECT` then.)
    timeout 180 "${COMPOSE_BIN[@]}" -p "$PROJECT" -f "$HERE/docker-compose.yml" down -v --remove-orphans \
      >/dev/null 2>&1 || log "warning: compose down failed; left-overs: docker ps -a --filter name=$PROJECT"
  fi
  rm -rf "$WORK"
  if [ "$rc" -eq 0 ]; then log "PASS"; else log "exit status $rc"; fi
  exit "$rc"
}
trap teardown EXIT
trap 'exit 130' INT TERM

# --- 1. images --------------------------------------------------------------------------------
if [ "${WBC_SMOKE_SKIP_BUILD:-0}" = "1" ]; then
  log "WBC_SMOKE_SKIP_BUILD=1: using the existing images"
else
  log "building images (deploy/docker/build-images.sh, bound ${BUILD_TIMEOUT}s)"
  timeout "$BUILD_TIMEOUT" "$HERE/docker/build-images.sh" || fail "building the images failed (status $?)"
  log "images built"
fi
for i in wbc-learner wbc-actor; do
  docker image inspect "$i:${WBC_IMAGE_TAG:-latest}" >/dev/null 2>&1 || fail "image $i:${WBC_IMAGE_TAG:-latest} is missing"
done
T_CLUSTER="$(date +%s)"
DEADLINE=$((T_CLUSTER + SMOKE_TIMEOUT))

# --- 2. token and cluster ---------------------------------------------------------------------
# A random 48-hex-character token, readable only by the containers' uid 10001 (when we can chown;
# otherwise world-readable, which wbc accepts with a warning).
umask 077
od -An -N24 -tx1 /dev/urandom | tr -d ' \n' >"$WORK/wbc_token"
if [ "$(id -u)" -eq 0 ]; then chown 10001:10001 "$WORK/wbc_token"; else chmod 644 "$WORK/wbc_token"; fi
export WBC_TOKEN_FILE="$WORK/wbc_token"
export WBC_LEARNER_PUBLISH="127.0.0.1::50051"

log "compose up -d: project $PROJECT, learner + 2 actors (${COMPOSE_BIN[*]})"
touch "$WORK/started"
timeout "$SMOKE_TIMEOUT" "${COMPOSE_BIN[@]}" -p "$PROJECT" -f "$HERE/docker-compose.yml" up -d --scale actor=2 \
  >"$WORK/up.log" 2>&1 || { cat "$WORK/up.log" >&2; fail "compose up failed"; }
LEARNER="$(compose ps -q learner)"
[ -n "$LEARNER" ] || fail "no learner container"

# --- helpers over the learner's log ----------------------------------------------------------
# The learner container's stdout+stderr (what `compose logs learner` shows, without the prefix;
# docker logs is much cheaper to poll than docker-compose v1).
learner_log() { docker logs "$LEARNER" 2>&1; }
# The progress lines are `it     7/20 | ... | actors 2 | ETA ...` (stderr of wbc learner).
progress_lines() { learner_log | grep -E 'it +[0-9]+/[0-9]+ \|' || true; }
# The highest iteration logged so far (0 before the first).
last_iteration() {
  local n
  n="$(progress_lines | sed -E 's/.*it +([0-9]+)\/.*/\1/' | sort -n | tail -n1)"
  echo "${n:-0}"
}
# Fails early when the learner is gone or has been restarted (a crash would hide behind the
# restart policy and a resume).
check_learner() {
  local state restarts
  state="$(docker inspect --format '{{.State.Status}} {{.State.ExitCode}}' "$LEARNER" 2>/dev/null || echo "missing -")"
  restarts="$(docker inspect --format '{{.RestartCount}}' "$LEARNER" 2>/dev/null || echo 0)"
  [ "$restarts" = "0" ] || fail "the learner restarted $restarts time(s) (state $state)"
  case "$state" in
    running*) ;;
    "exited 0") [ "${1:-}" = "may-finish" ] || fail "the learner exited early (state $state)" ;;
    *) fail "the learner is not running (state $state)" ;;
  esac
}
# wait_for_iteration N WHAT: polls the learner's log until it reports iteration >= N; sets IT.
# (Not a $(...) function: `fail` must exit this shell, where the teardown trap lives.)
wait_for_iteration() {
  local want="$1" what="$2"
  while :; do
    IT="$(last_iteration)"
    [ "$IT" -lt "$want" ] || return 0
    check_learner may-finish
    [ "$(date +%s)" -lt "$DEADLINE" ] || fail "timed out (${SMOKE_TIMEOUT}s) waiting for $what: learner at iteration $IT, wanted $want"
    sleep 2
  done
}

# --- 3. first iterations ----------------------------------------------------------------------
T_UP="$(date +%s)"
wait_for_iteration 2 'the first 2 iterations'
T_FIRST="$(date +%s)"
log "learner at iteration $IT/$MAX_IT $((T_FIRST - T_UP))s after compose up"
progress_lines | tail -n 2 | sed 's/^/    /' >&2
check_learner

# --- 4. kill one actor ------------------------------------------------------------------------
mapfile -t ACTORS < <(compose ps -q actor)
[ "${#ACTORS[@]}" -eq 2 ] || fail "expected 2 actor containers, found ${#ACTORS[@]}"
VICTIM="${ACTORS[0]}"
docker kill "$VICTIM" >/dev/null || fail "docker kill of actor ${VICTIM:0:12} failed"
T_KILL="$(date +%s)"
it_kill="$(last_iteration)"
log "killed actor ${VICTIM:0:12} at learner iteration $it_kill"
[ "$it_kill" -le $((MAX_IT - 2)) ] || fail "the run was at iteration $it_kill of $MAX_IT when the actor was killed: too late to test recovery (make the run longer)"

wait_for_iteration $((it_kill + 2)) "2 iterations after the kill"
T_AFTER="$(date +%s)"
log "learner continued to iteration $IT $((T_AFTER - T_KILL))s after the kill"
check_learner may-finish
# Proof that the loss was noticed: after the kill, some iteration trained on 1 actor's chunk.
# (In sync mode the first one waits straggler_timeout_s for the dead actor, then trains on the
# chunk that arrived; after actor_timeout_s the dead actor is dropped from the registry.)
after="$(progress_lines | awk -v k="$it_kill" 'match($0, /it +[0-9]+\//) { if (substr($0, RSTART + 2, RLENGTH - 3) + 0 > k + 0) print }')"
grep -q '| actors 1 |' <<<"$after" || fail "no iteration after the kill trained on the surviving actor alone:"$'\n'"$after"
head -n 3 <<<"$after" | sed 's/^/    /' >&2
{ learner_log | grep -E 'straggler timeout|actor timed out' || true; } | sed 's/^/    /' >&2
[ "$(docker inspect --format '{{.State.Status}}' "$VICTIM")" != "running" ] || fail "the killed actor was restarted"

# --- 5. the end of the run --------------------------------------------------------------------
log "waiting for the run to finish ($MAX_IT iterations) and export"
while [ "$(docker inspect --format '{{.State.Status}}' "$LEARNER")" = "running" ]; do
  [ "$(date +%s)" -lt "$DEADLINE" ] || fail "timed out (${SMOKE_TIMEOUT}s) waiting for the learner to finish: at iteration $(last_iteration)"
  sleep 2
done
check_learner may-finish
T_END="$(date +%s)"
[ "$(last_iteration)" = "$MAX_IT" ] || fail "the learner finished at iteration $(last_iteration), not $MAX_IT"
learner_log | grep -q 'exported ' || fail "the learner did not report an export"
# The export and checkpoints are on the named volume: look at them from a throwaway container.
VOLUME="$(docker inspect --format '{{range .Mounts}}{{if eq .Destination "/var/lib/wbc/runs"}}{{.Name}}{{end}}{{end}}' "$LEARNER")"
files="$(docker run --rm -v "$VOLUME:/runs:ro" --entrypoint bash "wbc-learner:${WBC_IMAGE_TAG:-latest}" \
          -c 'cd /runs/compose && ls checkpoints export | tr "\n" " "')" || fail "cannot list the run volume $VOLUME"
log "run volume $VOLUME: $files"
grep -q 'export:' <<<"$files" && [ "$(wc -w <<<"${files#*export:}")" -ge 1 ] || fail "no exported policy in the run volume"

log "timings: up -> 2 iterations $((T_FIRST - T_UP))s; kill -> 2 more $((T_AFTER - T_KILL))s; whole run $((T_END - T_UP))s; cluster phase $((T_END - T_CLUSTER))s of ${SMOKE_TIMEOUT}s"
