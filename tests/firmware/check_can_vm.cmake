# Host-side checks of the vcan VM runs of nldo_joint_controller_can (vcan_can_run.sh wrote OUT).
#   -DOUT=<dir> -DPART=closed_loop|fault|missing
# closed_loop: exit 0, "cycles 300", 0 faults, no frame lost or malformed (0 kernel drops, 0
#   wrong-length / unknown frames, 0 tx failures, 0 error frames), the missed-TPDO drive-cycles
#   all inside held cycles (late samples: see below), the reference started at the machine
#   file's offsets (the first measured position, not zero), and the final position within a
#   tolerance of the target (argued below).
# fault: exit 4, the fault named (drive 2 stopped sending TPDOs), zero torque written at the
#   fault and at shutdown (telemetry and summary), every emulated drive in switch on disabled
#   (the master's quick stop with option code 0x605A = 0: a stop category 0).
# missing: exit 6, the interface named with "no such interface".
function(value text key var)
  string(REGEX MATCH "(^|\n)${key} ([^\n]*)" m "${text}")
  if(NOT m)
    message(FATAL_ERROR "${PART}: summary line '${key}' missing")
  endif()
  set(${var} "${CMAKE_MATCH_2}" PARENT_SCOPE)
endfunction()
function(expect_eq what got want)
  if(NOT "${got}" STREQUAL "${want}")
    message(FATAL_ERROR "${PART}: ${what} is '${got}', expected '${want}'")
  endif()
endfunction()
function(expect_has text what)
  string(FIND "${text}" "${what}" at)
  if(at EQUAL -1)
    message(FATAL_ERROR "${PART}: output does not say: ${what}")
  endif()
endfunction()
# A "%.6f" value as an integer number of micro-units (CMake's math is integer only).
function(micro text var)
  if(NOT text MATCHES "^(-?)([0-9]+)\\.([0-9][0-9][0-9][0-9][0-9][0-9])$")
    message(FATAL_ERROR "${PART}: '${text}' is not a %.6f number")
  endif()
  set(sign "${CMAKE_MATCH_1}")
  math(EXPR digits "${CMAKE_MATCH_2}${CMAKE_MATCH_3}")  # decimal, leading zeros allowed
  set(${var} "${sign}${digits}" PARENT_SCOPE)
endfunction()
function(abs_diff a b var)
  math(EXPR d "${a} - (${b})")
  if(d LESS 0)
    math(EXPR d "-(${d})")
  endif()
  set(${var} ${d} PARENT_SCOPE)
endfunction()

file(READ ${OUT}/${PART}.rc rc)
string(STRIP "${rc}" rc)
set(out "")
if(EXISTS ${OUT}/${PART}.out)
  file(READ ${OUT}/${PART}.out out)
endif()
file(READ ${OUT}/${PART}.err err)
message(STATUS "exit ${rc}\nstdout:\n${out}\nstderr:\n${err}")

if(PART STREQUAL "missing")
  expect_eq("exit status" "${rc}" 6)
  expect_has("${err}" "backend.can.interfaces[0] (vcan7): cannot open: no such interface")
  return()
endif()

value("${out}" cycles cycles)
value("${out}" faults faults)
value("${out}" can_missed_tpdo_cycles missed)
value("${out}" can_errors can_errors)
value("${out}" shutdown shutdown)
value("${out}" reference_q0 q0)
value("${out}" last_q last_q)
expect_eq("shutdown" "${shutdown}" "zero_torque_write=ok disable=ok")

