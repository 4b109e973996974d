# Host-only code: plant models, the paper's studies, the design tool.

# The simulated arms the studies run (nldo::plant) are defined in hal/, beside SimBackend.

# The studies as static libraries: one runner (nldo_sim/study_runner.hpp, a template included
# only by the studies' sources) with the outputs and options every study shares
# (nldo_sim_study), and each study's cases, options and command line, compiled once for the
# scalars it uses (nldo_sim_scara, nldo_sim_phantom; nldo_sim_puma in puma_study.cmake). A
# study's program links only its own, so the main job (the SCARA study) builds no PHANToM code.
# nldo::sim is all of them. Public headers hold declarations and the types tests need.
add_library(nldo_sim_study STATIC
  src/study_io.cpp
  src/study_cli.cpp
  src/study_output.cpp
  src/study_figures.cpp)
target_include_directories(nldo_sim_study PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(nldo_sim_study PUBLIC nldo_plant nldo::nldo nldo::hal nldo::firmware PRIVATE nldo_build_flags)
add_library(nldo_sim_scara STATIC src/scara_study.cpp src/scara_study_cli.cpp)
target_link_libraries(nldo_sim_scara PUBLIC nldo_sim_study PRIVATE nldo_build_flags)
add_library(nldo_sim_phantom STATIC src/phantom_study.cpp src/phantom_study_cli.cpp)
target_link_libraries(nldo_sim_phantom PUBLIC nldo_sim_study PRIVATE nldo_build_flags)
add_library(nldo_sim INTERFACE)
add_library(nldo::sim ALIAS nldo_sim)
target_link_libraries(nldo_sim INTERFACE nldo_sim_scara nldo_sim_phantom)

# The SCARA pick-and-place study of section 5 (nldo_sim/scara_study.hpp) as a CLI.
add_executable(nldo_scara_study apps/scara_study_main.cpp)
target_link_libraries(nldo_scara_study PRIVATE nldo_sim_scara nldo::nldo nldo_build_flags)
nldo_host_pch(nldo_sim_study nldo_sim_scara nldo_sim_phantom nldo_scara_study)

# Each further study or tool owns a small CMake fragment beside this file.
# The design tool and the identification need host libraries (CSDP, LAPACK) that a cross
# sysroot lacks: a cross build (e.g. the aarch64 board) skips them.
set(nldo_host_only_fragments design_tool identification contact_study)
foreach(fragment phantom_study puma_study design_tool contact_study can_emulator omni_device identification)
  if(fragment STREQUAL "can_emulator" AND NOT NLDO_BUILD_CAN)
    continue()
  elseif(CMAKE_CROSSCOMPILING AND fragment IN_LIST nldo_host_only_fragments)
    message(STATUS "nldo: cross build, host_sim/${fragment} not built")
  else()
    include(${CMAKE_CURRENT_SOURCE_DIR}/${fragment}.cmake)
  endif()
endforeach()
