# The Linux joint-controller application (firmware/linux/): a real-time runner
# around ControlLoop with the backend chosen at build time, one main per backend. Host (and
# aarch64-linux) only. Built: the simulation main nldo_joint_controller. The backend-independent
# pieces (configuration, command line, real-time setup) are one small library.
find_package(nlohmann_json 3 REQUIRED)
find_package(Threads REQUIRED)

add_library(nldo_linux_app STATIC
  ${CMAKE_CURRENT_LIST_DIR}/linux/app_config.cpp
  ${CMAKE_CURRENT_LIST_DIR}/linux/cli_options.cpp
  ${CMAKE_CURRENT_LIST_DIR}/linux/realtime.cpp)
# Host-only headers live in firmware/linux/include; firmware/include stays freestanding (checked
# by lint.firmware_is_freestanding) and holds only what a bare-metal target could share
# (nldo_fw/linux/cycle_runner.hpp, latency_histogram.hpp: templates without OS calls).
target_include_directories(nldo_linux_app PUBLIC ${CMAKE_CURRENT_LIST_DIR}/linux/include)
target_link_libraries(nldo_linux_app
  PUBLIC nldo_firmware Threads::Threads
  PRIVATE nlohmann_json::nlohmann_json nldo_build_flags)

# Simulation backend: the SCARA of section 5 in real time.
add_executable(nldo_joint_controller ${CMAKE_CURRENT_LIST_DIR}/linux/main_sim.cpp)
target_link_libraries(nldo_joint_controller PRIVATE nldo_linux_app nldo::sim nldo::hal nldo_build_flags)
