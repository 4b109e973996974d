# The design tool's tests (dynamic Eigen: own executables, not nldo_add_gtest).
if(NOT TARGET nldo_design_lib)
  return()
endif()
# The design tool's steps (unit), and what runs its whole pipeline per test (integration): the
# closed-loop verification by simulation, the URDF import, and the contact thresholds derived
# from a complete design (contact_thresholds.hpp) with the --contact report.
function(nldo_design_test name label)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE nldo_design_lib GTest::gtest GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
    NLDO_DESIGN_ROBOTS="${NLDO_DESIGN_ROBOTS}" NLDO_DESIGN_SPECS="${NLDO_DESIGN_SPECS}"
    NLDO_DESIGN_EXE="$<TARGET_FILE:nldo_design>" NLDO_DESIGN_TEST_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
  add_dependencies(${name} nldo_design)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300 LABELS ${label})
endfunction()
nldo_design_test(test_design unit test_design.cpp test_design_chain.cpp)
nldo_design_test(test_design_sim integration test_design_sim.cpp)
nldo_design_test(test_contact_thresholds integration test_contact_thresholds.cpp)

# Generated-header test: run the tool at build time, compile a firmware-style consumer.
set(gen ${CMAKE_CURRENT_BINARY_DIR}/generated/scara_observer_design.hpp)
add_custom_command(OUTPUT ${gen}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${CMAKE_CURRENT_BINARY_DIR}/generated
  COMMAND nldo_design --robot ${NLDO_DESIGN_ROBOTS}/scara.json --spec ${NLDO_DESIGN_SPECS}/scara_beta6.json
          --header ${gen} --namespace scara_design --quiet
  DEPENDS nldo_design ${NLDO_DESIGN_ROBOTS}/scara.json ${NLDO_DESIGN_SPECS}/scara_beta6.json
  COMMENT "nldo_design: generating scara_observer_design.hpp")
add_custom_target(nldo_design_generated_header DEPENDS ${gen})
add_executable(test_design_header test_generated_header.cpp)
add_dependencies(test_design_header nldo_design_generated_header)
target_include_directories(test_design_header PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)
target_link_libraries(test_design_header PRIVATE nldo::nldo nldo_build_flags GTest::gtest GTest::gtest_main)
gtest_discover_tests(test_design_header DISCOVERY_TIMEOUT 60 PROPERTIES LABELS unit)
