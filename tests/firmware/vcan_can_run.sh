#!/bin/sh
# Runs inside the vcan VM (toolchain/vcan-vm/run.sh, real vcan0): nldo_can_emulator in the
# background and nldo_joint_controller_can in the foreground, three times:
#   closed_loop  300 cycles at 20 ms (backends/scara_can_vm.json)          -> expect exit 0
#   fault        the emulator silences drive 2 from SYNC period FAULT_AT   -> expect exit 4
#   missing      a machine on vcan7, which does not exist                  -> expect exit 6
# Everything (stdout, stderr, exit codes, telemetry, the emulator's report) goes to OUT; the
# host-side check (check_can_vm.cmake) asserts the counts and positions. This script fails
# only when a run could not be made at all or an exit status is not the expected one.
# usage: vcan_can_run.sh EMULATOR CONTROLLER CONFIG_DIR OUT FAULT_AT
set -u
emu=$1 ctl=$2 cfg=$3 out=$4 fault_at=$5
mkdir -p "$out"
status=0

# run NAME CONFIG [emulator options...]
run() {
  name=$1 config=$2
  shift 2
  # The emulator's plant advances the time between SYNCs in pieces of at most --period-us, each
  # in 10 RK4 substeps: --period-us 10000 makes that 20 substeps of 1 ms per 20 ms SYNC
  # instead of 200 of 0.1 ms (its 1 ms default), which TCG cannot afford in real time.
  "$emu" --interface vcan0 --period-us 10000 "$@" >"$out/$name.emulator.out" 2>&1 &
  epid=$!
  i=0
  until grep -q "CiA 402 drives on" "$out/$name.emulator.out" 2>/dev/null; do  # its sockets are bound
    i=$((i + 1))
    if [ $i -gt 300 ]; then echo "$name: the emulator did not start"; cat "$out/$name.emulator.out"; kill $epid; return 1; fi
    sleep 0.05
  done
  "$ctl" --config "$config" --allow-non-rt --telemetry "$out/$name.csv" >"$out/$name.out" 2>"$out/$name.err"
  echo $? >"$out/$name.rc"
  kill -INT $epid
  wait $epid
  echo "== $name: controller exit $(cat "$out/$name.rc")"
  cat "$out/$name.out" "$out/$name.err"
  echo "-- emulator:"
  cat "$out/$name.emulator.out"
}

expect() {
  rc=$(cat "$out/$1.rc" 2>/dev/null || echo none)
  if [ "$rc" != "$2" ]; then echo "FAIL: $1 exited $rc, expected $2"; status=1; fi
}

run closed_loop "$cfg/scara_can_vm.json" || status=1
expect closed_loop 0
run fault "$cfg/scara_can_vm.json" --inject "silence:2:forever@$fault_at" || status=1
expect fault 4
"$ctl" --config "$cfg/missing_interface.json" --allow-non-rt --telemetry "$out/missing.csv" >"$out/missing.out" 2>"$out/missing.err"
echo $? >"$out/missing.rc"
echo "== missing: controller exit $(cat "$out/missing.rc")"
cat "$out/missing.err"
expect missing 6
exit $status
