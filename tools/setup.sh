#!/usr/bin/env bash
# Installs the Debian packages pig builds with (Debian bookworm names).
# Needs root, or sudo for a non-root user.
set -euo pipefail
# --tests adds clang and its sanitizer runtime: tools/test.sh builds the layer-level
# test areas with clang under ASan+UBSan (it compiles them about 1.6x faster than g++),
# and pytest with scipy for tests/python (pig report's statistics, checked against scipy).
pkgs=(cmake ninja-build g++ libeigen3-dev libbox2d-dev doctest-dev libbenchmark-dev libpng-dev python3-matplotlib)
if [ "${1:-}" = "--tests" ]; then
  pkgs+=(clang libclang-rt-14-dev python3-pytest python3-scipy)
fi
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "setup: all packages present"
  exit 0
fi
echo "setup: installing ${missing[*]}"
SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO="sudo"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -q
$SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
