#!/usr/bin/env bash
# Download (and, for source-only packages, build) every pinned wheel of requirements.txt plus the
# build tools into the wheelhouse, on a connected machine with Python 3.11 (Debian 12's), so that
# docker/Dockerfile.pypi can install them with `pip install --no-index` (no network in the build).
#   docker/make-wheelhouse.sh [WHEELHOUSE]      (default: $DUCTBOT_DOCKER_CACHE/wheelhouse)
# Skipped when the wheelhouse already holds the wheels of this requirements.txt (a stamp file).
# Exit codes: 0 done or up to date, 1 no suitable Python or pip failed.
set -euo pipefail
# shellcheck source=docker/lib.sh
source "$(dirname "${BASH_SOURCE[0]}")/lib.sh"
wheelhouse=${1:-$docker_cache/wheelhouse}
python=${PYTHON:-$docker_root/.venv/bin/python}
[ -x "$python" ] || python=$(command -v python3.11 || true)
[ -n "$python" ] && "$python" -c 'import sys; raise SystemExit(sys.version_info[:2] != (3, 11))' \
  || die "needs Python 3.11 (the image's Debian 12 python3) with pip; set PYTHON=..."
# Build tools the image needs before requirements.txt: pip itself (setuptools is pinned there).
build_tools=(pip==26.3 wheel==0.45.1)
stamp="$wheelhouse/.requirements.sha256"
hash=$( (cat "$docker_root/requirements.txt"; printf '%s\n' "${build_tools[@]}") | sha256sum | cut -d' ' -f1)
if [ "$(cat "$stamp" 2>/dev/null)" = "$hash" ]; then
  say "up to date: $wheelhouse"; exit 0
fi
mkdir -p "$wheelhouse"
start=$(now_s)
# `pip wheel` keeps the published wheels as they are and builds a wheel of any sdist-only pin,
# so the offline install never needs a compiler or a build backend from the network. (The
# filter drops pip's notes on index directories a machine's pip.conf names but does not have.)
"$python" -m pip wheel -q --disable-pip-version-check -w "$wheelhouse" \
  -r "$docker_root/requirements.txt" "${build_tools[@]}" \
  2> >(grep -v 'is ignored: it is neither a file nor a directory' >&2)
echo "$hash" > "$stamp"
say "wheelhouse ready: $(find "$wheelhouse" -name '*.whl' | wc -l) wheels, $(du -sh "$wheelhouse" | cut -f1), $(elapsed "$start") s"
