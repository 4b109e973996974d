// The PHANToM Omni study of section 6 (Tables 6 and 7) in simulation, as a reusable function,
// plus the command-line parser of nldo_phantom_study (kept here so that tests can call it).
//
// Include nldo/fixed.hpp before this header (it does so itself, first): the controller can run
// in double, float or the fixed-point Q format below.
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

#include "nldo/fixed.hpp"  // before any Eigen code instantiates with Q
#include "nldo/nldo.hpp"
#include "nldo_fw/control_loop.hpp"
#include "nldo_hal/sim_backend.hpp"

#include <algorithm>
#include <cinttypes>
#include <cmath>
#include <cstdint>
#include <memory>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <limits>
#include <random>
#include <string>
#include <type_traits>
#include <vector>

#include "nldo_sim/friction.hpp"
#include "nldo_sim/study_io.hpp"

namespace nldo::sim::phantom {

inline constexpr double kPi = 3.14159265358979323846;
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
enum class ScalarKind : std::uint8_t { kDouble, kFloat, kFixed };

inline const char* case_name(PhantomCase c) {
  switch (c) {
    case PhantomCase::kNone: return "none";
    case PhantomCase::kLiuPeng: return "liu-peng";
    case PhantomCase::kKatsura: return "katsura";
    case PhantomCase::kNldo: return "nldo";
  }
  return "unknown";
}

inline const char* scalar_name(ScalarKind s) {
  switch (s) {
    case ScalarKind::kDouble: return "double";
    case ScalarKind::kFloat: return "float";
    case ScalarKind::kFixed: return "fixed";
  }
  return "unknown";
}

// The paper's Tables 6 and 7, indexed by PhantomCase (NaN where the paper has no value).
struct PaperTables {
  static constexpr double kNa = std::numeric_limits<double>::quiet_NaN();
  static constexpr double kPosition[4][2] = {{2.02e-2, 1.23e-1}, {1.19e-2, 7.69e-2}, {kNa, kNa}, {9.98e-3, 3.31e-2}};
  static constexpr double kDisturbance[4][2] = {{kNa, kNa}, {9.85e-3, 1.42e-2}, {1.44e-2, 2.02e-2}, {5.52e-3, 1.00e-2}};
};

// Omni joint friction (see the header comment).
inline FrictionModel<2> omni_friction() {
  FrictionModel<2> f;
  f.joint[0] = {2e-3, 2.5e-3, 5e-4, 0.05};
  f.joint[1] = {2e-3, 2.5e-3, 5e-4, 0.05};
  return f;
}

// Table 5 with each alpha_i uniform in [c_i - u_i, c_i + u_i], fixed seed.
inline model::PhantomParams perturbed_parameters(std::uint64_t seed) {
  model::PhantomParams p = model::phantom_table5_central();
  const model::PhantomParams u = model::phantom_table5_uncertainty();
  std::mt19937_64 rng(seed);
  for (int i = 0; i < 8; ++i) {
    const double r = static_cast<double>(rng() >> 11) * 0x1.0p-53;  // [0, 1)
    p.alpha[i] += (2.0 * r - 1.0) * u.alpha[i];
  }
  return p;
}

// Constant diagonal inertia of Liu & Peng and Katsura: diag M(q = 0) of the central model.
inline Vec<double, 2> nominal_diagonal_inertia() {
  const model::PhantomParams p = model::phantom_table5_central();
  return Vec<double, 2>(p.alpha[0] + p.alpha[1] + p.alpha[4], p.alpha[5]);
}

struct SineReference {
  double amplitude[2] = {0.6, 0.5};   // rad (joints 1 and 3)
  double frequency[2] = {0.2, 0.25};  // Hz
  double offset[2] = {0.0, 0.0};      // rad
  control::Reference<double, 2> at(double t) const {
    control::Reference<double, 2> r;
    for (int i = 0; i < 2; ++i) {
      const double w = 2.0 * kPi * frequency[i];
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

struct SampleLog {
  double t;
  double q[2], q_ref[2], tau_d[2], tau_hat[2], u[2];
};

struct PhantomResult {
  PhantomCase study_case = PhantomCase::kNldo;
  ScalarKind scalar = ScalarKind::kDouble;
  std::vector<SampleLog> log;
  std::size_t samples = 0;
  Vec<double, 2> rms_position = Vec<double, 2>::Zero();     // Table 6
  Vec<double, 2> rms_disturbance = Vec<double, 2>::Zero();  // Table 7: RMS(tau_d - tau_d^)
  Vec<double, 2> rms_tau_d = Vec<double, 2>::Zero();        // RMS(tau_d): the size of what is tracked
  Vec<double, 2> max_abs_u = Vec<double, 2>::Zero();
  double dt_lambda_max = 0.0;  // max over the run of dt lambda_max(Y M^-1) (0 for kNone)
  double min_plant_m11 = 0.0;
  bool stable = true;
  double diverged_at_s = 0.0;
  std::string message;
  std::uint64_t digest = 0;
  std::uint32_t faulted_steps = 0;
  std::uint32_t fixed_saturations = 0;  // Q counters over the run (0 for double/float)
  std::uint32_t fixed_divisions_by_zero = 0;
  double stuck_fraction[2] = {0, 0};
  std::uint64_t releases = 0, fallback_solves = 0;
  model::PhantomParams plant_parameters{};
};


// Largest real part of the eigenvalues of the 2x2 matrix a (all our Y M^-1 are diagonal, but
// this does not assume it).
inline double lambda_max_2x2(const SquareMat<double, 2>& a) {
  const double tr = a.trace(), det = a.determinant();
  const double disc = 0.25 * tr * tr - det;
  return disc >= 0.0 ? 0.5 * tr + std::sqrt(disc) : 0.5 * tr;
}

inline std::string validate(const PhantomOptions& o) {
  if (!(o.period_s > 0.0) || !(o.period_s <= 0.1)) return "sample period must be in (0, 0.1] s";
  if (o.substeps < 10 || o.substeps > 100000) return "plant substeps must be in [10, 100000]";
  if (!(o.duration_s > 0.0) || !(o.duration_s <= 1e4)) return "duration must be in (0, 1e4] s";
  if (!(o.y > 0.0) || !std::isfinite(o.y)) return "y must be finite and > 0";
  if (!(o.liu_peng_k > 0.0) || !std::isfinite(o.liu_peng_k)) return "Liu & Peng gain must be finite and > 0";
  if (!(o.katsura_g > 0.0) || !std::isfinite(o.katsura_g)) return "Katsura g_reac must be finite and > 0";
  if (!(o.payload_mass_kg >= 0.0) || !(o.payload_mass_kg <= 1.0)) return "payload mass must be in [0, 1] kg";
  if (!(o.kp > 0.0) || !(o.kd > 0.0) || !std::isfinite(o.kp) || !std::isfinite(o.kd)) return "Kp and Kd must be finite and > 0";
  for (int i = 0; i < 2; ++i)
    if (!std::isfinite(o.reference.amplitude[i]) || !std::isfinite(o.reference.frequency[i]) ||
        !std::isfinite(o.reference.offset[i]) || !(o.reference.frequency[i] >= 0.0))
      return "reference amplitudes, offsets and frequencies must be finite (frequencies >= 0)";
  return "";
}

namespace detail {

inline std::string at_time(const std::string& what, double t) {
  char buf[64];
  std::snprintf(buf, sizeof buf, " at t = %.3f s", t);
  return what + buf;
}

template <class Scalar>
Vec<Scalar, 2> to_scalar(const Vec<double, 2>& v) {
  return Vec<Scalar, 2>(from_double<Scalar>(v(0)), from_double<Scalar>(v(1)));
}
template <class Scalar>
Vec<double, 2> to_dbl(const Vec<Scalar, 2>& v) {
  return Vec<double, 2>(to_double(v(0)), to_double(v(1)));
}

inline PhantomResult failed(const PhantomOptions& o, const std::string& msg) {
  PhantomResult r;
  r.study_case = o.study_case;
  r.scalar = o.scalar;
  r.stable = false;
  r.message = msg;
  return r;
}

// The study's plant behind the SimBackend plant interface (nldo_hal/sim_backend.hpp):
// StickSlipPlant with the study's substeps and payload (73). It remembers the interval it last
// advanced (start state, applied torque, friction at the start, payload), from which the study
// computes the true disturbance of that interval.
class StudyPlant {
 public:
  static constexpr int kDof = 2;
  using V2 = Vec<double, 2>;
  using Plant = StickSlipPlant<model::Phantom<double>>;
  struct Interval {
    V2 q = V2::Zero(), qd = V2::Zero(), u = V2::Zero(), friction = V2::Zero(), tau_ext = V2::Zero();
  };

  StudyPlant(const model::Phantom<double>& m, const FrictionModel<2>& f, double m_g_l1, int substeps)
      : plant_(m, f), m_g_l1_(m_g_l1), substeps_(substeps) {}

  const Plant::State& state() const { return plant_.state(); }
  V2 external(const V2& q) const { return V2(0.0, m_g_l1_ * std::sin(q(1))); }
  void advance(const V2& tau, double period_s) {
    last_.q = plant_.state().q;
    last_.qd = plant_.state().qd;
    last_.u = tau;
    last_.tau_ext = external(last_.q);
    plant_.advance(tau, period_s, substeps_, [this](const V2& q) { return external(q); });
    last_.friction = plant_.interval_start_friction();
  }
  const Interval& last_interval() const { return last_; }
  const Plant::Stats& stats() const { return plant_.stats(); }

 private:
  Plant plant_;
  double m_g_l1_;
  int substeps_;
  Interval last_{};
};

// Closed loop: THE firmware control loop (nldo_fw/control_loop.hpp) over the simulation
// backend: per cycle k the backend's read advances the plant from t_{k-1} to t_k under the held
// torque and samples it exactly, then ControlLoop validates the sample, steps `ctl` (in Scalar)
// and writes the torque. Row k of the log is completed in cycle k + 1, once interval k is
// integrated. `y_minv(q)` returns Y M^-1(q) in double for the sampled-data limit.
template <class Scalar, class Controller, class YMinv>
PhantomResult run_loop(Controller& ctl, const typename Controller::Config& cfg, const PhantomOptions& o, YMinv&& y_minv) {
  using V2 = Vec<double, 2>;
  using Backend = hal::SimBackend<StudyPlant, Scalar>;
  using Loop = fw::ControlLoop<Backend, Controller, 16>;
  PhantomResult res;
  res.study_case = o.study_case;
  res.scalar = o.scalar;
  res.plant_parameters = o.perturb_parameters ? perturbed_parameters(o.seed) : model::phantom_table5_central();
  const model::Phantom<double> plant_model(res.plant_parameters);
  const model::Phantom<double> ctl_model_d;  // central values, for the true tau_d
  model::Phantom<double>::Data pd{}, cd{};
  model::DynamicsTerms<double, 2> pt{}, ct{};
  const double m_g_l1 = (o.payload_sign_printed ? 1.0 : -1.0) * o.payload_mass_kg * kGravity * res.plant_parameters.l1;
  StudyPlant plant(plant_model, o.friction ? omni_friction() : FrictionModel<2>{}, m_g_l1, o.substeps);
  hal::SimBackendConfig backend_config;
  backend_config.period_s = o.period_s;
  Backend backend(plant, backend_config);
  auto loop = std::make_unique<Loop>(backend, ctl);
  if (loop->configure(typename Loop::Config{}, cfg) != fw::LoopError::kNone) {
    return loop->controller_config_error() != observer::ConfigError::kNone
               ? failed(o, std::string("controller configuration rejected: ") + observer::to_string(loop->controller_config_error()))
               : failed(o, std::string("simulation backend rejected the configuration: ") + hal::to_string(loop->backend_config_status()));
  }
  loop->request_enable();  // acted on in cycle 0, which already steps the controller

  const double dt = o.period_s;
  const long n = std::lround(o.duration_s / dt);
  if (o.keep_log) res.log.reserve(static_cast<std::size_t>(n + 1));
  V2 sum_e = V2::Zero(), sum_d = V2::Zero(), sum_t = V2::Zero();
  long n_rms = 0;
  Fnv1a64 digest;
  res.min_plant_m11 = std::numeric_limits<double>::infinity();
  const long progress_every = n >= 10 ? n / 10 : 1;
  fixed::reset_counters();

  SampleLog row{};  // row k - 1, waiting for its interval
  bool row_pending = false;
  // Completes the pending row from the interval the plant just integrated: the true
  // disturbance relative to the controller's model at the start of the interval.
  auto complete_row = [&]() {
    const StudyPlant::Interval& iv = plant.last_interval();
    model::compute_terms(plant_model, pd, iv.q, iv.qd, pt);
    model::compute_terms(ctl_model_d, cd, iv.q, iv.qd, ct);
    const V2 qdd = pt.mass.diagonal().cwiseInverse().cwiseProduct(iv.u + iv.friction + iv.tau_ext - pt.nonlinear);  // M diagonal
    const V2 tau_d = ct.mass * qdd + ct.nonlinear - iv.u;
    res.min_plant_m11 = std::min(res.min_plant_m11, pt.mass(0, 0));
    for (int i = 0; i < 2; ++i) row.tau_d[i] = tau_d(i);
    digest.add(row.t);
    for (const double* a : {row.q, row.q_ref, row.tau_d, row.tau_hat, row.u})
      for (int i = 0; i < 2; ++i) digest.add(a[i]);
    if (o.keep_log) res.log.push_back(row);
    ++res.samples;
    for (int i = 0; i < 2; ++i) {
      sum_e(i) += (row.q_ref[i] - row.q[i]) * (row.q_ref[i] - row.q[i]);
      sum_d(i) += (tau_d(i) - row.tau_hat[i]) * (tau_d(i) - row.tau_hat[i]);
      sum_t(i) += tau_d(i) * tau_d(i);
    }
    ++n_rms;
    row_pending = false;
  };
  // After an interval: the arm must stay in the workspace where the model holds.
  auto plant_left_workspace = [&](double t) {
    const auto& ns = plant.state();
    const bool finite = std::isfinite(ns.q(0)) && std::isfinite(ns.q(1)) && std::isfinite(ns.qd(0)) && std::isfinite(ns.qd(1));
    model::compute_terms(plant_model, pd, ns.q, ns.qd, pt);
    if (finite && std::fabs(ns.q(0)) <= o.q_bound && std::fabs(ns.q(1)) <= o.q_bound && pt.mass(0, 0) > 0.0) return false;
    res.stable = false;
    res.diverged_at_s = t;
    char buf[200];
    std::snprintf(buf, sizeof buf, "diverged: the arm left the workspace (|q| > %.3g, M11 <= 0 or non-finite; q3 = %.3f rad)",
                  o.q_bound, ns.q(1));
    res.message = at_time(buf, t);
    return true;
  };

  for (long k = 0; k <= n; ++k) {
    const double t = static_cast<double>(k) * dt;
    const control::Reference<double, 2> ref = o.reference.at(t);
    control::Reference<Scalar, 2> rs;
    rs.q = to_scalar<Scalar>(ref.q);
    rs.qd = to_scalar<Scalar>(ref.qd);
    rs.qdd = to_scalar<Scalar>(ref.qdd);
    const auto r = loop->cycle(rs);
    typename Loop::Record telemetry_record;
    while (loop->telemetry().pop(telemetry_record)) {
    }
    if (row_pending) {
      complete_row();
      if (plant_left_workspace(t)) break;
    }
    if (r.state != fw::LoopState::kRunning) {
      std::string what = std::string("control loop fault (") + fw::to_string(r.error);
      if (r.error == fw::LoopError::kControllerFault) what += std::string(": ") + to_string(r.step_error);
      res.stable = false;
      res.diverged_at_s = t;
      res.message = at_time(what + ")", t);
      break;
    }
    const V2 u = to_dbl(r.torque), tau_hat = to_dbl(r.tau_hat);
    if (!(std::fabs(tau_hat(0)) <= o.tau_hat_bound) || !(std::fabs(tau_hat(1)) <= o.tau_hat_bound)) {
      res.stable = false;
      res.diverged_at_s = t;
      res.message = at_time("diverged: |tau_d^| exceeded " + std::to_string(o.tau_hat_bound) + " N.m", t);
      break;
    }
    const auto& s = plant.state();
    if (o.study_case != PhantomCase::kNone)
      res.dt_lambda_max = std::max(res.dt_lambda_max, dt * lambda_max_2x2(y_minv(s.q)));
    row = SampleLog{};
    row.t = t;
    for (int i = 0; i < 2; ++i) {
      row.q[i] = s.q(i);
      row.q_ref[i] = ref.q(i);
      row.tau_hat[i] = tau_hat(i);
      row.u[i] = u(i);
    }
    row_pending = true;
    res.max_abs_u = res.max_abs_u.cwiseMax(u.cwiseAbs());
    if (o.progress && (k % progress_every == 0 || k == n)) o.progress(static_cast<double>(k) / static_cast<double>(n > 0 ? n : 1));
  }
  if (row_pending) {  // the last sample's interval: the plant runs on under the held torque
    plant.advance(backend.applied_torque(), dt);
    complete_row();
    plant_left_workspace(static_cast<double>(n + 1) * dt);
  }

  res.digest = digest.value();
  res.faulted_steps = ctl.counters().faulted_steps;
  res.fixed_saturations = fixed::counters().saturations;
  res.fixed_divisions_by_zero = fixed::counters().divisions_by_zero;
  const auto& st = plant.stats();
  for (int i = 0; i < 2; ++i)
    res.stuck_fraction[i] = st.substeps ? static_cast<double>(st.stuck_substeps[i]) / static_cast<double>(st.substeps) : 0.0;
  res.releases = st.releases;
  res.fallback_solves = st.fallback_solves;
  if (res.stable && n_rms > 0) {
    res.rms_position = (sum_e / static_cast<double>(n_rms)).cwiseSqrt();
    res.rms_disturbance = (sum_d / static_cast<double>(n_rms)).cwiseSqrt();
    res.rms_tau_d = (sum_t / static_cast<double>(n_rms)).cwiseSqrt();
  }
  return res;
}

template <class Scalar>
PhantomResult run_in(const PhantomOptions& o) {
  using Model = model::Phantom<Scalar>;
  using Diag = model::ConstantInertia<Scalar, 2, Model>;
  using DiagNoN = model::ConstantInertia<Scalar, 2>;
  const Model ctl_model;  // Table 5 central values
  const model::Phantom<double> ctl_model_d;
  const Vec<double, 2> m_nominal = nominal_diagonal_inertia();

  auto base_config = [&](auto& cfg) {
    cfg.gains.kp = to_scalar<Scalar>(Vec<double, 2>::Constant(o.kp));
    cfg.gains.kv = to_scalar<Scalar>(Vec<double, 2>::Constant(o.kd));
    cfg.observer.period_s = o.period_s;
  };
  // Y M^-1 in double for the sampled-data limit (constant for the diagonal-inertia observers).
  auto constant_l = [&](const SquareMat<double, 2>& y) {
    const SquareMat<double, 2> l = y * SquareMat<double, 2>(m_nominal.cwiseInverse().asDiagonal());
    return [l](const Vec<double, 2>&) { return l; };
  };

  switch (o.study_case) {
    case PhantomCase::kNone:
    case PhantomCase::kNldo: {
      using Ctl = control::JointController<Model>;
      Ctl ctl(ctl_model);
      typename Ctl::Config cfg;
      base_config(cfg);
      cfg.compensation = o.study_case == PhantomCase::kNone ? control::Compensation::kNone
                                                            : control::Compensation::kSharedModel;
      cfg.observer.y = observer::scalar_gain<2>(o.y);
      const SquareMat<double, 2> y = cfg.observer.y;
      auto y_minv = [&](const Vec<double, 2>& q) {
        model::Phantom<double>::Data d{};
        model::DynamicsTerms<double, 2> t{};
        model::compute_terms(ctl_model_d, d, q, Vec<double, 2>::Zero(), t);
        return SquareMat<double, 2>(y * t.mass.inverse());
      };
      return run_loop<Scalar>(ctl, cfg, o, y_minv);
    }
    case PhantomCase::kLiuPeng:
    case PhantomCase::kKatsura: {
      // Liu & Peng: Y = k M^ (L = k I); Katsura: Y = g J_n (L = g I), J_n = M^.
      const SquareMat<double, 2> y = o.study_case == PhantomCase::kLiuPeng
                                         ? observer::katsura_gain<2>(m_nominal, o.liu_peng_k)
                                         : observer::katsura_gain<2>(m_nominal, o.katsura_g);
      // The same run with either observer model (N^ = 0 or the model's N^).
      auto run_with = [&](const auto& obs_model) {
        using ObsModel = std::decay_t<decltype(obs_model)>;
        using Ctl = control::JointController<Model, ObsModel>;
        Ctl ctl(ctl_model, &obs_model);
        typename Ctl::Config cfg;
        base_config(cfg);
        cfg.compensation = control::Compensation::kSeparateModel;
        cfg.observer.y = y;
        return run_loop<Scalar>(ctl, cfg, o, constant_l(y));
      };
      if (o.study_case == PhantomCase::kKatsura && o.katsura_nhat_zero) return run_with(DiagNoN(m_nominal));
      return run_with(Diag(m_nominal, ctl_model));
    }
  }
  return failed(o, "unknown case");
}

}  // namespace detail

// Runs one case in the scalar of o.scalar. Invalid options give an unstable result with the
// reason in `message`.
inline PhantomResult run_phantom_study(const PhantomOptions& o) {
  const std::string invalid = validate(o);
  if (!invalid.empty()) return detail::failed(o, "invalid options: " + invalid);
  switch (o.scalar) {
    case ScalarKind::kDouble: return detail::run_in<double>(o);
    case ScalarKind::kFloat: return detail::run_in<float>(o);
    case ScalarKind::kFixed: return detail::run_in<Fixed>(o);
  }
  return detail::failed(o, "unknown scalar");
}

// Agreement of a float / fixed run with the double run of the same case (closed loop: each
// scalar drives its own plant, so this includes the trajectories' divergence).
struct Agreement {
  double max_tau_hat_diff = 0.0;            // max_k max_i |tau_d^ - tau_d^_double|, N.m
  double max_u_diff = 0.0;                  // same for u
  Vec<double, 2> rms_position_rel = Vec<double, 2>::Zero();    // |RMS - RMS_double| / RMS_double
  Vec<double, 2> rms_disturbance_rel = Vec<double, 2>::Zero();
};

inline Agreement agreement(const PhantomResult& r, const PhantomResult& ref) {
  Agreement a;
  const std::size_t n = std::min(r.log.size(), ref.log.size());
  for (std::size_t k = 0; k < n; ++k)
    for (int i = 0; i < 2; ++i) {
      a.max_tau_hat_diff = std::max(a.max_tau_hat_diff, std::fabs(r.log[k].tau_hat[i] - ref.log[k].tau_hat[i]));
      a.max_u_diff = std::max(a.max_u_diff, std::fabs(r.log[k].u[i] - ref.log[k].u[i]));
    }
  for (int i = 0; i < 2; ++i) {
    a.rms_position_rel(i) = std::fabs(r.rms_position(i) - ref.rms_position(i)) / ref.rms_position(i);
    a.rms_disturbance_rel(i) = std::fabs(r.rms_disturbance(i) - ref.rms_disturbance(i)) / ref.rms_disturbance(i);
  }
  return a;
}

// ---------------------------------------------------------------------------------------------
// Command line of nldo_phantom_study.

struct CliOptions {
  std::vector<PhantomCase> cases{PhantomCase::kNone, PhantomCase::kLiuPeng, PhantomCase::kKatsura, PhantomCase::kNldo};
  std::vector<ScalarKind> scalars{ScalarKind::kDouble, ScalarKind::kFloat, ScalarKind::kFixed};
  std::string out_dir = "out/phantom";
  PhantomOptions study{};
  bool help = false;
};

struct CliParse {
  bool ok = true;
  std::string error;
  CliOptions options;
};

inline const char* cli_usage() {
  return "usage: nldo_phantom_study [options]\n"
         "The PHANToM Omni study of section 6 in simulation (joints 1 and 3, joint 2 locked;\n"
         "computed torque Kp = 1.4I, Kd = 0.5I at 1 kHz; plant RK4 at 10 kHz with stick-slip joint\n"
         "friction and the payload (73)). Prints Tables 6 and 7 next to the paper's values and the\n"
         "float / fixed-point agreement with double; writes DIR/<case>.csv (double),\n"
         "DIR/<case>-<scalar>.csv (float, fixed) and DIR/summary.json.\n"
         "\n"
         "  --case none|liu-peng|katsura|nldo|all   case(s) to run (default all)\n"
         "  --scalar double|float|fixed|all  scalar(s) of the controller (default all; double is\n"
         "                                  always run: it is the reference)\n"
         "  --out DIR                       output directory (default out/phantom)\n"
         "  --duration S                    T in s; RMS over 0..T (default 20)\n"
         "  --perturb-parameters            plant alpha_i uniform in the Table 5 ranges (seeded)\n"
         "  --seed N                        seed of --perturb-parameters (default 2024)\n"
         "  --payload-mass KG               metal cube mass in kg, 0 = none (default 0.05)\n"
         "  --payload-sign physical|printed tau_ext3 = -m g l1 s3 (default: adds to the arm's gravity)\n"
         "                                  or +m g l1 s3 as printed in (73) (destabilising)\n"
         "  --no-friction                   no joint friction in the plant\n"
         "  --y Y                           proposed observer Y = Y*I (default 0.02)\n"
         "  --liu-peng-gain K               Liu & Peng L = K*I (default 1)\n"
         "  --katsura-g G                   Katsura g_reac (default 100; K_tn = 1)\n"
         "  --katsura-nhat model|zero       N^ of the Katsura observer (default model; zero double\n"
         "                                  counts N^ with the CTC, see phantom_study.hpp)\n"
         "  --period-us US                  controller sample period in us (default 1000)\n"
         "  --substeps N                    plant RK4 substeps per sample, >= 10 (default 10)\n"
         "  --help                          this text\n"
         "Exit status: 0 ok, 2 bad option, 3 a case was unstable, 4 output could not be written.\n";
}

namespace detail {

using cli::parse_double;

}  // namespace detail

inline CliParse parse_cli(int argc, const char* const* argv) {
  CliParse r;
  auto fail = [&](const std::string& msg) {
    r.ok = false;
    r.error = msg;
    return r;
  };
  PhantomOptions& s = r.options.study;
  for (int i = 1; i < argc; ++i) {
    cli::Option opt = cli::split_option(argv[i]);
    const std::string& arg = opt.name;
    const std::string& value = opt.value;
    const bool has_value = opt.has_value;
    if (arg == "--help" || arg == "-h") {
      r.options.help = true;
      continue;
    }
    if (arg == "--perturb-parameters" || arg == "--no-friction") {
      if (has_value) return fail("option " + arg + " takes no value");
      if (arg == "--perturb-parameters") s.perturb_parameters = true;
      else s.friction = false;
      continue;
    }
    static const char* const kWithValue[] = {"--case", "--scalar", "--out", "--duration", "--seed",
                                             "--payload-mass", "--y", "--liu-peng-gain", "--katsura-g",
                                             "--katsura-nhat", "--period-us", "--substeps", "--payload-sign"};
    bool known = false;
    for (const char* k : kWithValue) known = known || arg == k;
    if (!known) return fail("unknown option '" + arg + "'");
    if (!cli::take_value(opt, i, argc, argv)) return fail("option " + arg + " needs a value");
    double d = 0.0;
    if (arg == "--case") {
      if (value == "all") r.options.cases = {PhantomCase::kNone, PhantomCase::kLiuPeng, PhantomCase::kKatsura, PhantomCase::kNldo};
      else if (value == "none") r.options.cases = {PhantomCase::kNone};
      else if (value == "liu-peng") r.options.cases = {PhantomCase::kLiuPeng};
      else if (value == "katsura") r.options.cases = {PhantomCase::kKatsura};
      else if (value == "nldo") r.options.cases = {PhantomCase::kNldo};
      else return fail("--case must be none, liu-peng, katsura, nldo or all (got '" + value + "')");
    } else if (arg == "--scalar") {
      if (value == "all") r.options.scalars = {ScalarKind::kDouble, ScalarKind::kFloat, ScalarKind::kFixed};
      else if (value == "double") r.options.scalars = {ScalarKind::kDouble};
      else if (value == "float") r.options.scalars = {ScalarKind::kDouble, ScalarKind::kFloat};
      else if (value == "fixed") r.options.scalars = {ScalarKind::kDouble, ScalarKind::kFixed};
      else return fail("--scalar must be double, float, fixed or all (got '" + value + "')");
    } else if (arg == "--out") {
      if (value.empty()) return fail("--out needs a directory");
      r.options.out_dir = value;
    } else if (arg == "--duration") {
      if (!detail::parse_double(value, d) || !(d > 0.0) || d > 1e4) return fail("--duration must be in (0, 10000] s");
      s.duration_s = d;
    } else if (arg == "--seed") {
      if (!detail::parse_double(value, d) || d < 0 || d != std::floor(d) || d > 9.0e15)
        return fail("--seed must be a non-negative integer");
      s.seed = static_cast<std::uint64_t>(d);
    } else if (arg == "--payload-mass") {
      if (!detail::parse_double(value, d) || !(d >= 0.0) || d > 1.0) return fail("--payload-mass must be in [0, 1] kg");
      s.payload_mass_kg = d;
    } else if (arg == "--y") {
      if (!detail::parse_double(value, d) || !(d > 0.0)) return fail("--y must be a number > 0");
      s.y = d;
    } else if (arg == "--liu-peng-gain") {
      if (!detail::parse_double(value, d) || !(d > 0.0)) return fail("--liu-peng-gain must be a number > 0");
      s.liu_peng_k = d;
    } else if (arg == "--katsura-g") {
      if (!detail::parse_double(value, d) || !(d > 0.0)) return fail("--katsura-g must be a number > 0");
      s.katsura_g = d;
    } else if (arg == "--payload-sign") {
      if (value == "physical") s.payload_sign_printed = false;
      else if (value == "printed") s.payload_sign_printed = true;
      else return fail("--payload-sign must be physical or printed (got '" + value + "')");
    } else if (arg == "--katsura-nhat") {
      if (value == "model") s.katsura_nhat_zero = false;
      else if (value == "zero") s.katsura_nhat_zero = true;
      else return fail("--katsura-nhat must be model or zero (got '" + value + "')");
    } else if (arg == "--period-us") {
      if (!detail::parse_double(value, d) || !(d > 0.0) || d > 1e5) return fail("--period-us must be a number in (0, 100000]");
      s.period_s = d * 1e-6;
    } else if (arg == "--substeps") {
      if (!detail::parse_double(value, d) || d != std::floor(d) || d < 10 || d > 100000)
        return fail("--substeps must be an integer in [10, 100000]");
      s.substeps = static_cast<int>(d);
    }
  }
  return r;
}

}  // namespace nldo::sim::phantom
