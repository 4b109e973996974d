# The Linux joint-controller application (firmware/linux_app.cmake) and the aarch64-linux build.
#
#   nldo_firmware_linux_tests          GoogleTest: config, CLI, jitter histogram, RT verdict,
#                                      the runner (scripted clock), shutdown on SIGINT, telemetry
#   firmware.linux_app.run_300_cycles  the real binary, 300 cycles at 1 kHz, --allow-non-rt
#   firmware.linux_app.sigint_shutdown the real binary, until SIGINT (sent after 0.5 s): exit 0,
#                                      zero torque + disable, telemetry complete
#   firmware.linux_app.bad_config      the real binary refuses a bad file (exit 2, names the field)
#   firmware.aarch64.configure/.build  core_link_check.cpp + host_shim.cpp (tests/cross, by path)
#                                      cross-built with toolchain/aarch64-linux-gnu.cmake
#   firmware.aarch64.bit_exact_vs_host its float/double/Q16.16 digests under qemu-aarch64 equal
#                                      the x86-64 build's, bit for bit
include(${CMAKE_CURRENT_LIST_DIR}/aarch64.cmake)

if(NOT TARGET nldo_joint_controller)
  return()
endif()

nldo_add_gtest(nldo_firmware_linux_tests SOURCES test_linux_app.cpp
  LIBS nldo_linux_app nldo::sim nldo::hal nldo_firmware)
target_compile_definitions(nldo_firmware_linux_tests PRIVATE
  NLDO_EXAMPLE_CONFIG="${PROJECT_SOURCE_DIR}/firmware/linux/config/scara_sim.json")

add_test(NAME firmware.linux_app.run_300_cycles
  COMMAND ${CMAKE_COMMAND} -DAPP=$<TARGET_FILE:nldo_joint_controller>
          -DCONFIG=${PROJECT_SOURCE_DIR}/firmware/linux/config/scara_sim.json
          -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/run_300 -DCYCLES=300
          -P ${CMAKE_CURRENT_SOURCE_DIR}/run_app.cmake)
add_test(NAME firmware.linux_app.bad_config
  COMMAND ${CMAKE_COMMAND} -DAPP=$<TARGET_FILE:nldo_joint_controller>
          -DCONFIG=${CMAKE_CURRENT_SOURCE_DIR}/bad_config.json
          -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/bad_config -DEXPECT_EXIT=2
          "-DEXPECT_STDERR=controller.kv: expected 4 values (one per joint), got 3"
          -P ${CMAKE_CURRENT_SOURCE_DIR}/run_app.cmake)
find_program(NLDO_TIMEOUT_TOOL timeout)  # coreutils
if(NLDO_TIMEOUT_TOOL)
  add_test(NAME firmware.linux_app.sigint_shutdown
    COMMAND ${CMAKE_COMMAND} -DAPP=$<TARGET_FILE:nldo_joint_controller>
            -DCONFIG=${PROJECT_SOURCE_DIR}/firmware/linux/config/scara_sim.json
            -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/sigint -DSIGINT_AFTER=0.5 -DTIMEOUT_TOOL=${NLDO_TIMEOUT_TOOL}
            -P ${CMAKE_CURRENT_SOURCE_DIR}/run_app.cmake)
  set_tests_properties(firmware.linux_app.sigint_shutdown PROPERTIES TIMEOUT 60)
endif()
# The real-time refusal, end to end: without CAP_SYS_NICE (setpriv drops it from the bounding
# set, so even root loses it; RLIMIT_RTPRIO is assumed 0, as by default) SCHED_FIFO is refused
# and the controller does not start unless --allow-non-rt is given (then it warns and runs).
find_program(NLDO_SETPRIV setpriv)  # util-linux
if(NLDO_SETPRIV)
  add_test(NAME firmware.linux_app.refuses_without_rt
    COMMAND ${CMAKE_COMMAND} -DAPP=$<TARGET_FILE:nldo_joint_controller>
            -DCONFIG=${PROJECT_SOURCE_DIR}/firmware/linux/config/scara_sim.json
            -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/refuse_rt -DNO_ALLOW_NON_RT=ON -DEXPECT_EXIT=3
            "-DWRAPPER=${NLDO_SETPRIV};--bounding-set;-sys_nice"
            "-DEXPECT_STDERR=SCHED_FIFO priority 80 refused: Operation not permitted"
            -P ${CMAKE_CURRENT_SOURCE_DIR}/run_app.cmake)
  add_test(NAME firmware.linux_app.allow_non_rt_runs
    COMMAND ${CMAKE_COMMAND} -DAPP=$<TARGET_FILE:nldo_joint_controller>
            -DCONFIG=${PROJECT_SOURCE_DIR}/firmware/linux/config/scara_sim.json
            -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/allow_non_rt -DCYCLES=100
            "-DWRAPPER=${NLDO_SETPRIV};--bounding-set;-sys_nice"
            -P ${CMAKE_CURRENT_SOURCE_DIR}/run_app.cmake)
  set_tests_properties(firmware.linux_app.refuses_without_rt firmware.linux_app.allow_non_rt_runs PROPERTIES TIMEOUT 60)
endif()
set_tests_properties(firmware.linux_app.run_300_cycles firmware.linux_app.bad_config PROPERTIES TIMEOUT 60)
