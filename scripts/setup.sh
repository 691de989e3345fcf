#!/usr/bin/env bash
# One-command, idempotent setup of the ductbot workspace:
#   1. system tools (cmake, a C++ compiler, make; installed with apt-get when run as root),
#   2. .venv from the pinned requirements.txt (ROS 2 Jazzy wheels, numpy, mcap, rosbags, tools),
#   3. the CMake path fix for the wheels (scripts/fix_wheel_cmake.py),
#   4. colcon build of the four packages and vendor/tf2_msgs into install/ (symlink install).
# Each stage is skipped when its inputs have not changed, so a second run takes about a second.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"
say() { printf 'setup: %s\n' "$*" >&2; }

# --- 1. system tools -------------------------------------------------------------------------
python_bin=""
for candidate in python3.11 python3; do
  if command -v "$candidate" >/dev/null 2>&1 &&
     "$candidate" -c 'import sys; raise SystemExit(sys.version_info[:2] != (3, 11))' 2>/dev/null; then
    python_bin=$(command -v "$candidate"); break
  fi
done
missing=()
[ -n "$python_bin" ] || missing+=(python3.11 python3.11-venv python3.11-dev)
command -v cmake >/dev/null 2>&1 || missing+=(cmake)
command -v g++ >/dev/null 2>&1 || missing+=(g++)
command -v make >/dev/null 2>&1 || missing+=(make)
if [ -n "$python_bin" ]; then
  "$python_bin" -c 'import venv, ensurepip' 2>/dev/null || missing+=(python3.11-venv)
  header=$("$python_bin" -c 'import sysconfig; print(sysconfig.get_paths()["include"])')/Python.h
  [ -f "$header" ] || missing+=(python3.11-dev)
fi
if [ ${#missing[@]} -gt 0 ]; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    say "installing system packages: ${missing[*]}"
    apt-get update -q >/dev/null
    DEBIAN_FRONTEND=noninteractive apt-get install -y -q "${missing[@]}" >/dev/null
    for candidate in python3.11 python3; do
      command -v "$candidate" >/dev/null 2>&1 && python_bin=$(command -v "$candidate") && break
    done
  else
    say "missing system packages: ${missing[*]}"
    say "install them with: sudo apt-get install ${missing[*]}"
    exit 1
  fi
fi

# --- 2. virtual environment ------------------------------------------------------------------
venv="$root/.venv"
req_hash=$( (cat requirements.txt; "$python_bin" -VV) | sha256sum | cut -d' ' -f1)
req_stamp="$venv/.ductbot-requirements"
if [ ! -x "$venv/bin/python" ] || [ "$(cat "$req_stamp" 2>/dev/null)" != "$req_hash" ]; then
  say "creating .venv from requirements.txt (about a minute)"
  [ -x "$venv/bin/python" ] || "$python_bin" -m venv "$venv"
  "$venv/bin/python" -m pip install -q --disable-pip-version-check "pip==26.3"
  "$venv/bin/python" -m pip install -q --disable-pip-version-check -r requirements.txt
  # --- 3. CMake path fix (idempotent) ---
  "$venv/bin/python" scripts/fix_wheel_cmake.py >&2
  echo "$req_hash" > "$req_stamp"
fi

# --- 4. colcon build -------------------------------------------------------------------------
# Rebuild when a build input changes: the package manifests, messages, config files or the set of
# files in a package (symlink install makes edits of existing Python files live without a build).
build_hash=$( {
  echo "$req_hash"
  find ductbot_msgs ductbot_control ductbot_sim ductbot_bringup vendor -type f \
    -not -path '*/__pycache__/*' -not -name '*.pyc' -not -path '*.egg-info*' | LC_ALL=C sort
  cat ductbot_*/package.xml ductbot_*/setup.py ductbot_*/setup.cfg ductbot_msgs/CMakeLists.txt \
      ductbot_msgs/msg/*.msg 2>/dev/null
} | sha256sum | cut -d' ' -f1)
build_stamp="$root/install/.ductbot-build"
if [ "$(cat "$build_stamp" 2>/dev/null)" != "$build_hash" ]; then
  say "colcon build (about 30 s)"
  mkdir -p log
  if ! env PATH="$venv/bin:$PATH" VIRTUAL_ENV="$venv" \
      CMAKE_PREFIX_PATH="$venv" AMENT_PREFIX_PATH="$venv" \
      "$venv/bin/colcon" --log-base log build --symlink-install \
      --cmake-args -DPython3_EXECUTABLE="$venv/bin/python" -DBUILD_TESTING=OFF \
      > log/colcon-build.txt 2>&1; then
    tail -n 40 log/colcon-build.txt >&2
    say "colcon build failed: full log in log/colcon-build.txt"
    exit 1
  fi
  echo "$build_hash" > "$build_stamp"
fi
# --- 5. the nodes' compiled kernels ------------------------------------------------------------
# Compiled once into the numba cache (~/.cache/ductbot/numba, keyed by the kernel sources), so a
# first `ductbot run` does not compile inside its stall timeout; again when a core module changes.
kernel_hash=$(cat "$build_stamp" ductbot_control/ductbot_control/core/*.py \
  ductbot_sim/ductbot_sim/core/*.py | sha256sum | cut -d' ' -f1)
kernel_stamp="$root/install/.ductbot-kernels"
if [ "$(cat "$kernel_stamp" 2>/dev/null)" != "$kernel_hash" ]; then
  say "loading the nodes' compiled kernels (the first time: compiling, about a minute)"
  # shellcheck disable=SC1091
  if ! (source scripts/env.sh && python -m ductbot_bringup.graph.kernels); then
    say "compiling the kernels failed (see above)"
    exit 1
  fi
  echo "$kernel_hash" > "$kernel_stamp"
fi
say "ready (run tools with ./ductbot, or: source scripts/env.sh)"
