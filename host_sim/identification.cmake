# nldo_identify: the PHANToM parameter identification of Appendix B (nldo_sim/ident/*.hpp).
add_executable(nldo_identify ${CMAKE_CURRENT_SOURCE_DIR}/ident/identify_main.cpp)
target_link_libraries(nldo_identify PRIVATE nldo::sim nldo::nldo nldo_build_flags)
