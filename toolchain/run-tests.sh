#!/usr/bin/env bash
# The whole test suite on a fresh Debian 12 machine: installs the packages, configures the
# host test build (ASan + UBSan, warnings as errors), builds, and runs ctest, then the fuzz
# step (toolchain/run-fuzz.sh). Exit status: ctest's, or the fuzz step's when ctest passed.
# Usage: toolchain/run-tests.sh [extra ctest args...]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
./toolchain/install-deps.sh
cmake --preset host-debug
cmake --build --preset host-debug -j "$(nproc)"
ctest --preset host-debug "$@"
# Then the fuzz step (its own clang build): reached only when the suite passed.
./toolchain/run-fuzz.sh
