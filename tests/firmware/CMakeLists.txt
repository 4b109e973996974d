# The control loop (nldo_fw/control_loop.hpp), the Linux joint-controller application
# (firmware/linux_app.cmake) and the aarch64-linux build.
#
#   nldo_control_loop_tests            GoogleTest: ControlLoop over SimBackend (faults, reset,
#                                      telemetry, the study torques bit for bit, no allocation)
#   nldo_fault_matrix_tests            GoogleTest: every injected fault x SimBackend, CAN master +
#                                      drive emulator, Omni + simulated device (docs/fault-matrix.md)
#   nldo_firmware_linux_tests          GoogleTest: config, CLI, jitter histogram, RT verdict,
#                                      the runner (scripted clock), shutdown on SIGINT, telemetry
#   firmware.linux_app.run_300_cycles  the real binary, 300 cycles at 1 kHz, --allow-non-rt
#   firmware.linux_app.sigint_shutdown the real binary, until SIGINT (sent after 0.5 s): exit 0,
#                                      zero torque + disable, telemetry complete
#   firmware.linux_app.bad_config      the real binary refuses a bad file (exit 2, names the field)
#   nldo_firmware_linux_backend_tests  GoogleTest: the can/omni sections, the "reference" section,
#                                      the real-arm reference from the first measured sample
#   firmware.linux_app.can_refuses_sim_config   exit 2, the sim section named
#   firmware.linux_app.can_missing_interface    exit 6, the interface named (host: no SocketCAN)
#   firmware.linux_app.omni_no_firewire         exit 6, the cause named (real libraw1394, 0 ports)
#   firmware.linux_app.can_vcan_vm              in the vcan VM: nldo_can_emulator + the controller
#                                               (closed loop, an injected drive silence, a
#                                               missing interface), then on the host:
#   firmware.linux_app.can_vcan_{closed_loop,fault,missing}_check   (check_can_vm.cmake)
#   firmware.aarch64.configure/.build  core_link_check.cpp + host_shim.cpp (tests/cross, by path)
#                                      cross-built with toolchain/aarch64-linux-gnu.cmake
#   firmware.aarch64.bit_exact_vs_host its float/double/Q16.16 digests under qemu-aarch64 equal
#                                      the x86-64 build's, bit for bit
include(${CMAKE_CURRENT_LIST_DIR}/aarch64.cmake)

# The control loop (nldo_fw/control_loop.hpp) over the simulation backend.
nldo_add_gtest(nldo_control_loop_tests SOURCES test_control_loop.cpp LIBS nldo::sim nldo_hal nldo_firmware)
# The fault matrix (issue 14): every injected fault x every host backend (SimBackend, the CAN
# master over the drive emulator, the Omni over the simulated device, the Cortex-M images'
# ReplayBackend) through ControlLoop; writes
# the Markdown table to $NLDO_FAULT_MATRIX_OUT (default below; docs/fault-matrix.md is a copy).
if(TARGET nldo_omni AND TARGET nldo_can)
  nldo_add_gtest(nldo_fault_matrix_tests SOURCES test_fault_matrix.cpp
    LIBS nldo::can_emulator nldo_can nldo::omni nldo_omni_device nldo::sim nldo_hal nldo_firmware)
  target_include_directories(nldo_fault_matrix_tests PRIVATE ${PROJECT_SOURCE_DIR}/tests/can_emulator
    ${PROJECT_SOURCE_DIR}/firmware/cortex_m)
  target_compile_definitions(nldo_fault_matrix_tests PRIVATE
    NLDO_FAULT_MATRIX_DEFAULT_OUT="${CMAKE_CURRENT_BINARY_DIR}/fault-matrix.md")
endif()
# Contact reactions (stop 0, stop 1, reflex) of the control loop over SimBackend.
nldo_add_gtest(nldo_contact_reaction_tests SOURCES test_contact_reactions.cpp
  LIBS nldo::sim nldo_hal nldo_firmware)
# The back-off reflex (along the estimated force at the isolated link's contact point).
nldo_add_gtest(nldo_contact_back_off_tests SOURCES test_contact_back_off.cpp
  LIBS nldo::sim nldo_hal nldo_firmware)
# The Cortex-M SysTick time arithmetic across its wraps (a header of firmware/cortex_m).
nldo_add_gtest(nldo_systick_time_tests SOURCES test_systick_time.cpp)
target_include_directories(nldo_systick_time_tests PRIVATE ${PROJECT_SOURCE_DIR}/firmware/cortex_m)

if(NOT TARGET nldo_joint_controller)
  return()
endif()

nldo_add_gtest(nldo_firmware_linux_tests SOURCES test_linux_app.cpp
  LIBS nldo_linux_app nldo::sim nldo::hal nldo_firmware)
