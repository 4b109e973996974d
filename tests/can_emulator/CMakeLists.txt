# The CiA 402 drive emulator: protocol tests over LoopbackBus (no Eigen: fast to build) and the
# in-process closed loop ControlLoop -> CanBackend -> LoopbackBus -> DriveEmulator -> SCARA plant.
nldo_add_gtest(nldo_can_emulator_tests SOURCES test_drive_emulator.cpp LIBS nldo::can_emulator)

nldo_add_gtest(nldo_can_closed_loop_tests SOURCES test_can_closed_loop.cpp
               LIBS nldo::can_emulator nldo_can nldo_firmware nldo::sim LABEL integration)
# The contact reactions over CAN (stop 0 as a quick stop, stop 1, reflex hold, back-off): the
# detecting cycle's write reaches the drives at its SYNC.
nldo_add_gtest(nldo_can_contact_reaction_tests SOURCES test_can_contact_reaction.cpp
               LIBS nldo::can_emulator nldo_can nldo_firmware nldo::sim)

# The closed loop over a real vcan0 inside the test VM (tests/vcan, toolchain/vcan-vm/run.sh):
# controller and emulator in two threads for the whole manoeuvre (a 2 ms real period, see
# below), the bus logged by candump in the VM; then on the host the log is decoded and the RMS compared with the
# in-process run. This one binary is built WITHOUT the sanitizers (but with the project's
# warnings as errors) and at -O2: under TCG emulation an ASan build of the plant costs ~30 ms
# per 1 ms cycle (measured). The SocketCAN transport and the emulator's sources come unsanitized
# for the same reason (nldo_can and nldo::can_emulator are built with ASan): the VM objects of
# tests/CMakeLists.txt. The same code runs sanitized in the host tests.
if(TARGET nldo_can AND COMMAND nldo_add_vcan_test)
  add_executable(nldo_vcan_closed_loop vcan_closed_loop.cpp $<TARGET_OBJECTS:nldo_vm_socketcan_objects>
                 $<TARGET_OBJECTS:nldo_vm_can_emulator_objects>)
  target_link_libraries(nldo_vcan_closed_loop PRIVATE nldo::sim nldo_hal nldo_firmware Threads::Threads
                        nldo_warnings)
  target_include_directories(nldo_vcan_closed_loop PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/tests)
  target_compile_options(nldo_vcan_closed_loop PRIVATE -O2)
  target_compile_definitions(nldo_vcan_closed_loop PRIVATE EIGEN_NO_MALLOC)
  # The full manoeuvre (10001 cycles) at a 2 ms real period; the plant advances 1 ms per SYNC,
  # so the run is the in-process one whatever the real period. Under TCG (no KVM) a cycle costs
  # 0.7-0.9 ms of the VM's one CPU on an idle host (plant ~210-250 us, the threads' kernel work
  # for the vcan frames, candump ~20 us per frame) and ~1.0-1.3 ms when the host's other core
  # is busy (it slows qemu even at nice -10). So 1 ms is at the VM's limit: 1000.0 us average
  # in 3 runs and 1011.7 us with a CPU hog beside it, but 1324 and 1493 us (behind all run
  # long) in the next two with the host at load 2.7. 2 ms: 2000.0-2015 us in all 7 runs of the
  # final code (host load 2-2.7, stalls up to 687 ms caught up), 2000.0-2003 us in 3 runs at
  # load 4-5 (before the last two fixes: ksoftirqd and candump priorities). On an idle
  # host, with KVM or real CAN: -DNLDO_VCAN_CLOSED_LOOP_PERIOD_US=1000. qemu runs at nice -10
  # (as root; else at 0) so that a test ctest runs beside it takes less of its CPU.
  # See toolchain/vcan-vm/README.md for the measurements and the levers.
  set(NLDO_VCAN_CLOSED_LOOP_PERIOD_US 2000 CACHE STRING "vcan closed loop: real period per cycle, us")
  set(NLDO_VCAN_CLOSED_LOOP_UNTIL_S 10 CACHE STRING "vcan closed loop: simulated seconds of the manoeuvre")
  # The closed loop in the VM, then its check on the host: can_emulator.vcan_closed_loop<suffix>
  # and can_emulator.vcan_check<suffix>, the master's cycle given to the binary.
  # Beside one other test (ctest -j2), as the other real-time VM runs: qemu at nice -10 keeps
  # its core, and the 2 ms period leaves ~35 % of a cycle free when the host's other core is
  # busy (above); toolchain/vcan-vm/README.md gives the runs under load.
  function(nldo_add_vcan_closed_loop suffix cycle)
    set(out ${CMAKE_CURRENT_BINARY_DIR}/vcan-out/can_emulator.vcan_closed_loop${suffix})
    nldo_add_vcan_test(can_emulator.vcan_closed_loop${suffix}
      COMMAND $<TARGET_FILE:nldo_vcan_closed_loop> vm vcan0 ${out} ${NLDO_VCAN_CLOSED_LOOP_PERIOD_US}
              ${NLDO_VCAN_CLOSED_LOOP_UNTIL_S} ${cycle}
      INTERFACES 1 CANDUMP candump.log TIMEOUT 150 NICE -10 OUTDIR ${out} FIXTURES_SETUP can_emulator_vcan_log${suffix})
    if(NLDO_VCAN_TESTS)
      add_test(NAME can_emulator.vcan_check${suffix} COMMAND nldo_vcan_closed_loop check ${out})
      set_tests_properties(can_emulator.vcan_check${suffix} PROPERTIES TIMEOUT 120 FIXTURES_REQUIRED can_emulator_vcan_log${suffix} LABELS vm)
    endif()
  endfunction()
  nldo_add_vcan_closed_loop("" sync_after_write)
  # The same with the master's cycle sync_before_read (SYNC in read(), a bounded wait for its
  # TPDOs, event-driven RPDOs): the paper's Y = 95.8 I, no CST delay, compared with the plain
  # in-process run.
  nldo_add_vcan_closed_loop(_sync_before_read sync_before_read)
endif()

# The command-line program: its help and its option errors (no CAN needed).
if(TARGET nldo_can_emulator)
  add_test(NAME can_emulator.cli_help COMMAND nldo_can_emulator --help)
  set_tests_properties(can_emulator.cli_help PROPERTIES PASS_REGULAR_EXPRESSION "--inject KIND:JOINT")
  add_test(NAME can_emulator.cli_bad_option COMMAND nldo_can_emulator --inject silence:9:3)
  set_tests_properties(can_emulator.cli_bad_option PROPERTIES WILL_FAIL TRUE)
  nldo_label_tests(unit can_emulator.cli_help can_emulator.cli_bad_option)
endif()
