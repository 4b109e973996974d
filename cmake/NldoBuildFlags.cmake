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
