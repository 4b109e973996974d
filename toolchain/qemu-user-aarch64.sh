#!/bin/sh
# Runs an aarch64-linux-gnu executable on an x86-64 host through qemu-user (Debian packages
# qemu-user and g++-aarch64-linux-gnu; the latter brings the target's libc and libstdc++
# under /usr/aarch64-linux-gnu, which -L makes the dynamic loader's root).
#   toolchain/qemu-user-aarch64.sh build/aarch64-linux/firmware/nldo_joint_controller --help
exec qemu-aarch64 -L "${NLDO_AARCH64_SYSROOT:-/usr/aarch64-linux-gnu}" "$@"
