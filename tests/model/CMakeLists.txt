# Serial-chain model tests: closed-form SCARA, structural properties, KDL agreement.
find_package(orocos_kdl REQUIRED)

# KDL's solvers use dynamic Eigen types internally. Everything that touches KDL lives in this
# small library, compiled WITHOUT nldo_build_flags' EIGEN_NO_MALLOC; the test sources talk to
# it through plain double arrays (kdl_reference.hpp), so they keep EIGEN_NO_MALLOC.
if(NOT TARGET nldo_kdl_reference)
  add_library(nldo_kdl_reference STATIC kdl_reference.cpp)
  target_include_directories(nldo_kdl_reference PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
  target_include_directories(nldo_kdl_reference SYSTEM PUBLIC ${orocos_kdl_INCLUDE_DIRS})
  target_link_libraries(nldo_kdl_reference PUBLIC nldo::nldo ${orocos_kdl_LIBRARIES})
  target_compile_options(nldo_kdl_reference PRIVATE
    -Wall -Wextra -Wpedantic -Wshadow -Wold-style-cast -Wdouble-promotion
    $<$<BOOL:${NLDO_WERROR}>:-Werror>)
  if(NLDO_SANITIZE)
    target_compile_options(nldo_kdl_reference PRIVATE
      -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
  endif()
endif()

nldo_add_gtest(nldo_model_tests
  SOURCES test_serial_chain.cpp test_kdl_agreement.cpp
  LIBS nldo_kdl_reference)
