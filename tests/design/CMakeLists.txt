# The design tool's tests (dynamic Eigen: own executables, not nldo_add_gtest).
if(NOT TARGET nldo_design_lib)
  return()
endif()
add_executable(test_design test_design.cpp test_design_sim.cpp test_design_chain.cpp)
target_link_libraries(test_design PRIVATE nldo_design_lib GTest::gtest GTest::gtest_main)
target_compile_definitions(test_design PRIVATE
  NLDO_DESIGN_ROBOTS="${NLDO_DESIGN_ROBOTS}" NLDO_DESIGN_SPECS="${NLDO_DESIGN_SPECS}"
  NLDO_DESIGN_EXE="$<TARGET_FILE:nldo_design>" NLDO_DESIGN_TEST_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
add_dependencies(test_design nldo_design)
gtest_discover_tests(test_design DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300 LABELS unit)
# The contact thresholds derived from the design (contact_thresholds.hpp) and the --contact report.
add_executable(test_contact_thresholds test_contact_thresholds.cpp)
target_link_libraries(test_contact_thresholds PRIVATE nldo_design_lib GTest::gtest GTest::gtest_main)
target_compile_definitions(test_contact_thresholds PRIVATE
  NLDO_DESIGN_ROBOTS="${NLDO_DESIGN_ROBOTS}" NLDO_DESIGN_SPECS="${NLDO_DESIGN_SPECS}")
gtest_discover_tests(test_contact_thresholds DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 120 LABELS unit)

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
