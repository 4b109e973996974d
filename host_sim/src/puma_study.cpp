// The PUMA 560 study (nldo_sim/puma_study.hpp): the cases' controllers and the supervision,
// run by the shared study runner over the shared plant (nldo_sim/puma_plant.hpp); instantiated
// for double, float and Fixed = Q<20>. The only translation unit that instantiates the 6-DOF
// controllers and the runner.
#include "nldo_sim/puma_study.hpp"

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>

#include "nldo/control/joint_controller.hpp"
#include "nldo/model/constant_inertia.hpp"
#include "nldo/observer/special_cases.hpp"
#include "nldo_hal/sim/pick_and_place.hpp"
#include "nldo_sim/study_io.hpp"
#include "nldo_sim/study_runner.hpp"

namespace nldo::sim::puma {

Vec6 linear_dob_inertia() {
  const Chain nominal(model::puma560_with_drives_description());
  Chain::Data d{};
  SquareMat<double, 6> m;
  nominal.update_configuration(d, Vec6::Zero());
  nominal.mass_matrix(d, m);
  return m.diagonal();
}

Status validate(const PumaOptions& o) {
  if (!(o.period_s > 0.0) || !(o.period_s <= 0.1)) return ToolError{"sample period must be in (0, 0.1] s"};
  if (o.substeps < 10 || o.substeps > 100000) return ToolError{"plant substeps must be in [10, 100000]"};
  if (!(o.duration_s > 0.0) || !(o.duration_s <= 1e4)) return ToolError{"duration must be in (0, 1e4] s"};
  if (!(o.manoeuvre_s > 0.0) || !(o.manoeuvre_s <= 1e4))
    return ToolError{"manoeuvre time must be in (0, 1e4] s"};
  if (!(o.y > 0.0) || !std::isfinite(o.y)) return ToolError{"y must be finite and > 0"};
  if (!(o.kp > 0.0) || !(o.kv > 0.0) || !std::isfinite(o.kp) || !std::isfinite(o.kv))
    return ToolError{"Kp and Kv must be finite and > 0"};
  if (!(o.payload.mass_kg >= 0.0) || !(o.payload.mass_kg <= 20.0))
    return ToolError{"payload mass must be in [0, 20] kg"};
  if (!(std::fabs(o.payload.offset_m) <= 1.0)) return ToolError{"payload offset must be in [-1, 1] m"};
  if (!(o.e_bound > 0.0) || !(o.tau_hat_bound > 0.0)) return ToolError{"divergence bounds must be > 0"};
  return {};
}

namespace {

PumaResult failed(const PumaOptions& o, const std::string& msg) {
  PumaResult r;
  r.study_case = o.study_case;
  r.scalar = o.scalar;
  r.stable = false;
  r.message = msg;
  return r;
}

// The study's supervision (see study_runner.hpp): the manoeuvre, the lumped disturbance, the
// divergence bounds, the certified box and the sampled-data figure dt lambda_max(Y M^-1).
class PumaSupervision {
 public:
  PumaSupervision(const PumaOptions& o, PumaPlant& plant)
      : o_(o),
        plant_(plant),
        nominal_(model::puma560_with_drives_description()),
        target_(manoeuvre_target()) {
    if (o.study_case == PumaCase::kLinearDob)
      constant_lambda_ = o.y / linear_dob_inertia().minCoeff();
  }

  control::Reference<double, 6> reference(double t) const {
    return pick_and_place<6>(target_, o_.manoeuvre_s, t);
  }

  Vec6 interval_disturbance() { return disturbance_.of_last_interval(plant_); }

  std::string check_plant(double t, bool) {
    const auto& s = plant_.state();
    if (!s.q.allFinite() || !s.qd.allFinite())
      return format_time("diverged: the plant state is not finite", t);
    const Vec6 e = reference(t).q - s.q;
    if (!(e.cwiseAbs().maxCoeff() <= o_.e_bound)) {
      char buf[160];
      std::snprintf(buf, sizeof buf, "diverged: |q_ref - q| = %.3g rad exceeded %.3g rad",
                    e.cwiseAbs().maxCoeff(), o_.e_bound);
      return format_time(buf, t);
    }
    bool inside = true;
    for (int i = 0; i < 6; ++i) {
      const double ratio = std::fabs(s.qd(i)) / nominal_.velocity_max()(i);
      max_velocity_ratio = std::max(max_velocity_ratio, ratio);
      inside = inside && ratio <= 1.0 && s.q(i) >= nominal_.position_min()(i) &&
               s.q(i) <= nominal_.position_max()(i);
    }
    if (!inside) ++box_violations;
    return "";
  }

  std::string check_estimate(long, double t, const Vec6& tau_hat) {
    if (!(tau_hat.cwiseAbs().maxCoeff() <= o_.tau_hat_bound))
      return format_time("diverged: |tau_d^| exceeded " + std::to_string(o_.tau_hat_bound) + " N.m",
                         t);
    if (o_.study_case == PumaCase::kNldo) {
      // Y = y I: lambda_max(Y M^-1) = y / lambda_min(M), M symmetric positive definite.
      nominal_.update_configuration(data_, plant_.state().q);
      nominal_.mass_matrix(data_, mass_);
      const Eigen::SelfAdjointEigenSolver<SquareMat<double, 6>> eig(mass_, Eigen::EigenvaluesOnly);
      dt_lambda_max = std::max(dt_lambda_max, o_.period_s * o_.y / eig.eigenvalues().minCoeff());
    } else if (o_.study_case == PumaCase::kLinearDob) {
      dt_lambda_max = o_.period_s * constant_lambda_;
    }
    return "";
  }

