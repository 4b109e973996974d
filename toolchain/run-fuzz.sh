#!/usr/bin/env bash
# The fuzz step (docs/robustness.md): installs clang + libFuzzer, builds the libFuzzer targets
# with the `fuzz` preset (clang, ASan + UBSan, build/fuzz) and runs each one briefly on its
# seed corpus (tests/fuzz/corpus/<target>/, left unchanged: new inputs go to build/fuzz/run/).
# A finding (a property violation, a sanitizer report, a crash, a timeout) fails the step; its
# reproducer and log are in build/fuzz/run/<target>/. Runs after the normal suite
# (toolchain/run-tests.sh); the runs take 7 x 15 s, one target per core at a time (about 65 s on
# 2 cores), and with the clang build (about 110 s from a clean clone) the step took 175 s.
# Usage: toolchain/run-fuzz.sh [seconds per target]   (default 15)
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
seconds="${1:-15}"
./toolchain/install-deps.sh --fuzz
cmake --preset fuzz
cmake --build --preset fuzz -j "$(nproc)"

# Third-party leaks (urdfdom's model graph) are suppressed; nldo's own are findings.
export LSAN_OPTIONS="suppressions=$root/tests/fuzz/lsan.supp${LSAN_OPTIONS:+:$LSAN_OPTIONS}"
targets=(fuzz_q_differential fuzz_can_codec fuzz_can_backend_rx fuzz_omni_rx fuzz_parsers fuzz_control_step
         fuzz_control_loop)
# One target per core at a time, each for its full time: the runs are independent processes.
run_one() {
  local t="$1" bin="build/fuzz/tests/fuzz/$1" out="build/fuzz/run/$1"
  mkdir -p "$out/corpus"
  if [ ! -x "$bin" ]; then
    echo "run-fuzz: $t: not built" >"$out/result"
    return
  fi
  # A fixed seed: a CI run from a clean clone repeats the same exploration (a slower machine
  # runs a prefix of it), so its result does not depend on luck. NLDO_FUZZ_SEED=0 picks a
  # random seed for exploratory runs.
  if "$bin" -seed="${NLDO_FUZZ_SEED:-1}" -max_total_time="$seconds" -timeout=20 -rss_limit_mb=2560 -print_final_stats=1 \
      -artifact_prefix="$out/" "$out/corpus" "tests/fuzz/corpus/$t" >"$out/log.txt" 2>&1; then
    local runs cov
    runs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$out/log.txt")
    cov=$(grep -Eo 'cov: [0-9]+' "$out/log.txt" | tail -1 | cut -d' ' -f2)
    echo "run-fuzz: $t: ok, ${runs:-?} executions, ${cov:-?} edges in ${seconds} s" >"$out/result"
  else
    {
      echo "run-fuzz: $t: FINDING (reproducer and log in $out/)"
      grep -E 'property violated|runtime error|ERROR: |SUMMARY|fuzz_[a-z_]+: ' "$out/log.txt" | head -20 || true
    } >"$out/result"
  fi
}
export -f run_one
export seconds
for t in "${targets[@]}"; do rm -f "build/fuzz/run/$t/result"; done
printf '%s\n' "${targets[@]}" | xargs -P "$(nproc)" -I{} bash -c 'run_one "$1"' _ {}
passed=0
failed=0
for t in "${targets[@]}"; do
  result="build/fuzz/run/$t/result"
  if [ -f "$result" ] && head -1 "$result" | grep -q ": ok, "; then
    passed=$((passed + 1))
  else
    failed=$((failed + 1))
  fi
  cat "$result" 2>/dev/null || echo "run-fuzz: $t: no result"
done
echo "fuzz: ${passed} passed, ${failed} failed"
[ "$failed" -eq 0 ]
