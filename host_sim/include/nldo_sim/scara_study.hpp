// The SCARA pick-and-place study of section 5 as a reusable function, plus the command-line
// parser of nldo_scara_study (kept here so that tests can call it directly).
//
// Loop per sample k (period dt, default 1 ms), run by the firmware's ControlLoop over the
// simulation backend (the same loop code as on a joint controller): measure (optional encoder
// quantisation and seeded Gaussian noise) -> validity checks -> JointController::step (computed
// torque (62), Kp = 2I, Kv = 1.5I, u = tau_ctc - tau_d^, torque limits) -> write; the plant
// (StickSlipPlant: RK4, `substeps` >= 10 per sample, ZOH torque, coupled stick-slip friction
// (63), payload (64)) advances one period under the held torque.
// Logged per sample: t, q (true), q_ref, tau_d (true: friction + J^T F as in (64), at the plant
// state at t_k under the torque applied from t_k; for a stuck joint the friction is its holding
// torque), tau_d^, u. RMS over 0 <= t <= T (errata) of q_ref - q (Table 3) and tau_d - tau_d^
// (Table 4).
//
// Cases: kNone (CTC alone); kLiuPeng (kSeparateModel, M^ = diag(95.8 / K), N^ of the SCARA,
// Y = y I, so L = Y M^-1 = (y / 95.8) K, = K at the paper's y); kNldo (kSharedModel, M^ = M of
// the controller's SCARA model, Y = y I).
//
// Scalars: the controller and observer run in `Scalar` (double, float or the fixed-point
// StudyFixed = Q16.16); the plant, the friction, the reference generator and the log stay in
// double. The measurement is converted to Scalar (round to nearest) at the controller input and
// the torque command back to double (exact for Q, exact for float) at the plant input, as on
// the target. The Q arithmetic counters are reset at the start of the loop and read at the end
// (a saturation inside a step also makes the controller fault, which stops the run).
//
// Divergence: the run stops at the first sample where q or tau_d^ is non-finite or beyond its
// bound, the controller reports a fault, or the plant state becomes non-finite; the result
// carries the verdict, the time and a message, and no RMS values.
#pragma once

#include <algorithm>
#include <cinttypes>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <limits>
#include <memory>
#include <random>
#include <string>
#include <type_traits>
#include <vector>

#include "nldo/fixed.hpp"  // before nldo.hpp: Q must meet Eigen through q_eigen.hpp
#include "nldo/nldo.hpp"
#include "nldo_fw/control_loop.hpp"
#include "nldo_hal/sim_backend.hpp"
#include "nldo_sim/friction.hpp"
#include "nldo_sim/payload.hpp"
#include "nldo_sim/pick_and_place.hpp"
#include "nldo_sim/study_io.hpp"

