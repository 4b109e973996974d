# PHANToM parameter identification of Appendix B (host_sim/include/nldo_sim/ident).
nldo_add_gtest(nldo_ident_tests SOURCES test_ident.cpp LIBS nldo_ident LABEL integration)
if(TARGET nldo_identify)
  target_compile_definitions(nldo_ident_tests PRIVATE NLDO_IDENTIFY_EXE="$<TARGET_FILE:nldo_identify>")
  add_dependencies(nldo_ident_tests nldo_identify)
endif()

# The written robot file against the design tool's own loader (dynamic Eigen: own executable,
# not nldo_add_gtest, whose EIGEN_NO_MALLOC would trip inside the loader's code).
if(TARGET nldo_design_lib)
  add_executable(nldo_ident_design_tests test_ident_design.cpp)
  target_link_libraries(nldo_ident_design_tests PRIVATE nldo_design_lib nldo_ident GTest::gtest GTest::gtest_main)
  target_compile_definitions(nldo_ident_design_tests PRIVATE NLDO_DESIGN_ROBOTS="${NLDO_DESIGN_ROBOTS}")
  gtest_discover_tests(nldo_ident_design_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300 LABELS unit)
endif()
