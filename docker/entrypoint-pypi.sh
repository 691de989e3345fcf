#!/usr/bin/env bash
# Entrypoint of docker/Dockerfile.pypi (ROS 2 from the PyPI wheels: no ros2 CLI). Sources the
# workspace, then
#   entrypoint.sh [SCENARIO] [OPTIONS...]       -> ductbot run SCENARIO OPTIONS  (the default)
#   entrypoint.sh ductbot VERB ...              -> the ductbot CLI (same entry point as ./ductbot)
#   entrypoint.sh node PACKAGE EXECUTABLE ...   -> one node, e.g. node ductbot_sim platform_sim
#   entrypoint.sh bash|sh|python|python3 ...    -> that command
# Discovery stays on this host (LOCALHOST) unless ROS_AUTOMATIC_DISCOVERY_RANGE says otherwise.
# Exit code 2 and one line on stderr for an unknown node.
set -eo pipefail
: "${ROS_AUTOMATIC_DISCOVERY_RANGE:=LOCALHOST}"
export ROS_AUTOMATIC_DISCOVERY_RANGE
# setup.bash reads unset variables: source it before `set -u`.
# shellcheck disable=SC1091
source /ws/install/setup.bash
export AMENT_PREFIX_PATH="${AMENT_PREFIX_PATH:+$AMENT_PREFIX_PATH:}$VIRTUAL_ENV"
set -u

case "${1:-}" in
  ductbot) shift; exec python -m ductbot_bringup.cli.main "$@" ;;
  node)
    package=${2:-} executable=${3:-}
    program="/ws/install/$package/lib/$package/$executable"
    if [[ ! "$package$executable" =~ ^[A-Za-z0-9_]+$ || ! -x "$program" ]]; then
      echo "entrypoint: no node '$executable' in package '$package' (usage: node PACKAGE EXECUTABLE ...)" >&2
      exit 2
    fi
    shift 3; exec "$program" "$@" ;;
  bash | sh | python | python3) exec "$@" ;;
  *) exec python -m ductbot_bringup.cli.main run "$@" ;;
esac
