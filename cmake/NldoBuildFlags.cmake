# The project's compile flags, defined once. Not exported to consumers of nldo::nldo.
#
#   nldo_warnings     the warning set (and -Werror with NLDO_WERROR)
#   nldo_sanitizers   ASan + UBSan with NLDO_SANITIZE (compile and link), else nothing
#   nldo_build_flags  both, plus EIGEN_NO_MALLOC: what the project's own real-time code builds
#                     with. Code that must allocate through Eigen (the design tool, the KDL
#                     reference) takes nldo_warnings + nldo_sanitizers instead.
set(NLDO_WARNING_FLAGS
  -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor -Wcast-align -Wold-style-cast
  -Wnull-dereference -Wdouble-promotion -Wformat=2 -Wimplicit-fallthrough
  $<$<BOOL:${NLDO_WERROR}>:-Werror>)
set(NLDO_SANITIZER_COMPILE_FLAGS "")
set(NLDO_SANITIZER_LINK_FLAGS "")
# UBSan without three of its checks. On Eigen's expression templates they cost more compile
# time than all the others together (a check at every reference binding and member access;
# CONTRIBUTING.md has the measurement), and they add little here:
#   null       a null dereference is already an ASan SEGV report with its stack;
#   alignment  the host code does not reinterpret byte buffers (frames and packets are decoded
#              by shifts), and x86-64 tolerates what the check reports;
#   vptr       the core has no RTTI and no polymorphic types.
# What matters for fixed point stays on: signed overflow, shifts, division by zero, float-cast
# overflow, bounds, bool/enum loads, pointer overflow, object size, unreachable/return.
# The host-debug preset builds all code under them at -Og (CMakePresets.json): on Eigen's
# templates the instrumented code is what -O1 spends its time on (the PUMA study 44 -> 27 s of
# CPU), while the run time it buys is small (CONTRIBUTING.md#build-and-test-time). The
# results do not depend on the level: -ffp-contract=off, and no flag that reorders arithmetic.
if(NLDO_SANITIZE)
  set(NLDO_SANITIZER_COMPILE_FLAGS -fsanitize=address,undefined -fno-sanitize=alignment,null,vptr
                                   -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
  set(NLDO_SANITIZER_LINK_FLAGS -fsanitize=address,undefined)
endif()

add_library(nldo_warnings INTERFACE)
target_compile_options(nldo_warnings INTERFACE ${NLDO_WARNING_FLAGS})

add_library(nldo_sanitizers INTERFACE)
target_compile_options(nldo_sanitizers INTERFACE ${NLDO_SANITIZER_COMPILE_FLAGS})
target_link_options(nldo_sanitizers INTERFACE ${NLDO_SANITIZER_LINK_FLAGS})

add_library(nldo_build_flags INTERFACE)
target_compile_options(nldo_build_flags INTERFACE ${NLDO_WARNING_FLAGS} ${NLDO_SANITIZER_COMPILE_FLAGS})
target_link_options(nldo_build_flags INTERFACE ${NLDO_SANITIZER_LINK_FLAGS})
# Any Eigen heap allocation in the project's own code is an assertion failure.
target_compile_definitions(nldo_build_flags INTERFACE EIGEN_NO_MALLOC)

# nldo_host_pch([ALLOCATING] <target>...): the sanitized host code (the host test build's
# libraries, applications and host twins) reuses a precompiled header of Eigen and the standard
# headers, compiled once with its flags: nldo_build_flags, or with ALLOCATING nldo_warnings +
# nldo_sanitizers (the design tool and the contact study, whose dynamic Eigen allocates; their
# header is Eigen/Dense). Each file still includes what it uses, so it builds the same without
# it (ccache builds, where it is off as the tests' one is). GCC takes a precompiled header only
# when the flags and the macros it reads match; CMake adds -Winvalid-pch, so under -Werror a
# mismatch fails the build instead of parsing silently. A target whose macros change Eigen
# (EIGEN_DONT_VECTORIZE) or whose code model differs (POSITION_INDEPENDENT_CODE) cannot take
# one. Measured: 0-1.1 s of CPU less per file on seven of the first kind (about 0.5 s on
# average), about 1.2 s on seven of the design tool's.
set(nldo_host_pch_default OFF)
if(NLDO_SANITIZE AND NOT CMAKE_CXX_COMPILER_LAUNCHER MATCHES "ccache")
  set(nldo_host_pch_default ON)
endif()
option(NLDO_HOST_PCH "Precompile Eigen once for the sanitized host libraries" ${nldo_host_pch_default})
# The real-time code's precompiled headers (the tests' own adds GoogleTest to them).
set(NLDO_PCH_HEADERS <Eigen/Core> <Eigen/Cholesky> <Eigen/LU> <Eigen/Eigenvalues> <algorithm> <array>
    <cmath> <cstdint> <cstdio> <cstring> <limits> <memory> <random> <string> <type_traits> <vector>)
function(nldo_host_pch)
  cmake_parse_arguments(ARG "ALLOCATING" "" "" ${ARGN})
  if(NOT NLDO_HOST_PCH)
    return()
  endif()
  if(ARG_ALLOCATING)
    set(pch nldo_host_pch_allocating)
    set(flags nldo_warnings nldo_sanitizers)
    set(headers <Eigen/Dense> <sstream> ${NLDO_PCH_HEADERS})
  else()
    set(pch nldo_host_pch)
    set(flags nldo_build_flags)
    set(headers ${NLDO_PCH_HEADERS})
  endif()
  if(NOT TARGET ${pch})
    add_library(${pch} OBJECT ${PROJECT_SOURCE_DIR}/cmake/host_pch.cpp)
    target_link_libraries(${pch} PRIVATE nldo::nldo ${flags})
    target_precompile_headers(${pch} PRIVATE ${headers})
  endif()
  foreach(t IN LISTS ARG_UNPARSED_ARGUMENTS)
    target_precompile_headers(${t} REUSE_FROM ${pch})
  endforeach()
endfunction()
