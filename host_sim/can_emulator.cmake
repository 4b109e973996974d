# The CiA 402 drive emulator (nldo_sim/can/) as a static library, nldo::can_emulator (installed:
# component can_emulator), and its command-line program nldo_can_emulator (can_emulator/main.cpp),
# which runs the emulated drives on SocketCAN interfaces (vcan0, can0) through the master's
# SocketCAN transport (nldo::can). The library needs the HAL, the simulated arms (nldo::plant)
# and nldo::can; the program also the studies' output helpers (nldo::sim), so it is built with
# NLDO_BUILD_HOST only. Included from host_sim/CMakeLists.txt, or from the root when
# NLDO_BUILD_CAN is on without NLDO_BUILD_HOST.
# DriveEmulator is a class template over the drive count and the transport: its header
# declares, drive_emulator_impl.hpp defines, and the library compiles the instances the programs
# use, one source file each (drive_emulator_loopback.cpp: LoopbackBus endpoints in-process;
# drive_emulator_socketcan.cpp: SocketCAN, hence nldo::can), beside the non-template parts
# (power state machine, drive configuration, the bridge from the master's machine description).
set(NLDO_CAN_EMULATOR_SOURCES
  ${CMAKE_CURRENT_LIST_DIR}/can_emulator/cia402_power.cpp
  ${CMAKE_CURRENT_LIST_DIR}/can_emulator/drive_config.cpp
  ${CMAKE_CURRENT_LIST_DIR}/can_emulator/master_config_bridge.cpp
  ${CMAKE_CURRENT_LIST_DIR}/can_emulator/drive_emulator_loopback.cpp
  ${CMAKE_CURRENT_LIST_DIR}/can_emulator/drive_emulator_socketcan.cpp
  ${CMAKE_CURRENT_LIST_DIR}/can_emulator/scara_study_plant.cpp
  CACHE INTERNAL "sources of nldo_can_drive_emulator (compiled into the unsanitized VM binaries too)")
add_library(nldo_can_drive_emulator STATIC ${NLDO_CAN_EMULATOR_SOURCES})
add_library(nldo::can_emulator ALIAS nldo_can_drive_emulator)
set_target_properties(nldo_can_drive_emulator PROPERTIES EXPORT_NAME can_emulator)
target_include_directories(nldo_can_drive_emulator PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_LIST_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(nldo_can_drive_emulator PUBLIC nldo_plant nldo_hal nldo_can PRIVATE $<BUILD_INTERFACE:nldo_build_flags>)
nldo_host_pch(nldo_can_drive_emulator)

if(TARGET nldo_sim)
  add_executable(nldo_can_emulator ${CMAKE_CURRENT_LIST_DIR}/can_emulator/main.cpp)
  target_link_libraries(nldo_can_emulator PRIVATE nldo_can_drive_emulator nldo_can nldo::sim nldo_build_flags)
  nldo_host_pch(nldo_can_emulator)
endif()
