#!/usr/bin/env bash
# Installs what gaitspec needs on a fresh Debian machine: the compilers, provers and emulator
# its tests and demo use (Debian packages; the Cortex-M4F cross compiler, newlib and QEMU for
# tests/test_m4f.py; llvm-cov, llvm-profdata and the libFuzzer runtime for tests/test_libfuzzer.py),
# then the Python package itself with its test and benchmark tools.
set -euo pipefail
cd "$(dirname "$0")"

apt_packages=(clang llvm libclang-rt-14-dev frama-c-base valgrind graphviz gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm)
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

python3 -m pip install -q --disable-pip-version-check -e ".[test,bench]"