namespace nldo::sim {

enum class StudyCase : std::uint8_t { kNone, kLiuPeng, kNldo };

inline const char* case_name(StudyCase c) {
  switch (c) {
    case StudyCase::kNone: return "none";
    case StudyCase::kLiuPeng: return "liu-peng";
    case StudyCase::kNldo: return "nldo";
  }
  return "unknown";
}

inline constexpr double kStudyPi = 3.14159265358979323846;

// The fixed-point format of the study: Q16.16 (range +-32768, 1 LSB = 1.53e-5). Chosen because
// the whole manoeuvre runs with zero saturations in it (the largest magnitude in the step is
// Y qd, about 30, against 32768: three decades of headroom; see the test) and its resolution is
// far below the encoder-level errors of the study. Q16.16 is also what the firmware benchmarks.
using StudyFixed = fixed::Q<16>;

enum class ScalarKind : std::uint8_t { kDouble, kFloat, kFixed };

inline const char* scalar_name(ScalarKind s) {
  switch (s) {
    case ScalarKind::kDouble: return "double";
    case ScalarKind::kFloat: return "float";
    case ScalarKind::kFixed: return "q16";
  }
  return "unknown";
}

template <class Scalar>
constexpr ScalarKind scalar_kind() {
  if constexpr (std::is_same_v<Scalar, double>) return ScalarKind::kDouble;
  else if constexpr (std::is_same_v<Scalar, float>) return ScalarKind::kFloat;
  else {
    static_assert(std::is_same_v<Scalar, StudyFixed>, "the study runs in double, float or StudyFixed");
    return ScalarKind::kFixed;
  }
}

// The paper's values (Tables 3 and 4).
struct PaperTables {
  static constexpr double kPosition[3][4] = {{9.11e-2, 2.38e-1, 5.92e-2, 3.29e-1},
                                             {3.70e-2, 3.06e-2, 4.91e-3, 3.51e-2},
                                             {3.39e-2, 2.14e-2, 3.89e-3, 2.87e-2}};
  // Row 0 (no DOB) is not in the paper.
  static constexpr double kDisturbance[3][4] = {{0, 0, 0, 0},
                                                {2.85e-1, 1.61e-1, 9.74e-2, 1.31e-2},
                                                {2.68e-1, 1.08e-1, 9.63e-2, 4.61e-3}};
};

struct StudyOptions {
  StudyCase study_case = StudyCase::kNldo;
  double period_s = 1e-3;       // controller/observer sample period
  int substeps = 10;            // plant RK4 substeps per sample (>= 10: 10 kHz at 1 ms)
  double duration_s = 10.0;     // T of (65); RMS over 0 <= t <= T
  double settle_s = 0.0;        // extra simulated time after T (logged, not in the RMS)
  double y = 95.8;              // Y = y I for both observers
  double payload_n = 2.0;       // weight at the end effector, N
  // Measurement: encoder quantisation (0 = off) of the positions, counts per revolution; the
  // prismatic joint is taken on a screw of `prismatic_lead_m` metres per revolution.
  double quantization_counts = 0.0;
  double prismatic_lead_m = 0.01;
  double noise_std = 0.0;           // Gaussian position noise, rad or m (before quantisation)
  double velocity_noise_std = 0.0;  // Gaussian velocity noise, rad/s or m/s
  std::uint64_t seed = 12345;       // fixed seed: runs are reproducible
  Vec<double, 4> torque_limit = Vec<double, 4>::Constant(std::numeric_limits<double>::infinity());
  // Plant lumped parameters p1..p5 = controller's x model_error(i) (1 = exact model).
  Vec<double, 5> model_error = Vec<double, 5>::Ones();
  bool friction = true;             // false: payload only (for tests)
  double q_bound = 10.0;            // |q| beyond this (rad or m) = diverged
  double tau_hat_bound = 1e4;       // |tau_d^| beyond this (N.m or N) = diverged
  // Sampled-data instability detector. Above the limit dt lambda_max(Y M^-1) < 2 the loop
  // rings at the Nyquist rate (tau_d^ alternating sample to sample); with stick-slip friction
  // the growth is stopped by the friction nonlinearity in a bounded limit cycle (y = 120: about
  // +-13 N.m on joint 4 while the true disturbance is 0.1-0.7 N.m), so |tau_d^| alone need not
  // exceed any bound. The detector takes a_k = |tau^_k - 2 tau^_{k-1} + tau^_{k-2}| / 4 per
  // joint (the amplitude of a (-1)^k component; 0 for anything slower), its RMS over a sliding
  // window, and declares instability when that exceeds `ringing_bound` (0 disables).
  double ringing_bound = 0.5;       // N.m or N
  double ringing_window_s = 0.1;
  bool keep_log = true;
  std::function<void(double)> progress;  // called with the fraction done (host only)
};

struct SampleLog {
  double t;
  double q[4], q_ref[4], tau_d[4], tau_hat[4], u[4];
  double q_meas[4], qd_meas[4];  // what the controller was given (after noise/quantisation)
};

struct StudyResult {
  StudyCase study_case = StudyCase::kNldo;
  ScalarKind scalar = ScalarKind::kDouble;
  std::vector<SampleLog> log;
  std::size_t samples = 0;
  Vec<double, 4> rms_position = Vec<double, 4>::Zero();
  Vec<double, 4> rms_disturbance = Vec<double, 4>::Zero();
  Vec<double, 4> max_abs_u = Vec<double, 4>::Zero();
  Vec<double, 4> max_ringing = Vec<double, 4>::Zero();  // max windowed Nyquist-rate RMS of tau_d^
  bool stable = true;
  double diverged_at_s = 0.0;
  std::string message;  // empty when stable
  std::uint64_t digest = 0;
  std::uint32_t limited_steps = 0;
  std::uint32_t faulted_steps = 0;
  double stuck_fraction[4] = {0, 0, 0, 0};  // fraction of plant substeps each joint was stuck
  std::uint64_t releases = 0, reversals = 0, fallback_solves = 0;
  // Q arithmetic events during the loop (always 0 for double and float) and the controller's
  // count of steps that saturated (each is also a fault).
  std::uint32_t saturations = 0, divisions_by_zero = 0, domain_errors = 0, saturated_steps = 0;
};


// The SCARA of section 5 behind the SimBackend plant interface (nldo_hal/sim_backend.hpp):
// StickSlipPlant (RK4, stick-slip friction (63)) with `substeps` per period and the payload
// (64). The plant of the study, of the Linux application's simulation build and of the loop
// tests. It remembers, for the interval it last advanced, the true disturbance
// tau_d = friction + J^T F at the interval's start (what the study's log and Table 4 compare
// tau_d^ with).
class ScaraPlant {
 public:
  static constexpr int kDof = 4;
  using V4 = Vec<double, 4>;
  using Plant = StickSlipPlant<model::Scara<double>>;

  ScaraPlant(const model::Scara<double>& m, const FrictionModel<4>& f, double payload_n, int substeps)
      : model_(m), plant_(m, f), wrench_(scara_payload_wrench(payload_n)), substeps_(substeps) {}

  const Plant::State& state() const { return plant_.state(); }
  void advance(const V4& tau, double period_s) {
    const V4 payload = payload_torque(model_, plant_.state().q, wrench_);
    plant_.advance(tau, period_s, substeps_, [&](const V4& q) { return payload_torque(model_, q, wrench_); });
    last_disturbance_ = plant_.interval_start_friction() + payload;
  }
  const V4& last_interval_disturbance() const { return last_disturbance_; }
  const Plant::Stats& stats() const { return plant_.stats(); }

 private:
  const model::Scara<double>& model_;
  Plant plant_;
  V4 wrench_;
  int substeps_;
  V4 last_disturbance_ = V4::Zero();
};

namespace detail {

// Box-Muller on mt19937_64 (both fully specified), unlike std::normal_distribution whose
// algorithm is implementation-defined: the same seed gives the same noise everywhere.
class Gaussian {
 public:
  explicit Gaussian(std::uint64_t seed) : rng_(seed) {}
  double next() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    const double u1 = (static_cast<double>(rng_() >> 11) + 1.0) * 0x1.0p-53;  // (0, 1]
    const double u2 = static_cast<double>(rng_() >> 11) * 0x1.0p-53;          // [0, 1)
    const double r = std::sqrt(-2.0 * std::log(u1));
    spare_ = r * std::sin(2.0 * kStudyPi * u2);
    has_spare_ = true;
    return r * std::cos(2.0 * kStudyPi * u2);
  }

