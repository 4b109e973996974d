// Collision-detection thresholds derived from the design's bounds (host only, part of
// nldo_design_lib; docs/design-tool.md, "Contact thresholds").
//
// The detector (lib/include/nldo/contact/collision_detector.hpp) compares |tau_ext^_i| with
//     th_i = static_i + velocity_gain_i |qd_i| + model_gain_i |tau_applied,i|.
// In free motion tau_ext = 0 and the estimate is the estimator's free-motion residual. This file
// bounds that residual per joint by what the design tool knows, and returns the three parts so
// that free motion inside the design box cannot cross them:
//
//   residual_i = tau_d,i - e_i,   e = tau_d - tau_d^ the estimation error, so
//   |residual_i| <= |tau_d,i| + |e_i|.
//
// 1. |tau_d,i|, the disturbance the estimator tracks (nothing is subtracted as modelled). With
//    the plant (1 + d) times the model (masses, inertias and armature scaled together,
//    |d| <= eps < 1), M q'' + N = u + tau_other becomes, against the model,
//    tau_d = M^ q'' + N^ - u = (tau_other - d u) / (1 + d), so
//        |tau_d,i| <= (|tau_other,i| + eps |u_i|) / (1 - eps),
//    with |tau_other,i| <= coulomb_i + viscous_i |qd_i| + payload_i (unmodelled friction and a
//    payload up to its maximum). This gives the velocity part viscous_i / (1 - eps), the model
//    part eps / (1 - eps) and the first static parts.
// 2. |e_i|, the estimator's error, from a contraction per sample: e_{k+1} = A_k e_k + Delta_k
//    with Delta_k the change of tau_d over the sample, ||A_k||_P <= rho in a norm P.
//    NLDO (Y symmetric): the design's discrete Lyapunov certificate (Design::sl_rho, P = X
//    without delay, or the full-matrix Design::sl_p when set), so ||e||_P <= sum rho^j ||Delta||_P
//    and in the 2-norm ||e|| <= c sum_j rho^j ||Delta_{k-j}||, c = sqrt(cond P). Momentum observer: each joint is
//    the scalar lag r+ - tau = (1 - T K_i)(r - tau), so the same with c = 1 per joint.
//    Delta splits into
//    - the smooth variation, |d tau_d,i / dt| <= kappa_i (payload, viscous friction and model
//      error along the planned motion; the Coulomb steps excluded): tracking part
//      c ||kappa|| T / (1 - rho) (NLDO; the Theorem 2 ball of the sampled observer), or
//      kappa_i / K_i (momentum observer: T / (1 - (1 - T K_i)) = 1 / K_i);
//    - Coulomb reversals, a change of at most 2 coulomb_i / (1 - eps) per reversal, taken as
//      one at a time (reversals further apart than the observer's settling): reversal part
//      c ||2 coulomb|| / (1 - eps) (NLDO: the coupling spreads a reversal over the joints), or
//      2 coulomb_i / (1 - eps);
//    - measurement: a position error |eta_j| <= encoder_step_j / 2 + noise_j per sample gives
//      a backward-difference velocity error |delta_j| <= (encoder_step_j + 2 noise_j) / T. The
//      NLDO's tau_d^ = z + Y qd passes Y delta unfiltered, and its error obeys
//      e' = -L e + tau_d' - Y delta': the direct term |(Y delta)_i| plus its low-passed copy,
//      whose gain is taken as the l1 norm of a scalar mode's response, 1 for a monotone mode
//      (dt mu <= 1; the detection gain below keeps every mode monotone) and dt mu / (2 - dt mu)
//      for a ringing one: noise part |(Y delta)_i| + g ||Y delta|| (frozen modes: the time
//      variation of M^'s eigenvectors is not covered, the study checks it). The momentum observer's r = K (p - p0) - J has
//      p = M^ qd, the same with K_i max_q |(M^ delta)_i| (sampled over the box, +10 %).
//    Position errors in M^(q), N^(q) are below 1e-3 N.m on these arms (gradient x step) and
//    left to `margin`, as is the O(dt^2) residual of the recursion (docs/design-tool.md).
// 3. The start: the estimators start from tau_d^ = 0, an error ||tau_d(0)||, decaying as
//    c rho^k. Detection is armed after arming_time_s, when that transient is below
//    kArmFraction of every static part; the static parts carry that fraction.
//
// The collision level is collision_factor times the contact level (all three parts).
//
// Latency: after a step tau_ext,i = k th_i at rest, |tau^_i - tau_ext,i| <= c rho^n k th_i,
// and the threshold grows by model_gain |tau^_i| (the compensation puts tau^ into u), so the
// channel is above it once c rho^n <= 1 - 1/k_eff, k_eff = k (1 - G); the onset comes
// debounce - 1 samples later:
//     t <= T ceil(ln((1 - 1/k_eff) / c) / ln rho) + T (debounce - 1)
// (with c = 1: -ln(1 - 1/k_eff) / beta + debounce periods, beta = -ln(rho) / T).
//
// Detection gain (design_matrix_detection): Y = y Mbar with Mbar = M^(q_bar) at the sampled q
// (or the box centre) that minimises the spread of eig(Mbar M^-1(q)) over the samples, so that
// every mode of Y M^-1(q) is near y: with every mode monotone, dt y lambda_max <= 1 caps y and
// the slowest mode is y lambda_min, so the spread alone sets how slow it is. The certificate is
// a full-matrix discrete Lyapunov P (sampled_matrix_certificate: A(q_s) = I - dt Y M^-1(q_s),
// CSDP, bisection on rho); the thresholds use its rho and c = sqrt(cond P). y is chosen by a
// latency target: the least y in (0, (1 - kMonotoneMargin) / (dt lambda_max)] whose latency
// bound for excess_factor x the threshold is <= latency_target_s (the cap if none is): the
// least gain, so the least noise part, that meets it. The momentum observer's K_i by the same
// criterion, per joint (the scalar lag's bound, which is the same on every joint). The
// scalar designs Y = y I (design_detection_observer) stay
// for comparison.
#pragma once

