#!/usr/bin/env bash
# Build docker/Dockerfile.pypi offline (`docker build --network none`) into $DUCTBOT_IMAGE
# (default ductbot:pypi): stage a build context of exactly what the Dockerfile copies (the
# wheelhouse hard-linked, the four packages from the working tree), then build.
#   docker/build-image.sh [WHEELHOUSE]    (default: $DUCTBOT_DOCKER_CACHE/wheelhouse)
# Needs a running engine (docker/dockerd.sh start), the wheelhouse (docker/make-wheelhouse.sh)
# and a debian:bookworm image (docker/make-base.sh). Prints the build time and image size.
# Exit codes: 0 built, 1 a prerequisite is missing or the build failed.
set -euo pipefail
# shellcheck source=docker/lib.sh
source "$(dirname "${BASH_SOURCE[0]}")/lib.sh"
wheelhouse=${1:-$docker_cache/wheelhouse}
[ -f "$wheelhouse/.requirements.sha256" ] || die "no wheelhouse at $wheelhouse: run docker/make-wheelhouse.sh"
docker image inspect debian:bookworm >/dev/null 2>&1 || die "no debian:bookworm image: run docker/make-base.sh"
context="$docker_cache/context"
rm -rf "$context"
mkdir -p "$context"
cp -al "$wheelhouse" "$context/wheelhouse" 2>/dev/null || cp -a "$wheelhouse" "$context/wheelhouse"
tar -C "$docker_root" --exclude=__pycache__ --exclude='*.pyc' --exclude='*.egg-info' -cf - \
    ductbot_msgs ductbot_control ductbot_sim ductbot_bringup vendor/tf2_msgs requirements.txt \
    scripts/fix_wheel_cmake.py docker/Dockerfile.pypi docker/entrypoint-pypi.sh \
  | tar -C "$context" -xf -
start=$(now_s)
# The classic builder (DOCKER_BUILDKIT=0): Debian's docker.io has no buildx plugin, and it is
# all this Dockerfile needs. Its deprecation notice is dropped from the log.
DOCKER_BUILDKIT=0 docker build --network none -q -f "$context/docker/Dockerfile.pypi" \
    -t "$docker_image" "$context" > "$docker_cache/build.log" 2>&1 \
  || { grep -v -i 'deprecat\|buildx\|BuildKit' "$docker_cache/build.log" | tail -n 40 >&2; die "docker build failed (log: $docker_cache/build.log)"; }
size_b=$(docker image inspect -f '{{.Size}}' "$docker_image")
say "built $docker_image in $(elapsed "$start") s; image size $(awk -v b="$size_b" 'BEGIN { printf "%.2f GB", b / 1e9 }')"
