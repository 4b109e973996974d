# nldo_kdl_contact: Orocos KDL's kinematics and its ChainExternalWrenchEstimator for a
# ChainDescription (motor armature as KDL joint inertia), behind plain double arrays
# (nldo_sim/kdl_contact.hpp). Used by the contact study's KDL column and by the contact tests.
# KDL allocates (dynamic Eigen), so this is compiled without nldo_build_flags'
# EIGEN_NO_MALLOC; its users keep it. Built only when cmake/NldoDependencies.cmake found
# orocos_kdl.
include_guard(GLOBAL)
if(NOT orocos_kdl_FOUND)
  message(STATUS "nldo: orocos_kdl not found, nldo_kdl_contact not built")
  return()
endif()
add_library(nldo_kdl_contact STATIC ${CMAKE_CURRENT_LIST_DIR}/kdl_contact/kdl_contact.cpp)
target_include_directories(nldo_kdl_contact PUBLIC ${CMAKE_CURRENT_LIST_DIR}/kdl_contact/include)
target_include_directories(nldo_kdl_contact SYSTEM PRIVATE ${orocos_kdl_INCLUDE_DIRS})
target_link_libraries(nldo_kdl_contact PUBLIC nldo::nldo PRIVATE ${orocos_kdl_LIBRARIES} nldo_warnings nldo_sanitizers)
