# libFuzzer targets (NLDO_BUILD_FUZZ, the `fuzz` preset; docs/robustness.md). Clang only: the
# preset compiles every translation unit with -fsanitize=fuzzer-no-link (coverage) plus the
# project's ASan + UBSan, and each target here links libFuzzer's main (-fsanitize=fuzzer).
# Each target asserts its properties itself and traps on a violation; its seed corpus is
# corpus/<target>/. `nldo_fuzz` builds them all (toolchain/run-fuzz.sh runs them).
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "NLDO_BUILD_FUZZ needs clang (libFuzzer): configure with --preset fuzz")
endif()

add_custom_target(nldo_fuzz)

# nldo_add_fuzzer(<name> SOURCES <files...> [LIBS <targets...>] [NO_MALLOC_CHECK])
function(nldo_add_fuzzer name)
  cmake_parse_arguments(ARG "NO_MALLOC_CHECK" "" "SOURCES;LIBS" ${ARGN})
  if(ARG_NO_MALLOC_CHECK)
    set(flags nldo_warnings nldo_sanitizers)
  else()
    set(flags nldo_build_flags)
  endif()
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE nldo::nldo ${flags} ${ARG_LIBS})
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/tests)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  add_dependencies(nldo_fuzz ${name})
endfunction()

nldo_add_fuzzer(fuzz_q_differential SOURCES fuzz_q_differential.cpp)
