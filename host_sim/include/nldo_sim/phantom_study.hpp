// The PHANToM Omni study of section 6 (Tables 6 and 7) in simulation, as a library
// (host_sim/src/phantom_study.cpp; the loop itself is the shared study runner,
// nldo_sim/study_runner.hpp), plus the command-line parser of nldo_phantom_study
// (host_sim/src/phantom_study_cli.cpp; here so that tests call it).
//
// Loop per sample k (period dt, default 1 ms), run by the firmware's ControlLoop over the
// simulation backend (the same loop code as on a joint controller): measure (exact q, qd) ->
// validity checks -> JointController::step in the chosen scalar (computed torque (62), Kp = 1.4 I, Kd = 0.5 I, u = tau_ctc - tau_d^) ->
// the double plant (StickSlipPlant: RK4, `substeps` >= 10 per sample, ZOH torque, joint
// friction with stick-slip, payload (73)) advances one period. Joint 2 is locked at 0, so the
// coordinates are (q1, q3).
//
// Modelling choices (the paper does not give them; see also the README paragraph):
//  - Plant parameters: the Table 5 central values, or (perturb_parameters) each alpha_i drawn
//    uniformly inside its Table 5 uncertainty interval with a fixed seed (mt19937_64, the
//    53-bit mantissa formula below: the same numbers on every platform). The controller and
//    all observers always use the central values.
//  - Friction (the paper gives none for the Omni): per joint Coulomb 2e-3 N.m, break-away
//    2.5e-3 N.m, Stribeck velocity 0.05 rad/s, viscous 5e-4 N.m.s/rad. Why: the Omni is a
//    capstan-driven, easily backdriven device; its data sheet bounds the backdrive friction by
//    0.26 N at the tip, i.e. <= 0.035 N.m at the 0.135 m lever, and the values here are ~7 % of
//    that bound, ~1 % of the links' gravity torque alpha7. Larger values inside the bound (e.g.
//    7e-3) keep both joints stuck for the whole run without a DOB, because the CTC's stiffness
//    Kp M^ is only 7e-3 (joint 1) and 2.7e-3 (joint 3) N.m/rad. StickSlipPlant of friction.hpp
//    handles the zero-velocity case exactly (no smoothing).
//  - Payload (73): a metal cube of m = 0.05 kg (a ~19 mm steel cube) at the gimbal,
//    |tau_ext| = m g l1 |s3| (g = 9.81, l1 = 0.135 m). Sign: (73) prints J^T [0, m g] =
//    +m g l1 s3, but the arm's own gravity term in V2 is +alpha7 s3 (alpha7 > 0: restoring
//    towards q3 = 0, the potential alpha7 (1 - c3)), and a weight on the same link must add to
//    it: in (1)'s convention tau_ext = -m g l1 s3, i.e. F = [0, -m g] with the Naerum et al.
//    vertical axis pointing up. The printed sign is a destabilising negative spring of
//    m g l1 / alpha6 = 34 rad/s^2 per rad on joint 3, 25x the CTC's Kp = 1.4; with the
//    proposed observer's bandwidth y / alpha6 = 10.4 /s the closed loop (s^2 + Kd s + Kp)
//    (s + lambda) - 34 s has a negative s coefficient (unstable; needs lambda > 65), which a
//    real arm under real gravity cannot show. Default: the physical sign;
//    payload_sign_printed = true gives (73) as printed (tested to destabilise the NLDO).
//  - Reference: q1r = 0.6 sin(2 pi 0.2 t), q3r = 0.5 sin(2 pi 0.25 t) (rad): inside 0.2-1 Hz
//    (Appendix B), |qd3r| <= 0.79 rad/s < qd3max = 1 rad/s of (75), q3 in [-0.5, 0.5], far
//    from the region [-3.03, -2.12] where M11 < 0. T = 20 s (not given in the paper).
//  - The disturbance every case is measured against: the one the compensation must cancel,
//    relative to the controller's model (M^, N^) (15): tau_d = M^(q) qdd + N^(q, qd) - u, with
//    qdd the plant's acceleration at the start of the interval. With the plant equation
//    M qdd + N = u + f + tau_ext this is f + tau_ext + (M^ - M) qdd + N^ - N: friction, payload
//    and the parameter error. It is the same for all cases (the CTC is the same), and exactly
//    what drives the tracking error: e'' + Kd e' + Kp e = -M^-1 (tau_d - tau_d^).
//
// Cases:
//  kNone    CTC alone.
//  kLiuPeng constant gain L = K = k I (paper: k = 1). In the framework M^ = diag M(q = 0) of
//           the central model = diag(alpha1 + alpha2 + alpha5, alpha6) (the constant diagonal
//           inertia, ConstantInertia), N^ of the model (as in the SCARA study), and
//           Y = k M^ so that L = Y M^-1 = k I exactly.
//  kKatsura conventional DOB, g_reac = 100, K_tn = 1 (observer::katsura_gain): J_n = the same
//           diag M(q = 0), Y = g J_n, L = g I. N^: the conventional DOB has N^ = 0 and then
//           estimates tau_d - N (gravity and Coriolis included). Feeding that into u = tau_ctc
//           - tau_d^ with the CTC's own N^ counts N twice (the plant is left with an extra N^ it
//           cannot cancel: e -> -M^-1 N^ / Kp, about -60 s3 rad on joint 3, i.e. the arm falls).
//           So by default the Katsura observer uses the model's N^ (katsura_nhat_zero = false):
//           the same structure as Liu & Peng with L = 100 I, which is what "conventional DOB on
//           top of computed torque" has to mean to compare disturbance estimates of the same
//           tau_d. katsura_nhat_zero = true gives the literal N^ = 0 variant (tested to fail).
//  kNldo    the proposed observer with Y = y I (paper: y = 0.02), M^ = M, N^ = N of the
//           controller's model (shared terms).
//
// Sampled-data limit (errata): dt lambda_max(Y M^-1) < 2. Computed for each case as the max
// over the samples of the run (M^ at the plant's q): ~0.0104 (NLDO: 0.02 / alpha6), 1e-3
// (Liu & Peng), 0.1 (Katsura).
//
// Divergence: the run stops at the first sample where the controller faults (e.g. fixed-point
// saturation), |tau_d^| exceeds its bound, |q| exceeds q_bound, the plant's M11 <= 0 (the arm
// entered the region where the model is not positive definite) or the state is non-finite.
#pragma once

