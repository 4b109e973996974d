#include "nldo_sim/ident/simulate.hpp"

#include <cmath>
#include <random>

#include "nldo/model/dynamics_terms.hpp"

namespace nldo::sim::ident {

Status validate(const SimulationOptions& o) {
  if (!(o.duration_s > 0.0) || !(o.duration_s <= 3600.0)) return ToolError{"duration must be in (0, 3600] s"};
  if (!(o.period_s > 0.0) || !(o.period_s <= 0.01)) return ToolError{"period must be in (0, 0.01] s"};
  if (o.substeps < 1 || o.substeps > 1000) return ToolError{"substeps must be in [1, 1000]"};
  if (!(o.noise_rad >= 0.0) || !std::isfinite(o.noise_rad)) return ToolError{"noise must be finite and >= 0"};
  if (!(o.counts_per_rev >= 0.0) || !std::isfinite(o.counts_per_rev)) return ToolError{"counts per revolution must be >= 0"};
  if (!(o.kp > 0.0) || !(o.kd > 0.0)) return ToolError{"gains must be > 0"};
  if (!(o.velocity_filter_hz > 0.0) || !(o.velocity_filter_hz < 0.5 / o.period_s)) return ToolError{"velocity filter must be in (0, Nyquist) Hz"};
  return o.excitation.validate(o.limits);
}

Result<Simulation> simulate_log(const SimulationOptions& o) {
  using Model = model::Phantom<double>;
  using V2 = Model::Vector;
  if (Status valid = validate(o); !valid) return valid.error();
  Simulation res;
  const Model plant_model(o.plant), ctl_model(o.controller);
  Model::Data cd{};
  model::DynamicsTerms<double, 2> ct{};
  StickSlipPlant<Model> plant(plant_model, o.friction ? study_friction() : FrictionModel<2>{});
  const auto no_external = [](const V2&) { return V2::Zero().eval(); };
  std::mt19937_64 rng(o.seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  const double delta = o.counts_per_rev > 0.0 ? 2.0 * kPi / o.counts_per_rev : 0.0;
  auto measure = [&](double q) {
    double m = q + (o.noise_rad > 0.0 ? o.noise_rad * normal(rng) : 0.0);
    if (delta > 0.0) m = std::round(m / delta) * delta;
    return m;
  };

  const Excitation::State r0 = o.excitation.at(0.0);
  typename StickSlipPlant<Model>::State s0;
  s0.q = V2(r0.q[0], r0.q[1]);
  s0.qd = V2(r0.qd[0], r0.qd[1]);
  plant.set_state(s0);

  const double dt = o.period_s;
  const long n = std::lround(o.duration_s / dt);
  res.log.rows.reserve(static_cast<std::size_t>(n));
  for (auto& v : res.q_true) v.reserve(static_cast<std::size_t>(n));
  for (auto& v : res.qd_true) v.reserve(static_cast<std::size_t>(n));
  const double av = std::exp(-2.0 * kPi * o.velocity_filter_hz * dt);
  V2 q_prev = V2::Zero(), v_hat = s0.qd;
  for (long k = 0; k < n; ++k) {
    const double t = static_cast<double>(k) * dt;
    const auto& s = plant.state();
    if (!s.q.allFinite() || !s.qd.allFinite()) {
      return ToolError{"plant state non-finite at t = " + std::to_string(t) + " s"};
    }
    const V2 q_hat(measure(s.q(0)), measure(s.q(1)));
    if (k > 0) v_hat = av * v_hat + (1.0 - av) * (q_hat - q_prev) / dt;
    q_prev = q_hat;
    const Excitation::State r = o.excitation.at(t);
    const V2 a_cmd = V2(r.qdd[0], r.qdd[1]) + o.kd * (V2(r.qd[0], r.qd[1]) - v_hat) + o.kp * (V2(r.q[0], r.q[1]) - q_hat);
    model::compute_terms(ctl_model, cd, q_hat, v_hat, ct);
    V2 tau = ct.mass * a_cmd + ct.nonlinear;
    bool clipped = false;
    for (int i = 0; i < 2; ++i) {
      if (std::fabs(tau(i)) > o.limits.torque_max[i]) {
        tau(i) = std::copysign(o.limits.torque_max[i], tau(i));
        clipped = true;
      }
      res.max_abs_tau[i] = std::max(res.max_abs_tau[i], std::fabs(tau(i)));
      res.max_abs_qd[i] = std::max(res.max_abs_qd[i], std::fabs(s.qd(i)));
      res.q_min[i] = std::min(res.q_min[i], s.q(i));
      res.q_max[i] = std::max(res.q_max[i], s.q(i));
      res.q_true[i].push_back(s.q(i));
      res.qd_true[i].push_back(s.qd(i));
    }
    if (clipped) ++res.torque_clipped;
    res.log.rows.push_back(LogRow{t, q_hat(0), q_hat(1), tau(0), tau(1)});
    plant.advance(tau, dt, o.substeps, no_external);
  }
  return res;
}

}  // namespace nldo::sim::ident