 private:
  std::mt19937_64 rng_;
  double spare_ = 0.0;
  bool has_spare_ = false;
};

inline model::ScaraLumped scaled_lumped(const model::ScaraLumped& p, const Vec<double, 5>& s) {
  model::ScaraLumped r = p;
  r.p1 *= s(0);
  r.p2 *= s(1);
  r.p3 *= s(2);
  r.p4 *= s(3);
  r.p5 *= s(4);
  return r;
}

inline std::string format_time(const char* what, double t) {
  char buf[160];
  std::snprintf(buf, sizeof buf, "%s at t = %.3f s", what, t);
  return buf;
}

// The study's sensor: seeded Gaussian noise on q (then qd), then encoder quantisation of q (the
// prismatic joint on a screw of `prismatic_lead_m` per revolution). Keeps what it delivered last
// (the log's q_meas, qd_meas).
class StudyMeasurement {
 public:
  using V4 = Vec<double, 4>;
  explicit StudyMeasurement(const StudyOptions& o)
      : noise_(o.seed), noise_std_(o.noise_std), velocity_noise_std_(o.velocity_noise_std),
        quantize_(o.quantization_counts > 0.0) {
    if (quantize_) {
      const double rev = 2.0 * kStudyPi / o.quantization_counts;
      resolution_ << rev, rev, o.prismatic_lead_m / o.quantization_counts, rev;
    }
  }
  void operator()(V4& q, V4& qd) {
    if (noise_std_ > 0.0)
      for (int i = 0; i < 4; ++i) q(i) += noise_std_ * noise_.next();
    if (velocity_noise_std_ > 0.0)
      for (int i = 0; i < 4; ++i) qd(i) += velocity_noise_std_ * noise_.next();
    if (quantize_)
      for (int i = 0; i < 4; ++i) q(i) = std::round(q(i) / resolution_(i)) * resolution_(i);
    last_q = q;
    last_qd = qd;
  }
  V4 last_q = V4::Zero(), last_qd = V4::Zero();