# The application's "contact" section and the contact events in its summary.
nldo_add_gtest(nldo_firmware_linux_contact_tests SOURCES test_linux_app_contact.cpp
  LIBS nldo_linux_app nldo::sim nldo::hal nldo_firmware)
target_compile_definitions(nldo_firmware_linux_tests PRIVATE
  NLDO_EXAMPLE_CONFIG="${PROJECT_SOURCE_DIR}/firmware/linux/config/scara_sim.json")

add_test(NAME firmware.linux_app.run_300_cycles
  COMMAND ${CMAKE_COMMAND} -DAPP=$<TARGET_FILE:nldo_joint_controller>
          -DCONFIG=${PROJECT_SOURCE_DIR}/firmware/linux/config/scara_sim.json
          -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/run_300 -DCYCLES=300
          -P ${CMAKE_CURRENT_SOURCE_DIR}/run_app.cmake)
# The summary's contact events, end to end (the detector watching the simulated SCARA).
add_test(NAME firmware.linux_app.contact_events
  COMMAND ${CMAKE_COMMAND} -DAPP=$<TARGET_FILE:nldo_joint_controller>
          -DCONFIG=${PROJECT_SOURCE_DIR}/firmware/linux/config/scara_sim_contact.json
          -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/contact_events -DCYCLES=3000
          -P ${CMAKE_CURRENT_SOURCE_DIR}/run_app_contact.cmake)
set_tests_properties(firmware.linux_app.contact_events PROPERTIES TIMEOUT 90 LABELS integration)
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
  set_tests_properties(firmware.linux_app.sigint_shutdown PROPERTIES TIMEOUT 60 LABELS integration)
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
  set_tests_properties(firmware.linux_app.refuses_without_rt firmware.linux_app.allow_non_rt_runs PROPERTIES TIMEOUT 60
                       LABELS integration)
endif()
set_tests_properties(firmware.linux_app.run_300_cycles firmware.linux_app.bad_config PROPERTIES TIMEOUT 60
                     LABELS integration)
# The sim binary with a "reference" section (a 0.3 s move from the first measured position):
# the same runner path as the CAN and Omni binaries, on the host.
add_test(NAME firmware.linux_app.sim_with_arm_reference
  COMMAND ${CMAKE_COMMAND} -DAPP=$<TARGET_FILE:nldo_joint_controller>
          -DCONFIG=${CMAKE_CURRENT_SOURCE_DIR}/backends/scara_sim_move.json
          -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/sim_move -DCYCLES=500
          -P ${CMAKE_CURRENT_SOURCE_DIR}/run_app.cmake)
set_tests_properties(firmware.linux_app.sim_with_arm_reference PROPERTIES TIMEOUT 60 LABELS integration)

