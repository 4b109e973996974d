// The translation unit that owns the test executables' precompiled header (tests/CMakeLists.txt,
// nldo_test_pch): CMake compiles the header itself; this file only gives the target a source.
