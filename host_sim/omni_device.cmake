# The simulated PHANToM Omni (nldo_sim/omni/simulated_omni.hpp): a header-only device behind the
# Omni transport seam of hal/, for tests and the host simulator.
add_library(nldo_omni_device INTERFACE)
target_link_libraries(nldo_omni_device INTERFACE nldo::sim nldo_hal)

# nldo_omni_probe: the motors-off bring-up tool for a real device (needs the nldo_omni library
# of hal/omni_backend.cmake, i.e. libraw1394-dev and nlohmann-json3-dev).
if(TARGET nldo_omni)
  add_executable(nldo_omni_probe ${CMAKE_CURRENT_SOURCE_DIR}/omni_device/omni_probe_main.cpp)
  target_link_libraries(nldo_omni_probe PRIVATE nldo_omni nldo_hal nldo_build_flags)
  nldo_host_pch(nldo_omni_probe)
endif()