 private:
  Gaussian noise_;
  double noise_std_, velocity_noise_std_;
  bool quantize_;
  V4 resolution_ = V4::Zero();
};

// The closed loop of the study: THE firmware control loop (nldo_fw/control_loop.hpp) over the
// simulation backend, i.e. per cycle k: backend read (the plant advances from t_{k-1} to t_k
// under the held torque, then is sampled through StudyMeasurement) -> validity checks ->
// JointController::step -> backend write. The study adds only the supervision a simulator
// needs (divergence and ringing detectors) and the log. Row k of the log is completed in cycle
// k + 1, when the plant has integrated interval k and its true disturbance is known.
template <class Controller>
StudyResult run_loop(Controller& ctl, const typename Controller::Config& cfg, const model::Scara<double>& plant_model,
                     const StudyOptions& o) {
  using V4 = Vec<double, 4>;
  using S = typename Controller::Scalar;
  using Backend = hal::SimBackend<ScaraPlant, S, StudyMeasurement>;
  using Loop = fw::ControlLoop<Backend, Controller, 16>;
  StudyResult res;
  res.study_case = o.study_case;
  res.scalar = scalar_kind<S>();
  ScaraPlant plant(plant_model, o.friction ? scara_friction_table2() : FrictionModel<4>{}, o.payload_n, o.substeps);
  hal::SimBackendConfig backend_config;
  backend_config.period_s = o.period_s;
  Backend backend(plant, backend_config, StudyMeasurement(o));
  auto loop = std::make_unique<Loop>(backend, ctl);  // ~3 KiB of telemetry ring: not on the stack
  if (loop->configure(typename Loop::Config{}, cfg) != fw::LoopError::kNone) {
    res.stable = false;
    res.message = loop->controller_config_error() != observer::ConfigError::kNone
                      ? std::string("controller configuration rejected: ") + observer::to_string(loop->controller_config_error())
                      : std::string("simulation backend rejected the configuration: ") + hal::to_string(loop->backend_config_status());
    return res;
  }
  loop->request_enable();  // acted on in cycle 0, which already steps the controller
  const V4 theta_final = (V4() << kStudyPi / 5, kStudyPi / 8, 0.01, kStudyPi / 6).finished();

  const double dt = o.period_s;
  const long n_rms = std::lround(o.duration_s / dt);               // samples 0..n_rms in the RMS
  const long n_total = std::lround((o.duration_s + o.settle_s) / dt);
  if (o.keep_log) res.log.reserve(static_cast<std::size_t>(n_total + 1));
  V4 sum_e = V4::Zero(), sum_d = V4::Zero();
  long n_in_rms = 0;
  Fnv1a64 digest;
  const long progress_every = n_total >= 10 ? n_total / 10 : 1;
  // Nyquist-ringing detector state (see StudyOptions::ringing_bound).
  const long ring_window = std::max(1L, std::lround(o.ringing_window_s / dt));
  std::vector<V4> ring_sq(static_cast<std::size_t>(ring_window), V4::Zero());
  V4 ring_sum = V4::Zero();
  V4 th_prev1 = V4::Zero(), th_prev2 = V4::Zero();
  if constexpr (fixed::is_q_v<S>) fixed::reset_counters();

  SampleLog row{};  // row k - 1, waiting for its interval's disturbance
  bool row_pending = false;
  auto complete_row = [&](long k_row) {
    const V4& tau_d = plant.last_interval_disturbance();
    for (int i = 0; i < 4; ++i) row.tau_d[i] = tau_d(i);
    digest.add(row.t);
    for (const double* a : {row.q, row.q_ref, row.tau_d, row.tau_hat, row.u})
      for (int i = 0; i < 4; ++i) digest.add(a[i]);
    if (o.keep_log) res.log.push_back(row);
    ++res.samples;
    if (k_row <= n_rms) {
      for (int i = 0; i < 4; ++i) {
        sum_e(i) += (row.q_ref[i] - row.q[i]) * (row.q_ref[i] - row.q[i]);
        sum_d(i) += (row.tau_d[i] - row.tau_hat[i]) * (row.tau_d[i] - row.tau_hat[i]);
      }
      ++n_in_rms;
    }
    row_pending = false;
  };
  auto fail = [&](double t, const std::string& message) {
    res.stable = false;
    res.diverged_at_s = t;
    res.message = message;
  };

  for (long k = 0; k <= n_total; ++k) {
    const double t = static_cast<double>(k) * dt;
    const control::Reference<double, 4> ref = pick_and_place<4>(theta_final, o.duration_s, t);
    control::Reference<S, 4> ref_s;
    ref_s.q = ref.q.template cast<S>();
    ref_s.qd = ref.qd.template cast<S>();
    ref_s.qdd = ref.qdd.template cast<S>();
    const auto r = loop->cycle(ref_s);
    typename Loop::Record telemetry_record;
    while (loop->telemetry().pop(telemetry_record)) {
    }
    if (row_pending) complete_row(k - 1);

    const auto& s = plant.state();
    bool plant_bad = false;
    for (int i = 0; i < 4; ++i)
      if (!std::isfinite(s.q(i)) || !std::isfinite(s.qd(i)) || std::fabs(s.q(i)) > o.q_bound) plant_bad = true;
    if (plant_bad) {
      char buf[200];
      std::snprintf(buf, sizeof buf, "diverged: |q| exceeded %.3g (or the state became non-finite) at t = %.3f s",
                    o.q_bound, t);
      fail(t, buf);
      break;
    }
    if (r.state != fw::LoopState::kRunning) {
      std::string what = std::string("control loop fault (") + fw::to_string(r.error);
      if (r.error == fw::LoopError::kControllerFault) what += std::string(": ") + to_string(r.step_error);
      fail(t, format_time((what + ")").c_str(), t));
      break;
    }
    const V4 tau_hat = r.tau_hat.template cast<double>(), u = r.torque.template cast<double>();
    bool bad = false;
    for (int i = 0; i < 4; ++i)
      if (!std::isfinite(tau_hat(i)) || std::fabs(tau_hat(i)) > o.tau_hat_bound) bad = true;
    if (bad) {
      char buf[200];
      std::snprintf(buf, sizeof buf, "diverged: |tau_d^| exceeded %.3g at t = %.3f s", o.tau_hat_bound, t);
      fail(t, buf);
      break;
    }
    if (o.ringing_bound > 0.0 && k >= 2) {
      const V4 a = (tau_hat - 2.0 * th_prev1 + th_prev2).cwiseAbs() / 4.0;
      V4& slot = ring_sq[static_cast<std::size_t>(k % ring_window)];
      ring_sum += a.cwiseAbs2() - slot;
      slot = a.cwiseAbs2();
      res.max_ringing = res.max_ringing.cwiseMax((ring_sum.cwiseMax(0.0) / static_cast<double>(ring_window)).cwiseSqrt());
      for (int i = 0; i < 4 && res.stable; ++i) {
        if (res.max_ringing(i) > o.ringing_bound) {
          char buf[260];
          std::snprintf(buf, sizeof buf,
                        "sampled-data instability: tau_d^ of joint %d oscillates at the Nyquist rate "
                        "(RMS %.3g > %.3g over %.3g s) at t = %.3f s; check dt*lambda_max(Y M^-1) < 2 "
                        "(or the measurement noise)",
                        i + 1, res.max_ringing(i), o.ringing_bound, o.ringing_window_s, t);
          fail(t, buf);
        }
      }
      if (!res.stable) break;
    }
    th_prev2 = th_prev1;
    th_prev1 = tau_hat;

    row = SampleLog{};
    row.t = t;
    for (int i = 0; i < 4; ++i) {
      row.q[i] = s.q(i);
      row.q_ref[i] = ref.q(i);
      row.tau_hat[i] = tau_hat(i);
      row.u[i] = u(i);
      row.q_meas[i] = backend.measurement().last_q(i);
      row.qd_meas[i] = backend.measurement().last_qd(i);
    }
    row_pending = true;
    res.max_abs_u = res.max_abs_u.cwiseMax(u.cwiseAbs());
    if (o.progress && (k % progress_every == 0 || k == n_total))
      o.progress(static_cast<double>(k) / static_cast<double>(n_total > 0 ? n_total : 1));
  }
  if (row_pending) {  // the last sample's interval: the plant runs on under the held torque
    plant.advance(backend.applied_torque(), dt);
    complete_row(n_total);
    const auto& s = plant.state();
    for (int i = 0; i < 4; ++i)
      if (!std::isfinite(s.q(i)) || !std::isfinite(s.qd(i)) || std::fabs(s.q(i)) > o.q_bound) {
        fail(static_cast<double>(n_total + 1) * dt, "diverged: |q| exceeded the bound after the last sample");
        break;
      }
  }

  res.digest = digest.value();
  res.limited_steps = ctl.limiter().limited_steps();
  res.faulted_steps = ctl.counters().faulted_steps;
  res.saturated_steps = ctl.counters().saturated_steps;
  if constexpr (fixed::is_q_v<S>) {
    res.saturations = fixed::counters().saturations;
    res.divisions_by_zero = fixed::counters().divisions_by_zero;
    res.domain_errors = fixed::counters().domain_errors;
  }
  const auto& st = plant.stats();
  for (int i = 0; i < 4; ++i)
    res.stuck_fraction[i] = st.substeps ? static_cast<double>(st.stuck_substeps[i]) / static_cast<double>(st.substeps) : 0.0;
  res.releases = st.releases;
  res.reversals = st.reversals;
  res.fallback_solves = st.fallback_solves;
  if (res.stable && n_in_rms > 0) {
    res.rms_position = (sum_e / static_cast<double>(n_in_rms)).cwiseSqrt();
    res.rms_disturbance = (sum_d / static_cast<double>(n_in_rms)).cwiseSqrt();
  }
  return res;
}

}  // namespace detail

