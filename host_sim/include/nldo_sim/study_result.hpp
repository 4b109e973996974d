// What the study runner (study_runner.hpp) measures in one run of any study: the log rows, the
// RMS values of the tables, the digest of the log, the divergence verdict and the counters of
// the controller, the fixed-point arithmetic and the plant. A study's result adds its case,
// its scalar and its own supervision figures to this record.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "nldo/core/types.hpp"

namespace nldo::sim::study {

// The controller's scalar in a study run. The fixed-point format is each study's own; its
// name ("q16", "q20", "fixed") is the study's.
enum class ScalarKind : std::uint8_t { kDouble, kFloat, kFixed };

inline const char* scalar_name(ScalarKind s, const char* fixed_name) {
  switch (s) {
    case ScalarKind::kDouble: return "double";
    case ScalarKind::kFloat: return "float";
    case ScalarKind::kFixed: return fixed_name;
  }
  return "unknown";
}

template <int N>
struct SampleRow {
  double t;
  double q[N], q_ref[N], tau_d[N], tau_hat[N], u[N];
  double q_meas[N], qd_meas[N];  // what the controller was given (after noise/quantisation)
};

template <int N>
struct RunRecord {
  std::vector<SampleRow<N>> log;
  std::size_t samples = 0;
  Vec<double, N> rms_position = Vec<double, N>::Zero();     // RMS(q_ref - q) over 0 <= t <= T
  Vec<double, N> rms_disturbance = Vec<double, N>::Zero();  // RMS(tau_d - tau_d^)
  Vec<double, N> rms_tau_d = Vec<double, N>::Zero();        // RMS(tau_d): the size of what is tracked
  Vec<double, N> max_abs_u = Vec<double, N>::Zero();
  bool stable = true;
  double diverged_at_s = 0.0;
  std::string message;  // empty when stable
  std::uint64_t digest = 0;  // FNV-1a over t, q, q_ref, tau_d, tau_d^, u of every row
  std::uint32_t limited_steps = 0, faulted_steps = 0, saturated_steps = 0;
  // Q arithmetic events during the loop (always 0 for double and float).
  std::uint32_t saturations = 0, divisions_by_zero = 0, domain_errors = 0;
  double stuck_fraction[N] = {};  // fraction of plant substeps each joint was stuck
  std::uint64_t releases = 0, reversals = 0, fallback_solves = 0;
};

}  // namespace nldo::sim::study
