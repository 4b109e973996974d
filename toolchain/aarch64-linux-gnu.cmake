# AArch64 Linux cross build with Debian's cross compiler (package g++-aarch64-linux-gnu, which
# brings the target libc/libstdc++ under /usr/aarch64-linux-gnu). With qemu-user installed,
# CMAKE_CROSSCOMPILING_EMULATOR lets ctest run the test executables through qemu-aarch64.
# Usage: cmake -DCMAKE_TOOLCHAIN_FILE=<nldo>/toolchain/aarch64-linux-gnu.cmake ...
#
# STATUS: not exercised by any test yet (g++-aarch64-linux-gnu and qemu-user are not in
# toolchain/install-deps.sh). Host-only dependencies (GTest, benchmark, KDL) are not
# available for the target unless their arm64 packages are installed under the sysroot.

set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR aarch64)

set(NLDO_AARCH64_TRIPLE aarch64-linux-gnu)
set(CMAKE_C_COMPILER   ${NLDO_AARCH64_TRIPLE}-gcc)
set(CMAKE_CXX_COMPILER ${NLDO_AARCH64_TRIPLE}-g++)
set(CMAKE_LIBRARY_ARCHITECTURE ${NLDO_AARCH64_TRIPLE})

set(NLDO_AARCH64_SYSROOT "/usr/${NLDO_AARCH64_TRIPLE}" CACHE PATH "Target libraries and headers")
list(APPEND CMAKE_TRY_COMPILE_PLATFORM_VARIABLES NLDO_AARCH64_SYSROOT NLDO_EIGEN3_DIR)
set(CMAKE_FIND_ROOT_PATH "${NLDO_AARCH64_SYSROOT}")
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE ONLY)

# Eigen is header-only and architecture independent: use the host's package (see
# arm-none-eabi-common.cmake for why Eigen3_DIR rather than the root path).
set(NLDO_EIGEN3_DIR "/usr/share/eigen3/cmake" CACHE PATH "Eigen3 CMake package directory")
if(NOT DEFINED Eigen3_DIR AND EXISTS "${NLDO_EIGEN3_DIR}/Eigen3Config.cmake")
  set(Eigen3_DIR "${NLDO_EIGEN3_DIR}" CACHE PATH "Eigen3 CMake package (header-only, host copy)")
endif()

# AArch64 has fused multiply-add and GCC contracts by default; the core's bit-exactness
# across targets needs it off everywhere (nldo::nldo also adds it to its consumers).
set(CMAKE_C_FLAGS_INIT "-ffp-contract=off")
set(CMAKE_CXX_FLAGS_INIT "-ffp-contract=off")

find_program(NLDO_QEMU_AARCH64 qemu-aarch64)
if(NLDO_QEMU_AARCH64)
  set(CMAKE_CROSSCOMPILING_EMULATOR "${NLDO_QEMU_AARCH64};-L;${NLDO_AARCH64_SYSROOT}")
endif()