if(PART STREQUAL "closed_loop")
  expect_eq("exit status" "${rc}" 0)
  expect_eq("cycles" "${cycles}" 300)
  expect_eq("faults" "${faults}" 0)
  expect_eq("CAN errors" "${can_errors}" "error_frames=0 bus_off=0 error_passive=0 tx_failures=0 kernel_rx_dropped=0")
  value("${out}" can_ignored ignored)
  expect_eq("CAN frames ignored" "${ignored}" "unknown_ids=0 wrong_length=0 unexpected=0")
  # Missed TPDO drive-cycles: a read that came before the drives' answer to the last SYNC. The
  # enabling cycle (enable() blocks ~44 ms, > 2 periods) no longer causes them: the runner
  # restarts its schedule after it (restarted_schedule=1 below; 0 held in 6 of 6 runs, where
  # 0-7 were measured before). What remains is a TCG emulation stall after which a cycle starts
  # late, right after the previous write's SYNC (1-3 per run seen under CI load). Each such
  # cycle is HELD by the loop (counted, the torque kept) and the TPDOs arrive for the next
  # read: so every missed drive-cycle must lie in a held cycle (missed <= 4 x held), and held
  # cycles stay rare (<= 5 of 300). A lost or malformed frame would show above.
  value("${out}" enable_cycle_us enable_line)
  if(NOT enable_line MATCHES "restarted_schedule=1$")
    message(FATAL_ERROR "closed_loop: the enabling cycle did not restart the schedule: ${enable_line}")
  endif()
  value("${out}" held_cycles held)
  math(EXPR max_missed "4 * ${held}")
  if(missed GREATER max_missed OR held GREATER 5)
    message(FATAL_ERROR "closed_loop: ${missed} missed TPDO drive-cycles in ${held} held cycles")
  endif()
  # The first measured position is the machine file's offsets (the emulated arm starts at 0),
  # in micro-units; the quantisation of 131072 increments x gear ratio per revolution is < 1e-5.
  set(offsets_u 300000 0 20000 -200000)
  # The target of backends/scara_can_vm.json, micro-units. Tolerance: 5 % of each joint's move
  # (>= 0.03 rad, 0.0015 m). It separates "reached the target" from the failures that matter: a
  # reference that started from zero would end offset by 0.3 / 0.02 / 0.2 (joints 1, 3, 4), an
  # open loop would not move at all (0.03-0.72 away, more than 5 % everywhere). The residual it
  # covers: 4 s of hold after the 2 s quintic with Kp = 25 (time constant 0.2 s) against
  # stick-slip friction that the slow y = 2 observer of joints 1, 2, 4 compensates, under TCG timing jitter.
  set(target_u 628319 392699 50000 523599)
  string(REPLACE " " ";" q0 "${q0}")
  string(REPLACE " " ";" last_q "${last_q}")
  foreach(i RANGE 3)
    list(GET q0 ${i} a)
    list(GET last_q ${i} q)
    list(GET offsets_u ${i} o_u)
    list(GET target_u ${i} t_u)
    micro(${a} a_u)
    micro(${q} q_u)
    abs_diff(${a_u} ${o_u} d0)
    if(d0 GREATER 10)
      message(FATAL_ERROR "closed_loop: joint ${i}: the reference started at ${a}, not at the first measured position ${o_u}e-6")
    endif()
    abs_diff(${t_u} ${o_u} move)
    math(EXPR tol "${move} / 20")
    abs_diff(${q_u} ${t_u} d)
    message(STATUS "joint ${i}: q0 ${a} (offset ${o_u}e-6), final ${q}, target ${t_u}e-6: error ${d}e-6, tolerance ${tol}e-6")
    if(d GREATER tol)
      message(FATAL_ERROR "closed_loop: joint ${i} ended at ${q}, target ${t_u}e-6: error ${d}e-6 > ${tol}e-6")
    endif()
  endforeach()
  return()
endif()

# fault
expect_eq("exit status" "${rc}" 4)
expect_has("${err}" "fault at cycle")
expect_has("${err}" "torque zeroed and backend disabled")
expect_has("${err}" "CAN fault: drive stopped sending TPDOs: drives[1] (node 2, joint 1)")
value("${out}" can_fault can_fault)
expect_eq("can_fault" "${can_fault}" "drive stopped sending TPDOs")
# The master's fault reaction (torque 0 + quick stop to every drive) reached all four drives:
# with 0x605A = 0 each went straight to switch on disabled.
file(READ ${OUT}/fault.emulator.out emu)
foreach(node 1 2 3 4)
  expect_has("${emu}" "node ${node}: switch on disabled")
endforeach()
# The telemetry's last record: the loop in fault, zero torque on every joint.
file(STRINGS ${OUT}/fault.csv rows)
list(GET rows -1 last)
string(REPLACE "," ";" f "${last}")
list(GET f 3 state)
expect_eq("last telemetry state" "${state}" "fault")
list(LENGTH f n)
math(EXPR first_torque "${n} - 4")
math(EXPR last_index "${n} - 1")
foreach(i RANGE ${first_torque} ${last_index})
  list(GET f ${i} tq)
  if(NOT tq EQUAL 0)
    message(FATAL_ERROR "fault: torque column ${i} of the last record is ${tq}, not 0")
  endif()
endforeach()
