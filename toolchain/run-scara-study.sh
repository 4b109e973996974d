#!/usr/bin/env bash
# The main job on a fresh Debian 12 machine (as root, or with sudo): installs the packages
# (toolchain/install-deps.sh, including gnuplot-nox for the figures), configures the
# host-release preset, builds nldo_scara_study and runs the SCARA study of section 5 with every
# case (no DOB, Liu & Peng, proposed NLDO) and every controller scalar (double, float, Q16.16),
# writing everything into out/scara (relative to the repository root).
# Usage: toolchain/run-scara-study.sh [extra nldo_scara_study options...]
# Exit status: nldo_scara_study's (0 ok, 3 a case was unstable, ...), or the build's.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
start=$(date +%s)
./toolchain/install-deps.sh
cmake --preset host-release
cmake --build --preset host-release --target nldo_scara_study -j "$(nproc)"
out="out/scara"
status=0
./build/host-release/host_sim/nldo_scara_study --out "$out" "$@" || status=$?
echo
echo "run-scara-study: outputs in $root/$out"
echo "  tables (Tables 3, 4 per scalar, agreement, run times): printed above; all figures in summary.json"
echo "  JSON:    $out/summary.json"
echo "  CSV:     $out/<case>.csv (double), $out/<case>_float.csv, $out/<case>_q16.csv"
if ls "$out"/fig*.png >/dev/null 2>&1; then
  echo "  figures: $out/fig4_positions*.png fig5_position_errors*.png fig6_disturbances*.png fig7_disturbance_errors*.png"
  echo "           (gnuplot script: $out/scara_figures.gp)"
else
  echo "  figures: none (gnuplot missing or --no-plots)"
fi
echo "run-scara-study: exit status $status, $(( $(date +%s) - start )) s in total"
exit "$status"
