#!/usr/bin/env bash
# Make sure the engine has a `debian:bookworm` image for docker/Dockerfile.pypi:
#   1. already there: nothing to do;  2. pullable from a registry: pull it;
#   3. else import a local one: a Debian 12 root file system made with debootstrap from Debian's
#      own packages (python3, venv, headers, cmake, g++, make included, which the real image
#      lacks and the Dockerfile would otherwise apt-get), cached as a tarball so a second
#      machine run only imports it.
#   docker/make-base.sh            (needs root and debootstrap for step 3)
# Exit codes: 0 the image is there, 1 it could not be made.
set -euo pipefail
# shellcheck source=docker/lib.sh
source "$(dirname "${BASH_SOURCE[0]}")/lib.sh"
base=debian:bookworm
tarball="$docker_cache/debian-bookworm-rootfs.tar"
packages=python3,python3-venv,python3-dev,cmake,g++,make,ca-certificates

if docker image inspect "$base" >/dev/null 2>&1; then
  say "$base is there"; exit 0
fi
start=$(now_s)
if timeout 60 docker pull -q "$base" >/dev/null 2>&1; then
  say "pulled $base ($(elapsed "$start") s)"; exit 0
fi
say "$base cannot be pulled: importing a debootstrap root file system"
if [ ! -s "$tarball" ]; then
  [ "$(id -u)" = 0 ] || die "debootstrap needs root"
  command -v debootstrap >/dev/null || die "no debootstrap: apt-get install debootstrap"
  # The Debian mirror apt already uses (deb822 sources or the one-line list).
  mirror=$(grep -h -E '^(URIs:|deb) ' /etc/apt/sources.list.d/*.sources /etc/apt/sources.list \
             2>/dev/null | grep -o -E 'https?://[^ ]+/debian/?$' | head -n 1 || true)
  mirror=${mirror:-http://deb.debian.org/debian}
  rootfs=$(mktemp -d "$docker_cache/rootfs.XXXXXX")
  trap 'rm -rf "$rootfs"' EXIT
  say "debootstrap bookworm from $mirror (about 2 min)"
  debootstrap --variant=minbase --include="$packages" bookworm "$rootfs" "$mirror" \
    > "$docker_cache/debootstrap.log" 2>&1 || { tail -n 20 "$docker_cache/debootstrap.log" >&2; die "debootstrap failed"; }
  # What a base image does not carry: the downloaded .debs and the package lists.
  rm -rf "$rootfs"/var/cache/apt/archives/*.deb "$rootfs"/var/lib/apt/lists/*
  tar -C "$rootfs" -cf "$tarball.part" . && mv "$tarball.part" "$tarball"
  say "root file system: $(du -sh "$tarball" | cut -f1) ($(elapsed "$start") s)"
fi
docker import --change 'CMD ["bash"]' \
  --change 'LABEL org.ductbot.base="debootstrap bookworm minbase + '"$packages"'"' \
  "$tarball" "$base" >/dev/null
say "imported $base ($(elapsed "$start") s)"
