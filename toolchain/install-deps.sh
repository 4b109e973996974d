#!/usr/bin/env bash
# Installs every Debian 12 package the nldo build and test suite need.
# Idempotent and non-interactive; run as root (or it re-runs itself through sudo).
# Usage: toolchain/install-deps.sh [--quiet] [--fuzz]
#   --fuzz  also the libFuzzer build (toolchain/run-fuzz.sh): clang and its libFuzzer
set -euo pipefail

packages=(
  # host build and tests
  build-essential cmake ninja-build pkg-config
  libeigen3-dev libgtest-dev libgmock-dev libbenchmark-dev
  # reference dynamics for the side-by-side benchmark and agreement test
  liborocos-kdl-dev
  # the observer design tool (host_sim/design): CSDP (+ BLAS/LAPACK), JSON
  libsdp-dev liblapack-dev libblas-dev nlohmann-json3-dev
  # Cortex-M cross build and emulator
  gcc-arm-none-eabi libnewlib-arm-none-eabi libstdc++-arm-none-eabi-newlib
  binutils-arm-none-eabi qemu-system-arm
  # figures of the SCARA study (PNG through gnuplot's pngcairo terminal)
  gnuplot-nox
  # the API reference (Doxygen, warnings as errors)
  doxygen
  # URDF import of the design tool
  liburdfdom-dev
  # the PHANToM Omni FireWire backend (linked for real; tests use the simulated device)
  libraw1394-dev
  # real SocketCAN tests: Debian's kernel booted under QEMU with a busybox initramfs (the
  # kernel image itself is fetched by toolchain/vcan-vm/, not installed)
  qemu-system-x86 busybox-static can-utils cpio xz-utils iproute2
  # the aarch64 Linux build and its run under qemu-user
  g++-aarch64-linux-gnu qemu-user
)

for arg in "$@"; do
  if [ "$arg" = "--fuzz" ]; then packages+=(clang libfuzzer-14-dev); fi
done

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#packages[@]} packages present"
  exit 0
fi

if [ "$(id -u)" -ne 0 ]; then
  exec sudo "$0" "$@"
fi

echo "install-deps: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq
apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
echo "install-deps: done"
