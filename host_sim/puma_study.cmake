# The PUMA 560 study (nldo_sim/puma_study.hpp) as a CLI. The simulated arm (nldo_sim/puma_plant.hpp)
# is its own small library: the fixed-point closed-loop test (tests/control) uses the same plant
# without building the study.
add_library(nldo_sim_puma_plant STATIC ${CMAKE_CURRENT_SOURCE_DIR}/src/puma_plant.cpp)
target_include_directories(nldo_sim_puma_plant PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(nldo_sim_puma_plant PUBLIC nldo_plant nldo::nldo PRIVATE nldo_build_flags)
add_library(nldo_sim_puma STATIC ${CMAKE_CURRENT_SOURCE_DIR}/src/puma_study.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/puma_study_cli.cpp)
target_link_libraries(nldo_sim_puma PUBLIC nldo_sim_study nldo_sim_puma_plant PRIVATE nldo_build_flags)
target_link_libraries(nldo_sim INTERFACE nldo_sim_puma)
add_executable(nldo_puma_study ${CMAKE_CURRENT_SOURCE_DIR}/apps/puma_study_main.cpp)
target_link_libraries(nldo_puma_study PRIVATE nldo_sim_puma nldo::nldo nldo_build_flags)
nldo_host_pch(nldo_sim_puma_plant nldo_sim_puma nldo_puma_study)
