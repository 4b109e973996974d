# The freestanding core: header-only, no heap, no exceptions, no RTTI, no OS calls.
add_library(nldo INTERFACE)
add_library(nldo::nldo ALIAS nldo)
target_include_directories(nldo INTERFACE
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_features(nldo INTERFACE cxx_std_17)
target_link_libraries(nldo INTERFACE Eigen3::Eigen)
# Determinism: float results are bit-identical across x86-64 and Cortex-M only without
# fused multiply-add contraction, so every consumer of the core compiles with it.
target_compile_options(nldo INTERFACE -ffp-contract=off)
target_compile_definitions(nldo INTERFACE EIGEN_MPL2_ONLY)
