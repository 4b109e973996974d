cmake_minimum_required(VERSION 3.22)
project(nldo VERSION 0.1.0 DESCRIPTION "Nonlinear disturbance observer and computed-torque core" LANGUAGES CXX)

# The core (lib/) is header-only C++17 and freestanding; everything else is host tooling.
option(NLDO_BUILD_TESTS "Build the GoogleTest suite" ${PROJECT_IS_TOP_LEVEL})
option(NLDO_BUILD_BENCHMARKS "Build the Google Benchmark programs" ${PROJECT_IS_TOP_LEVEL})
option(NLDO_BUILD_HOST "Build host_sim and hal (host only)" ${PROJECT_IS_TOP_LEVEL})
# The CiA 402 CAN master (nldo::can) and the drive emulator (nldo::can_emulator), Linux host:
# on with NLDO_BUILD_HOST, or alone for a package of the CAN pieces without the host tools.
option(NLDO_BUILD_CAN "Build the CAN master and the drive emulator (Linux host)" ${NLDO_BUILD_HOST})
option(NLDO_SANITIZE "Build host code with ASan and UBSan" OFF)
option(NLDO_WERROR "Treat warnings as errors" OFF)
option(NLDO_BUILD_DOCS "Build the Doxygen API reference (warnings are errors) with the default target" OFF)
# libFuzzer targets (tests/fuzz/): clang only, the `fuzz` preset (toolchain/run-fuzz.sh).
option(NLDO_BUILD_FUZZ "Build the libFuzzer targets (clang)" OFF)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(NldoDependencies)
include(NldoBuildFlags)
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

add_subdirectory(lib)
# The HAL interface (nldo::hal) and the control loop (nldo::firmware) are header-only and
# freestanding: defined in every build, bare-metal included. Their host backends and the
# Linux application only with NLDO_BUILD_HOST.
add_subdirectory(hal)
add_subdirectory(firmware)
if(NLDO_BUILD_HOST)
  add_subdirectory(host_sim)
elseif(NLDO_BUILD_CAN)
  include(host_sim/can_emulator.cmake)
endif()

# The bare-metal firmware images when the root project itself is configured for a Cortex-M
# (the cortex-m3 / cortex-m4f presets). Not when nldo is a subproject (the firmware's own
# stand-alone configure adds the root as one).
if(CMAKE_SYSTEM_NAME STREQUAL "Generic" AND PROJECT_IS_TOP_LEVEL)
  add_subdirectory(firmware/cortex_m)
endif()

if(NLDO_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

if(NLDO_BUILD_DOCS)
  add_subdirectory(docs)
endif()

if(NLDO_BUILD_FUZZ)
  add_subdirectory(tests/fuzz)
endif()

# Benchmarks are measurements, not tests: built by the host-release preset, never run by ctest.
if(NLDO_BUILD_BENCHMARKS)
  add_subdirectory(tests/bench)
endif()

# --- install and export: find_package(nldo CONFIG) ---------------------------------------------
# nldo::nldo (the core), nldo::hal and nldo::firmware (header-only) in every build; with
# NLDO_BUILD_CAN also nldo::plant (the simulated arms), nldo::can (the CAN master's
# host library) and nldo::can_emulator (the drive emulator), the components can and
# can_emulator of the package. The Omni backend and the host tools are not installed.
set(nldo_export_targets nldo nldo_hal nldo_firmware)
if(NLDO_BUILD_CAN)
  list(APPEND nldo_export_targets nldo_plant nldo_can nldo_can_drive_emulator)
endif()
install(TARGETS ${nldo_export_targets} EXPORT nldoTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(DIRECTORY lib/include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(DIRECTORY hal/include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} PATTERN omni EXCLUDE)
install(DIRECTORY firmware/include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} PATTERN linux EXCLUDE)
if(NLDO_BUILD_CAN)
  install(DIRECTORY host_sim/include/nldo_sim/can DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/nldo_sim)
endif()
install(EXPORT nldoTargets NAMESPACE nldo:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/nldo)
configure_package_config_file(cmake/nldoConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/nldoConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/nldo)
# Architecture-independent while it holds headers only; the CAN libraries are compiled code.
set(nldo_arch_independent ARCH_INDEPENDENT)
if(NLDO_BUILD_CAN)
  set(nldo_arch_independent "")
endif()
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/nldoConfigVersion.cmake
  COMPATIBILITY SameMinorVersion ${nldo_arch_independent})
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/nldoConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/nldoConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/nldo)
