#!/usr/bin/env bash
# Builds the container images without any image registry:
#
#   wbc-base:bookworm      Debian bookworm minbase from debootstrap + ca-certificates (cached:
#                          skipped when the image exists; WBC_REBUILD_BASE=1 forces it)
#   wbc-learner:$TAG       the `wbc` binary + CPU libtorch + configs      (Dockerfile.learner)
#   wbc-actor:$TAG         the `wbc-actor` binary + CPU libtorch           (Dockerfile.actor)
#
# Usage: deploy/docker/build-images.sh            (as root: debootstrap needs it)
# Environment:
#   WBC_IMAGE_TAG=latest     tag of the learner and actor images
#   WBC_SKIP_CARGO=1         use the release binaries already in target/release
#   CARGO_TARGET_DIR, LIBTORCH   honoured as cargo and torch-sys honour them
#   WBC_REBUILD_BASE=1       debootstrap the base image again even if it exists
#   WBC_FORCE=1              rebuild the learner/actor images even if their inputs are unchanged
#   DEBIAN_MIRROR=URL        debootstrap mirror (default: the one apt is configured with)
#   DEBIAN_SUITE=bookworm
#
# Idempotent: the base is built once; the app images are rebuilt only when a hash of their whole
# build context (binaries, libraries, configs, Dockerfile) and of the base image differs from the
# `wbc.inputs` label of the existing image.
set -euo pipefail

log() { printf '[build-images] %s\n' "$*" >&2; }
die() { printf '[build-images] ERROR: %s\n' "$*" >&2; exit 1; }

HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
ROOT="$(cd "$HERE/../.." && pwd)"
TAG="${WBC_IMAGE_TAG:-latest}"
SUITE="${DEBIAN_SUITE:-bookworm}"
BASE_IMAGE="wbc-base:${SUITE}"
# What debootstrap adds to minbase. ca-certificates: TLS to a learner with a real certificate.
# tini: PID 1 in the containers. The binaries install no signal handlers, and the kernel drops
# SIGTERM for a PID 1 without one, so without tini `docker stop` / a pod deletion would always
# wait out the grace period and SIGKILL. libgomp1 is not needed from Debian: the torch wheel
# ships its own libgomp.so.1, which is copied with the other libraries.
BASE_PACKAGES="ca-certificates,tini"
# The legacy builder resolves `FROM wbc-base:bookworm` from the local image store. BuildKit (when
# the buildx plugin is installed) may try to resolve it against a registry, and there is none.
export DOCKER_BUILDKIT=0

command -v docker >/dev/null || die "docker is not installed"
docker info >/dev/null 2>&1 || die "cannot talk to the Docker daemon (is it running? are you root or in the docker group?)"

WORK="$(mktemp -d "${TMPDIR:-/tmp}/wbc-images.XXXXXX")"
# Always remove the staging area (a rootfs and a ~500 MB build context).
cleanup() { rm -rf "$WORK"; }
trap cleanup EXIT

# ---------------------------------------------------------------------------------------------
# 1. Base image: debootstrap --variant=minbase, imported as wbc-base:bookworm.
# ---------------------------------------------------------------------------------------------

