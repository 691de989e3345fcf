#!/usr/bin/env bash
# ductbot image entrypoint: source ROS 2 Jazzy and the workspace, then
#   entrypoint.sh [SCENARIO] [--duration S] ...  -> ductbot run SCENARIO ...  (the default)
#   entrypoint.sh ductbot VERB ...               -> the ductbot CLI
#   entrypoint.sh ros2|bash|sh|python3 ...        -> that command (e.g. ros2 run ductbot_sim platform_sim)
# Discovery stays on this host (LOCALHOST) unless ROS_AUTOMATIC_DISCOVERY_RANGE is set, as the
# compose file does (SUBNET) for nodes in separate containers.
set -eo pipefail
: "${ROS_AUTOMATIC_DISCOVERY_RANGE:=LOCALHOST}"
export ROS_AUTOMATIC_DISCOVERY_RANGE
# setup.bash reads unset variables: source it before `set -u`.
# shellcheck disable=SC1091
source /opt/ros/jazzy/setup.bash
# shellcheck disable=SC1091
source /ws/install/setup.bash
set -u

case "${1:-}" in
  ductbot) shift; exec ros2 run ductbot_bringup ductbot "$@" ;;
  ros2 | bash | sh | python3) exec "$@" ;;
  *) exec ros2 run ductbot_bringup ductbot run "$@" ;;
esac
