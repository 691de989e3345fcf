#!/usr/bin/env bash
# The full test suite: set up (idempotent), lint (ruff), type-check the ROS-free core (mypy),
# then pytest (unit tests of the core and integration tests with real nodes over DDS on
# loopback). Extra arguments go to pytest, e.g. scripts/test.sh -k plant; scripts/test.sh
# --prepare installs what the tests need (network) and runs no test.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"
scripts/setup.sh
# the browser test of the HTML report (test/core/test_report_browser.py) needs Chromium
if ! command -v chromium >/dev/null 2>&1 && [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
  apt-get update -q >/dev/null && DEBIAN_FRONTEND=noninteractive apt-get install -y -q chromium >/dev/null
fi
# --prepare: only the steps above (the ones that use the network), e.g. before .ci/run's guard
if [ "${1:-}" = "--prepare" ]; then exit 0; fi
# shellcheck disable=SC1091
source scripts/env.sh
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST

echo "== ruff"
ruff check .
echo "== mypy (ROS-free modules)"
# ROS-free = imports neither rclpy nor generated message packages
shopt -s globstar
mapfile -t ros_free < <(grep -L -E '^\s*(import|from) (rclpy|[a-z_]+_msgs|builtin_interfaces|rcl_interfaces)\b' \
  ductbot_control/ductbot_control/**/*.py ductbot_sim/ductbot_sim/**/*.py \
  ductbot_bringup/ductbot_bringup/**/*.py)
mypy "${ros_free[@]}"
echo "== pytest"
python -m pytest -p no:cacheprovider "$@"
