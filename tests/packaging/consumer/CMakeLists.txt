# A downstream project using an installed nldo (driven by tests/packaging/run_consumer.cmake).
cmake_minimum_required(VERSION 3.22)
project(nldo_consumer LANGUAGES CXX)

find_package(nldo 0.1 CONFIG REQUIRED)
message(STATUS "nldo ${nldo_VERSION} from ${nldo_DIR}")

# The test points CMAKE_PREFIX_PATH at a fresh install; make sure that is what was found
# (not the source tree, a build tree or another copy under /usr/local).
if(NLDO_EXPECTED_PREFIX)
  file(REAL_PATH "${nldo_DIR}" found_dir)
  file(REAL_PATH "${NLDO_EXPECTED_PREFIX}" expected_prefix)
  string(FIND "${found_dir}/" "${expected_prefix}/" pos)
  if(NOT pos EQUAL 0)
    message(FATAL_ERROR "nldo found in ${found_dir}, expected under ${expected_prefix}")
  endif()
  get_target_property(includes nldo::nldo INTERFACE_INCLUDE_DIRECTORIES)
  foreach(dir IN LISTS includes)
    file(REAL_PATH "${dir}" dir)
    string(FIND "${dir}/" "${expected_prefix}/" pos)
    if(NOT pos EQUAL 0)
      message(FATAL_ERROR "nldo::nldo include directory ${dir} is outside ${expected_prefix}")
    endif()
  endforeach()
endif()

add_executable(app main.cpp)
# Nothing else: C++17, Eigen, -ffp-contract=off and EIGEN_MPL2_ONLY must all come with the target.
target_link_libraries(app PRIVATE nldo::nldo)
