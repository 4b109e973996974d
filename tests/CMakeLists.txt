# GoogleTest suite. Each subfolder owns one test executable (Eigen-heavy translation units are
# slow to compile here, so each executable keeps its sources few).
find_package(GTest REQUIRED)
include(GoogleTest)

# nldo_add_gtest(<name> SOURCES <files...> [LIBS <targets...>])
function(nldo_add_gtest name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE nldo::nldo nldo_build_flags GTest::gtest GTest::gtest_main ${ARG_LIBS})
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/tests)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)
endfunction()

foreach(dir lint fixed model observer sim phantom design hal packaging cross vcan can can_emulator omni ident firmware)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()
