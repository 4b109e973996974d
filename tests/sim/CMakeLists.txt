# The host simulation: the stick-slip plant, friction and payload, and the SCARA study.
nldo_add_gtest(nldo_sim_tests SOURCES test_plant.cpp test_scara_study.cpp LIBS nldo::sim LABEL integration)
# The PUMA 560 study: the library's claims (Q<20> against double, determinism, the cases) and
# the program end to end (puma_study_cli.cmake: --help, outputs, --quiet, --no-plots).
nldo_add_gtest(nldo_puma_study_tests SOURCES test_puma_study.cpp LIBS nldo_sim_puma LABEL integration)
add_test(NAME sim.puma_study_cli
  COMMAND ${CMAKE_COMMAND} -DSTUDY=$<TARGET_FILE:nldo_puma_study> -DOUT=${CMAKE_CURRENT_BINARY_DIR}/puma_study_cli
          -P ${CMAKE_CURRENT_SOURCE_DIR}/puma_study_cli.cmake)
nldo_label_tests(integration sim.puma_study_cli)
# The contact study (host_sim/contact_study.cmake; host only, with the design tool): the
# obstacle, the statistics, the command line and a reduced PUMA study against its targets.
# Dynamic Eigen in the design tool: its own executable, not nldo_add_gtest (EIGEN_NO_MALLOC).
if(TARGET nldo_sim_contact)
  add_executable(nldo_contact_study_tests test_contact_study.cpp)
  target_link_libraries(nldo_contact_study_tests PRIVATE nldo_sim_contact GTest::gtest GTest::gtest_main
                        nldo_warnings nldo_sanitizers)
  gtest_discover_tests(nldo_contact_study_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 120 LABELS integration)
endif()
