# Shared part of the bare-metal arm-none-eabi toolchain files (GNU Arm Embedded / Debian's
# gcc-arm-none-eabi). Do not use directly: include it from a per-CPU file that first sets
#   NLDO_ARM_CPU_FLAGS   e.g. "-mcpu=cortex-m3 -mthumb -mfloat-abi=soft"
#   NLDO_ARM_CPU         e.g. cortex-m3 (becomes CMAKE_SYSTEM_PROCESSOR)
#
# Optional cache variables / environment:
#   NLDO_ARM_TOOLCHAIN_DIR  directory holding arm-none-eabi-gcc (default: search PATH)
#   NLDO_EIGEN3_DIR         Eigen3's CMake package directory (default /usr/share/eigen3/cmake)
#
# What the file sets, and what it leaves to the project:
#   - compiler, binutils and the target flags (CPU, FPU, float ABI) for compile AND link, so the
#     right newlib/libgcc multilib is selected;
#   - the freestanding C++ dialect of the nldo core: no exceptions, no RTTI, no thread-safe
#     static guards, no __cxa_atexit, one section per function/object, no FMA contraction;
#   - --specs=nano.specs and --gc-sections at link. The startup files, linker script and the
#     syscall layer (rdimon semihosting, nosys, or a real BSP) are the application's choice.
#   The C++ standard is left to the project (nldo::nldo requires cxx_std_17).
#
# CMake re-reads this file for every try_compile, so it must stay idempotent.

if(NOT DEFINED NLDO_ARM_CPU_FLAGS)
  message(FATAL_ERROR "arm-none-eabi-common.cmake: include a per-CPU toolchain file "
                      "(e.g. arm-none-eabi-cortex-m3.cmake), not this one")
endif()

set(CMAKE_SYSTEM_NAME Generic)
set(CMAKE_SYSTEM_PROCESSOR ${NLDO_ARM_CPU})
# No OS, no crt0 until the application supplies its startup: test-compile, never test-link.
set(CMAKE_TRY_COMPILE_TARGET_TYPE STATIC_LIBRARY)

if(NOT DEFINED NLDO_ARM_TOOLCHAIN_DIR AND DEFINED ENV{NLDO_ARM_TOOLCHAIN_DIR})
  set(NLDO_ARM_TOOLCHAIN_DIR "$ENV{NLDO_ARM_TOOLCHAIN_DIR}")
endif()
# try_compile projects get a fresh cache: forward the variables this file reads.
list(APPEND CMAKE_TRY_COMPILE_PLATFORM_VARIABLES NLDO_ARM_TOOLCHAIN_DIR NLDO_EIGEN3_DIR)

if(NLDO_ARM_TOOLCHAIN_DIR)
  set(_nldo_arm_prefix "${NLDO_ARM_TOOLCHAIN_DIR}/arm-none-eabi-")
else()
  find_program(_nldo_arm_gcc arm-none-eabi-gcc)
  if(NOT _nldo_arm_gcc)
    message(FATAL_ERROR "arm-none-eabi-gcc not found: install gcc-arm-none-eabi "
                        "(toolchain/install-deps.sh) or set NLDO_ARM_TOOLCHAIN_DIR")
  endif()
  get_filename_component(_nldo_arm_bindir "${_nldo_arm_gcc}" DIRECTORY)
  set(_nldo_arm_prefix "${_nldo_arm_bindir}/arm-none-eabi-")
endif()

set(CMAKE_C_COMPILER   "${_nldo_arm_prefix}gcc")
set(CMAKE_CXX_COMPILER "${_nldo_arm_prefix}g++")
set(CMAKE_ASM_COMPILER "${_nldo_arm_prefix}gcc")
# CMake derives nm/objdump/objcopy/readelf/ar/ranlib from the compiler prefix; size it does not.
set(CMAKE_SIZE "${_nldo_arm_prefix}size" CACHE FILEPATH "arm-none-eabi-size")

# Find libraries and headers only in the target's sysroot (newlib), programs only on the host.
get_filename_component(_nldo_arm_root "${_nldo_arm_prefix}" DIRECTORY)  # .../bin
get_filename_component(_nldo_arm_root "${_nldo_arm_root}" DIRECTORY)    # .../ (e.g. /usr)
foreach(_nldo_dir "${_nldo_arm_root}/arm-none-eabi" "${_nldo_arm_root}/lib/arm-none-eabi")
  if(IS_DIRECTORY "${_nldo_dir}")
    list(APPEND CMAKE_FIND_ROOT_PATH "${_nldo_dir}")  # GNU Arm Embedded / Debian layouts
  endif()
endforeach()
list(REMOVE_DUPLICATES CMAKE_FIND_ROOT_PATH)  # keeps user-given roots; file is read repeatedly
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE ONLY)

# Eigen is header-only and architecture independent (its version file does no 32/64-bit check),
# so the host's package is right for the target. With MODE_PACKAGE ONLY find_package(Eigen3)
# would only look inside the sysroot; an explicit Eigen3_DIR is used as is, so point it there.
# (A project that prefers include paths can use ${NLDO_EIGEN3_INCLUDE_DIR} instead.)
set(NLDO_EIGEN3_DIR "/usr/share/eigen3/cmake" CACHE PATH "Eigen3 CMake package directory")
if(NOT DEFINED Eigen3_DIR AND EXISTS "${NLDO_EIGEN3_DIR}/Eigen3Config.cmake")
  set(Eigen3_DIR "${NLDO_EIGEN3_DIR}" CACHE PATH "Eigen3 CMake package (header-only, host copy)")
endif()
set(NLDO_EIGEN3_INCLUDE_DIR "/usr/include/eigen3" CACHE PATH "Eigen3 headers")

set(_nldo_arm_common "${NLDO_ARM_CPU_FLAGS} -ffunction-sections -fdata-sections -ffp-contract=off")
set(CMAKE_C_FLAGS_INIT   "${_nldo_arm_common}")
set(CMAKE_CXX_FLAGS_INIT "${_nldo_arm_common} -fno-exceptions -fno-rtti -fno-threadsafe-statics -fno-use-cxa-atexit")
set(CMAKE_ASM_FLAGS_INIT "${NLDO_ARM_CPU_FLAGS}")
set(CMAKE_EXE_LINKER_FLAGS_INIT "${NLDO_ARM_CPU_FLAGS} --specs=nano.specs -Wl,--gc-sections")
