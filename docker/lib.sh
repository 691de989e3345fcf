# Shared settings of the docker/*.sh scripts (sourced, not run).
#   DUCTBOT_DOCKER_CACHE  cache directory kept between runs on one machine (default below):
#                         wheelhouse/, debian-bookworm-rootfs.tar, dockerd/ (the engine's data root)
#   DOCKER_HOST           the engine to talk to; docker/dockerd.sh start sets it to its own socket
docker_root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
docker_cache=${DUCTBOT_DOCKER_CACHE:-${XDG_CACHE_HOME:-$HOME/.cache}/ductbot-docker}
docker_image=${DUCTBOT_IMAGE:-ductbot:pypi}
# The engine docker/dockerd.sh starts listens here (not /var/run/docker.sock: never someone else's).
docker_own_socket=/run/ductbot-dockerd/docker.sock
if [ -z "${DOCKER_HOST:-}" ] && [ -S "$docker_own_socket" ]; then
  export DOCKER_HOST="unix://$docker_own_socket"
fi
say() { printf '%s: %s\n' "$(basename "$0")" "$*" >&2; }
die() { say "$*"; exit 1; }
# Seconds since the epoch with a fraction, for the wall times the scripts print.
now_s() { date +%s.%N; }
elapsed() { awk -v a="$1" -v b="$(now_s)" 'BEGIN { printf "%.1f", b - a }'; }
