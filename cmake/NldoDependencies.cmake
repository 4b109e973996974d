# Every external package the project uses, probed once here (included by the root
# CMakeLists.txt after the options). Imported targets found here are visible in every folder.
#
#   Eigen3                 always (the core)
#   nlohmann_json          host code (NLDO_BUILD_HOST) and the CAN master (NLDO_BUILD_CAN)
#   Threads                host code (NLDO_BUILD_HOST)
#   libraw1394             optional: the Omni backend (NLDO_HAVE_RAW1394)
#   CSDP, LAPACK, urdfdom  the design tool; host builds only, not cross builds (no arm64 copy)
#   GTest, orocos_kdl      the tests (NLDO_BUILD_TESTS); orocos_kdl also the benchmarks, and
#                          optional for host builds (the contact study's KDL column)
#   benchmark              the benchmarks (NLDO_BUILD_BENCHMARKS)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)

if(NLDO_BUILD_HOST OR NLDO_BUILD_CAN)
  find_package(nlohmann_json 3 REQUIRED)
endif()
if(NLDO_BUILD_HOST)
  find_package(Threads REQUIRED)

  find_package(PkgConfig QUIET)
  if(PkgConfig_FOUND)
    pkg_check_modules(NLDO_RAW1394 QUIET IMPORTED_TARGET libraw1394)
  endif()
  set(NLDO_HAVE_RAW1394 ${NLDO_RAW1394_FOUND})

  if(NOT CMAKE_CROSSCOMPILING)
    find_library(NLDO_CSDP_LIB NAMES sdp REQUIRED)
    find_package(LAPACK REQUIRED)  # CSDP calls BLAS/LAPACK (dgemm_, dpotrf_, ...)
    find_path(NLDO_URDF_INCLUDE urdf_parser/urdf_parser.h)
    find_library(NLDO_URDF_LIB NAMES urdfdom_model)
  endif()
endif()

if(NLDO_BUILD_TESTS)
  find_package(GTest REQUIRED)
endif()
if(NLDO_BUILD_TESTS OR NLDO_BUILD_BENCHMARKS)
  find_package(orocos_kdl REQUIRED)
elseif(NLDO_BUILD_HOST AND NOT CMAKE_CROSSCOMPILING)
  find_package(orocos_kdl QUIET)
endif()
if(NLDO_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
endif()
