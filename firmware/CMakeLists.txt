# The joint-controller application: the control loop shared by the simulator and the firmware
# (nldo_fw/control_loop.hpp). Header-only; it is a template over the backend, so it links only
# the HAL interface.
add_library(nldo_firmware INTERFACE)
add_library(nldo::firmware ALIAS nldo_firmware)
target_include_directories(nldo_firmware INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(nldo_firmware INTERFACE nldo::hal nldo::nldo)

# Each backend or application variant owns a small CMake fragment beside this file.
foreach(fragment linux_app)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${fragment}.cmake)
    include(${CMAKE_CURRENT_SOURCE_DIR}/${fragment}.cmake)
  endif()
endforeach()
