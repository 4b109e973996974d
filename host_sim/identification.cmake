# nldo_identify: the PHANToM parameter identification of Appendix B (nldo_sim/ident/*.hpp); its
# pipeline, log reader and simulated log are a library (one TU each) that the command line and
# the tests call.
add_library(nldo_ident STATIC ${CMAKE_CURRENT_SOURCE_DIR}/ident/cli.cpp ${CMAKE_CURRENT_SOURCE_DIR}/ident/identify.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/ident/log.cpp ${CMAKE_CURRENT_SOURCE_DIR}/ident/simulate.cpp)
target_link_libraries(nldo_ident PUBLIC nldo::sim PRIVATE nldo_build_flags)
add_executable(nldo_identify ${CMAKE_CURRENT_SOURCE_DIR}/ident/identify_main.cpp)
target_link_libraries(nldo_identify PRIVATE nldo_ident nldo::nldo nldo_build_flags)
nldo_host_pch(nldo_ident nldo_identify)
