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

# Host unit test of the SCARA closed-form inertia solve the firmware's budget relies on (runs
# without the Arm toolchain: before the early return below).
nldo_add_gtest(nldo_scara_solver_tests SOURCES test_scara_inertia_solver.cpp)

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
    set_tests_properties(cross.tools_missing PROPERTIES LABELS cross)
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

  # One core: core_link_check.cpp is nearly all of it (10-11 s of the build's 11-13 s of CPU,
  # the negative control and the startup about 1 s), so a second slot would stand idle.
  add_test(NAME cross.${cpu}.build COMMAND ${CMAKE_COMMAND} --build ${binary_dir} --parallel 2)
  set_tests_properties(cross.${cpu}.build PROPERTIES
    TIMEOUT 300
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
nldo_host_pch(nldo_core_link_check_host)
add_test(NAME cross.bit_exact_host_vs_cortex_m
  COMMAND ${CMAKE_COMMAND} -DHOST=$<TARGET_FILE:nldo_core_link_check_host> -DQEMU=${NLDO_QEMU_SYSTEM_ARM}
          "-DIMAGES=mps2-an385=${CMAKE_CURRENT_BINARY_DIR}/cortex-m3/core_link_check.elf;mps2-an386=${CMAKE_CURRENT_BINARY_DIR}/cortex-m4f/core_link_check.elf"
          -P ${CMAKE_CURRENT_SOURCE_DIR}/compare_digests.cmake)
set_tests_properties(cross.bit_exact_host_vs_cortex_m PROPERTIES
  TIMEOUT 60 FIXTURES_REQUIRED "cross_cortex-m3_built;cross_cortex-m4f_built")

# --- The bare-metal FIRMWARE (firmware/cortex_m): the application images themselves ----------
# Per CPU, a fresh configure + build of firmware/cortex_m (its own cross project), then:
#   cross.<cpu>.firmware_no_heap      check_no_malloc.cmake on every firmware image (no heap,
#                                     no exception runtime/tables, no RTTI, no stdio)
#   cross.firmware_bit_exact_<app>    the host twin of app.cpp and the images on mps2-an385
#                                     (Cortex-M3) and mps2-an386 (Cortex-M4F) print identical
#                                     output digests (ControlLoop -> JointController on the
#                                     recorded sequence; the loop and the direct step agree)
#   cross.cortex-m3.firmware_paced_1khz  the real-board pacing (1 kHz SysTick, WFI) on mps2:
#                                     passes only if no period overran and no check failed
# Images are MinSizeRel (-Os -DNDEBUG, forced inlining: firmware/cortex_m/inline_policy.hpp), i.e.
# what would be flashed. The QEMU runs here are plain (no -icount): the instruction counts
# are the report's job (toolchain/qemu-cortex-m-report.sh), not a test's.
set(fw_source_dir ${PROJECT_SOURCE_DIR}/firmware/cortex_m)
set(fw_apps scara_q16 scara_float puma_float puma_q20)
foreach(cpu cortex-m3 cortex-m4f)
  set(fw_binary_dir ${CMAKE_CURRENT_BINARY_DIR}/firmware-${cpu})
  add_test(NAME cross.${cpu}.firmware_configure
    COMMAND ${CMAKE_COMMAND} ${fresh} -S ${fw_source_dir} -B ${fw_binary_dir}
            -G ${CMAKE_GENERATOR} ${make_program}
            -DCMAKE_TOOLCHAIN_FILE=${PROJECT_SOURCE_DIR}/toolchain/arm-none-eabi-${cpu}.cmake
            -DCMAKE_BUILD_TYPE=MinSizeRel -DNLDO_WERROR=${NLDO_WERROR})
  set_tests_properties(cross.${cpu}.firmware_configure PROPERTIES
    TIMEOUT 60 FIXTURES_SETUP cross_${cpu}_fw_configured)
  # Two cores: about twenty translation units of 1-3.5 s each (measured 23-30 s of CPU in a
  # 12-15 s build), so the build uses both slots it takes.
  add_test(NAME cross.${cpu}.firmware_build COMMAND ${CMAKE_COMMAND} --build ${fw_binary_dir} --parallel 2)
  set_tests_properties(cross.${cpu}.firmware_build PROPERTIES
    TIMEOUT 300 PROCESSORS 2
    FIXTURES_REQUIRED cross_${cpu}_fw_configured FIXTURES_SETUP cross_${cpu}_fw_built)
  # One test, check_no_malloc.cmake once per image (check_firmware_images.cmake).
  add_test(NAME cross.${cpu}.firmware_no_heap
    COMMAND ${CMAKE_COMMAND} "-DCHECKS=${fw_apps}" -DDIR=${fw_binary_dir} -DNM=${NLDO_ARM_NM}
            -DOBJDUMP=${NLDO_ARM_OBJDUMP} -DSIZE=${NLDO_ARM_SIZE} -DCHECKER=${checker}
            -P ${CMAKE_CURRENT_SOURCE_DIR}/check_firmware_images.cmake)
  set_tests_properties(cross.${cpu}.firmware_no_heap PROPERTIES
    TIMEOUT 60 FIXTURES_REQUIRED cross_${cpu}_fw_built)
endforeach()

foreach(app IN LISTS fw_apps)
  string(TOUPPER ${app} app_macro)
  add_executable(nldo_fw_host_${app} ${fw_source_dir}/app.cpp ${fw_source_dir}/control_step.cpp
                 fw_host_board.cpp)
  target_link_libraries(nldo_fw_host_${app} PRIVATE nldo::firmware nldo::hal nldo::nldo nldo_build_flags)
  target_include_directories(nldo_fw_host_${app} PRIVATE ${fw_source_dir})
  target_compile_definitions(nldo_fw_host_${app} PRIVATE NLDO_FW_APP_${app_macro})
  if(app STREQUAL "puma_float")
    # Eigen's SSE packet reductions sum the 6-vectors of the chain in another order than the
    # scalar loops on the Cortex-M (no SIMD there), so a vectorised host build differs in the
    # last bits (measured: digest 0x5e4e800d vs 0x6010756f). The 4x4 SCARA products are not
    # reordered. Scalar Eigen on the host reproduces the target bit for bit.
    target_compile_definitions(nldo_fw_host_${app} PRIVATE EIGEN_DONT_VECTORIZE)
  else()
    nldo_host_pch(nldo_fw_host_${app})  # not with EIGEN_DONT_VECTORIZE: it changes Eigen
  endif()
  add_test(NAME cross.firmware_bit_exact_${app}
    COMMAND ${CMAKE_COMMAND} -DHOST=$<TARGET_FILE:nldo_fw_host_${app}> -DQEMU=${NLDO_QEMU_SYSTEM_ARM}
            "-DIMAGES=mps2-an385=${CMAKE_CURRENT_BINARY_DIR}/firmware-cortex-m3/nldo_fw_${app}.elf;mps2-an386=${CMAKE_CURRENT_BINARY_DIR}/firmware-cortex-m4f/nldo_fw_${app}.elf"
            -DMIN_LINES=3 -P ${CMAKE_CURRENT_SOURCE_DIR}/compare_digests.cmake)
  set_tests_properties(cross.firmware_bit_exact_${app} PROPERTIES
    TIMEOUT 60 FIXTURES_REQUIRED "cross_cortex-m3_fw_built;cross_cortex-m4f_fw_built")
endforeach()

# -icount shift=0,sleep=off: virtual time = instructions (1 ns each), and idle time (WFI) jumps
# to the next SysTick, so the run is deterministic and takes ~0.2 s; in real time a loaded
# host would make QEMU itself overrun the period.
# One firmware image under mps2-an385 with -icount shift=0,sleep=off; passes on `regex`.
function(nldo_add_mps2_image_test name image regex)
  add_test(NAME ${name}
    COMMAND ${NLDO_QEMU_SYSTEM_ARM} -M mps2-an385 -nographic -monitor none -serial none
            -semihosting-config enable=on,target=native -icount shift=0,sleep=off
            -kernel ${CMAKE_CURRENT_BINARY_DIR}/firmware-cortex-m3/${image}.elf)
  set_tests_properties(${name} PROPERTIES TIMEOUT 30 FIXTURES_REQUIRED cross_cortex-m3_fw_built
    PASS_REGULAR_EXPRESSION "${regex}")
endfunction()
nldo_add_mps2_image_test(cross.cortex-m3.firmware_paced_1khz nldo_fw_scara_q16_paced "paced_overruns 0\n.*failures 0")
# The hardware watchdog (CMSDK APB watchdog, NMI): a hang injected at cycle 64 of the replay
# stops the kicks; after the timeout (1000 ticks at 25 MHz; the 64 cycles before take ~5100,
# so they pass only because each kicks) the NMI zeroes
# the outputs (ReplayBackend::emergency_stop) and reports; exit 0 only if it fired in cycle 64,
# with the outputs zero and at least the timeout after the last kick.
nldo_add_mps2_image_test(cross.cortex-m3.firmware_watchdog_catches_a_stalled_loop nldo_fw_scara_q16_watchdog
  "watchdog_fired_in_cycle 64\n.*watchdog_kicks 64\nwatchdog_outputs_zero 1\nwatchdog: the injected stall was caught")

# Every add_test() of this folder is a cross test (the GoogleTest above is a unit test).
get_directory_property(cross_tests TESTS)
nldo_label_tests(cross ${cross_tests})
