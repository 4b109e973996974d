# Cortex-M4F (ARMv7E-M, single-precision FPv4: float in hardware, double in software).
# Usage: cmake -DCMAKE_TOOLCHAIN_FILE=<nldo>/toolchain/arm-none-eabi-cortex-m4f.cmake ...
# Runs under QEMU as -M mps2-an386. The startup code must enable the FPU (CPACR CP10/CP11)
# before the first floating-point instruction: -mfloat-abi=hard passes floats in s0-s15.
set(NLDO_ARM_CPU cortex-m4f)
set(NLDO_ARM_CPU_FLAGS "-mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16")
include("${CMAKE_CURRENT_LIST_DIR}/arm-none-eabi-common.cmake")
