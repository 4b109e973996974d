// Appendix B identification from a log (log.hpp): filtered regressor (B.3) + recursive least
// squares, with the batch solution of the same rows as a cross-check, the condition number,
// and the identified uncertainty.
//
// Pipeline (see filters.hpp for the two filters and why they are exact / needed):
//  1. Checks: >= 2 rows, uniform step (|t_k+1 - t_k - T| <= time_step_tolerance T, T from the
//     first and last rows), duration >= min_duration_s after skipping skip_s at both ends.
//  2. Angles and torques -> the same zero-phase Butterworth S (smoothing_cutoff_hz); angles ->
//     central difference: q, qd at t_k.
//  3. Row k: r_k = (H_{k+1} - H_k) / T + (G_k + G_{k+1}) / 2 (regressor.hpp), y_k = tau_k; both
//     through F(z) = (1 - a) / (1 - a z^-1), a = exp(-omega T), from zero state.
//  4. Rows with t in [t_0 + skip_s, t_end - skip_s] (filter start-up and smoother edges) are
//     kept. Condition number of the column-equilibrated regressor; above max_condition: refused.
//  5. Weighted least squares: an unweighted batch pass gives each joint's residual RMS s_j; the
//     rows of joint j are multiplied by max(s) / s_j, then RLS (forgetting lambda, P0 = p0 I) runs over
//     them (the estimate written) and the batch solution of the same weighted rows is the
//     cross-check (with the RLS prior added it must equal RLS to rounding).
//  6. Uncertainty: the filtered residuals e are coloured (F, the smoother) and the two rows have
//     different levels, so the white-noise formula sigma^2 (A^T A)^-1 is wrong for both
//     reasons. Used instead: Cov = (A^T A)^-1 [sum_r kappa_r s_r^2 A_r^T A_r] (A^T A)^-1, with
//     A_r the rows of joint r, s_r^2 their residual variance and kappa_r = 1 + 2 sum_j rho_r(j)
//     the integrated autocorrelation of their residual (summed up to the first non-positive
//     lag). This is the long-run-variance (HAC) sandwich under the approximation that the
//     regressor is nearly constant over the residual's correlation time (tens of ms against the
//     excitation's >= 1 s): the effective number of independent samples is N / kappa.
//     alpha_halfwidth = confidence (3) * sqrt(Cov_ii). It covers noise, not bias: unmodelled
//     friction biases the estimate (shown by a test); see friction_columns.
// Defined in host_sim/ident/identify.cpp.
#pragma once

#include <cstdint>
#include <string>

#include "nldo/core/constants.hpp"
#include "nldo_sim/ident/excitation.hpp"
#include "nldo_sim/ident/log.hpp"
#include "nldo_sim/ident/regressor.hpp"
#include "nldo_sim/result.hpp"

namespace nldo::sim::ident {

struct IdentifyOptions {
  double omega_rad_s = 2.0 * kPi * 8.0;  // L(s) cut-off: 8 Hz (Appendix B)
  double lambda = 1.0;                   // RLS forgetting factor
  double initial_covariance = 1e4;       // P0 = p0 I
  double smoothing_cutoff_hz = 4.0;
  double skip_s = 0.5;
  double min_duration_s = 10.0;          // two periods of the slowest (0.2 Hz) excitation
  double time_step_tolerance = 1e-3;     // relative
  double max_condition = 1e4;
  double confidence = 3.0;               // halfwidth = confidence * standard deviation
  bool friction_columns = false;         // + viscous and Coulomb per joint (4 columns)
};

// Why identify() failed; nldo_identify's exit status depends on it.
enum class IdentError { kBadOptions, kTooShort, kNonUniformTime, kIllConditioned, kNumerical };

inline const char* to_string(IdentError e) {
  switch (e) {
    case IdentError::kBadOptions: return "bad options";
    case IdentError::kTooShort: return "log too short";
    case IdentError::kNonUniformTime: return "non-uniform time step";
    case IdentError::kIllConditioned: return "ill-conditioned regressor";
    case IdentError::kNumerical: return "numerical failure";
  }
  return "?";
}

// The error of identify(): the code, the message, and the regressor's condition number once it
// was computed (0 before), which a kIllConditioned caller reports.
struct IdentFailure {
  IdentError code;
  std::string message;
  double condition = 0.0;
};

struct IdentResult {
  double alpha[kAlphaCount] = {};           // RLS estimate (the method of Appendix B)
  double alpha_batch[kAlphaCount] = {};     // batch least squares of the same rows
  double alpha_halfwidth[kAlphaCount] = {};
  double alpha_std[kAlphaCount] = {};
  double alpha_covariance[kAlphaCount][kAlphaCount] = {};  // the sandwich Cov of alpha
  bool has_friction = false;
  double friction[kFrictionColumns] = {};   // viscous1, Coulomb1, viscous3, Coulomb3 (RLS)
  double friction_halfwidth[kFrictionColumns] = {};
  double condition = 0.0;
  double period_s = 0.0, duration_s = 0.0;
  long rows_used = 0;                       // samples (each gives 2 equations)
  double residual_rms[2] = {0, 0};          // filtered torque residual per joint, N.m
  double kappa[2] = {1, 1};
  double max_rls_batch_difference = 0.0;    // max_i |alpha_rls - alpha_batch| / alpha_halfwidth
  double max_rls_vs_batch_prior = 0.0;      // max_i relative |rls - batch with the RLS prior| (rounding only)
  double row_weight[2] = {1, 1};            // max_j s_j / s_j, s_j = pass-1 residual RMS of joint j
  std::uint64_t rls_rejected_rows = 0;
};

Status validate(const IdentifyOptions& o);

Result<IdentResult, IdentFailure> identify(const Log& log, const IdentifyOptions& o);

// The robot file of the design tool (host_sim/design/robots/phantom.json schema): "model":
// "phantom", "alpha" (RLS), "alpha_halfwidth", l1, l2, limits, plus an "identification" block
// the design tool ignores (method, filter, condition number, residuals, batch estimate).
Status write_robot_json(const std::string& path, const IdentResult& r, const IdentifyOptions& o,
                        const JointLimits& lim = JointLimits{}, const std::string& source = "");

}  // namespace nldo::sim::ident
