# The contact study (nldo_sim/contact_study.hpp) as a CLI. It derives its thresholds with the
# design tool (nldo_design_lib, dynamic Eigen), so like the tool it is host-only and compiled
# without nldo_build_flags' EIGEN_NO_MALLOC; the core headers it runs are the same.
include(${CMAKE_CURRENT_LIST_DIR}/kdl_contact.cmake)
if(NOT TARGET nldo_design_lib)
  message(STATUS "nldo: no design tool, nldo_contact_study not built")
  return()
endif()
add_library(nldo_sim_contact STATIC ${CMAKE_CURRENT_SOURCE_DIR}/src/contact_study.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/contact_study_cli.cpp)
target_include_directories(nldo_sim_contact PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(nldo_sim_contact PUBLIC nldo_sim_study nldo_design_lib nldo_plant nldo::nldo nldo::hal
                      PRIVATE nldo_warnings nldo_sanitizers)
target_compile_definitions(nldo_sim_contact PRIVATE NLDO_CONTACT_DESIGN_DIR="${CMAKE_CURRENT_SOURCE_DIR}/design")
add_executable(nldo_contact_study ${CMAKE_CURRENT_SOURCE_DIR}/apps/contact_study_main.cpp)
target_link_libraries(nldo_contact_study PRIVATE nldo_sim_contact nldo_warnings nldo_sanitizers)
nldo_host_pch(ALLOCATING nldo_sim_contact nldo_contact_study)
# KDL's ChainExternalWrenchEstimator as a third column (PUMA) when orocos_kdl was found;
# without it the column is reported "absent".
if(TARGET nldo_kdl_contact)
  target_link_libraries(nldo_sim_contact PUBLIC nldo_kdl_contact)
  target_compile_definitions(nldo_sim_contact PUBLIC NLDO_CONTACT_HAVE_KDL=1)
endif()
