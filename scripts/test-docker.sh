#!/usr/bin/env bash
# The Docker end-to-end test (called by .ci/run after scripts/test.sh): install the engine if
# needed, start one without any bridge network (docker/dockerd.sh), make the wheelhouse, the
# base image and the image offline, run test/docker (DUCTBOT_DOCKER_E2E=1), stop the engine if
# we started it. Prints the wall time of each stage and the image size.
# Needs root and apt-get (docker.io, debootstrap); without them it says SKIPPED and exits 0.
# Cached between runs under $DUCTBOT_DOCKER_CACHE (docker/lib.sh): wheelhouse, base tarball,
# the engine's data root (image layers). Extra arguments go to pytest.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"
skip() { echo "== docker e2e: SKIPPED ($*)"; exit 0; }
[ "$(id -u)" = 0 ] || skip "needs root to run dockerd"
command -v apt-get >/dev/null || skip "needs apt-get to install docker.io and debootstrap"
if ! command -v dockerd >/dev/null || ! command -v debootstrap >/dev/null; then
  # Installing docker.io must not start a (bridged) engine: deny service starts while it runs.
  policy=/usr/sbin/policy-rc.d own_policy=""
  if [ ! -e "$policy" ]; then printf '#!/bin/sh\nexit 101\n' > "$policy"; chmod +x "$policy"; own_policy=1; fi
  apt-get update -q >/dev/null 2>&1 || true
  DEBIAN_FRONTEND=noninteractive apt-get install -y -q docker.io debootstrap >/dev/null 2>&1 \
    || { if [ -n "$own_policy" ]; then rm -f "$policy"; fi; skip "apt-get cannot install docker.io debootstrap"; }
  if [ -n "$own_policy" ]; then rm -f "$policy"; fi
fi
echo "== docker e2e"
scripts/setup.sh
started=""
if ! docker/dockerd.sh status; then started=1; fi
eval "$(docker/dockerd.sh start)"
if [ -n "$started" ]; then trap 'docker/dockerd.sh stop' EXIT; fi
# shellcheck source=docker/lib.sh
source docker/lib.sh
stage() {  # stage NAME COMMAND...: run it and print its wall time
  local name=$1 t0; shift; t0=$(now_s)
  "$@"
  printf 'docker e2e: %-10s %6s s\n' "$name" "$(elapsed "$t0")"
}
stage wheelhouse docker/make-wheelhouse.sh
stage base docker/make-base.sh
stage build docker/build-image.sh
# shellcheck disable=SC1091
source scripts/env.sh
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
stage test env DUCTBOT_DOCKER_E2E=1 python -m pytest -p no:cacheprovider -q test/docker "$@"
echo "docker e2e: image $(docker image inspect -f '{{.Size}}' "${DUCTBOT_IMAGE:-ductbot:pypi}" | awk '{ printf "%.2f GB", $1 / 1e9 }')"