# The Debian mirror apt already uses (deb822 .sources "URIs:" or one-line "deb URL SUITE"), so
# debootstrap goes through whatever mirror or proxy this machine is set up for.
detect_mirror() {
  local f uri
  for f in /etc/apt/sources.list.d/*.sources; do
    [ -r "$f" ] || continue
    # The first URIs: line of a stanza whose Suites include the release itself.
    uri="$(awk -v s="$SUITE" '
      /^URIs:/ { u=$2 } /^Suites:/ { for (i=2;i<=NF;i++) if ($i==s) { print u; exit } }' "$f")"
    if [ -n "$uri" ]; then echo "$uri"; return; fi
  done
  for f in /etc/apt/sources.list /etc/apt/sources.list.d/*.list; do
    [ -r "$f" ] || continue
    uri="$(awk -v s="$SUITE" '$1=="deb" && $3==s { print $2; exit }' "$f")"
    if [ -n "$uri" ]; then echo "$uri"; return; fi
  done
  echo "http://deb.debian.org/debian"
}

build_base() {
  [ "$(id -u)" -eq 0 ] || die "building $BASE_IMAGE needs root (debootstrap); run as root or build it once elsewhere"
  if ! command -v debootstrap >/dev/null; then
    log "installing debootstrap (apt-get)"
    # A fresh machine may have no package lists yet: update once if the first try fails.
    apt-get install -y --no-install-recommends debootstrap >/dev/null 2>&1 \
      || { apt-get update >/dev/null && apt-get install -y --no-install-recommends debootstrap >/dev/null; } \
      || die "apt-get install debootstrap failed"
  fi
  local mirror="${DEBIAN_MIRROR:-$(detect_mirror)}"
  local rootfs="$WORK/rootfs"
  local old_id
  old_id="$(docker image inspect --format '{{.Id}}' "$BASE_IMAGE" 2>/dev/null || true)"
  log "debootstrap --variant=minbase $SUITE from $mirror (a few minutes)"
  if ! debootstrap --variant=minbase --include="$BASE_PACKAGES" "$SUITE" "$rootfs" "$mirror" \
      >"$WORK/debootstrap.log" 2>&1; then
    tail -n 30 "$WORK/debootstrap.log" >&2
    die "debootstrap failed (full log above, last 30 lines)"
  fi
  # Keep the rootfs small and free of this machine's identity: package caches and lists, docs,
  # and the host's resolv.conf/hostname that debootstrap copied (Docker provides its own).
  rm -rf "$rootfs"/var/cache/apt/archives/*.deb "$rootfs"/var/cache/apt/*.bin \
         "$rootfs"/var/lib/apt/lists/* "$rootfs"/usr/share/doc/* "$rootfs"/usr/share/man/* \
         "$rootfs"/usr/share/info/* "$rootfs"/var/log/*.log "$rootfs"/tmp/*
  : >"$rootfs/etc/resolv.conf"
  : >"$rootfs/etc/hostname"
  log "importing the rootfs as $BASE_IMAGE ($(du -sh "$rootfs" | cut -f1))"
  # --numeric-owner: ownership by uid/gid as inside the rootfs, not by this host's user names.
  tar --numeric-owner -C "$rootfs" -c . | docker import \
    --change 'ENV PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin' \
    --change 'ENV LANG=C.UTF-8' \
    --change 'CMD ["/bin/bash"]' \
    --change "LABEL wbc.base.suite=$SUITE wbc.base.packages=$BASE_PACKAGES wbc.base.mirror=$mirror" \
    - "$BASE_IMAGE" >/dev/null
  rm -rf "$rootfs"
  # The image the tag pointed at before is now untagged: remove it unless something uses it.
  if [ -n "$old_id" ] && [ "$old_id" != "$(docker image inspect --format '{{.Id}}' "$BASE_IMAGE")" ]; then
    docker image rm "$old_id" >/dev/null 2>&1 || log "note: the previous $BASE_IMAGE ($old_id) is still in use; kept"
  fi
}

# The cache key is the image's existence plus its package label, so a change to BASE_PACKAGES
# rebuilds it.
base_packages="$(docker image inspect --format '{{ index .Config.Labels "wbc.base.packages" }}' "$BASE_IMAGE" 2>/dev/null || true)"
if [ "${WBC_REBUILD_BASE:-0}" != "1" ] && [ "$base_packages" = "$BASE_PACKAGES" ]; then
  log "$BASE_IMAGE exists with $BASE_PACKAGES; skipping debootstrap (WBC_REBUILD_BASE=1 to redo it)"
else
  build_base
fi
BASE_ID="$(docker image inspect --format '{{.Id}}' "$BASE_IMAGE")"

# ---------------------------------------------------------------------------------------------
# 2. Release binaries.
# ---------------------------------------------------------------------------------------------
# cargo puts them under $CARGO_TARGET_DIR when that is set.
BIN_DIR="${CARGO_TARGET_DIR:-$ROOT/target}/release"
if [ "${WBC_SKIP_CARGO:-0}" = "1" ]; then
  log "WBC_SKIP_CARGO=1: using the binaries in $BIN_DIR"
else
  command -v cargo >/dev/null || die "cargo not found (or set WBC_SKIP_CARGO=1 to use existing binaries)"
  log "cargo build --release (a no-op when up to date; several minutes on 2 cores otherwise)"
  (cd "$ROOT" && cargo build --release -p learner --bin wbc -p actor --bin wbc-actor) \
    || die "cargo build --release failed"
fi
for b in wbc wbc-actor; do
  [ -x "$BIN_DIR/$b" ] || die "$BIN_DIR/$b is missing (build it, or unset WBC_SKIP_CARGO)"
done

# ---------------------------------------------------------------------------------------------
# 3. Stage the build context: bin/, lib/ (only the libraries the binaries load), configs/.
# ---------------------------------------------------------------------------------------------
CTX="$WORK/context"
mkdir -p "$CTX/bin" "$CTX/lib" "$CTX/configs"
# The libtorch the binaries were linked against: $LIBTORCH if set (as torch-sys reads it), else
# the .libtorch symlink that .cargo/config.toml points cargo at.
TORCH_LIB="$(readlink -f "${LIBTORCH:-$ROOT/.libtorch}")/lib"
[ -f "$TORCH_LIB/libtorch_cpu.so" ] || die "no libtorch at $TORCH_LIB (run scripts/setup.sh)"
# Where the wheel's libraries live: torch/lib and the nvidia/*/lib folders next to torch/.
SEARCH=("$TORCH_LIB")
for d in "$TORCH_LIB"/../../nvidia/*/lib; do [ -d "$d" ] && SEARCH+=("$(readlink -f "$d")"); done

needed_of() { readelf -d "$1" | sed -n 's/.*(NEEDED).*\[\(.*\)\]/\1/p'; }
find_wheel_lib() {
  local d
  for d in "${SEARCH[@]}"; do [ -f "$d/$1" ] && { echo "$d/$1"; return 0; }; done
  return 1
}

# Breadth-first over DT_NEEDED from the two binaries. A library found in the wheel is copied and
# followed; anything else must come from the base image (glibc, libstdc++, libgcc_s: checked with
# `ldd -r` inside the images below). libtorch_cuda.so is replaced by the stub and not followed,
# which is what keeps cuBLAS/cuDNN/NCCL/... out of the images.
STUB=libtorch_cuda.so
declare -A seen=()
queue=("$BIN_DIR/wbc" "$BIN_DIR/wbc-actor")
while [ "${#queue[@]}" -gt 0 ]; do
  obj="${queue[0]}"; queue=("${queue[@]:1}")
  while read -r name; do
    [ -n "$name" ] && [ -z "${seen[$name]:-}" ] || continue
    seen[$name]=1
    if [ "$name" = "$STUB" ]; then continue; fi
    if path="$(find_wheel_lib "$name")"; then
      cp -L "$path" "$CTX/lib/$name"
      queue+=("$path")
    fi
  done < <(needed_of "$obj")
done
[ -f "$CTX/lib/libtorch_cpu.so" ] || die "libtorch_cpu.so was not among the binaries' dependencies: has the link changed?"

if [ -n "${seen[$STUB]:-}" ]; then
  command -v cc >/dev/null || die "a C compiler (cc) is needed to build the $STUB stub"
  log "binaries need $STUB: building the CPU-only stub (see torch_cuda_stub.c)"
  cc -shared -fPIC -o "$CTX/lib/$STUB" -Wl,-soname,$STUB "$HERE/torch_cuda_stub.c" \
     -L"$CTX/lib" -Wl,--no-as-needed -ltorch_cpu -lc10 -Wl,--as-needed -Wl,-rpath,'$ORIGIN' \
     || die "building the $STUB stub failed"
fi
log "libraries for the images: $(cd "$CTX/lib" && ls | tr '\n' ' ')($(du -sh "$CTX/lib" | cut -f1))"

# Debug info is of no use in the image and is most of a release binary's size.
for b in wbc wbc-actor; do
  cp "$BIN_DIR/$b" "$CTX/bin/$b"
  strip --strip-debug "$CTX/bin/$b" 2>/dev/null || true
done
cp "$ROOT"/configs/*.toml "$ROOT"/deploy/configs/*.toml "$CTX/configs/"
# Deterministic mtimes, so an unchanged input gives a byte-identical context (and cache hits).
find "$CTX" -exec touch -h -d '2000-01-01 00:00:00 UTC' {} +

# ---------------------------------------------------------------------------------------------
# 4. The learner and actor images.
# ---------------------------------------------------------------------------------------------
build_app() {
  local name="$1" dockerfile="$HERE/$2" image="$1:$TAG"
  local inputs
  # Hash of everything the image is made of: the base image, the Dockerfile, the context.
  inputs="$( { echo "$BASE_ID"; sha256sum "$dockerfile" | cut -d' ' -f1;
               (cd "$CTX" && find . -type f -print0 | sort -z | xargs -0 sha256sum); } \
             | sha256sum | cut -c1-32)"
  local have
  have="$(docker image inspect --format '{{ index .Config.Labels "wbc.inputs" }}' "$image" 2>/dev/null || true)"
  if [ "${WBC_FORCE:-0}" != "1" ] && [ "$have" = "$inputs" ]; then
    log "$image is up to date (inputs $inputs)"
    return
  fi
  log "docker build $image from $(basename "$dockerfile")"
  local old_id
  old_id="$(docker image inspect --format '{{.Id}}' "$image" 2>/dev/null || true)"
  if ! docker build -f "$dockerfile" --label "wbc.inputs=$inputs" -t "$image" "$CTX" \
      >"$WORK/build-$name.log" 2>&1; then
    tail -n 40 "$WORK/build-$name.log" >&2
    die "docker build of $image failed (last 40 lines above)"
  fi
  # The previous build is untagged now; drop it (and its unique layers) unless a container uses it.
  if [ -n "$old_id" ] && [ "$old_id" != "$(docker image inspect --format '{{.Id}}' "$image")" ]; then
    docker image rm "$old_id" >/dev/null 2>&1 || log "note: the previous $image ($old_id) is in use; kept"
  fi
}
build_app wbc-learner Dockerfile.learner
build_app wbc-actor Dockerfile.actor

# ---------------------------------------------------------------------------------------------
# 5. Check that the binaries link and start inside the images.
# ---------------------------------------------------------------------------------------------
check_image() {
  local image="$1" bin="$2" out
  # ldd -r also resolves every symbol relocation: a symbol that only the real libtorch_cuda had
  # would show up here as "undefined symbol", a missing library as "not found".
  out="$(docker run --rm --entrypoint ldd "$image" -r "$bin" 2>&1)" || die "ldd failed in $image: $out"
  if grep -E 'not found|undefined symbol' <<<"$out" >&2; then
    die "$image: $bin has unresolved libraries or symbols (above)"
  fi
  docker run --rm "$image" "$bin" --version >/dev/null || die "$image: '$bin --version' failed"
}
check_image "wbc-learner:$TAG" /usr/local/bin/wbc
check_image "wbc-actor:$TAG" /usr/local/bin/wbc-actor
log "done: $(docker image ls --format '{{.Repository}}:{{.Tag}} {{.Size}}' | grep -E "^(wbc-base:$SUITE|wbc-learner:$TAG|wbc-actor:$TAG) " | tr '\n' ';')"
