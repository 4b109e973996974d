#!/usr/bin/env bash
# The Cortex-M benchmark report (a measurement, not a test): builds the bare-metal firmware
# (firmware/cortex_m) for the Cortex-M3 and the Cortex-M4F, runs every image under
# qemu-system-arm -icount shift=0 (1 instruction = 1 ns of virtual time, counts repeat exactly)
# and prints a Markdown table:
#   flash (text + data) and static RAM (data + bss) from arm-none-eabi-size, and the part of
#   flash that is the compiled-in recorded input (replay data, not firmware);
#   instructions per JointController::step and per ControlLoop::cycle (mean and max over the
#   128 recorded samples), from SysTick (25 MHz under QEMU = 1 tick per 40 instructions;
#   calibrated by a loop of known length in every run, measurement overhead subtracted);
#   the share of a 1 kHz period they take at a given clock (72 MHz M3, 168 MHz M4F), taking
#   1 instruction = 1 cycle (QEMU counts instructions, not cycles: a real M3/M4 needs more
#   cycles for loads, branches, multiplies and libgcc's 64-bit division);
#   stack: painted high-water mark of the whole run and the static bound from
#   -fcallgraph-info=su (firmware/cortex_m/tools/stack_bound.py);
#   controller state (sizeof JointController) and the whole loop object;
#   instructions per CollisionDetector::step (the detector the loop's supervisor runs every
#   cycle, in the image's scalar), stepped alone on the same samples.
# A second Cortex-M3 build compiles the 1 kHz path at -O2 (NLDO_FW_HOT_PATH_FLAGS=-O2) to show
# what optimising it for speed would buy and cost against the default all -Os image.
#
# Usage: toolchain/qemu-cortex-m-report.sh [build-root]   (default build/cortex-m-report)
# Needs gcc-arm-none-eabi, libnewlib-arm-none-eabi, qemu-system-arm, python3, cmake, ninja.
# Takes about 4-5 minutes on 2 cores (four firmware images per build).
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
root=${1:-$here/build/cortex-m-report}
mkdir -p "$root"

build() {  # build <dir> <cpu> <hot flags>
  cmake -S "$here/firmware/cortex_m" -B "$1" -G Ninja \
    -DCMAKE_TOOLCHAIN_FILE="$here/toolchain/arm-none-eabi-$2.cmake" \
    -DCMAKE_BUILD_TYPE=MinSizeRel "-DNLDO_FW_HOT_PATH_FLAGS=$3" \
    "-DNLDO_FW_IMAGES=scara_q16;scara_float;puma_float;puma_q20" >/dev/null
  cmake --build "$1" --parallel 2 >/dev/null
}

[ -n "${NLDO_REPORT_NO_BUILD:-}" ] || build "$root/cortex-m3" cortex-m3 ""
[ -n "${NLDO_REPORT_NO_BUILD:-}" ] || build "$root/cortex-m4f" cortex-m4f ""
[ -n "${NLDO_REPORT_NO_BUILD:-}" ] || build "$root/cortex-m3-o2" cortex-m3 "-O2"

value() { awk -v k="$1" '$1 == k { print $2 }' "$2"; }

echo "| image | CPU | hot path | flash B (of it replay data) | static RAM B | instr/step mean (max) | instr/cycle mean (max) | instr/detect mean (max) | 1 kHz budget used | stack painted / static bound B | controller state B |"
echo "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"
for spec in "cortex-m3:mps2-an385:72:-Os" "cortex-m4f:mps2-an386:168:-Os" "cortex-m3-o2:mps2-an385:72:-O2"; do
  IFS=: read -r dir machine mhz hot <<<"$spec"
  cpu=${dir%-o2}
  for app in scara_q16 scara_float puma_float puma_q20; do
    elf="$root/$dir/nldo_fw_$app.elf"
    out="$root/$dir/nldo_fw_$app.run.txt"
    qemu-system-arm -M "$machine" -nographic -monitor none -serial none \
      -semihosting-config enable=on,target=native -icount shift=0 -kernel "$elf" >"$out" 2>&1 || {
      echo "run of $elf failed:"; cat "$out"; exit 1; }
    read -r text data bss _ < <(arm-none-eabi-size "$elf" | tail -1)
    replay=$(arm-none-eabi-nm -S "$elf" | python3 -c 'import sys; print(sum(int(l.split()[1], 16) for l in sys.stdin if "recorded" in l))')
    python3 "$here/firmware/cortex_m/tools/stack_bound.py" Reset_Handler \
      $(find "$root/$dir/CMakeFiles/nldo_fw_$app.dir" "$root/$dir/CMakeFiles/nldo_fw_startup.dir" -name '*.ci') \
      --elf "$elf" --objdump arm-none-eabi-objdump >"$root/$dir/nldo_fw_$app.stack.txt"
    bound=$(value stack_bound_bytes "$root/$dir/nldo_fw_$app.stack.txt")
    cal=$(value ticks_per_2e6_instructions "$out")
    ovh=$(value tick_overhead_mean_x100 "$out")
    python3 - "$out" "$app" "$cpu" "$hot" "$mhz" "$text" "$data" "$bss" "$replay" "$bound" "$cal" "$ovh" <<'PY'
import sys
out, app, cpu, hot, mhz, text, data, bss, replay, bound, cal, ovh = sys.argv[1:]
v = {}
for line in open(out):
    p = line.split()
    if len(p) == 2 and p[1].isdigit():
        v[p[0]] = int(p[1])
ipt = 2e6 / int(cal)                       # instructions per SysTick tick (40 under QEMU)
ovh = int(ovh) / 100.0
step = (v["step_ticks_mean_x100"] / 100.0 - ovh) * ipt
cyc = (v["cycle_ticks_mean_x100"] / 100.0 - ovh) * ipt
step_max = (v["step_ticks_max"] - ovh) * ipt   # +-1 tick (40 instructions) resolution
cyc_max = (v["cycle_ticks_max"] - ovh) * ipt
det = (v["detect_ticks_mean_x100"] / 100.0 - ovh) * ipt
det_max = (v["detect_ticks_max"] - ovh) * ipt
budget = float(mhz) * 1e3                      # cycles per 1 ms period
flash = int(text) + int(data)
print(f"| {app} | {cpu} | {hot} | {flash} ({replay}) | {int(data) + int(bss)} | {step:.0f} ({step_max:.0f}) "
      f"| {cyc:.0f} ({cyc_max:.0f}) | {det:.0f} ({det_max:.0f}) | {100 * cyc_max / budget:.1f} % of {mhz} MHz "
      f"| {v['stack_used_bytes']} / {bound} | {v['controller_bytes']} |")
PY
  done
done
echo
echo "instr = QEMU instructions (-icount shift=0), per call, mean over 128 recorded samples; max has"
echo "+-40 instructions resolution. Budget: worst cycle as cycles at 1 instruction/cycle."
echo "Static RAM includes the 8 KiB stack region of mps2.ld and the 16-record telemetry ring."
echo "Stack bound: deepest call path from Reset_Handler (-fcallgraph-info=su for the project's code,"
echo "prologues from the disassembly for libgcc/newlib); add 32 B for the SysTick exception entry"
echo "(+72 B FP context on the M4F). main's own frame (the replay harness: digests, records) is in it."
