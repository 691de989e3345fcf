# Source this file to get the ductbot environment in a shell (what ./ductbot does for you):
#   source scripts/env.sh
# It sources the colcon workspace, puts the venv first on PATH and keeps DDS on loopback.
_ductbot_root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
if [ ! -f "$_ductbot_root/install/setup.bash" ]; then
  echo "ductbot: workspace not built; run scripts/setup.sh first" >&2
  return 1 2>/dev/null || exit 1
fi
export VIRTUAL_ENV="$_ductbot_root/.venv"
export PATH="$VIRTUAL_ENV/bin:$PATH"
# colcon's setup scripts read unset variables: relax `set -u` while sourcing them
case $- in *u*) _ductbot_nounset=1; set +u ;; *) _ductbot_nounset= ;; esac
# shellcheck disable=SC1091
source "$_ductbot_root/install/setup.bash"
[ -n "$_ductbot_nounset" ] && set -u
export AMENT_PREFIX_PATH="${AMENT_PREFIX_PATH:+$AMENT_PREFIX_PATH:}$VIRTUAL_ENV"
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
unset _ductbot_root _ductbot_nounset
