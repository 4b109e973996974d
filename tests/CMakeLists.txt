# GoogleTest suite. Each subfolder owns its test executables (Eigen-heavy translation units are
# slow to compile here, so each executable keeps its sources few).
#
# Every test carries one ctest label:
#   unit         fast in-process checks (the developer's loop: ctest -L unit, under a minute)
#   integration  multi-second closed loops, real binaries run end to end, fresh sub-builds
#   vm           runs inside the QEMU vcan VM (tests/vcan), or checks what such a run wrote
#   cross        the Cortex-M cross builds, their images under QEMU, the host twins' digests
include(GoogleTest)

# Precompiled header: every test translation unit parses GoogleTest and Eigen, 1-2 s of CPU
# each under the host-debug flags. nldo_test_pch compiles them once (about 7 s), with the flags
# of nldo_build_flags, and every nldo_add_gtest executable with those flags reuses it. GCC
# takes a precompiled header only when the flags and the macros it reads match, so the
# NO_MALLOC_CHECK executables (no EIGEN_NO_MALLOC) parse the headers themselves; CMake adds
# -Winvalid-pch, so under -Werror a mismatch fails the build instead of silently parsing.
# Off by default under ccache, which caches such a file only with
# CCACHE_SLOPPINESS=pch_defines,time_macros (and a cache hit is cheaper than the header).
# Third-party headers only: each test file still includes what it uses, so it builds the same
# without the precompiled header.
set(nldo_test_pch_default ON)
if(CMAKE_CXX_COMPILER_LAUNCHER MATCHES "ccache")
  set(nldo_test_pch_default OFF)
endif()
option(NLDO_TEST_PCH "Precompile GoogleTest and Eigen once for the test executables" ${nldo_test_pch_default})
if(NLDO_TEST_PCH)
  add_library(nldo_test_pch OBJECT support/test_pch.cpp)
  target_link_libraries(nldo_test_pch PRIVATE nldo::nldo nldo_build_flags GTest::gtest)
  target_precompile_headers(nldo_test_pch PRIVATE <gtest/gtest.h> ${NLDO_PCH_HEADERS})
endif()

# nldo_add_gtest(<name> SOURCES <files...> [LIBS <targets...>] [LABEL <label>] [NO_MALLOC_CHECK]
#                [ONE_TU])
# One GoogleTest executable, its tests discovered into ctest with LABEL (default unit).
# NO_MALLOC_CHECK: for code that allocates through Eigen (the design tool, KDL): the project's
# warnings and sanitizers without nldo_build_flags' EIGEN_NO_MALLOC.
# ONE_TU: the sources are compiled as one translation unit (CMake's unity build), for files
# that instantiate the same heavy templates (one controller, observer and plant per scalar):
# each instantiation is then compiled once, not once per file. The files share one namespace,
# so their file-local names must differ.
function(nldo_add_gtest name)
  cmake_parse_arguments(ARG "NO_MALLOC_CHECK;ONE_TU" "LABEL" "SOURCES;LIBS" ${ARGN})
  if(NOT ARG_LABEL)
    set(ARG_LABEL unit)
  endif()
  if(ARG_NO_MALLOC_CHECK)
    set(flags nldo_warnings nldo_sanitizers)
  else()
    set(flags nldo_build_flags)
  endif()
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE nldo::nldo ${flags} GTest::gtest GTest::gtest_main ${ARG_LIBS})
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/tests)
  if(NLDO_TEST_PCH AND NOT ARG_NO_MALLOC_CHECK)
    target_precompile_headers(${name} REUSE_FROM nldo_test_pch)
  endif()
  if(ARG_ONE_TU)
    set_target_properties(${name} PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 0)
  endif()
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300 LABELS ${ARG_LABEL})
endfunction()

# nldo_label_tests(<label> <test>...): the label of tests added with add_test().
function(nldo_label_tests label)
  set_tests_properties(${ARGN} PROPERTIES LABELS ${label})
endfunction()

# The unsanitized -O2 binaries that run in the vcan VM (tests/can_emulator, tests/firmware) share
# these objects, each source compiled once: nldo_can's SocketCAN transport and machine JSON, and
# the compiled parts of the drive emulator and of the SCARA plant. Flags as those binaries': the
# project's warnings, EIGEN_NO_MALLOC, no sanitizers. Built only when a VM binary uses them.
if(TARGET nldo_can)
  add_library(nldo_vm_socketcan_objects OBJECT EXCLUDE_FROM_ALL
    ${PROJECT_SOURCE_DIR}/hal/src/can/socketcan_transport.cpp)
  target_link_libraries(nldo_vm_socketcan_objects PRIVATE nldo_hal)
  add_library(nldo_vm_can_json_objects OBJECT EXCLUDE_FROM_ALL
    ${PROJECT_SOURCE_DIR}/hal/src/can/can_config_json.cpp)
  target_link_libraries(nldo_vm_can_json_objects PRIVATE nldo_hal nlohmann_json::nlohmann_json)
  add_library(nldo_vm_can_emulator_objects OBJECT EXCLUDE_FROM_ALL ${NLDO_CAN_EMULATOR_SOURCES}
              ${NLDO_PLANT_SOURCES})
  target_link_libraries(nldo_vm_can_emulator_objects PRIVATE nldo::sim nldo_hal)
  foreach(t nldo_vm_socketcan_objects nldo_vm_can_json_objects nldo_vm_can_emulator_objects)
    target_compile_options(${t} PRIVATE -O2)
    target_compile_definitions(${t} PRIVATE EIGEN_NO_MALLOC)
    target_link_libraries(${t} PRIVATE nldo_warnings)
  endforeach()
endif()

# One folder per source folder: fixed, model, observer, contact, control (lib/include/nldo/), can, omni
# (hal/), sim, phantom, design, ident, can_emulator (host_sim/), firmware (firmware/: the
# control loop and the Linux application), cross (firmware/cortex_m and the core on Cortex-M);
# lint, packaging and vcan check the tree, the install and the VM runner.
foreach(dir lint fixed model observer contact control sim phantom design packaging cross vcan can can_emulator omni ident firmware)
  add_subdirectory(${dir})
endforeach()
