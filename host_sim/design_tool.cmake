# The observer design tool (host only; dynamic Eigen, so no nldo_build_flags / EIGEN_NO_MALLOC).
# Its packages (CSDP, LAPACK, urdfdom) are probed in cmake/NldoDependencies.cmake.

# The readers of the tool's inputs (the robot and spec files, the URDF import) are a library of
# their own, nldo_design_files, so that the parser fuzz target builds them without the solvers.
add_library(nldo_design_files STATIC
  ${CMAKE_CURRENT_SOURCE_DIR}/design/robot.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/design/spec.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/design/urdf.cpp)
target_include_directories(nldo_design_files PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/design ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(nldo_design_files PUBLIC nldo::nldo nlohmann_json::nlohmann_json m)
# URDF import (urdf.cpp) with urdfdom (Debian liburdfdom-dev); without it --urdf reports so.
if(NLDO_URDF_INCLUDE AND NLDO_URDF_LIB)
  target_include_directories(nldo_design_files SYSTEM PRIVATE ${NLDO_URDF_INCLUDE})
  target_link_libraries(nldo_design_files PUBLIC ${NLDO_URDF_LIB})
  target_compile_definitions(nldo_design_files PUBLIC NLDO_DESIGN_HAVE_URDF=1)
else()
  message(WARNING "urdfdom not found (liburdfdom-dev): nldo_design builds without URDF import")
endif()
target_link_libraries(nldo_design_files PUBLIC nldo_warnings nldo_sanitizers)

add_library(nldo_design_lib STATIC
  ${CMAKE_CURRENT_SOURCE_DIR}/design/bounds.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/design/chain_fixed_point.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/design/contact_thresholds.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/design/design.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/design/linalg.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/design/lmi_csdp.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/design/output.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/design/sampled_rate.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/design/verify.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/design/verify_loop_2_4.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/design/verify_loop_5_7.cpp)
target_link_libraries(nldo_design_lib PUBLIC nldo_design_files ${NLDO_CSDP_LIB} LAPACK::LAPACK m
                      nldo_warnings nldo_sanitizers)
# GCC 12 at -O3 (host-release) reports -Warray-bounds inside Eigen's SSE2 packet load when a
# fixed 1x1 matrix (the 1-joint SerialChain that robot.cpp instantiates) is assigned to a
# dynamic one: the packet path is guarded by a run-time size check the warning cannot see.
# Only that file, only GCC.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/design/robot.cpp PROPERTIES
    COMPILE_OPTIONS -Wno-array-bounds)
endif()

add_executable(nldo_design ${CMAKE_CURRENT_SOURCE_DIR}/design/main.cpp)
target_link_libraries(nldo_design PRIVATE nldo_design_lib)
nldo_host_pch(ALLOCATING nldo_design_files nldo_design_lib nldo_design)
set(NLDO_DESIGN_ROBOTS ${CMAKE_CURRENT_SOURCE_DIR}/design/robots CACHE INTERNAL "")
set(NLDO_DESIGN_SPECS ${CMAKE_CURRENT_SOURCE_DIR}/design/specs CACHE INTERNAL "")