// Liu & Peng's published gain K (section 5) and the y it was derived with (errata).
inline Vec<double, 4> liu_peng_k() { return (Vec<double, 4>() << 11.60, 38.17, 23.95, 159.67).finished(); }
inline constexpr double kLiuPengY = 95.8;

// Returns an empty string if the options are valid, else what is wrong.
inline std::string validate(const StudyOptions& o) {
  if (!(o.period_s > 0.0) || !std::isfinite(o.period_s) || o.period_s > 0.1) return "sample period must be in (0, 0.1] s";
  if (o.substeps < 10 || o.substeps > 100000) return "plant substeps must be in [10, 100000]";
  if (!(o.duration_s > 0.0) || !(o.duration_s <= 1e4)) return "duration must be in (0, 1e4] s";
  if (!(o.settle_s >= 0.0) || !(o.settle_s <= 1e4)) return "settle time must be in [0, 1e4] s";
  if (!(o.y > 0.0) || !std::isfinite(o.y)) return "y must be finite and > 0";
  if (!(o.quantization_counts >= 0.0) || !std::isfinite(o.quantization_counts)) return "quantization counts must be >= 0";
  if (!(o.noise_std >= 0.0) || !std::isfinite(o.noise_std)) return "noise std must be finite and >= 0";
  if (!(o.ringing_bound >= 0.0) || !(o.ringing_window_s > 0.0)) return "ringing bound must be >= 0 and its window > 0";
  if (!(o.velocity_noise_std >= 0.0) || !std::isfinite(o.velocity_noise_std)) return "velocity noise std must be finite and >= 0";
  for (int i = 0; i < 5; ++i)
    if (!(o.model_error(i) > 0.0) || !std::isfinite(o.model_error(i))) return "model error factors must be finite and > 0";
  for (int i = 0; i < 4; ++i)
    if (!(o.torque_limit(i) > 0.0)) return "torque limits must be > 0";
  return "";
}

namespace detail {

// |u_i| limits in Scalar: an infinite limit (the default: none) becomes the largest value of
// the scalar (for Q that is Q::highest(), set without a saturating conversion).
template <class Scalar>
Vec<Scalar, 4> limit_to(const Vec<double, 4>& limit) {
  Vec<Scalar, 4> r;
  for (int i = 0; i < 4; ++i)
    r(i) = std::isfinite(limit(i)) ? from_double<Scalar>(limit(i)) : std::numeric_limits<Scalar>::max();
  return r;
}

template <class Scalar>
StudyResult config_failure(const StudyOptions& o, const std::string& message) {
  StudyResult r;
  r.study_case = o.study_case;
  r.scalar = scalar_kind<Scalar>();
  r.stable = false;
  r.message = message;
  return r;
}

}  // namespace detail

// Runs one case with the controller and observer in Scalar (double, float or StudyFixed).
// Invalid options give an unstable result with the reason in `message`.
template <class Scalar = double>
StudyResult run_scara_study(const StudyOptions& o) {
  const std::string invalid = validate(o);
  if (!invalid.empty()) return detail::config_failure<Scalar>(o, "invalid options: " + invalid);
  const model::Scara<Scalar> ctl_model;  // Table 2 nominal
  const model::Scara<double> nominal;
  const model::Scara<double> plant_model(detail::scaled_lumped(nominal.lumped_parameters(), o.model_error));

  using Shared = control::JointController<model::Scara<Scalar>>;
  typename Shared::Config cfg;
  cfg.gains.kp = Vec<double, 4>::Constant(2.0).template cast<Scalar>();
  cfg.gains.kv = Vec<double, 4>::Constant(1.5).template cast<Scalar>();
  cfg.torque_limit = detail::limit_to<Scalar>(o.torque_limit);
  cfg.observer.y = observer::scalar_gain<4>(o.y);
  cfg.observer.period_s = o.period_s;

  if (o.study_case == StudyCase::kLiuPeng) {
    using LpModel = model::ConstantInertia<Scalar, 4, model::Scara<Scalar>>;
    const LpModel lp(observer::liu_peng_inertia<4>(liu_peng_k(), kLiuPengY), ctl_model);
    using Lp = control::JointController<model::Scara<Scalar>, LpModel>;
    Lp ctl(ctl_model, &lp);
    typename Lp::Config c;
    c.gains = cfg.gains;
    c.torque_limit = cfg.torque_limit;
    c.observer = cfg.observer;
    c.compensation = control::Compensation::kSeparateModel;
    return detail::run_loop(ctl, c, plant_model, o);
  }
  Shared ctl(ctl_model);
  cfg.compensation = o.study_case == StudyCase::kNone ? control::Compensation::kNone : control::Compensation::kSharedModel;
  return detail::run_loop(ctl, cfg, plant_model, o);
}

