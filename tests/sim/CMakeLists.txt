# The host simulation: the stick-slip plant, friction and payload, and the SCARA study.
nldo_add_gtest(nldo_sim_tests SOURCES test_plant.cpp test_scara_study.cpp LIBS nldo::sim LABEL integration)
# The PUMA 560 study: the library's claims (Q<20> against double, determinism, the cases) and
# the program end to end (puma_study_cli.cmake: --help, outputs, --quiet, --no-plots).
nldo_add_gtest(nldo_puma_study_tests SOURCES test_puma_study.cpp LIBS nldo_sim_puma LABEL integration)
add_test(NAME sim.puma_study_cli
  COMMAND ${CMAKE_COMMAND} -DSTUDY=$<TARGET_FILE:nldo_puma_study> -DOUT=${CMAKE_CURRENT_BINARY_DIR}/puma_study_cli
          -P ${CMAKE_CURRENT_SOURCE_DIR}/puma_study_cli.cmake)
nldo_label_tests(integration sim.puma_study_cli)
