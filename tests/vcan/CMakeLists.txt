# Real SocketCAN tests on machines whose kernel has no CAN: each test boots Debian's kernel
# under qemu-system-x86_64 (TCG) with vcan interfaces, shares the host's / read-only over 9p
# and runs a host binary inside (toolchain/vcan-vm/run.sh). About 5-7 s per boot on a quiet
# host, 12-30 s on a loaded one.
#
#   vcan.prepare               toolchain/vcan-vm/prepare.sh (kernel .deb download once, ~70 MB)
#   vcan.socketcan_checks      1 kHz x 3000 frames, CAN FD, sendmmsg/recvmmsg, ENOBUFS, the
#                              emulated bus rate (one boot)
#   vcan.candump_capture       pattern traffic on vcan0 + vcan1 logged by candump -L in the VM
#   vcan.candump_decode        host: the log decoded and checked frame by frame
#   vcan.runner_*              run.sh's contract: exit codes, console, cwd/env, timeout, panic
#
# Other folders add their own VM tests with nldo_add_vcan_test() from NldoVcanVm.cmake (defined
# even when the suite is off, then it adds nothing). Turn the suite off with -DNLDO_VCAN_TESTS=OFF.

include(${CMAKE_CURRENT_SOURCE_DIR}/NldoVcanVm.cmake)

if(NOT NLDO_VCAN_TESTS)
  return()
endif()

# Fail loudly in ctest rather than silently dropping the tests.
set(vcan_missing "")
foreach(tool_pkg qemu-system-x86_64:qemu-system-x86 busybox:busybox-static candump:can-utils
                 cpio:cpio xz:xz-utils dpkg-deb:dpkg apt-get:apt tc:iproute2)
  string(REPLACE ":" ";" tp ${tool_pkg})
  list(GET tp 0 tool)
  list(GET tp 1 pkg)
  find_program(NLDO_VCAN_${tool}_PROGRAM ${tool})
  if(NOT NLDO_VCAN_${tool}_PROGRAM)
    list(APPEND vcan_missing ${pkg})
  endif()
endforeach()
if(vcan_missing)
  string(REPLACE ";" " " vcan_missing "${vcan_missing}")
  message(WARNING "tests/vcan: missing packages ${vcan_missing}; vcan.tools_missing will fail "
                  "(apt-get install ${vcan_missing}, or toolchain/install-deps.sh, or -DNLDO_VCAN_TESTS=OFF)")
  add_test(NAME vcan.tools_missing
    COMMAND sh -c "echo 'vcan tests need: apt-get install ${vcan_missing} (or -DNLDO_VCAN_TESTS=OFF)'; exit 1")
  nldo_label_tests(vm vcan.tools_missing)
endif()

add_test(NAME vcan.prepare COMMAND ${NLDO_VCAN_VM_SCRIPTS}/prepare.sh ${NLDO_VCAN_VM_CACHE})
# Cold: ~10-20 s (70 MB download + unpack); warm: ~1 s.
set_tests_properties(vcan.prepare PROPERTIES TIMEOUT 600 FIXTURES_SETUP vcan_vm LABELS vm)

add_executable(nldo_vcan_socketcan_checks socketcan_checks.cpp)
target_link_libraries(nldo_vcan_socketcan_checks PRIVATE nldo_build_flags)

# vcan0: plain (noqueue, the 1 kHz / FD / mmsg checks); vcan1: a 125 kbit/s "bus" holding 10
# frames (Linux's default txqueuelen), where a fast sender must see ENOBUFS.
nldo_add_vcan_test(vcan.socketcan_checks
  COMMAND $<TARGET_FILE:nldo_vcan_socketcan_checks> vm vcan0 vcan1
  INTERFACES 2 TXQUEUELEN 10 BITRATE 0,125000 TIMEOUT 120)

nldo_add_vcan_test(vcan.candump_capture
  COMMAND $<TARGET_FILE:nldo_vcan_socketcan_checks> traffic vcan0 vcan1
  INTERFACES 2 CANDUMP candump.log TIMEOUT 90 FIXTURES_SETUP vcan_candump_log)
add_test(NAME vcan.candump_decode
  COMMAND nldo_vcan_socketcan_checks decode ${CMAKE_CURRENT_BINARY_DIR}/vcan-out/vcan.candump_capture/candump.log
          vcan0 vcan1)
set_tests_properties(vcan.candump_decode PROPERTIES TIMEOUT 30 FIXTURES_REQUIRED vcan_candump_log LABELS vm)

# run.sh's contract, each through a real boot (expect_run.sh checks the exact exit status).
set(expect ${CMAKE_CURRENT_SOURCE_DIR}/expect_run.sh)
set(run ${NLDO_VCAN_VM_SCRIPTS}/run.sh --cache ${NLDO_VCAN_VM_CACHE})
set(out ${CMAKE_CURRENT_BINARY_DIR}/vcan-out)
# Exit code, console pass-through, cwd, environment, the writable outdir, 2 FD-capable vcans.
add_test(NAME vcan.runner_exit_code_and_env
  COMMAND ${expect} --exit 3 --stdout-has "cwd=${CMAKE_CURRENT_BINARY_DIR}"
          --stdout-has "ifaces=vcan0 vcan1 mtu=72 qlen=1000" --stdout-has "env=passed"
          --file ${out}/runner_env/written
          -- ${run} --interfaces 2 --outdir ${out}/runner_env --env NLDO_PROBE=passed --
          sh -c "echo cwd=$(pwd); echo ifaces=$NLDO_VCAN_INTERFACES mtu=$(cat /sys/class/net/vcan1/mtu) qlen=$(cat /sys/class/net/vcan1/tx_queue_len); echo env=$NLDO_PROBE; touch $NLDO_VCAN_OUTDIR/written; exit 3"
  WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
# Codes above 127 do not fit the debug-exit byte: run.sh takes the exact one from the status file.
add_test(NAME vcan.runner_exit_code_200
  COMMAND ${expect} --exit 200 -- ${run} --outdir ${out}/runner_200 -- sh -c "exit 200")
# The limit counts from qemu's start: the job must have started (the ready line) and then been
# stopped. Boot to the job takes 2-3 s on a quiet host; at niceness 0 beside ctest -j2's unit
# tests and another VM test (load ~4) it took over 10 s, so qemu runs at nice -10, as the
# real-time VM tests do, and keeps its core whatever runs beside it.
add_test(NAME vcan.runner_timeout
  COMMAND ${expect} --exit 124 --stderr-has "TIMEOUT" --stdout-has "nldo-vm: ready"
          -- ${run} --timeout 10 --nice -10 --outdir ${out}/runner_timeout -- sleep 600)
# A kernel panic (sysrq crash) is a distinct VM failure (125), never a pass.
add_test(NAME vcan.runner_kernel_panic
  COMMAND ${expect} --exit 125 --stderr-has "KERNEL PANIC"
          -- ${run} --outdir ${out}/runner_panic -- sh -c "echo c > /proc/sysrq-trigger; sleep 30")
set_tests_properties(vcan.runner_exit_code_and_env vcan.runner_exit_code_200 vcan.runner_timeout
                     vcan.runner_kernel_panic PROPERTIES TIMEOUT 90 FIXTURES_REQUIRED vcan_vm LABELS vm)
