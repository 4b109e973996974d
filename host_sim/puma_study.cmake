# The simulated PUMA 560 (nldo_sim/puma_plant.hpp) as its own small library: the fixed-point
# closed-loop test (tests/control) uses it without building any study.
add_library(nldo_sim_puma_plant STATIC ${CMAKE_CURRENT_SOURCE_DIR}/src/puma_plant.cpp)
target_include_directories(nldo_sim_puma_plant PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(nldo_sim_puma_plant PUBLIC nldo_plant nldo::nldo PRIVATE nldo_build_flags)
