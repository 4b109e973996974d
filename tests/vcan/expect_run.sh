#!/usr/bin/env bash
# Self-test helper for toolchain/vcan-vm/run.sh: runs it and checks its exit status exactly,
# plus optional facts about its output and the files it left.
# Usage: expect_run.sh --exit N [--stdout-has TEXT]... [--stderr-has TEXT]... [--file PATH]...
#                      -- <run.sh> [run.sh args...]
set -uo pipefail
want_exit="" stdout_has=() stderr_has=() files=()
while [ $# -gt 0 ]; do
  case "$1" in
    --exit) want_exit="$2"; shift 2 ;;
    --stdout-has) stdout_has+=("$2"); shift 2 ;;
    --stderr-has) stderr_has+=("$2"); shift 2 ;;
    --file) files+=("$2"); shift 2 ;;
    --) shift; break ;;
    *) echo "expect_run: unknown option $1" >&2; exit 2 ;;
  esac
done
[ -n "$want_exit" ] && [ $# -gt 0 ] || { echo "expect_run: need --exit N -- <command>" >&2; exit 2; }
for f in "${files[@]}"; do rm -f "$f"; done
out="$(mktemp)" err="$(mktemp)"
trap 'rm -f "$out" "$err"' EXIT
start=$(date +%s%N)
"$@" >"$out" 2>"$err"
rc=$?
ms=$(( ($(date +%s%N) - start) / 1000000 ))
sed 's/^/  stdout: /' "$out"
sed 's/^/  stderr: /' "$err"
fail=0
if [ "$rc" != "$want_exit" ]; then echo "FAIL: exit status $rc, expected $want_exit"; fail=1
else echo "PASS: exit status $rc (${ms} ms)"; fi
for t in "${stdout_has[@]}"; do
  if grep -qF -- "$t" "$out"; then echo "PASS: stdout has '$t'"; else echo "FAIL: stdout lacks '$t'"; fail=1; fi
done
for t in "${stderr_has[@]}"; do
  if grep -qF -- "$t" "$err"; then echo "PASS: stderr has '$t'"; else echo "FAIL: stderr lacks '$t'"; fail=1; fi
done
# The console is \r\n on the serial line; run.sh must have stripped every \r.
if grep -q $'\r' "$out"; then echo "FAIL: stdout contains \\r"; fail=1; fi
for f in "${files[@]}"; do
  if [ -f "$f" ]; then echo "PASS: $f was written"; else echo "FAIL: $f missing"; fail=1; fi
done
exit "$fail"