// The same, with the scalar chosen at run time.
inline StudyResult run_scara_study(ScalarKind scalar, const StudyOptions& o) {
  switch (scalar) {
    case ScalarKind::kFloat: return run_scara_study<float>(o);
    case ScalarKind::kFixed: return run_scara_study<StudyFixed>(o);
    case ScalarKind::kDouble: break;
  }
  return run_scara_study<double>(o);
}

// Closed-loop agreement of a run in another scalar with the double run of the same case:
// per joint, the largest |x - x_double| over the samples both runs logged. In the closed loop
// the plant feeds back, so these include the divergence of the two trajectories, not only
// the arithmetic error of one step (for that, see replay_against_log).
struct Agreement {
  StudyCase study_case = StudyCase::kNldo;
  ScalarKind scalar = ScalarKind::kFloat;
  std::size_t samples = 0;
  bool complete = false;  // both runs logged the same number of samples
  Vec<double, 4> max_tau_hat_diff = Vec<double, 4>::Zero();
  Vec<double, 4> max_u_diff = Vec<double, 4>::Zero();
  Vec<double, 4> max_q_diff = Vec<double, 4>::Zero();
};

inline Agreement compare_runs(const StudyResult& reference, const StudyResult& r) {
  Agreement a;
  a.study_case = r.study_case;
  a.scalar = r.scalar;
  a.samples = std::min(reference.log.size(), r.log.size());
  a.complete = reference.log.size() == r.log.size() && !r.log.empty();
  for (std::size_t k = 0; k < a.samples; ++k) {
    const SampleLog& x = reference.log[k];
    const SampleLog& y = r.log[k];
    for (int i = 0; i < 4; ++i) {
      a.max_tau_hat_diff(i) = std::fmax(a.max_tau_hat_diff(i), std::fabs(y.tau_hat[i] - x.tau_hat[i]));
      a.max_u_diff(i) = std::fmax(a.max_u_diff(i), std::fabs(y.u[i] - x.u[i]));
      a.max_q_diff(i) = std::fmax(a.max_q_diff(i), std::fabs(y.q[i] - x.q[i]));
    }
  }
  return a;
}

// Per-sample replay: the controller's arithmetic in Scalar on exactly the inputs the double
// run saw (its measured q, qd, the reference at t_k) with the observer fed the torque the double
// run applied, compared with the double run's tau_d^ and u at each sample. The plant does not
// feed back, so the difference is the arithmetic error alone and can be bounded from the
// format's step (tests/sim/test_scara_study.cpp). Torque limits are not applied (the study's
// default has none).
struct ReplayAgreement {
  std::size_t samples = 0;
  Vec<double, 4> max_tau_hat_diff = Vec<double, 4>::Zero();
  Vec<double, 4> max_u_diff = Vec<double, 4>::Zero();
  Vec<double, 4> max_abs_qd = Vec<double, 4>::Zero();       // inputs seen (for the bound's premises)
  Vec<double, 4> max_abs_tau_hat = Vec<double, 4>::Zero();
  std::uint32_t saturations = 0;  // Q events during the replay
  bool ok = true;
  std::string message;
};

template <class Scalar>
ReplayAgreement replay_against_log(const StudyOptions& o, const std::vector<SampleLog>& log) {
  using VS = Vec<Scalar, 4>;
  ReplayAgreement res;
  const model::Scara<Scalar> m;
  typename model::Scara<Scalar>::Data d{};
  model::DynamicsTerms<Scalar, 4> terms{};
  using LpModel = model::ConstantInertia<Scalar, 4, model::Scara<Scalar>>;
  const LpModel lp(observer::liu_peng_inertia<4>(liu_peng_k(), kLiuPengY), m);
  typename LpModel::Data dlp{};
  model::DynamicsTerms<Scalar, 4> terms_lp{};
  control::ComputedTorqueGains<Scalar, 4> gains;
  gains.kp = Vec<double, 4>::Constant(2.0).template cast<Scalar>();
  gains.kv = Vec<double, 4>::Constant(1.5).template cast<Scalar>();
  // Each case's observer with the inertia solver its controller uses (the SCARA's closed form
  // for the shared model, the generic LDL^T for Liu & Peng's constant diagonal inertia).
  observer::DisturbanceObserver<Scalar, 4, inertia_solver_t<model::Scara<Scalar>>> obs_shared;
  observer::DisturbanceObserver<Scalar, 4, inertia_solver_t<LpModel>> obs_lp;
  const bool liu_peng = o.study_case == StudyCase::kLiuPeng;
  observer::ObserverConfig<4> oc;
  oc.y = observer::scalar_gain<4>(o.y);
  oc.period_s = o.period_s;
  if (obs_shared.configure(oc) != observer::ConfigError::kNone || obs_lp.configure(oc) != observer::ConfigError::kNone) {
    res.ok = false;
    res.message = "observer configuration rejected";
    return res;
  }
  const Vec<double, 4> theta_final = (Vec<double, 4>() << kStudyPi / 5, kStudyPi / 8, 0.01, kStudyPi / 6).finished();
  const bool compensate = o.study_case != StudyCase::kNone;
  if constexpr (fixed::is_q_v<Scalar>) fixed::reset_counters();
  for (const SampleLog& row : log) {
    Vec<double, 4> qd_d, tau_log, u_log;
    VS q, qd, u_applied;
    for (int i = 0; i < 4; ++i) {
      q(i) = from_double<Scalar>(row.q_meas[i]);
      qd(i) = from_double<Scalar>(row.qd_meas[i]);
      u_applied(i) = from_double<Scalar>(row.u[i]);
      qd_d(i) = row.qd_meas[i];
      tau_log(i) = row.tau_hat[i];
      u_log(i) = row.u[i];
    }
    const control::Reference<double, 4> ref = pick_and_place<4>(theta_final, o.duration_s, row.t);
    control::Reference<Scalar, 4> rs;
    rs.q = ref.q.template cast<Scalar>();
    rs.qd = ref.qd.template cast<Scalar>();
    rs.qdd = ref.qdd.template cast<Scalar>();
    model::compute_terms(m, d, q, qd, terms);
    const VS tau_hat = !compensate ? VS(VS::Zero()) : liu_peng ? VS(obs_lp.estimate(qd)) : VS(obs_shared.estimate(qd));
    const VS u = control::computed_torque(terms, gains, rs, q, qd) - tau_hat;
    const Vec<double, 4> tau_hat_d = tau_hat.template cast<double>(), u_d = u.template cast<double>();
    res.max_tau_hat_diff = res.max_tau_hat_diff.cwiseMax((tau_hat_d - tau_log).cwiseAbs());
    res.max_u_diff = res.max_u_diff.cwiseMax((u_d - u_log).cwiseAbs());
    res.max_abs_qd = res.max_abs_qd.cwiseMax(qd_d.cwiseAbs());
    res.max_abs_tau_hat = res.max_abs_tau_hat.cwiseMax(tau_log.cwiseAbs());
    ++res.samples;
    if (compensate) {
      StepError e = StepError::kNone;
      if (liu_peng) {
        model::compute_terms(lp, dlp, q, qd, terms_lp);
        e = obs_lp.update(terms_lp, qd, u_applied);
      } else {
        e = obs_shared.update(terms, qd, u_applied);
      }
      if (e != StepError::kNone) {
        res.ok = false;
        res.message = detail::format_time((std::string("observer update failed (") + to_string(e) + ")").c_str(), row.t);
        break;
      }
    }
  }
  if constexpr (fixed::is_q_v<Scalar>) res.saturations = fixed::counters().saturations;
  return res;
}

