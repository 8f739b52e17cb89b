#!/usr/bin/env bash
# Installs what gaitspec needs on a fresh Debian machine: the compilers and provers its tests
# and demo use (Debian packages), then the Python package itself with its test tools.
set -euo pipefail
cd "$(dirname "$0")"

apt_packages=(clang frama-c-base valgrind graphviz)
missing=()
for p in "${apt_packages[@]}"; do
    dpkg -s "$p" >/dev/null 2>&1 || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
    sudo=""
    [ "$(id -u)" -eq 0 ] || sudo="sudo"
    $sudo apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq "${missing[@]}" >/dev/null
fi

python3 -m pip install -q --disable-pip-version-check -e ".[test]"
