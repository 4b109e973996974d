// Simulation check of a design: does the sampled closed loop converge at the designed rate?
//
// Plant: the model itself (M^ = M, so the lumped disturbance is exactly the injected torque),
// RK4 at `substeps` per sample under a zero-order-hold torque. Controller: the core's
// JointController (computed torque + the modified observer, shared model terms) at dt with the
// designed Y, tracking q_ref = q_mid + a sin(w t + phi) inside the workspace and at most half
// the velocity limits. Disturbance: a constant tau_d from t = 0 (tau_d^(0) = 0).
//
// Envelope (rigorous for this exact-model loop, see Design::rate_sampled_data): the sampled
// error obeys e_{k+1} = (I - dt Y M_k^-1) e_k - r_k, with r_k the residual of the forward-Euler
// sample, r_k = Y [(qd_{k+1} - qd_k) - dt M_k^-1 (u_k + tau_d - N_k)] (computed exactly as
// defined). With W = e' X' M X e and rho = sqrt(1 - 2 r_sd dt):
//   sqrt(W_{k+1}) <= rho sqrt(W_k) + sqrt(sigma2) ||X|| ||r_k||,
// so sqrt(W_k) <= env_k with env_0 = sqrt(W_0), env_{k+1} = rho env_k + sqrt(sigma2)||X|| ||r_k||.
// This holds while (q, qd) stay inside the boxes the bounds were computed on; that is checked at
// every RK4 stage and reported.
// Second envelope, from the discrete-time Lyapunov certificate (Design::rate_sampled_lmi; no
// delay here, so P = p X): ||A_k||_X <= rho for every M_k in the boxes, hence
//   ||e_{k+1}||_X <= rho ||e_k||_X + ||r_k||_X,  ||v||_X = sqrt(v' X v).
//
// The definition of closed_loop<N>; verify_loop_2_4.cpp and verify_loop_5_7.cpp instantiate it
// (the core's controller for six sizes is the tool's heaviest code to compile).
#pragma once

#include <algorithm>
#include <cmath>
#include <vector>

#include "design.hpp"
#include "linalg.hpp"
#include "nldo/core/constants.hpp"
#include "nldo/control/joint_controller.hpp"
#include "verify_loop.hpp"

