#!/bin/sh
# Inside the vcan VM: records vcan0 with candump (large receive buffer: with the default one it
# drops most frames on the single emulated CPU) while `nldo_can_vcan_check loop` runs.
# usage: record_candump.sh <nldo_can_vcan_check> <outdir>
prog="$1"
out="$2"
candump -L -r 16777216 vcan0 > "$out/candump.log" 2> "$out/candump.stderr" &
pid=$!
sleep 1  # bound before the first frame (generous under emulation)
"$prog" loop vcan0 "$out/summary.txt"
rc=$?
sleep 1  # let candump drain
kill -INT "$pid"
wait "$pid"
exit "$rc"
