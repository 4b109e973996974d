# The observer design tool (host only; dynamic Eigen, so no nldo_build_flags / EIGEN_NO_MALLOC).
find_package(nlohmann_json 3 REQUIRED)
find_library(NLDO_CSDP_LIB NAMES sdp REQUIRED)
find_package(LAPACK REQUIRED)  # CSDP calls BLAS/LAPACK (dgemm_, dpotrf_, ...)

add_library(nldo_design_lib STATIC
  ${CMAKE_CURRENT_SOURCE_DIR}/design/robot.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/design/bounds.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/design/design.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/design/lmi_csdp.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/design/output.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/design/verify.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/design/urdf.cpp)
target_include_directories(nldo_design_lib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/design)
target_link_libraries(nldo_design_lib PUBLIC nldo::nldo nlohmann_json::nlohmann_json ${NLDO_CSDP_LIB} LAPACK::LAPACK m)
# URDF import (urdf.cpp) with urdfdom (Debian liburdfdom-dev); without it --urdf reports so.
find_path(NLDO_URDF_INCLUDE urdf_parser/urdf_parser.h)
find_library(NLDO_URDF_LIB NAMES urdfdom_model)
if(NLDO_URDF_INCLUDE AND NLDO_URDF_LIB)
  target_include_directories(nldo_design_lib SYSTEM PRIVATE ${NLDO_URDF_INCLUDE})
  target_link_libraries(nldo_design_lib PUBLIC ${NLDO_URDF_LIB})
  target_compile_definitions(nldo_design_lib PUBLIC NLDO_DESIGN_HAVE_URDF=1)
else()
  message(WARNING "urdfdom not found (liburdfdom-dev): nldo_design builds without URDF import")
endif()
add_library(nldo_design_flags INTERFACE)
target_compile_options(nldo_design_flags INTERFACE
  -Wall -Wextra -Wpedantic -Wshadow -Wold-style-cast $<$<BOOL:${NLDO_WERROR}>:-Werror>)
if(NLDO_SANITIZE)
  target_compile_options(nldo_design_flags INTERFACE
    -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
  target_link_options(nldo_design_flags INTERFACE -fsanitize=address,undefined)
endif()
target_link_libraries(nldo_design_lib PUBLIC nldo_design_flags)

add_executable(nldo_design ${CMAKE_CURRENT_SOURCE_DIR}/design/main.cpp)
target_link_libraries(nldo_design PRIVATE nldo_design_lib)
set(NLDO_DESIGN_ROBOTS ${CMAKE_CURRENT_SOURCE_DIR}/design/robots CACHE INTERNAL "")
set(NLDO_DESIGN_SPECS ${CMAKE_CURRENT_SOURCE_DIR}/design/specs CACHE INTERNAL "")
