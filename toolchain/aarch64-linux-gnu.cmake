# AArch64 Linux cross build with Debian's cross compiler (package g++-aarch64-linux-gnu, which
# brings the target libc/libstdc++ under /usr/aarch64-linux-gnu). With qemu-user installed,
# CMAKE_CROSSCOMPILING_EMULATOR lets ctest and add_custom_command run target executables
# through qemu-aarch64 (toolchain/qemu-user-aarch64.sh does the same by hand).
# Usage: cmake -DCMAKE_TOOLCHAIN_FILE=<nldo>/toolchain/aarch64-linux-gnu.cmake ...
#
# Tested by tests/firmware (firmware.aarch64.*): the core's SCARA step digests built with this
# file and run under qemu-aarch64 equal the x86-64 ones bit for bit. The Linux application
# (nldo_joint_controller) also cross-builds: its only other dependency, nlohmann-json, is
# header-only and taken from the host like Eigen. Host-only test dependencies (GTest,
# benchmark, KDL) have no arm64 copy here: configure with -DNLDO_BUILD_TESTS=OFF
# -DNLDO_BUILD_BENCHMARKS=OFF.

set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR aarch64)

set(NLDO_AARCH64_TRIPLE aarch64-linux-gnu)
set(CMAKE_C_COMPILER   ${NLDO_AARCH64_TRIPLE}-gcc)
set(CMAKE_CXX_COMPILER ${NLDO_AARCH64_TRIPLE}-g++)
set(CMAKE_LIBRARY_ARCHITECTURE ${NLDO_AARCH64_TRIPLE})

set(NLDO_AARCH64_SYSROOT "/usr/${NLDO_AARCH64_TRIPLE}" CACHE PATH "Target libraries and headers")
list(APPEND CMAKE_TRY_COMPILE_PLATFORM_VARIABLES NLDO_AARCH64_SYSROOT NLDO_EIGEN3_DIR NLDO_NLOHMANN_JSON_DIR)
# Debian's cross toolchain is not a --sysroot toolchain (its libraries live in
# /usr/aarch64-linux-gnu/{lib,include}); the root path keeps find_library/find_path there and
# never on the host's x86-64 libraries.
set(CMAKE_FIND_ROOT_PATH "${NLDO_AARCH64_SYSROOT}")
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE ONLY)

# Header-only, architecture-independent packages come from the host: an explicit <Pkg>_DIR is
# used as given (not re-rooted), so packages stay ONLY-in-sysroot for everything else.
set(NLDO_EIGEN3_DIR "/usr/share/eigen3/cmake" CACHE PATH "Eigen3 CMake package directory")
if(NOT DEFINED Eigen3_DIR AND EXISTS "${NLDO_EIGEN3_DIR}/Eigen3Config.cmake")
  set(Eigen3_DIR "${NLDO_EIGEN3_DIR}" CACHE PATH "Eigen3 CMake package (header-only, host copy)")
endif()
set(NLDO_NLOHMANN_JSON_DIR "/usr/share/cmake/nlohmann_json" CACHE PATH "nlohmann_json CMake package directory")
if(NOT DEFINED nlohmann_json_DIR AND EXISTS "${NLDO_NLOHMANN_JSON_DIR}/nlohmann_jsonConfig.cmake")
  set(nlohmann_json_DIR "${NLDO_NLOHMANN_JSON_DIR}" CACHE PATH "nlohmann_json CMake package (header-only, host copy)")
endif()

# Bit-exactness with x86-64 and Cortex-M (tests/firmware firmware.aarch64.bit_exact_vs_host):
# - AArch64 has fused multiply-add and GCC contracts by default: -ffp-contract=off (nldo::nldo
#   also adds it to its consumers).
# - Eigen's NEON back end calls the FMA intrinsics (vfmaq_f32 / vfmaq_f64 in pmadd, under
#   __ARM_FEATURE_FMA, which every AArch64 compiler defines), which -ffp-contract=off does not
#   reach: measured, the float and double digests differ from x86-64 with it (Q16.16, integer
#   only, agrees). EIGEN_DONT_VECTORIZE gives the scalar path the Cortex-M builds use; the
#   core's 4x4 fixed-size algebra loses little by it.
set(CMAKE_C_FLAGS_INIT "-ffp-contract=off")
set(CMAKE_CXX_FLAGS_INIT "-ffp-contract=off -DEIGEN_DONT_VECTORIZE")

find_program(NLDO_QEMU_AARCH64 qemu-aarch64)
if(NLDO_QEMU_AARCH64)
  set(CMAKE_CROSSCOMPILING_EMULATOR "${NLDO_QEMU_AARCH64};-L;${NLDO_AARCH64_SYSROOT}")
endif()