#include <cstdint>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "nldo/fixed.hpp"
#include "nldo/control/computed_torque.hpp"
#include "nldo/core/constants.hpp"
#include "nldo/core/types.hpp"
#include "nldo/model/phantom.hpp"
#include "nldo_hal/sim/friction.hpp"
#include "nldo_sim/study_cli.hpp"
#include "nldo_sim/result.hpp"
#include "nldo_sim/study_result.hpp"

namespace nldo::sim::phantom {

inline constexpr double kGravity = 9.81;

// The fixed-point format of the Q run. Q10.21: range +-1024, resolution 4.8e-7. Why not Q<24>
// (range +-128): the LDL^T solve forms 1/M^ and 1/alpha6 = 521 (> 128) would saturate every
// step. Q<21> is the finest format that holds 1/alpha6 with a 2x margin; it resolves
// alpha6 = 1.92e-3 to 2.5e-4 relative and dt*Y = 2e-5 (NLDO) to 42 LSB (rounding error 0.14 %
// of the gain); Liu & Peng's dt*Y = 1e-3 diag(5.27e-3, 1.92e-3) is only 11 and 4 LSB (gain
// error up to 0.7 %), the coarsest quantity in the study.
inline constexpr int kFixedFracBits = 21;
using Fixed = fixed::Q<kFixedFracBits>;

enum class PhantomCase : std::uint8_t { kNone, kLiuPeng, kKatsura, kNldo };
using study::ScalarKind;

inline const char* case_name(PhantomCase c) {
  switch (c) {
    case PhantomCase::kNone: return "none";
    case PhantomCase::kLiuPeng: return "liu-peng";
    case PhantomCase::kKatsura: return "katsura";
    case PhantomCase::kNldo: return "nldo";
  }
  return "unknown";
}

inline const char* scalar_name(ScalarKind s) { return study::scalar_name(s, "fixed"); }

// The paper's Tables 6 and 7, indexed by PhantomCase (NaN where the paper has no value).
struct PaperTables {
  static constexpr double kNa = std::numeric_limits<double>::quiet_NaN();
  static constexpr double kPosition[4][2] = {{2.02e-2, 1.23e-1}, {1.19e-2, 7.69e-2}, {kNa, kNa}, {9.98e-3, 3.31e-2}};
  static constexpr double kDisturbance[4][2] = {{kNa, kNa}, {9.85e-3, 1.42e-2}, {1.44e-2, 2.02e-2}, {5.52e-3, 1.00e-2}};
};

// Omni joint friction (see the header comment).
FrictionModel<2> omni_friction();

// Table 5 with each alpha_i uniform in [c_i - u_i, c_i + u_i], fixed seed.
model::PhantomParams perturbed_parameters(std::uint64_t seed);

// Constant diagonal inertia of Liu & Peng and Katsura: diag M(q = 0) of the central model.
Vec<double, 2> nominal_diagonal_inertia();

struct SineReference {
  double amplitude[2] = {0.6, 0.5};   // rad (joints 1 and 3)
  double frequency[2] = {0.2, 0.25};  // Hz
  double offset[2] = {0.0, 0.0};      // rad
  control::Reference<double, 2> at(double t) const {
    control::Reference<double, 2> r;
    for (int i = 0; i < 2; ++i) {
      const double w = kTwoPi * frequency[i];
      r.q(i) = offset[i] + amplitude[i] * std::sin(w * t);
      r.qd(i) = amplitude[i] * w * std::cos(w * t);
      r.qdd(i) = -amplitude[i] * w * w * std::sin(w * t);
    }
    return r;
  }
};

struct PhantomOptions {
  PhantomCase study_case = PhantomCase::kNldo;
  ScalarKind scalar = ScalarKind::kDouble;
  double period_s = 1e-3;     // controller/observer sample period (1 kHz)
  int substeps = 10;          // plant RK4 substeps per sample (>= 10: >= 10 kHz)
  double duration_s = 20.0;   // T; RMS over 0 <= t <= T
  double kp = 1.4, kd = 0.5;  // (62)
  double y = 0.02;            // proposed: Y = y I (76)
  double liu_peng_k = 1.0;    // Liu & Peng: L = k I
  double katsura_g = 100.0;   // Katsura: g_reac (K_tn = 1)
  bool katsura_nhat_zero = false;
  double payload_mass_kg = 0.05;
  bool payload_sign_printed = false;  // true: tau_ext = +m g l1 s3 as printed in (73)
  bool friction = true;
  bool perturb_parameters = false;
  std::uint64_t seed = 2024;  // for perturb_parameters
  SineReference reference{};
  double q_bound = 2.0 * kPi;     // |q| beyond this = diverged
  double tau_hat_bound = 10.0;    // |tau_d^| beyond this (N.m) = diverged (the arm's torques are ~0.2)
  bool keep_log = true;
  std::function<void(double)> progress;  // fraction done (host only)
};

using SampleLog = study::SampleRow<2>;

// The runner's record (study_result.hpp; rms_position: Table 6, rms_disturbance: Table 7) with
// the case, the scalar and this study's supervision figures.
struct PhantomResult : study::RunRecord<2> {
  PhantomCase study_case = PhantomCase::kNldo;
  ScalarKind scalar = ScalarKind::kDouble;
  double dt_lambda_max = 0.0;  // max over the run of dt lambda_max(Y M^-1) (0 for kNone)
  double min_plant_m11 = 0.0;
  model::PhantomParams plant_parameters{};
};

// Largest real part of the eigenvalues of the 2x2 matrix a (all our Y M^-1 are diagonal, but
// this does not assume it).
double lambda_max_2x2(const SquareMat<double, 2>& a);

// "" if the options are valid, else what is wrong.
Status validate(const PhantomOptions& o);

// Runs one case with the controller in Scalar, whatever o.scalar says (double, float, Fixed,
// and Q<24> for the test that shows why Fixed is Q<21>).
template <class Scalar>
PhantomResult run_phantom_study_in(const PhantomOptions& o);
extern template PhantomResult run_phantom_study_in<double>(const PhantomOptions&);
extern template PhantomResult run_phantom_study_in<float>(const PhantomOptions&);
extern template PhantomResult run_phantom_study_in<Fixed>(const PhantomOptions&);
extern template PhantomResult run_phantom_study_in<fixed::Q<24>>(const PhantomOptions&);

// Runs one case in the scalar of o.scalar. Invalid options give an unstable result with the
// reason in `message`.
PhantomResult run_phantom_study(const PhantomOptions& o);

// Agreement of a float / fixed run with the double run of the same case (closed loop: each
// scalar drives its own plant, so this includes the trajectories' divergence).
struct Agreement {
  double max_tau_hat_diff = 0.0;            // max_k max_i |tau_d^ - tau_d^_double|, N.m
  double max_u_diff = 0.0;                  // same for u
  Vec<double, 2> rms_position_rel = Vec<double, 2>::Zero();    // |RMS - RMS_double| / RMS_double
  Vec<double, 2> rms_disturbance_rel = Vec<double, 2>::Zero();
};

Agreement agreement(const PhantomResult& r, const PhantomResult& ref);

// ---------------------------------------------------------------------------------------------
// Command line of nldo_phantom_study.

// The common options (study_cli.hpp: --out, --no-plots, --quiet, --duration, --period-us,
// --substeps, --help) and the study's own.
struct CliOptions : study::CommonOptions {
  CliOptions() { out_dir = "out/phantom"; }
  std::vector<PhantomCase> cases{PhantomCase::kNone, PhantomCase::kLiuPeng, PhantomCase::kKatsura, PhantomCase::kNldo};
  std::vector<ScalarKind> scalars{ScalarKind::kDouble, ScalarKind::kFloat, ScalarKind::kFixed};
  PhantomOptions study{};
};

std::string cli_usage();
// The options, or an error naming the option and what its value must be.
Result<CliOptions> parse_cli(int argc, const char* const* argv);

}  // namespace nldo::sim::phantom
