# The hardware boundary (nldo_hal/hal.hpp, joint_io.hpp) and its backends. nldo::hal is
# header-only and freestanding, defined in every build (bare-metal included). The simulation
# backend (sim_backend.hpp) lives here because it is a backend; it depends only on the core
# (the plant is a template parameter).
add_library(nldo_hal INTERFACE)
add_library(nldo::hal ALIAS nldo_hal)
set_target_properties(nldo_hal PROPERTIES EXPORT_NAME hal)
target_include_directories(nldo_hal INTERFACE
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(nldo_hal INTERFACE nldo::nldo)

# The host backends, each in its own fragment beside this file (the CAN master also alone,
# NLDO_BUILD_CAN, for a package of the CAN pieces).
if(NLDO_BUILD_HOST OR NLDO_BUILD_CAN)
  # The simulated arms behind SimBackend (nldo_hal/sim/: the plant models with friction and
  # payload, and the reference trajectories they follow), host-only. Here and not in host_sim/
  # because the Linux application's simulation build (firmware/) runs the same SCARA plant, and
  # firmware/ depends on nothing in host_sim/; the studies, the drive emulator and the simulated
  # Omni use them too. Templates in headers, except the SCARA plant's integration, compiled once
  # (NLDO_PLANT_SOURCES, also in the unsanitized VM binaries).
  set(NLDO_PLANT_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/src/sim/scara_plant.cpp
      CACHE INTERNAL "sources of nldo_plant (compiled into the unsanitized VM binaries too)")
  add_library(nldo_plant STATIC ${NLDO_PLANT_SOURCES})
  add_library(nldo::plant ALIAS nldo_plant)
  target_link_libraries(nldo_plant PUBLIC nldo_hal PRIVATE $<BUILD_INTERFACE:nldo_build_flags>)
  set_target_properties(nldo_plant PROPERTIES EXPORT_NAME plant)
  nldo_host_pch(nldo_plant)
endif()
if(NLDO_BUILD_CAN)
  include(${CMAKE_CURRENT_SOURCE_DIR}/can_backend.cmake)
endif()
if(NLDO_BUILD_HOST)
  include(${CMAKE_CURRENT_SOURCE_DIR}/omni_backend.cmake)
endif()