// ---------------------------------------------------------------------------------------------
// Command line of nldo_scara_study.

struct CliOptions {
  std::vector<StudyCase> cases{StudyCase::kNone, StudyCase::kLiuPeng, StudyCase::kNldo};
  // double first: it is the reference the other scalars are compared with (and is always run
  // when another scalar is asked for).
  std::vector<ScalarKind> scalars{ScalarKind::kDouble, ScalarKind::kFloat, ScalarKind::kFixed};
  bool plots = true;
  std::string out_dir = "out/scara";
  StudyOptions study{};
  bool help = false;
};

struct CliParse {
  bool ok = true;
  std::string error;  // set when !ok
  CliOptions options;
};

inline const char* cli_usage() {
  return "usage: nldo_scara_study [options]\n"
         "The SCARA pick-and-place study of section 5 (computed torque Kp = 2I, Kv = 1.5I,\n"
         "friction (63) with stick-slip, 2 N payload (64), T = 10 s). Prints Tables 3 and 4 next to\n"
         "the paper's values for each scalar, and the agreement of float and Q16.16 with double;\n"
         "writes DIR/<case>[_<scalar>].csv, DIR/summary.json and, through gnuplot, DIR/fig4..7*.png.\n"
         "\n"
         "  --case none|liu-peng|nldo|all   which case(s) to run (default all)\n"
         "  --scalar double|float|q16|all   controller/observer scalar(s) (default all; the plant\n"
         "                                  is double; double is always run as the reference)\n"
         "  --no-plots                      do not write the gnuplot script nor run gnuplot\n"
         "  --out DIR                       output directory (default out/scara)\n"
         "  --period-us US                  controller sample period in microseconds (default 1000)\n"
         "  --substeps N                    plant RK4 substeps per sample, >= 10 (default 10)\n"
         "  --y Y                           observer gain Y = Y*I (default 95.8)\n"
         "  --duration S                    manoeuvre time T in s; RMS over 0..T (default 10)\n"
         "  --settle S                      extra simulated time after T in s (default 0)\n"
         "  --quantization-counts C         encoder counts per revolution (default 0 = off;\n"
         "                                  the prismatic joint: a 10 mm/rev screw)\n"
         "  --noise-std S                   position noise std, rad or m (default 0)\n"
         "  --velocity-noise-std S          velocity noise std, rad/s or m/s (default 0)\n"
         "  --seed N                        noise seed (default 12345)\n"
         "  --model-error F[,F2,F3,F4,F5]   plant p1..p5 = controller's x F (default 1)\n"
         "  --torque-limit L[,L2,L3,L4]     |u_i| limits in N.m / N (default none)\n"
         "  --ringing-bound B               Nyquist-rate RMS of tau_d^ (N.m) over 0.1 s that counts as\n"
         "                                  sampled-data instability (default 0.5; 0 = off)\n"
         "  --help                          this text\n"
         "Exit status: 0 ok, 2 bad option, 3 a case was unstable, 4 output could not be written.\n";
}

namespace detail {

using cli::parse_double;

inline bool parse_list(const std::string& s, double* out, int max_n, int& n) {
  n = 0;
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = s.find(',', start);
    const std::string item = s.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
    if (n >= max_n || !parse_double(item, out[n])) return false;
    ++n;
    if (comma == std::string::npos) return true;
    start = comma + 1;
  }
}

}  // namespace detail

