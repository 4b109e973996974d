# The PHANToM Omni study of section 6 (nldo_sim/phantom_study.hpp) as a CLI.
add_executable(nldo_phantom_study ${CMAKE_CURRENT_SOURCE_DIR}/apps/phantom_study_main.cpp)
target_link_libraries(nldo_phantom_study PRIVATE nldo_sim_phantom nldo::nldo nldo_build_flags)
nldo_host_pch(nldo_phantom_study)