# ---- the CAN and Omni mains ------------------------------------------------------------------
if(TARGET nldo_joint_controller_can AND TARGET nldo_joint_controller_omni)
  nldo_add_gtest(nldo_firmware_linux_backend_tests SOURCES test_linux_app_backends.cpp
    LIBS nldo_linux_app_can nldo_linux_app_omni nldo::sim nldo::hal nldo_firmware)
  target_compile_definitions(nldo_firmware_linux_backend_tests PRIVATE
    NLDO_CONFIG_DIR="${PROJECT_SOURCE_DIR}/firmware/linux/config" NLDO_TEST_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
endif()

if(TARGET nldo_joint_controller_can)
  add_test(NAME firmware.linux_app.can_refuses_sim_config
    COMMAND ${CMAKE_COMMAND} -DAPP=$<TARGET_FILE:nldo_joint_controller_can>
            -DCONFIG=${PROJECT_SOURCE_DIR}/firmware/linux/config/scara_sim.json
            -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/can_sim_config -DEXPECT_EXIT=2
            "-DEXPECT_STDERR=backend.sim: this binary is built for the \"can\" backend"
            -P ${CMAKE_CURRENT_SOURCE_DIR}/run_app.cmake)
  # On this host the kernel has no SocketCAN at all; on one with CAN the message is "no such
  # interface" (the VM run below checks that one). Either way: exit 6, the interface named.
  add_test(NAME firmware.linux_app.can_missing_interface
    COMMAND ${CMAKE_COMMAND} -DAPP=$<TARGET_FILE:nldo_joint_controller_can>
            -DCONFIG=${CMAKE_CURRENT_SOURCE_DIR}/backends/missing_interface.json
            -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/can_missing -DEXPECT_EXIT=6
            "-DEXPECT_STDERR=backend.can.interfaces[0] (vcan7): cannot open: "
            -P ${CMAKE_CURRENT_SOURCE_DIR}/run_app.cmake)
  set_tests_properties(firmware.linux_app.can_refuses_sim_config firmware.linux_app.can_missing_interface PROPERTIES TIMEOUT 60
                       LABELS integration)
endif()

if(TARGET nldo_joint_controller_omni)
  # The real libraw1394 on a machine without FireWire: 0 ports, errno 19.
  add_test(NAME firmware.linux_app.omni_no_firewire
    COMMAND ${CMAKE_COMMAND} -DAPP=$<TARGET_FILE:nldo_joint_controller_omni>
            -DCONFIG=${PROJECT_SOURCE_DIR}/firmware/linux/config/omni.json
            -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/omni_no_firewire -DEXPECT_EXIT=6
            "-DEXPECT_STDERR=backend.omni: transport failure: FireWire port 0: no such FireWire port (libraw1394 found 0 ports"
            -P ${CMAKE_CURRENT_SOURCE_DIR}/run_app.cmake)
  set_tests_properties(firmware.linux_app.omni_no_firewire PROPERTIES TIMEOUT 60 LABELS integration)
endif()

# The vcan VM run. The controller and the emulator are rebuilt for it WITHOUT the sanitizers (the
# project's warnings as errors kept) at -O2, from the same sources: under TCG an ASan build of the
# plant costs ~30 ms per 1 ms cycle (tests/can_emulator measured it). The same code runs
# sanitized in the host tests above. The VM gets 2 CPUs so the two processes run side by side.
include(${PROJECT_SOURCE_DIR}/tests/vcan/NldoVcanVm.cmake)
if(TARGET nldo_joint_controller_can AND TARGET nldo_can_emulator AND NLDO_VCAN_TESTS)
  set(fw ${PROJECT_SOURCE_DIR}/firmware/linux)
  # nldo_can's sources and the emulator's: the shared VM objects (tests/CMakeLists.txt).
  set(can_objects $<TARGET_OBJECTS:nldo_vm_socketcan_objects> $<TARGET_OBJECTS:nldo_vm_can_json_objects>)
  add_executable(nldo_vm_joint_controller_can ${fw}/main_can.cpp ${fw}/can_section.cpp ${fw}/app_config.cpp
                 ${fw}/cli_options.cpp ${fw}/realtime.cpp ${can_objects})
  target_link_libraries(nldo_vm_joint_controller_can PRIVATE nldo_firmware nldo_hal nlohmann_json::nlohmann_json Threads::Threads)
  add_executable(nldo_vm_can_emulator ${PROJECT_SOURCE_DIR}/host_sim/can_emulator/main.cpp ${can_objects}
                 $<TARGET_OBJECTS:nldo_vm_can_emulator_objects>)
  target_link_libraries(nldo_vm_can_emulator PRIVATE nldo::sim nldo_hal nlohmann_json::nlohmann_json)
  foreach(t nldo_vm_joint_controller_can nldo_vm_can_emulator)
    target_compile_options(${t} PRIVATE -O2)
    target_link_libraries(${t} PRIVATE nldo_warnings)
    target_compile_definitions(${t} PRIVATE EIGEN_NO_MALLOC)
  endforeach()
  set(vm_out ${CMAKE_CURRENT_BINARY_DIR}/vcan-out/can_vcan_vm)
  # The drive silence starts at the emulator's SYNC period 100: ~2 s into the 6 s run. NICE -10,
  # as the other 1 kHz VM runs: under a build beside it, emulation stalls held 6 of 300 cycles.
  nldo_add_vcan_test(firmware.linux_app.can_vcan_vm
    COMMAND /bin/sh ${CMAKE_CURRENT_SOURCE_DIR}/vcan_can_run.sh $<TARGET_FILE:nldo_vm_can_emulator>
            $<TARGET_FILE:nldo_vm_joint_controller_can> ${CMAKE_CURRENT_SOURCE_DIR}/backends ${vm_out}/runs 100
    INTERFACES 1 MTU 16 SMP 2 TIMEOUT 150 NICE -10 OUTDIR ${vm_out} FIXTURES_SETUP firmware_can_vm_runs)
  foreach(part closed_loop fault missing)
    add_test(NAME firmware.linux_app.can_vcan_${part}_check
      COMMAND ${CMAKE_COMMAND} -DOUT=${vm_out}/runs -DPART=${part} -P ${CMAKE_CURRENT_SOURCE_DIR}/check_can_vm.cmake)
    set_tests_properties(firmware.linux_app.can_vcan_${part}_check PROPERTIES TIMEOUT 30 FIXTURES_REQUIRED firmware_can_vm_runs
                         LABELS vm)
  endforeach()
endif()