inline CliParse parse_cli(int argc, const char* const* argv) {
  CliParse r;
  auto fail = [&](const std::string& msg) {
    r.ok = false;
    r.error = msg;
    return r;
  };
  StudyOptions& s = r.options.study;
  for (int i = 1; i < argc; ++i) {
    cli::Option opt = cli::split_option(argv[i]);
    const std::string& arg = opt.name;
    const std::string& value = opt.value;
    const bool has_value = opt.has_value;
    if (arg == "--help" || arg == "-h") {
      r.options.help = true;
      continue;
    }
    if (arg == "--no-plots" && !has_value) {
      r.options.plots = false;
      continue;
    }
    static const char* const kWithValue[] = {"--case", "--scalar", "--out", "--period-us", "--substeps", "--y", "--duration",
                                             "--settle", "--quantization-counts", "--noise-std",
                                             "--velocity-noise-std", "--seed", "--model-error", "--torque-limit",
                                             "--ringing-bound"};
    bool known = false;
    for (const char* k : kWithValue) known = known || arg == k;
    if (!known) return fail("unknown option '" + arg + "'");
    if (!cli::take_value(opt, i, argc, argv)) return fail("option " + arg + " needs a value");
    double d = 0.0;
    if (arg == "--case") {
      if (value == "all") r.options.cases = {StudyCase::kNone, StudyCase::kLiuPeng, StudyCase::kNldo};
      else if (value == "none") r.options.cases = {StudyCase::kNone};
      else if (value == "liu-peng") r.options.cases = {StudyCase::kLiuPeng};
      else if (value == "nldo") r.options.cases = {StudyCase::kNldo};
      else return fail("--case must be none, liu-peng, nldo or all (got '" + value + "')");
    } else if (arg == "--scalar") {
      if (value == "all") r.options.scalars = {ScalarKind::kDouble, ScalarKind::kFloat, ScalarKind::kFixed};
      else if (value == "double") r.options.scalars = {ScalarKind::kDouble};
      else if (value == "float") r.options.scalars = {ScalarKind::kDouble, ScalarKind::kFloat};
      else if (value == "q16") r.options.scalars = {ScalarKind::kDouble, ScalarKind::kFixed};
      else return fail("--scalar must be double, float, q16 or all (got '" + value + "')");
    } else if (arg == "--out") {
      if (value.empty()) return fail("--out needs a directory");
      r.options.out_dir = value;
    } else if (arg == "--period-us") {
      if (!detail::parse_double(value, d) || !(d > 0.0) || d > 1e5) return fail("--period-us must be a number in (0, 100000]");
      s.period_s = d * 1e-6;
    } else if (arg == "--substeps") {
      if (!detail::parse_double(value, d) || d != std::floor(d) || d < 10 || d > 100000)
        return fail("--substeps must be an integer in [10, 100000]");
      s.substeps = static_cast<int>(d);
    } else if (arg == "--y") {
      if (!detail::parse_double(value, d) || !(d > 0.0)) return fail("--y must be a number > 0");
      s.y = d;
    } else if (arg == "--duration") {
      if (!detail::parse_double(value, d) || !(d > 0.0) || d > 1e4) return fail("--duration must be in (0, 10000] s");
      s.duration_s = d;
    } else if (arg == "--settle") {
      if (!detail::parse_double(value, d) || !(d >= 0.0) || d > 1e4) return fail("--settle must be in [0, 10000] s");
      s.settle_s = d;
    } else if (arg == "--quantization-counts") {
      if (!detail::parse_double(value, d) || !(d >= 0.0) || d != std::floor(d) || d > 1e12)
        return fail("--quantization-counts must be a non-negative integer");
      s.quantization_counts = d;
    } else if (arg == "--noise-std") {
      if (!detail::parse_double(value, d) || !(d >= 0.0)) return fail("--noise-std must be a number >= 0");
      s.noise_std = d;
    } else if (arg == "--velocity-noise-std") {
      if (!detail::parse_double(value, d) || !(d >= 0.0)) return fail("--velocity-noise-std must be a number >= 0");
      s.velocity_noise_std = d;
    } else if (arg == "--seed") {
      if (!detail::parse_double(value, d) || d < 0 || d != std::floor(d) || d > 9.0e15)
        return fail("--seed must be a non-negative integer");
      s.seed = static_cast<std::uint64_t>(d);
    } else if (arg == "--ringing-bound") {
      if (!detail::parse_double(value, d) || !(d >= 0.0)) return fail("--ringing-bound must be a number >= 0");
      s.ringing_bound = d;
    } else if (arg == "--model-error") {
      double v[5];
      int n = 0;
      if (!detail::parse_list(value, v, 5, n) || (n != 1 && n != 5)) return fail("--model-error takes 1 or 5 comma-separated factors");
      for (int k = 0; k < 5; ++k) {
        const double f = n == 1 ? v[0] : v[k];
        if (!(f > 0.0)) return fail("--model-error factors must be > 0");
        s.model_error(k) = f;
      }
    } else if (arg == "--torque-limit") {
      double v[4];
      int n = 0;
      if (!detail::parse_list(value, v, 4, n) || (n != 1 && n != 4)) return fail("--torque-limit takes 1 or 4 comma-separated limits");
      for (int k = 0; k < 4; ++k) {
        const double f = n == 1 ? v[0] : v[k];
        if (!(f > 0.0)) return fail("--torque-limit values must be > 0");
        s.torque_limit(k) = f;
      }
    }
  }
  return r;
}

}  // namespace nldo::sim