#include <string>

#include "design.hpp"

namespace nldo_design {

enum class ContactEstimator { kNldo, kMomentum };
const char* contact_estimator_name(ContactEstimator e);

inline constexpr double kArmFraction = 0.05;
inline constexpr double kMonotoneMargin = 0.05;  // dt lambda_max(Y M^-1) <= 1 - this at the samples

struct ContactSpec {
  ContactEstimator estimator = ContactEstimator::kNldo;
  VectorXd coulomb;           // unmodelled Coulomb friction bound per joint, N.m (N)
  VectorXd viscous;           // unmodelled viscous friction per joint, N.m.s/rad (N.s/m)
  VectorXd payload_torque;    // max |payload torque| per joint over the box, N.m (N)
  double model_error = 0.0;   // eps: plant = (1 + d) model, |d| <= eps, in [0, 1)
  VectorXd disturbance_rate;  // kappa_i >= |d tau_d,i / dt| without the Coulomb steps, N.m/s
  VectorXd encoder_step;      // rad (m)
  VectorXd noise_amplitude;   // bound of the position noise, rad (m)
  VectorXd momentum_gain;     // K_I per joint (momentum observer; empty: (1 - rho) / T of the design)
  VectorXd initial_disturbance;  // ||tau_d(0)|| bound per joint for the arming time (empty: payload + coulomb)
  double margin = 1.0;           // multiplies every part, >= 1
  double collision_factor = 1.5; // collision level / contact level, >= 1
  int debounce_samples = 3;
  double excess_factor = 3.0;    // k of the reported latency bound, > 1
  double latency_target_s = 0.010;  // the detection gains' criterion (design_matrix_detection)
  int m_samples = 4096;          // q samples for max |(M^ delta)_i| (momentum observer)
};

struct ContactLevel {
  VectorXd static_part, velocity_gain, model_gain;
};

struct ContactThresholds {
  ContactEstimator estimator = ContactEstimator::kNldo;
  int n = 0;
  double period_s = 0;
  // The static part's components per joint (contact level, before the margin).
  VectorXd friction, payload, tracking, reversal, noise;
  VectorXd velocity_noise;   // |delta_j| bound, rad/s
  double noise_lowpass_gain = 1;  // NLDO: gain of the filtered noise path (1: monotone modes)
  ContactLevel level[2];     // [0] contact, [1] collision
  double rho = 0;            // contraction per sample (NLDO: the design's; MO: max_i (1 - T K_i))
  double coupling = 1;       // c: ||e_k|| <= c rho^k ||e_0||
  double rate = 0;           // -ln(rho) / T, 1/s
  VectorXd momentum_gain;    // the K_I used (momentum observer)
  double y_norm = 0;         // ||Y|| (NLDO)
  double noise_gain = 0;     // the design's ||Y|| / sigma1
  double theorem2_tracking = 0;  // the continuous Theorem 2 ball for ||kappa|| (for comparison)
  double arming_time_s = 0;
  double latency_excess = 0;     // k of latency_bound_s
  double latency_bound_s = 0;
  int debounce_samples = 0;
};

// Thresholds for the estimator of `c` (NLDO: `d` is the detection design, Y symmetric with a
// valid sampled certificate; momentum observer: `d` gives rho when c.momentum_gain is empty).
// `models` is used for max |(M^ delta)_i| (momentum observer). An error names the field.
Result<ContactThresholds> derive_contact_thresholds(const std::vector<std::unique_ptr<DynModel>>& models,
                                                    const Spec& spec, const Bounds& b, const Design& d,
                                                    const ContactSpec& c);

// The latency bound of `t` for an excess factor k > 1 over the contact threshold (seconds;
// infinite if k (1 - G) <= 1, where G is the largest model gain).
double contact_latency_bound(const ContactThresholds& t, double k);

// The detection design: Y = y I at the fastest certified sampled rate, with every mode monotone
// (monotone = true: y <= sigma1 / dt without delay) or unrestricted (sampled_max_rate).
// sampled_data_check has run on the result.
Result<Design> design_detection_observer(const std::vector<std::unique_ptr<DynModel>>& models, const Robot& robot,
                                         const Spec& spec, const Bounds& b, bool monotone);

// The matrix detection design of the header comment, for the contact spec `c` (its
// estimator field is ignored; both estimators' gains are designed).
struct DetectionDesign {
  Design design;            // Y = y Mbar; sl_rho, sl_p: the matrix certificate
  double y = 0;
  VectorXd q_bar;           // where Mbar = M^(q_bar) is taken
  MatrixXd m_bar;
  bool q_bar_is_centre = false;
  double spread = 0;        // lambda_max / lambda_min of eig(Mbar M^-1(q)) over the samples
  double spread_centre = 0; // the same with Mbar at the box centre
  double spread_scalar = 0; // the same for Y = y I: sigma2 / sigma1 over the samples
  double lambda_min = 0, lambda_max = 0;  // sampled range of eig(Mbar M^-1(q))
  long samples = 0;         // q samples (corners, then uniform)
  double latency_excess = 0, latency_target_s = 0;
  double latency_bound_s = 0;           // the NLDO's at y
  double momentum_latency_bound_s = 0;  // the momentum observer's at K
  double objective = 0;     // max_i static_i / (friction_i + payload_i) at y (reported)
  MatrixCertificate certificate;
  double rate = 0;          // -ln(sl_rho) / T, what the thresholds use
  double rate_least = 0;    // -ln(rho_least) / T, the fastest the certificate finds
  VectorXd momentum_gain;   // K_i
  double momentum_objective = 0;
};
Result<DetectionDesign> design_matrix_detection(const std::vector<std::unique_ptr<DynModel>>& models,
                                                const Spec& spec, const Bounds& b, const ContactSpec& c);
std::string detection_text(const DetectionDesign& d);
std::string detection_json(const DetectionDesign& d);  // a JSON object

// A contact spec file (JSON) for `robot`: {"coulomb": [...], "viscous": [...], "payload_torque":
// [...], "model_error": e, "disturbance_rate": [...], "encoder_step": [...],
// "noise_amplitude": [...], optional "margin", "collision_factor", "debounce_samples",
// "excess_factor", "latency_target_s", "momentum_gain", "initial_disturbance"}. An error names the field.
Result<ContactSpec> parse_contact_spec(const std::string& json_text, const std::string& origin, const Robot& robot);

// The report section (text) and the JSON object of a set of thresholds.
std::string contact_text(const ContactThresholds& t);
std::string contact_json(const ContactThresholds& t);  // a JSON object

}  // namespace nldo_design