  void measured(Vec6& q, Vec6& qd) const {  // the backend's measurement is exact
    q = plant_.state().q;
    qd = plant_.state().qd;
  }

  double dt_lambda_max = 0.0;
  std::size_t box_violations = 0;
  double max_velocity_ratio = 0.0;

 private:
  const PumaOptions& o_;
  PumaPlant& plant_;
  Chain nominal_;
  Chain::Data data_{};
  SquareMat<double, 6> mass_ = SquareMat<double, 6>::Zero();
  Vec6 target_;
  double constant_lambda_ = 0.0;
  LumpedDisturbance disturbance_{};
};

template <class Controller>
PumaResult run_loop(Controller& ctl, const typename Controller::Config& cfg, const PumaOptions& o) {
  using Backend = hal::SimBackend<PumaPlant, typename Controller::Scalar>;
  PumaResult res;
  res.study_case = o.study_case;
  res.scalar = o.scalar;
  JointFriction friction;
  friction.enabled = o.friction;
  PumaPlant plant(o.payload, friction, o.substeps);
  hal::SimBackendConfig backend_config;
  backend_config.period_s = o.period_s;
  Backend backend(plant, backend_config);
  PumaSupervision supervision(o, plant);
  study::Schedule schedule;
  schedule.period_s = o.period_s;
  schedule.duration_s = o.duration_s;
  schedule.keep_log = o.keep_log;
  schedule.progress = o.progress;
  study::run(plant, backend, ctl, cfg, supervision, schedule, res);
  res.dt_lambda_max = supervision.dt_lambda_max;
  res.box_violations = supervision.box_violations;
  res.max_velocity_ratio = supervision.max_velocity_ratio;
  return res;
}

}  // namespace

template <class Scalar>
PumaResult run_puma_study_in(const PumaOptions& o) {
  using Model = model::SerialChain<6, Scalar>;
  const Model ctl_model(model::puma560_with_drives_description());
  auto base_config = [&](auto& cfg) {
    cfg.gains.kp = Vec<Scalar, 6>::Constant(from_double<Scalar>(o.kp));
    cfg.gains.kv = Vec<Scalar, 6>::Constant(from_double<Scalar>(o.kv));
    cfg.observer.y = observer::scalar_gain<6>(o.y);
    cfg.observer.period_s = o.period_s;
  };
  switch (o.study_case) {
    case PumaCase::kNone:
    case PumaCase::kNldo: {
      using Ctl = control::JointController<Model>;
      Ctl ctl(ctl_model);
      typename Ctl::Config cfg;
      base_config(cfg);
      cfg.compensation = o.study_case == PumaCase::kNone ? control::Compensation::kNone
                                                         : control::Compensation::kSharedModel;
      return run_loop(ctl, cfg, o);
    }
    case PumaCase::kLinearDob: {
      using ObsModel = model::ConstantInertia<Scalar, 6, Model>;
      const ObsModel obs_model(linear_dob_inertia(), ctl_model);
      using Ctl = control::JointController<Model, ObsModel>;
      Ctl ctl(ctl_model, &obs_model);
      typename Ctl::Config cfg;
      base_config(cfg);
      cfg.compensation = control::Compensation::kSeparateModel;
      return run_loop(ctl, cfg, o);
    }
  }
  return failed(o, "unknown case");
}

template PumaResult run_puma_study_in<double>(const PumaOptions&);
template PumaResult run_puma_study_in<float>(const PumaOptions&);
template PumaResult run_puma_study_in<Fixed>(const PumaOptions&);

PumaResult run_puma_study(const PumaOptions& o) {
  if (const Status valid = validate(o); !valid) return failed(o, "invalid options: " + valid.error().message);
  switch (o.scalar) {
    case ScalarKind::kDouble: return run_puma_study_in<double>(o);
    case ScalarKind::kFloat: return run_puma_study_in<float>(o);
    case ScalarKind::kFixed: return run_puma_study_in<Fixed>(o);
  }
  return failed(o, "unknown scalar");
}

Agreement agreement(const PumaResult& r, const PumaResult& ref) {
  Agreement a;
  const std::size_t n = std::min(r.log.size(), ref.log.size());
  for (std::size_t k = 0; k < n; ++k)
    for (int i = 0; i < 6; ++i) {
      a.max_tau_hat_diff =
          std::max(a.max_tau_hat_diff, std::fabs(r.log[k].tau_hat[i] - ref.log[k].tau_hat[i]));
      a.max_u_diff = std::max(a.max_u_diff, std::fabs(r.log[k].u[i] - ref.log[k].u[i]));
    }
  for (int i = 0; i < 6; ++i) {
    a.rms_position_rel(i) =
        std::fabs(r.rms_position(i) - ref.rms_position(i)) / ref.rms_position(i);
    a.rms_disturbance_rel(i) =
        std::fabs(r.rms_disturbance(i) - ref.rms_disturbance(i)) / ref.rms_disturbance(i);
  }
  return a;
}

}  // namespace nldo::sim::puma
