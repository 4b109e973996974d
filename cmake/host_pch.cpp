// The translation unit that owns the sanitized host code's precompiled headers
// (cmake/NldoBuildFlags.cmake, nldo_host_pch): CMake compiles the header itself; this file
// only gives the target a source.
