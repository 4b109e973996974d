# The hardware boundary (nldo_hal/hal.hpp, joint_io.hpp) and its backends. Header-only. The
# simulation backend (sim_backend.hpp) is host-only but lives here because it is a backend; it
# depends only on the core (the plant is a template parameter).
add_library(nldo_hal INTERFACE)
add_library(nldo::hal ALIAS nldo_hal)
target_include_directories(nldo_hal INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(nldo_hal INTERFACE nldo::nldo)

# Each backend or application variant owns a small CMake fragment beside this file.
foreach(fragment can_backend omni_backend)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${fragment}.cmake)
    include(${CMAKE_CURRENT_SOURCE_DIR}/${fragment}.cmake)
  endif()
endforeach()
