# The CiA 402 drive emulator: protocol tests over LoopbackBus (no Eigen: fast to build) and the
# in-process closed loop ControlLoop -> CanBackend -> LoopbackBus -> DriveEmulator -> SCARA plant.
nldo_add_gtest(nldo_can_emulator_tests SOURCES test_drive_emulator.cpp LIBS nldo::can_emulator)

if(TARGET nldo_can AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/test_can_closed_loop.cpp)
  nldo_add_gtest(nldo_can_closed_loop_tests SOURCES test_can_closed_loop.cpp
                 LIBS nldo::can_emulator nldo_can nldo_firmware)
endif()

# The closed loop over a real vcan0 inside the test VM (tests/vcan, toolchain/vcan-vm/run.sh):
# controller and emulator in two threads at 1 kHz for the whole manoeuvre, the bus logged by
# candump in the VM; then on the host the log is decoded and the RMS compared with the
# in-process run. This one binary is built WITHOUT the sanitizers (but with the project's
# warnings as errors) and at -O2: under TCG emulation an ASan build of the plant costs ~30 ms
# per 1 ms cycle (measured). The SocketCAN transport's source is compiled in for the same
# reason (nldo_can is built with ASan); the same code runs sanitized in the host tests.
if(TARGET nldo_can AND COMMAND nldo_add_vcan_test)
  find_package(Threads REQUIRED)
  add_executable(nldo_vcan_closed_loop vcan_closed_loop.cpp ${PROJECT_SOURCE_DIR}/hal/src/can/socketcan_transport.cpp)
  target_link_libraries(nldo_vcan_closed_loop PRIVATE nldo::can_emulator nldo_hal nldo_firmware Threads::Threads)
  target_include_directories(nldo_vcan_closed_loop PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/tests)
  target_compile_options(nldo_vcan_closed_loop PRIVATE -O2 -Wall -Wextra -Wpedantic -Wshadow -Wold-style-cast
                         -Wnull-dereference -Wdouble-promotion -Wformat=2 -Werror)
  target_compile_definitions(nldo_vcan_closed_loop PRIVATE EIGEN_NO_MALLOC)
  set(vcan_out ${CMAKE_CURRENT_BINARY_DIR}/vcan-out/can_emulator.vcan_closed_loop)
  # Under TCG one cycle (plant + emulator + controller) costs ~9.5 ms of CPU (measured), so the
  # VM run is paced at 20 ms per cycle (the plant still advances 1 ms per SYNC) over the first
  # 2 s of the manoeuvre; on a machine with KVM or real CAN use 1000 and 10.
  set(NLDO_CAN_EMULATOR_VCAN_PERIOD_US 20000 CACHE STRING "vcan closed loop: real period per cycle, us")
  set(NLDO_CAN_EMULATOR_VCAN_UNTIL_S 2 CACHE STRING "vcan closed loop: simulated seconds of the manoeuvre")
  nldo_add_vcan_test(can_emulator.vcan_closed_loop
    COMMAND $<TARGET_FILE:nldo_vcan_closed_loop> vm vcan0 ${vcan_out} ${NLDO_CAN_EMULATOR_VCAN_PERIOD_US} ${NLDO_CAN_EMULATOR_VCAN_UNTIL_S}
    INTERFACES 1 CANDUMP candump.log TIMEOUT 300 OUTDIR ${vcan_out} FIXTURES_SETUP can_emulator_vcan_log)
  if(NLDO_VCAN_TESTS)
    add_test(NAME can_emulator.vcan_check COMMAND nldo_vcan_closed_loop check ${vcan_out})
    set_tests_properties(can_emulator.vcan_check PROPERTIES TIMEOUT 120 FIXTURES_REQUIRED can_emulator_vcan_log)
  endif()
endif()

# The command-line program: its help and its option errors (no CAN needed).
if(TARGET nldo_can_emulator)
  add_test(NAME can_emulator.cli_help COMMAND nldo_can_emulator --help)
  set_tests_properties(can_emulator.cli_help PROPERTIES PASS_REGULAR_EXPRESSION "--inject KIND:JOINT")
  add_test(NAME can_emulator.cli_bad_option COMMAND nldo_can_emulator --inject silence:9:3)
  set_tests_properties(can_emulator.cli_bad_option PROPERTIES WILL_FAIL TRUE)
endif()
