# Cross "core link check": the freestanding core built for Cortex-M3 and Cortex-M4F with the
# project's toolchain files, proven heap-free and exception-free at link time, and booted
# under QEMU. Per CPU (cortex-m3 -> mps2-an385, cortex-m4f -> mps2-an386):
#
#   cross.<cpu>.configure         fresh configure of cross_project/ in <build>/tests/cross/<cpu>
#   cross.<cpu>.build             build core_link_check.elf + negative_control.elf (-Os)
#   cross.<cpu>.no_heap           check_no_malloc.cmake on core_link_check.elf must pass
#   cross.<cpu>.negative_control  check_no_malloc.cmake on negative_control.elf must FAIL,
#                                 naming malloc (proves the check can fail)
#   cross.<cpu>.qemu              core_link_check.elf boots under QEMU and exits 0 (30 s cap)
#
# The images keep assertions (plain -Os, no NDEBUG) so Eigen's asserts run on the target and
# the startup's __assert_func is linked in the check. Turn the suite off with
# -DNLDO_CROSS_TESTS=OFF on machines without the Arm toolchain (toolchain/install-deps.sh).

option(NLDO_CROSS_TESTS "Cortex-M cross build + QEMU tests (needs gcc-arm-none-eabi, qemu-system-arm)" ON)
if(NOT NLDO_CROSS_TESTS)
  return()
endif()

find_program(NLDO_ARM_GXX arm-none-eabi-g++)
find_program(NLDO_ARM_NM arm-none-eabi-nm)
find_program(NLDO_ARM_OBJDUMP arm-none-eabi-objdump)
find_program(NLDO_ARM_SIZE arm-none-eabi-size)
find_program(NLDO_QEMU_SYSTEM_ARM qemu-system-arm)
foreach(tool NLDO_ARM_GXX NLDO_ARM_NM NLDO_ARM_OBJDUMP NLDO_QEMU_SYSTEM_ARM)
  if(NOT ${tool})
    # Fail loudly in ctest rather than silently dropping the tests.
    message(WARNING "tests/cross: ${tool} not found; cross.tools_missing will fail "
                    "(run toolchain/install-deps.sh or configure with -DNLDO_CROSS_TESTS=OFF)")
    add_test(NAME cross.tools_missing COMMAND ${CMAKE_COMMAND} -E false)
    return()
  endif()
endforeach()

set(cross_source_dir ${CMAKE_CURRENT_SOURCE_DIR}/cross_project)
set(checker ${CMAKE_CURRENT_SOURCE_DIR}/check_no_malloc.cmake)
# A fresh configure every run: the toolchain's flags reach a build tree only through its first
# configure (CMAKE_<LANG>_FLAGS_INIT), so a reused cache would hide toolchain-file edits.
# --fresh also drops CMakeFiles/ (the objects), so every ctest run rebuilds: ~15 s per CPU.
if(CMAKE_VERSION VERSION_GREATER_EQUAL 3.24)
  set(fresh --fresh)
else()
  set(fresh "")
endif()
set(make_program "")
if(CMAKE_MAKE_PROGRAM)
  set(make_program -DCMAKE_MAKE_PROGRAM=${CMAKE_MAKE_PROGRAM})
endif()

