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
# Eigen's NEON kernels use explicit FMA instructions, which -ffp-contract=off does not reach:
# on AArch64 the float path is bit-exact with x86-64 and Cortex-M only on Eigen's scalar path
# (measured: float and double digests differ under qemu-aarch64 without this).
if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(aarch64|arm64|ARM64)$")
  target_compile_definitions(nldo INTERFACE EIGEN_DONT_VECTORIZE)
endif()
target_compile_definitions(nldo INTERFACE EIGEN_MPL2_ONLY)
