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

# The CAN master: codecs + SDO client, and the backend's receive path with scripted drives.
if(TARGET nldo_can)
  nldo_add_fuzzer(fuzz_can_codec SOURCES fuzz_can_codec.cpp LIBS nldo::can nldo::hal)
  nldo_add_fuzzer(fuzz_can_backend_rx SOURCES fuzz_can_backend_rx.cpp LIBS nldo::can nldo::hal)
  target_include_directories(fuzz_can_backend_rx PRIVATE ${PROJECT_SOURCE_DIR}/host_sim/include)
  target_compile_definitions(fuzz_can_backend_rx PRIVATE NLDO_CAN_CONFIG_DIR="${NLDO_CAN_CONFIG_DIR}")
endif()

# Every configuration and data parser (one target, a selector byte: fuzz_parsers.cpp says why).
# The identification log reader is compiled in (its library would bring the studies along).
if(TARGET nldo_can AND TARGET nldo_omni AND TARGET nldo_design_files AND TARGET nldo_linux_app)
  nldo_add_fuzzer(fuzz_parsers NO_MALLOC_CHECK
    SOURCES fuzz_parsers.cpp ${PROJECT_SOURCE_DIR}/host_sim/ident/log.cpp
    LIBS nldo::can nldo_omni nldo_design_files nldo_linux_app nlohmann_json::nlohmann_json)
  target_include_directories(fuzz_parsers PRIVATE ${PROJECT_SOURCE_DIR}/host_sim/include)
  target_compile_definitions(fuzz_parsers PRIVATE NLDO_DESIGN_ROBOTS="${NLDO_DESIGN_ROBOTS}")
else()
  message(STATUS "nldo: fuzz_parsers skipped (needs nldo_can, nldo_omni, the design tool and the Linux app)")
endif()

# The Omni backend's receive path through a scripted transport (header-only backend).
nldo_add_fuzzer(fuzz_omni_rx SOURCES fuzz_omni_rx.cpp LIBS nldo::hal)

# The control step: JointController on the SCARA in double, float and Q<16>.
nldo_add_fuzzer(fuzz_control_step SOURCES fuzz_control_step.cpp)

# The firmware ControlLoop around the same controller, over a backend scripted by the input.
nldo_add_fuzzer(fuzz_control_loop SOURCES fuzz_control_loop.cpp LIBS nldo::firmware)