foreach(cpu cortex-m3 cortex-m4f)
  if(cpu STREQUAL "cortex-m3")
    set(machine mps2-an385)
  else()
    set(machine mps2-an386)
  endif()
  set(binary_dir ${CMAKE_CURRENT_BINARY_DIR}/${cpu})
  set(elf ${binary_dir}/core_link_check.elf)
  set(negative_elf ${binary_dir}/negative_control.elf)

  add_test(NAME cross.${cpu}.configure
    COMMAND ${CMAKE_COMMAND} ${fresh} -S ${cross_source_dir} -B ${binary_dir}
            -G ${CMAKE_GENERATOR} ${make_program}
            -DCMAKE_TOOLCHAIN_FILE=${PROJECT_SOURCE_DIR}/toolchain/arm-none-eabi-${cpu}.cmake
            -DCMAKE_BUILD_TYPE=MinSizeRel -DCMAKE_CXX_FLAGS_MINSIZEREL=-Os
            -DNLDO_SOURCE_DIR=${PROJECT_SOURCE_DIR} -DNLDO_WERROR=${NLDO_WERROR})
  set_tests_properties(cross.${cpu}.configure PROPERTIES
    TIMEOUT 60 FIXTURES_SETUP cross_${cpu}_configured)

  # Two TUs with Eigen (~15 s each on 2 cores): the build takes both cores, so tell ctest.
  add_test(NAME cross.${cpu}.build COMMAND ${CMAKE_COMMAND} --build ${binary_dir} --parallel 2)
  set_tests_properties(cross.${cpu}.build PROPERTIES
    TIMEOUT 300 PROCESSORS 2
    FIXTURES_REQUIRED cross_${cpu}_configured FIXTURES_SETUP cross_${cpu}_built)

  add_test(NAME cross.${cpu}.no_heap
    COMMAND ${CMAKE_COMMAND} -DELF=${elf} -DNM=${NLDO_ARM_NM} -DOBJDUMP=${NLDO_ARM_OBJDUMP}
            -DSIZE=${NLDO_ARM_SIZE} "-DREQUIRE_SYMBOLS=main;Reset_Handler;__assert_func"
            -P ${checker})
  add_test(NAME cross.${cpu}.negative_control
    COMMAND ${CMAKE_COMMAND} -DELF=${negative_elf} -DNM=${NLDO_ARM_NM}
            -DOBJDUMP=${NLDO_ARM_OBJDUMP} -DEXPECT_VIOLATION=malloc
            "-DREQUIRE_SYMBOLS=main;Reset_Handler" -P ${checker})
  # Semihosting: SYS_WRITE0 prints to QEMU's stdout, SYS_EXIT_EXTENDED sets its exit status
  # (main's number of failed checks; 128+n for an unexpected exception n, 134 for an assert).
  add_test(NAME cross.${cpu}.qemu
    COMMAND ${NLDO_QEMU_SYSTEM_ARM} -M ${machine} -nographic -monitor none -serial none
            -semihosting-config enable=on,target=native -kernel ${elf})
  set_tests_properties(cross.${cpu}.no_heap cross.${cpu}.negative_control cross.${cpu}.qemu
    PROPERTIES TIMEOUT 30 FIXTURES_REQUIRED cross_${cpu}_built)
endforeach()

# Bit-exactness across architectures: the same core_link_check.cpp on the host (x86-64, with
# -ffp-contract=off from nldo::nldo) must print the same float, double and Q16.16 digests as
# the Cortex-M3 and Cortex-M4F images under QEMU.
add_executable(nldo_core_link_check_host core_link_check.cpp host_shim.cpp)
target_link_libraries(nldo_core_link_check_host PRIVATE nldo::nldo nldo_build_flags)
add_test(NAME cross.bit_exact_host_vs_cortex_m
  COMMAND ${CMAKE_COMMAND} -DHOST=$<TARGET_FILE:nldo_core_link_check_host> -DQEMU=${NLDO_QEMU_SYSTEM_ARM}
          "-DIMAGES=mps2-an385=${CMAKE_CURRENT_BINARY_DIR}/cortex-m3/core_link_check.elf;mps2-an386=${CMAKE_CURRENT_BINARY_DIR}/cortex-m4f/core_link_check.elf"
          -P ${CMAKE_CURRENT_SOURCE_DIR}/compare_digests.cmake)
set_tests_properties(cross.bit_exact_host_vs_cortex_m PROPERTIES
  TIMEOUT 60 FIXTURES_REQUIRED "cross_cortex-m3_built;cross_cortex-m4f_built")