namespace nldo_design::verify_detail {

// The design tool's dynamic model in the core's Model concept (the seam between the two).
template <int N>
struct ModelAdapter {
  using Scalar = double;
  static constexpr int kDof = N;
  using Vector = nldo::Vec<double, N>;
  using Matrix = nldo::SquareMat<double, N>;
  struct Data {
    VectorXd q = VectorXd::Zero(N);
    MatrixXd m;
    VectorXd n;
  };
  const DynModel* model = nullptr;
  void update_configuration(Data& d, const Vector& q) const { d.q = q; }
  void mass_matrix(Data& d, Matrix& m) const {
    model->mass(d.q, d.m);
    m = d.m;
  }
  void nonlinear_effects(Data& d, const Vector& qd, Vector& n) const {
    model->nonlinear(d.q, VectorXd(qd), d.n);
    n = d.n;
  }
};

using linalg::spectral_norm;

// Least-squares slope of y(t).
inline double slope(const std::vector<double>& t, const std::vector<double>& y) {
  const double n = static_cast<double>(t.size());
  if (t.size() < 2) return 0.0;
  double st = 0, sy = 0, stt = 0, sty = 0;
  for (size_t i = 0; i < t.size(); ++i) {
    st += t[i];
    sy += y[i];
    stt += t[i] * t[i];
    sty += t[i] * y[i];
  }
  const double den = n * stt - st * st;
  return den > 0 ? (n * sty - st * sy) / den : 0.0;
}

template <int N>
Result<VerifyResult> closed_loop(const DynModel& plant_model, const Robot& robot, const Spec& spec, const Bounds& b,
                 const Design& design, const VerifyOptions& opt) {
  using Adapter = ModelAdapter<N>;
  using Controller = nldo::control::JointController<Adapter>;
  using Vector = typename Adapter::Vector;
  const double dt = spec.period_s;
  const double sigma2 = spec.use_margin ? b.sigma2.bound : b.sigma2.sampled;
  VerifyResult v;
  v.rate_certified = design.rate_certified;
  v.rate_sampled = design.rate_sampled_data;
  v.rate_sampled_lmi = design.rate_sampled_lmi;
  v.w_envelope = v.rate_sampled > 0.0;
  v.p_envelope = design.sl_valid && design.rate_sampled_lmi > 0.0 && design.sl_rho < 1.0;
  if (!v.w_envelope && !v.p_envelope)
    return ToolError{"verify: neither sampled-data guaranteed rate is positive: no envelope to check"};
  v.duration_s = opt.duration_s > 0 ? opt.duration_s : std::clamp(8.0 / spec.beta, 1.5, 5.0);

  Adapter model{&plant_model};
  Controller ctl(model);
  typename Controller::Config cfg;
  cfg.gains.kp = Vector::Constant(opt.kp);
  cfg.gains.kv = Vector::Constant(opt.kv);
  cfg.observer.y = opt.y_scale * design.y;
  cfg.observer.period_s = dt;
  cfg.bounds.q_min = spec.q_min;  // a sample outside the design's boxes is a fault, reported
  cfg.bounds.q_max = spec.q_max;
  cfg.bounds.qd_abs_max = spec.qd_max;
  if (ctl.configure(cfg) != nldo::observer::ConfigError::kNone) return ToolError{"verify: observer rejected Y"};

  // Reference: per-joint sinusoid, a quarter of the range, at most half the velocity limit.
  const VectorXd mid = 0.5 * (spec.q_min + spec.q_max);
  VectorXd amp(N), w(N), phase(N), tau_d(N);
  for (int i = 0; i < N; ++i) {
    w(i) = nldo::kTwoPi * (0.25 + 0.07 * i);
    amp(i) = std::min(0.25 * (spec.q_max(i) - spec.q_min(i)), 0.5 * spec.qd_max(i) / w(i));
    phase(i) = 0.9 * i;
    tau_d(i) = (i % 2 == 0 ? 1.0 : -1.0) * opt.disturbance_fraction * robot.tau_max(i);
  }
  auto reference = [&](double t) {
    nldo::control::Reference<double, N> r;
    for (int i = 0; i < N; ++i) {
      const double s = std::sin(w(i) * t + phase(i)), c = std::cos(w(i) * t + phase(i));
      r.q(i) = mid(i) + amp(i) * s;
      r.qd(i) = amp(i) * w(i) * c;
      r.qdd(i) = -amp(i) * w(i) * w(i) * s;
    }
    return r;
  };

  MatrixXd m;
  VectorXd nl;
  auto check_box = [&](const Vector& q, const Vector& qd) {
    for (int i = 0; i < N; ++i) {
      if (q(i) < spec.q_min(i) || q(i) > spec.q_max(i)) v.in_workspace = false;
      v.max_velocity_ratio = std::max(v.max_velocity_ratio, std::abs(qd(i)) / spec.qd_max(i));
    }
  };
  auto accel = [&](const Vector& q, const Vector& qd, const Vector& tau) {
    check_box(q, qd);
    plant_model.mass(q, m);
    plant_model.nonlinear(q, VectorXd(qd), nl);
    return Vector(m.ldlt().solve(VectorXd(tau) + tau_d - nl));
  };

  const MatrixXd x = design.x;
  const double x_norm = spectral_norm(x);
  const double rho = std::sqrt(std::max(0.0, 1.0 - 2.0 * v.rate_sampled * dt));
  const double rho_p = design.sl_rho;
  auto x_norm_of = [&x](const VectorXd& e) { return std::sqrt(std::max(0.0, e.dot(x * e))); };
  const double gain = std::sqrt(sigma2) * x_norm;
  const nldo::control::Reference<double, N> r0 = reference(0.0);
  Vector q = r0.q, qd = r0.qd;
  const long steps = static_cast<long>(v.duration_s / dt + 0.5);
  std::vector<double> ts, sw, se, sp;  // time, sqrt(W), ||e||, ||e||_X
  double env = 0, max_forcing = 0, env_p = 0, max_forcing_p = 0, e0_p = 0;
  const double h = dt / opt.substeps;
  for (long k = 0; k <= steps; ++k) {
    const double t = static_cast<double>(k) * dt;
    const auto out = ctl.step(q, qd, reference(t));
    if (out.error != nldo::StepError::kNone) ++v.faults;
    const VectorXd e = tau_d - VectorXd(out.tau_hat);
    plant_model.mass(q, m);
    const VectorXd xe = x * e;
    const double sqrt_w = std::sqrt(std::max(0.0, xe.dot(m * xe)));
    const double e_p = x_norm_of(e);
    if (k == 0) {
      env = sqrt_w;
      v.sqrt_w0 = sqrt_w;
      v.error0 = e.norm();
      env_p = e_p;
      e0_p = e_p;
    }
    // k = 0 gives exactly 0 (the envelope starts at sqrt(W_0)); > 0 anywhere is a violation.
    if (v.w_envelope) v.envelope_excess = std::max(v.envelope_excess, (sqrt_w - env) / v.sqrt_w0);
    if (v.p_envelope) v.envelope_excess_p = std::max(v.envelope_excess_p, (e_p - env_p) / e0_p);
    sp.push_back(e_p);
    ts.push_back(t);
    sw.push_back(sqrt_w);
    se.push_back(e.norm());
    if (k == steps) break;
    // Plant over one sample (ZOH torque), then the residual of the sampled recursion.
    plant_model.nonlinear(q, VectorXd(qd), nl);
    const VectorXd predicted = m.ldlt().solve(VectorXd(out.torque_command) + tau_d - nl);
    const Vector qd_k = qd;
    for (int s = 0; s < opt.substeps; ++s) {
      const Vector u = out.torque_command;
      const Vector a1 = accel(q, qd, u);
      const Vector q2 = q + 0.5 * h * qd, v2 = qd + 0.5 * h * a1;
      const Vector a2 = accel(q2, v2, u);
      const Vector q3 = q + 0.5 * h * v2, v3 = qd + 0.5 * h * a2;
      const Vector a3 = accel(q3, v3, u);
      const Vector q4 = q + h * v3, v4 = qd + h * a3;
      const Vector a4 = accel(q4, v4, u);
      q = q + (h / 6.0) * (qd + 2.0 * v2 + 2.0 * v3 + v4);
      qd = qd + (h / 6.0) * (a1 + 2.0 * a2 + 2.0 * a3 + a4);
    }
    check_box(q, qd);
    const VectorXd residual = (opt.y_scale * design.y) * (VectorXd(qd - qd_k) - dt * predicted);
    v.max_residual = std::max(v.max_residual, residual.norm());
    max_forcing = std::max(max_forcing, gain * residual.norm());
    env = rho * env + gain * residual.norm();
    max_forcing_p = std::max(max_forcing_p, x_norm_of(residual));
    env_p = rho_p * env_p + x_norm_of(residual);
  }
  v.samples = static_cast<long>(ts.size());
  v.sqrt_w_final = sw.back();
  v.error_final = se.back();
  v.floor = v.w_envelope ? max_forcing / (1.0 - rho) : 0.0;
  v.floor_p = v.p_envelope ? max_forcing_p / (1.0 - rho_p) : 0.0;
  // Decay window: from t = 0 while the envelope's norm is above 10x its floor (and 1e-9 of the
  // start, the double-precision noise of the estimate): sqrt(W) when the W envelope exists.
  std::vector<double> wt, wy, wey, wpy;
  v.rate_worst = 1e300;
  const bool by_w = v.w_envelope;
  const double stop = by_w ? std::max(10.0 * v.floor, 1e-9 * v.sqrt_w0) : std::max(10.0 * v.floor_p, 1e-9 * e0_p);
  for (size_t i = 0; i < ts.size() && (by_w ? sw[i] : sp[i]) > stop; ++i) {
    wt.push_back(ts[i]);
    wy.push_back(-std::log(sw[i] / v.sqrt_w0));
    wey.push_back(-std::log(se[i] / v.error0));
    wpy.push_back(-std::log(sp[i] / e0_p));
    if (ts[i] >= 0.05) v.rate_worst = std::min(v.rate_worst, wy.back() / ts[i]);
  }
  v.window_samples = static_cast<long>(wt.size());
  v.rate_measured = slope(wt, wy);
  v.error_rate_measured = slope(wt, wey);
  v.rate_measured_p = slope(wt, wpy);
  if (v.rate_worst > 1e299) v.rate_worst = 0.0;
  return v;
}

}  // namespace nldo_design::verify_detail
