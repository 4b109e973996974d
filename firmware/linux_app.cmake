# The Linux joint-controller application (firmware/linux/): a real-time runner
# around ControlLoop with the backend chosen at build time, one main per backend. Host (and
# aarch64-linux) only. Built: the simulation main nldo_joint_controller, and when their backend
# libraries exist the CAN main nldo_joint_controller_can (nldo_can: SocketCAN + the machine
# JSON) and the Omni main nldo_joint_controller_omni (nldo_omni: libraw1394 + the calibration
# file). A build without them (a cross sysroot without libraw1394, hal/ not added) skips those
# mains. The backend-independent pieces (configuration, command line, real-time setup) are one
# small library; each backend section's reader is a small library of its own.
add_library(nldo_linux_app STATIC
  ${CMAKE_CURRENT_LIST_DIR}/linux/app_config.cpp
  ${CMAKE_CURRENT_LIST_DIR}/linux/cli_options.cpp
  ${CMAKE_CURRENT_LIST_DIR}/linux/realtime.cpp)
# Its headers are in firmware/include/nldo_fw/linux (one folder per include prefix); the
# host-only ones are listed in tests/lint/CMakeLists.txt, the rest is checked freestanding.
target_link_libraries(nldo_linux_app
  PUBLIC nldo_firmware Threads::Threads
  PRIVATE nlohmann_json::nlohmann_json nldo_build_flags)

# Simulation backend: the SCARA of section 5 in real time.
add_executable(nldo_joint_controller ${CMAKE_CURRENT_LIST_DIR}/linux/main_sim.cpp)
# The simulated SCARA (nldo::plant, in hal/): firmware/ depends on nothing in host_sim/.
target_link_libraries(nldo_joint_controller PRIVATE nldo_linux_app nldo::plant nldo::hal nldo_build_flags)
nldo_host_pch(nldo_linux_app nldo_joint_controller)

# CAN main: the SCARA on CiA 402 drives over SocketCAN.
if(TARGET nldo_can)
  add_library(nldo_linux_app_can STATIC ${CMAKE_CURRENT_LIST_DIR}/linux/can_section.cpp)
  target_link_libraries(nldo_linux_app_can PUBLIC nldo_linux_app nldo_can PRIVATE nlohmann_json::nlohmann_json nldo_build_flags)
  add_executable(nldo_joint_controller_can ${CMAKE_CURRENT_LIST_DIR}/linux/main_can.cpp)
  target_link_libraries(nldo_joint_controller_can PRIVATE nldo_linux_app_can nldo::hal nldo_build_flags)
  nldo_host_pch(nldo_linux_app_can nldo_joint_controller_can)
else()
  message(STATUS "nldo: nldo_can not built here: nldo_joint_controller_can skipped")
endif()

# Omni main: the PHANToM (joints 1 and 3) over FireWire.
if(TARGET nldo_omni)
  add_library(nldo_linux_app_omni STATIC ${CMAKE_CURRENT_LIST_DIR}/linux/omni_section.cpp)
  target_link_libraries(nldo_linux_app_omni PUBLIC nldo_linux_app nldo_omni PRIVATE nlohmann_json::nlohmann_json nldo_build_flags)
  add_executable(nldo_joint_controller_omni ${CMAKE_CURRENT_LIST_DIR}/linux/main_omni.cpp)
  target_link_libraries(nldo_joint_controller_omni PRIVATE nldo_linux_app_omni nldo::hal nldo_build_flags)
  nldo_host_pch(nldo_linux_app_omni nldo_joint_controller_omni)
else()
  message(STATUS "nldo: nldo_omni not built here (libraw1394-dev missing?): nldo_joint_controller_omni skipped")
endif()
