// The PHANToM Omni study of section 6 (nldo_sim/phantom_study.hpp): the cases' controllers,
// the plant and the supervision, run by the shared study runner; instantiated for double,
// float, Fixed = Q10.21 and Q7.24.
#include "nldo_sim/phantom_study.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <string>
#include <type_traits>

#include "nldo_sim/study_runner.hpp"
#include "nldo_sim/study_io.hpp"

namespace nldo::sim::phantom {

// Omni joint friction (see the header comment).
FrictionModel<2> omni_friction() {
  FrictionModel<2> f;
  f.joint[0] = {2e-3, 2.5e-3, 5e-4, 0.05};
  f.joint[1] = {2e-3, 2.5e-3, 5e-4, 0.05};
  return f;
}

// Table 5 with each alpha_i uniform in [c_i - u_i, c_i + u_i], fixed seed.
model::PhantomParams perturbed_parameters(std::uint64_t seed) {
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
Vec<double, 2> nominal_diagonal_inertia() {
  const model::PhantomParams p = model::phantom_table5_central();
  return Vec<double, 2>(p.alpha[0] + p.alpha[1] + p.alpha[4], p.alpha[5]);
}

// Largest real part of the eigenvalues of the 2x2 matrix a (all our Y M^-1 are diagonal, but
// this does not assume it).
double lambda_max_2x2(const SquareMat<double, 2>& a) {
  const double tr = a.trace(), det = a.determinant();
  const double disc = 0.25 * tr * tr - det;
  return disc >= 0.0 ? 0.5 * tr + std::sqrt(disc) : 0.5 * tr;
}

Status validate(const PhantomOptions& o) {
  if (!(o.period_s > 0.0) || !(o.period_s <= 0.1)) return ToolError{"sample period must be in (0, 0.1] s"};
  if (o.substeps < 10 || o.substeps > 100000) return ToolError{"plant substeps must be in [10, 100000]"};
  if (!(o.duration_s > 0.0) || !(o.duration_s <= 1e4)) return ToolError{"duration must be in (0, 1e4] s"};
  if (!(o.y > 0.0) || !std::isfinite(o.y)) return ToolError{"y must be finite and > 0"};
  if (!(o.liu_peng_k > 0.0) || !std::isfinite(o.liu_peng_k)) return ToolError{"Liu & Peng gain must be finite and > 0"};
  if (!(o.katsura_g > 0.0) || !std::isfinite(o.katsura_g)) return ToolError{"Katsura g_reac must be finite and > 0"};
  if (!(o.payload_mass_kg >= 0.0) || !(o.payload_mass_kg <= 1.0)) return ToolError{"payload mass must be in [0, 1] kg"};
  if (!(o.kp > 0.0) || !(o.kd > 0.0) || !std::isfinite(o.kp) || !std::isfinite(o.kd)) return ToolError{"Kp and Kd must be finite and > 0"};
  for (int i = 0; i < 2; ++i)
    if (!std::isfinite(o.reference.amplitude[i]) || !std::isfinite(o.reference.frequency[i]) ||
        !std::isfinite(o.reference.offset[i]) || !(o.reference.frequency[i] >= 0.0))
      return ToolError{"reference amplitudes, offsets and frequencies must be finite (frequencies >= 0)"};
  return {};
}

namespace {

template <class Scalar>
Vec<Scalar, 2> to_scalar(const Vec<double, 2>& v) {
  return Vec<Scalar, 2>(from_double<Scalar>(v(0)), from_double<Scalar>(v(1)));
}

PhantomResult failed(const PhantomOptions& o, const std::string& msg) {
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

// The study's supervision (see study_runner.hpp): the sine reference, the true disturbance
// relative to the controller's model, the workspace and estimate bounds, and the sampled-data
// figure dt lambda_max(Y M^-1). `y_minv(q)` returns Y M^-1(q) in double.
template <class YMinv>
class PhantomSupervision {
 public:
  using V2 = Vec<double, 2>;
  PhantomSupervision(const PhantomOptions& o, const StudyPlant& plant, const model::Phantom<double>& plant_model,
                     YMinv& y_minv)
      : o_(o), plant_(plant), plant_model_(plant_model), y_minv_(y_minv) {}

  control::Reference<double, 2> reference(double t) const { return o_.reference.at(t); }

  // tau_d = M^ qdd + N^ - u at the start of the interval, qdd the plant's acceleration there.
  V2 interval_disturbance() {
    const StudyPlant::Interval& iv = plant_.last_interval();
    model::compute_terms(plant_model_, pd_, iv.q, iv.qd, pt_);
    model::compute_terms(ctl_model_d_, cd_, iv.q, iv.qd, ct_);
    const V2 qdd = pt_.mass.diagonal().cwiseInverse().cwiseProduct(iv.u + iv.friction + iv.tau_ext - pt_.nonlinear);  // M diagonal
    min_plant_m11 = std::min(min_plant_m11, pt_.mass(0, 0));
    return ct_.mass * qdd + ct_.nonlinear - iv.u;
  }

  // The arm must stay in the workspace where the model holds.
  std::string check_plant(double t, bool) {
    const auto& ns = plant_.state();
    const bool finite = std::isfinite(ns.q(0)) && std::isfinite(ns.q(1)) && std::isfinite(ns.qd(0)) && std::isfinite(ns.qd(1));
    model::compute_terms(plant_model_, pd_, ns.q, ns.qd, pt_);
    if (finite && std::fabs(ns.q(0)) <= o_.q_bound && std::fabs(ns.q(1)) <= o_.q_bound && pt_.mass(0, 0) > 0.0) return "";
    char buf[200];
    std::snprintf(buf, sizeof buf, "diverged: the arm left the workspace (|q| > %.3g, M11 <= 0 or non-finite; q3 = %.3f rad)",
                  o_.q_bound, ns.q(1));
    return format_time(buf, t);
  }

  std::string check_estimate(long, double t, const V2& tau_hat) {
    if (!(std::fabs(tau_hat(0)) <= o_.tau_hat_bound) || !(std::fabs(tau_hat(1)) <= o_.tau_hat_bound))
      return format_time("diverged: |tau_d^| exceeded " + std::to_string(o_.tau_hat_bound) + " N.m", t);
    if (o_.study_case != PhantomCase::kNone)
      dt_lambda_max = std::max(dt_lambda_max, o_.period_s * lambda_max_2x2(y_minv_(plant_.state().q)));
    return "";
  }

  void measured(V2& q, V2& qd) const {  // the backend's measurement is exact
    q = plant_.state().q;
    qd = plant_.state().qd;
  }

  double dt_lambda_max = 0.0;
  double min_plant_m11 = std::numeric_limits<double>::infinity();

 private:
  const PhantomOptions& o_;
  const StudyPlant& plant_;
  const model::Phantom<double>& plant_model_;
  const model::Phantom<double> ctl_model_d_;  // central values, for the true tau_d
  YMinv& y_minv_;
  model::Phantom<double>::Data pd_{}, cd_{};
  model::DynamicsTerms<double, 2> pt_{}, ct_{};
};

template <class Controller, class YMinv>
PhantomResult run_loop(Controller& ctl, const typename Controller::Config& cfg, const PhantomOptions& o, YMinv&& y_minv) {
  using Scalar = typename Controller::Scalar;
  using Backend = hal::SimBackend<StudyPlant, Scalar>;
  PhantomResult res;
  res.study_case = o.study_case;
  res.scalar = o.scalar;
  res.plant_parameters = o.perturb_parameters ? perturbed_parameters(o.seed) : model::phantom_table5_central();
  const model::Phantom<double> plant_model(res.plant_parameters);
  const double m_g_l1 = (o.payload_sign_printed ? 1.0 : -1.0) * o.payload_mass_kg * kGravity * res.plant_parameters.l1;
  StudyPlant plant(plant_model, o.friction ? omni_friction() : FrictionModel<2>{}, m_g_l1, o.substeps);
  hal::SimBackendConfig backend_config;
  backend_config.period_s = o.period_s;
  Backend backend(plant, backend_config);
  PhantomSupervision<std::remove_reference_t<YMinv>> supervision(o, plant, plant_model, y_minv);
  study::Schedule schedule;
  schedule.period_s = o.period_s;
  schedule.duration_s = o.duration_s;
  schedule.keep_log = o.keep_log;
  schedule.progress = o.progress;
  study::run(plant, backend, ctl, cfg, supervision, schedule, res);
  res.dt_lambda_max = supervision.dt_lambda_max;
  res.min_plant_m11 = supervision.min_plant_m11;
  return res;
}

}  // namespace

template <class Scalar>
PhantomResult run_phantom_study_in(const PhantomOptions& o) {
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
      return run_loop(ctl, cfg, o, y_minv);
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
        return run_loop(ctl, cfg, o, constant_l(y));
      };
      if (o.study_case == PhantomCase::kKatsura && o.katsura_nhat_zero) return run_with(DiagNoN(m_nominal));
      return run_with(Diag(m_nominal, ctl_model));
    }
  }
  return failed(o, "unknown case");
}

template PhantomResult run_phantom_study_in<double>(const PhantomOptions&);
template PhantomResult run_phantom_study_in<float>(const PhantomOptions&);
template PhantomResult run_phantom_study_in<Fixed>(const PhantomOptions&);
template PhantomResult run_phantom_study_in<fixed::Q<24>>(const PhantomOptions&);

PhantomResult run_phantom_study(const PhantomOptions& o) {
  if (const Status valid = validate(o); !valid) return failed(o, "invalid options: " + valid.error().message);
  switch (o.scalar) {
    case ScalarKind::kDouble: return run_phantom_study_in<double>(o);
    case ScalarKind::kFloat: return run_phantom_study_in<float>(o);
    case ScalarKind::kFixed: return run_phantom_study_in<Fixed>(o);
  }
  return failed(o, "unknown scalar");
}

Agreement agreement(const PhantomResult& r, const PhantomResult& ref) {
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

}  // namespace nldo::sim::phantom
