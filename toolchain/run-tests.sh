#!/usr/bin/env bash
# The whole test suite on a fresh Debian 12 machine: installs the packages, configures the
# host test build (ASan + UBSan, warnings as errors), builds, and runs ctest. Exit status is
# ctest's. Usage: toolchain/run-tests.sh [extra ctest args...]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
./toolchain/install-deps.sh
cmake --preset host-debug
cmake --build --preset host-debug -j "$(nproc)"
ctest --preset host-debug "$@"
