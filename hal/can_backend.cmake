# The CiA 402 CAN master (header-only templates: nldo_hal/can/can_backend.hpp, its link and its
# start-up) and its host pieces: the SocketCAN transport, the JSON machine description and the
# bus-load CLI. Linux host only.
add_library(nldo_can STATIC
  ${CMAKE_CURRENT_SOURCE_DIR}/src/can/socketcan_transport.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/can/can_config_json.cpp)
add_library(nldo::can ALIAS nldo_can)
set_target_properties(nldo_can PROPERTIES EXPORT_NAME can)
# nlohmann_json is header-only and used in the .cpp alone: the installed nldo::can needs nothing
# of it, nor of the project's build flags.
target_link_libraries(nldo_can PUBLIC nldo::hal
  PRIVATE $<BUILD_INTERFACE:nlohmann_json::nlohmann_json> $<BUILD_INTERFACE:nldo_build_flags>)

add_executable(nldo_can_busload ${CMAKE_CURRENT_SOURCE_DIR}/src/can/busload_main.cpp)
target_link_libraries(nldo_can_busload PRIVATE nldo::can nldo_build_flags)
nldo_host_pch(nldo_can nldo_can_busload)

# Example machine descriptions (tests and the README refer to this folder).
set(NLDO_CAN_CONFIG_DIR ${CMAKE_CURRENT_SOURCE_DIR}/src/can/configs CACHE INTERNAL "example CAN machine descriptions")
