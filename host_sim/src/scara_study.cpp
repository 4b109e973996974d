// The SCARA study of section 5 (nldo_sim/scara_study.hpp): the cases' controllers, the study's
// sensor and supervision, run by the shared study runner; instantiated for double, float and
// StudyFixed = Q16.16.
#include "nldo_sim/scara_study.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include "nldo_sim/study_runner.hpp"
#include "nldo/core/constants.hpp"
#include "nldo_hal/sim/friction.hpp"
#include "nldo_hal/sim/pick_and_place.hpp"
#include "nldo_hal/sim/scara_plant.hpp"
#include "nldo_sim/study_io.hpp"

namespace nldo::sim {
namespace {

using V4 = Vec<double, 4>;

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
    spare_ = r * std::sin(kTwoPi * u2);
    has_spare_ = true;
    return r * std::cos(kTwoPi * u2);
  }

 private:
  std::mt19937_64 rng_;
  double spare_ = 0.0;
  bool has_spare_ = false;
};

// The study's sensor: seeded Gaussian noise on q (then qd), then encoder quantisation of q (the
// prismatic joint on a screw of `prismatic_lead_m` per revolution). Keeps what it delivered last
// (the log's q_meas, qd_meas).
class StudyMeasurement {
 public:
  explicit StudyMeasurement(const StudyOptions& o)
      : noise_(o.seed), noise_std_(o.noise_std), velocity_noise_std_(o.velocity_noise_std),
        quantize_(o.quantization_counts > 0.0) {
    if (quantize_) {
      const double rev = kTwoPi / o.quantization_counts;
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

// The study's supervision (see study_runner.hpp): the pick-and-place reference, the plant's
// true disturbance, the divergence bounds and the sampled-data instability detector of
// StudyOptions::ringing_bound.
class ScaraSupervision {
 public:
  ScaraSupervision(const StudyOptions& o, const ScaraPlant& plant, const StudyMeasurement& measurement)
      : o_(o), plant_(plant), measurement_(measurement), theta_final_(scara_pick_and_place_target()),
        ring_window_(std::max(1L, std::lround(o.ringing_window_s / o.period_s))),
        ring_sq_(static_cast<std::size_t>(ring_window_), V4::Zero()) {}

  control::Reference<double, 4> reference(double t) const { return pick_and_place<4>(theta_final_, o_.duration_s, t); }
  V4 interval_disturbance() const { return plant_.last_interval_disturbance(); }

  std::string check_plant(double t, bool after_last_sample) const {
    const auto& s = plant_.state();
    for (int i = 0; i < 4; ++i)
      if (!std::isfinite(s.q(i)) || !std::isfinite(s.qd(i)) || std::fabs(s.q(i)) > o_.q_bound) {
        if (after_last_sample) return "diverged: |q| exceeded the bound after the last sample";
        char buf[200];
        std::snprintf(buf, sizeof buf, "diverged: |q| exceeded %.3g (or the state became non-finite) at t = %.3f s",
                      o_.q_bound, t);
        return buf;
      }
    return "";
  }

  std::string check_estimate(long k, double t, const V4& tau_hat) {
    for (int i = 0; i < 4; ++i)
      if (!std::isfinite(tau_hat(i)) || std::fabs(tau_hat(i)) > o_.tau_hat_bound) {
        char buf[200];
        std::snprintf(buf, sizeof buf, "diverged: |tau_d^| exceeded %.3g at t = %.3f s", o_.tau_hat_bound, t);
        return buf;
      }
    if (o_.ringing_bound > 0.0 && k >= 2) {
      const V4 a = (tau_hat - 2.0 * th_prev1_ + th_prev2_).cwiseAbs() / 4.0;
      V4& slot = ring_sq_[static_cast<std::size_t>(k % ring_window_)];
      ring_sum_ += a.cwiseAbs2() - slot;
      slot = a.cwiseAbs2();
      max_ringing = max_ringing.cwiseMax((ring_sum_.cwiseMax(0.0) / static_cast<double>(ring_window_)).cwiseSqrt());
      for (int i = 0; i < 4; ++i) {
        if (max_ringing(i) > o_.ringing_bound) {
          char buf[260];
          std::snprintf(buf, sizeof buf,
                        "sampled-data instability: tau_d^ of joint %d oscillates at the Nyquist rate "
                        "(RMS %.3g > %.3g over %.3g s) at t = %.3f s; check dt*lambda_max(Y M^-1) < 2 "
                        "(or the measurement noise)",
                        i + 1, max_ringing(i), o_.ringing_bound, o_.ringing_window_s, t);
          return buf;
        }
      }
    }
    th_prev2_ = th_prev1_;
    th_prev1_ = tau_hat;
    return "";
  }

  void measured(V4& q, V4& qd) const {
    q = measurement_.last_q;
    qd = measurement_.last_qd;
  }

  V4 max_ringing = V4::Zero();

 private:
  const StudyOptions& o_;
  const ScaraPlant& plant_;
  const StudyMeasurement& measurement_;
  V4 theta_final_;
  long ring_window_;
  std::vector<V4> ring_sq_;
  V4 ring_sum_ = V4::Zero();
  V4 th_prev1_ = V4::Zero(), th_prev2_ = V4::Zero();
};

template <class Controller>
StudyResult run_loop(Controller& ctl, const typename Controller::Config& cfg, const model::Scara<double>& plant_model,
                     const StudyOptions& o) {
  using S = typename Controller::Scalar;
  using Backend = hal::SimBackend<ScaraPlant, S, StudyMeasurement>;
  StudyResult res;
  res.study_case = o.study_case;
  res.scalar = scalar_kind<S>();
  ScaraPlant plant(plant_model, o.friction ? scara_friction_table2() : FrictionModel<4>{}, o.payload_n, o.substeps);
  hal::SimBackendConfig backend_config;
  backend_config.period_s = o.period_s;
  Backend backend(plant, backend_config, StudyMeasurement(o));
  ScaraSupervision supervision(o, plant, backend.measurement());
  study::Schedule schedule;
  schedule.period_s = o.period_s;
  schedule.duration_s = o.duration_s;
  schedule.settle_s = o.settle_s;
  schedule.keep_log = o.keep_log;
  schedule.progress = o.progress;
  study::run(plant, backend, ctl, cfg, supervision, schedule, res);
  res.max_ringing = supervision.max_ringing;
  return res;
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

}  // namespace

Status validate(const StudyOptions& o) {
  if (!(o.period_s > 0.0) || !std::isfinite(o.period_s) || o.period_s > 0.1) return ToolError{"sample period must be in (0, 0.1] s"};
  if (o.substeps < 10 || o.substeps > 100000) return ToolError{"plant substeps must be in [10, 100000]"};
  if (!(o.duration_s > 0.0) || !(o.duration_s <= 1e4)) return ToolError{"duration must be in (0, 1e4] s"};
  if (!(o.settle_s >= 0.0) || !(o.settle_s <= 1e4)) return ToolError{"settle time must be in [0, 1e4] s"};
  if (!(o.y > 0.0) || !std::isfinite(o.y)) return ToolError{"y must be finite and > 0"};
  if (!(o.quantization_counts >= 0.0) || !std::isfinite(o.quantization_counts)) return ToolError{"quantization counts must be >= 0"};
  if (!(o.noise_std >= 0.0) || !std::isfinite(o.noise_std)) return ToolError{"noise std must be finite and >= 0"};
  if (!(o.ringing_bound >= 0.0) || !(o.ringing_window_s > 0.0)) return ToolError{"ringing bound must be >= 0 and its window > 0"};
  if (!(o.velocity_noise_std >= 0.0) || !std::isfinite(o.velocity_noise_std)) return ToolError{"velocity noise std must be finite and >= 0"};
  for (int i = 0; i < 5; ++i)
    if (!(o.model_error(i) > 0.0) || !std::isfinite(o.model_error(i))) return ToolError{"model error factors must be finite and > 0"};
  for (int i = 0; i < 4; ++i)
    if (!(o.torque_limit(i) > 0.0)) return ToolError{"torque limits must be > 0"};
  return {};
}

namespace detail {

model::ScaraLumped scaled_lumped(const model::ScaraLumped& p, const Vec<double, 5>& s) {
  model::ScaraLumped r = p;
  r.p1 *= s(0);
  r.p2 *= s(1);
  r.p3 *= s(2);
  r.p4 *= s(3);
  r.p5 *= s(4);
  return r;
}

}  // namespace detail

template <class Scalar>
StudyResult run_scara_study(const StudyOptions& o) {
  if (const Status valid = validate(o); !valid) return config_failure<Scalar>(o, "invalid options: " + valid.error().message);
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
    return run_loop(ctl, c, plant_model, o);
  }
  Shared ctl(ctl_model);
  cfg.compensation = o.study_case == StudyCase::kNone ? control::Compensation::kNone : control::Compensation::kSharedModel;
  return run_loop(ctl, cfg, plant_model, o);
}

template StudyResult run_scara_study<double>(const StudyOptions&);
template StudyResult run_scara_study<float>(const StudyOptions&);
template StudyResult run_scara_study<StudyFixed>(const StudyOptions&);

StudyResult run_scara_study(ScalarKind scalar, const StudyOptions& o) {
  switch (scalar) {
    case ScalarKind::kFloat: return run_scara_study<float>(o);
    case ScalarKind::kFixed: return run_scara_study<StudyFixed>(o);
    case ScalarKind::kDouble: break;
  }
  return run_scara_study<double>(o);
}

Agreement compare_runs(const StudyResult& reference, const StudyResult& r) {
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
  const Vec<double, 4> theta_final = scara_pick_and_place_target();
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
        res.message = format_time(std::string("observer update failed (") + to_string(e) + ")", row.t);
        break;
      }
    }
  }
  if constexpr (fixed::is_q_v<Scalar>) res.saturations = fixed::counters().saturations;
  return res;
}

template ReplayAgreement replay_against_log<float>(const StudyOptions&, const std::vector<SampleLog>&);
template ReplayAgreement replay_against_log<StudyFixed>(const StudyOptions&, const std::vector<SampleLog>&);

}  // namespace nldo::sim
