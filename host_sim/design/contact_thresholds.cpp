// Contact thresholds from the design's bounds: see contact_thresholds.hpp for the argument.
#include "contact_thresholds.hpp"

#include <cmath>
#include <iomanip>
#include <limits>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>

#include "failure.hpp"
#include "linalg.hpp"

namespace nldo_design {
namespace {

using json = nlohmann::json;

std::string field_error(const std::string& field, const std::string& what) { return "contact." + field + ": " + what; }

// An error text if v is not n finite entries >= 0 ("" otherwise).
std::string check_vector(const VectorXd& v, int n, const std::string& field, bool positive = false) {
  if (v.size() != n) return field_error(field, "needs " + std::to_string(n) + " entries, has " + std::to_string(v.size()));
  for (int i = 0; i < n; ++i)
    if (!std::isfinite(v(i)) || v(i) < 0.0 || (positive && !(v(i) > 0.0)))
      return field_error(field + "[" + std::to_string(i) + "]", positive ? "must be finite and > 0" : "must be finite and >= 0");
  return "";
}

json to_json(const VectorXd& v) {
  json a = json::array();
  for (int i = 0; i < v.size(); ++i) a.push_back(v(i));
  return a;
}

// The k-th q sample of the box: its corners first (k < 2^n), then uniform points from `rng`.
void box_sample(const Spec& s, int n, int k, std::mt19937_64& rng, VectorXd& q) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int i = 0; i < n; ++i) {
    const double lo = s.q_min(i), hi = s.q_max(i);
    q(i) = k < (1 << std::min(n, 12)) ? ((k >> i) & 1 ? hi : lo) : lo + (hi - lo) * u(rng);
  }
}

// max_i static_i / (friction_i + payload_i): the criterion of the detection gains (the
// largest static part if a joint has no floor).
double static_objective(const ContactThresholds& t) {
  const VectorXd floor = t.friction + t.payload;
  if (!(floor.minCoeff() > 0.0)) return t.level[0].static_part.maxCoeff();
  return t.level[0].static_part.cwiseQuotient(floor).maxCoeff();
}

// G = max over `samples` box samples of sum_j |A^j (I - A)| entrywise, A = I - T Y M^-1(q),
// with the tail bound c rho^J ||I - A|| / (1 - rho) added to every entry (see the NLDO noise).
MatrixXd filtered_l1_gain(const DynModel& m, const Spec& s, const MatrixXd& y, double c, double rho, int samples) {
  const int n = m.dof();
  std::mt19937_64 rng(0x6c315f6e6f697365ull);
  VectorXd q(n);
  MatrixXd mass(n, n), g = MatrixXd::Zero(n, n);
  const MatrixXd identity = MatrixXd::Identity(n, n);
  for (int k = 0; k < samples; ++k) {
    box_sample(s, n, k, rng, q);
    m.mass(q, mass);
    const MatrixXd step = s.period_s * y * linalg::inverse(mass);  // I - A
    const MatrixXd a = identity - step;
    const double step_norm = linalg::spectral_norm(step);
    MatrixXd term = step, sum = MatrixXd::Zero(n, n);
    double tail = c * step_norm / (1.0 - rho);
    for (int j = 0; j < 1000000 && tail > 1e-9 * std::max(1.0, sum.maxCoeff()); ++j) {
      sum += term.cwiseAbs();
      term = a * term;
      tail *= rho;
    }
    g = g.cwiseMax((sum.array() + tail).matrix());
  }
  return g;
}

// max over sampled q of |(M^(q) delta)_i| per joint, +10 % for the points between samples.
VectorXd mass_times_delta_max(const DynModel& m, const Spec& s, const VectorXd& delta, int samples) {
  const int n = m.dof();
  std::mt19937_64 rng(0x6d6173735f6d6178ull);
  VectorXd best = VectorXd::Zero(n), q(n);
  MatrixXd mass(n, n);
  for (int k = 0; k < samples; ++k) {
    box_sample(s, n, k, rng, q);
    m.mass(q, mass);
    for (int i = 0; i < n; ++i) best(i) = std::max(best(i), mass.row(i).cwiseAbs().dot(delta));
  }
  return 1.1 * best;
}

}  // namespace

const char* contact_estimator_name(ContactEstimator e) {
  return e == ContactEstimator::kNldo ? "nldo" : "momentum";
}

Result<ContactThresholds> derive_contact_thresholds(const std::vector<std::unique_ptr<DynModel>>& models,
                                                    const Spec& spec, const Bounds& b, const Design& d,
                                                    const ContactSpec& c) {
  if (models.empty()) return ToolError{"contact: no model"};
  const int n = models.front()->dof();
  for (const auto& [v, name] : {std::pair<const VectorXd*, const char*>{&c.coulomb, "coulomb"},
                                {&c.viscous, "viscous"},
                                {&c.payload_torque, "payload_torque"},
                                {&c.disturbance_rate, "disturbance_rate"},
                                {&c.encoder_step, "encoder_step"},
                                {&c.noise_amplitude, "noise_amplitude"}}) {
    const std::string e = check_vector(*v, n, name);
    if (!e.empty()) return ToolError{e};
  }
  if (!(c.model_error >= 0.0 && c.model_error < 1.0)) return ToolError{field_error("model_error", "must be in [0, 1)")};
  if (!(c.margin >= 1.0) || !std::isfinite(c.margin)) return ToolError{field_error("margin", "must be finite and >= 1")};
  if (!(c.collision_factor >= 1.0) || !std::isfinite(c.collision_factor))
    return ToolError{field_error("collision_factor", "must be finite and >= 1")};
  if (c.debounce_samples < 1) return ToolError{field_error("debounce_samples", "must be >= 1")};
  if (!(c.excess_factor > 1.0) || !std::isfinite(c.excess_factor))
    return ToolError{field_error("excess_factor", "must be finite and > 1")};
  if (c.initial_disturbance.size() != 0) {
    const std::string e = check_vector(c.initial_disturbance, n, "initial_disturbance");
    if (!e.empty()) return ToolError{e};
  }
  if (!(spec.period_s > 0.0)) return ToolError{"contact: the spec's sample period must be > 0"};

  const double T = spec.period_s, eps = c.model_error, scale = 1.0 / (1.0 - eps);
  ContactThresholds t;
  t.estimator = c.estimator;
  t.n = n;
  t.period_s = T;
  t.debounce_samples = c.debounce_samples;
  t.friction = scale * c.coulomb;
  t.payload = scale * c.payload_torque;
  t.velocity_noise = (c.encoder_step + 2.0 * c.noise_amplitude) / T;
  t.y_norm = d.y_norm;
  t.noise_gain = d.noise_gain;

  if (c.estimator == ContactEstimator::kNldo) {
    if (d.y.rows() != n) return ToolError{"contact: the design's Y is not " + std::to_string(n) + " x " + std::to_string(n)};
    if (!d.sl_valid || !(d.sl_rho > 0.0 && d.sl_rho < 1.0))
      return ToolError{"contact: the NLDO thresholds need the design's sampled Lyapunov certificate (Y symmetric "
                       "positive definite, rho < 1); this design has none"};
    if (spec.actuation_delay_periods != 0)
      return ToolError{"contact: the thresholds use P = X (no actuation delay); the delayed loop's P2 (x) X is not handled"};
    t.rho = d.sl_rho;
    const bool full = d.sl_p.rows() == n;  // a full-matrix certificate, else P = X
    const VectorXd ex = linalg::symmetric_eigenvalues(full ? d.sl_p : d.x);
    t.coupling = std::sqrt(ex(n - 1) / ex(0));
    t.tracking = VectorXd::Constant(n, t.coupling * c.disturbance_rate.norm() * T / (1.0 - t.rho));
    t.reversal = VectorXd::Constant(n, t.coupling * 2.0 * scale * c.coulomb.norm());
    const VectorXd y_delta = d.y.cwiseAbs() * t.velocity_noise;  // max |(Y delta)_i| over |delta_j| <= bound
    if (!full) {
      // Low-pass gain of the filtered copy: the l1 norm of a scalar mode's response,
      // dt mu / (1 - |1 - dt mu|): 1 for a monotone mode, dt mu / (2 - dt mu) for a ringing one.
      double lowpass = 1.0;
      for (double mu : {d.sl_mu_min, d.sl_mu_max}) {
        const double a = T * mu;
        if (a > 1.0) lowpass = std::max(lowpass, a / (2.0 - a));
      }
      t.noise_lowpass_gain = lowpass;
      t.noise = y_delta.array() + lowpass * y_delta.norm();
    } else {
      // A full Y: the filtered copy sum_j A^j (I - A) w_{k-j} per joint, by the l1 norm of the
      // frozen response, G = max over box samples of sum_j |A(q)^j (I - A(q))| (entrywise), so
      // |copy_i| <= (G |Y| delta)_i; the tail after J terms is below c rho^J ||I - A|| / (1 - rho)
      // per entry. noise_lowpass_gain reports max_i sum_l G_il.
      const MatrixXd g = filtered_l1_gain(*models.front(), spec, d.y, t.coupling, t.rho, 256);
      t.noise_lowpass_gain = (g.rowwise().sum()).maxCoeff();
      t.noise = y_delta + g * y_delta;
    }
    // The continuous Theorem 2 ball for ||kappa||, in the 2-norm (W's level set): reported only.
    const double sigma1 = spec.use_margin ? b.sigma1.bound : b.sigma1.sampled;
    const double sigma2 = spec.use_margin ? b.sigma2.bound : b.sigma2.sampled;
    const double xn2 = d.x_norm * d.x_norm;
    const double xtx_min = linalg::symmetric_eigenvalues(d.x.transpose() * d.x)(0);
    const double ball = 2.0 * c.disturbance_rate.norm() * sigma2 * xn2 / (spec.theta * std::max(d.gamma_scalar, 1e-300));
    t.theorem2_tracking = full ? 0.0 : ball * std::sqrt(sigma2 * xn2 / (sigma1 * xtx_min));  // Y = y I only
  } else {
    VectorXd k = c.momentum_gain;
    if (k.size() == 0) {
      if (!(d.sl_valid && d.sl_rho > 0.0 && d.sl_rho < 1.0))
        return ToolError{"contact.momentum_gain: not given, and the design has no sampled rate to match"};
      k = VectorXd::Constant(n, (1.0 - d.sl_rho) / T);  // the NLDO design's contraction per sample
    }
    const std::string e = check_vector(k, n, "momentum_gain", true);
    if (!e.empty()) return ToolError{e};
    for (int i = 0; i < n; ++i)
      if (!(T * k(i) <= 1.0))
        return ToolError{field_error("momentum_gain[" + std::to_string(i) + "]",
                                     "T K must be <= 1 (a monotone lag; the argument needs it)")};
    t.momentum_gain = k;
    t.rho = 1.0 - T * k.minCoeff();
    t.coupling = 1.0;
    t.tracking = c.disturbance_rate.cwiseQuotient(k);
    t.reversal = 2.0 * scale * c.coulomb;
    const VectorXd md = mass_times_delta_max(*models.front(), spec, t.velocity_noise, c.m_samples);
    t.noise = 2.0 * k.cwiseProduct(md);
  }
  t.rate = -std::log(t.rho) / T;

  const VectorXd rest = t.friction + t.payload + t.tracking + t.reversal + t.noise;
  ContactLevel& lo = t.level[0];
  lo.static_part = c.margin * rest / (1.0 - kArmFraction);
  lo.velocity_gain = c.margin * scale * c.viscous;
  lo.model_gain = VectorXd::Constant(n, c.margin * eps * scale);
  for (int i = 0; i < n; ++i)
    if (!(lo.static_part(i) > 0.0)) return ToolError{"contact: joint " + std::to_string(i) + ": every static component is 0"};
  t.level[1].static_part = c.collision_factor * lo.static_part;
  t.level[1].velocity_gain = c.collision_factor * lo.velocity_gain;
  t.level[1].model_gain = c.collision_factor * lo.model_gain;

  // Arming: c rho^k ||tau_d(0)|| <= kArmFraction min_i static_i.
  const VectorXd d0 = c.initial_disturbance.size() == n ? c.initial_disturbance : VectorXd(t.payload + t.friction);
  const double e0 = t.coupling * d0.norm(), floor = kArmFraction * lo.static_part.minCoeff();
  t.arming_time_s = e0 <= floor ? 0.0 : T * std::ceil(std::log(floor / e0) / std::log(t.rho));
  t.latency_excess = c.excess_factor;
  t.latency_bound_s = contact_latency_bound(t, c.excess_factor);
  return t;
}

double contact_latency_bound(const ContactThresholds& t, double k) {
  const double g = t.level[0].model_gain.size() ? t.level[0].model_gain.maxCoeff() : 0.0;
  const double k_eff = k * (1.0 - g);
  if (!(k_eff > 1.0) || !(t.rho > 0.0 && t.rho < 1.0)) return std::numeric_limits<double>::infinity();
  const double target = (1.0 - 1.0 / k_eff) / t.coupling;  // c rho^n <= 1 - 1/k_eff
  const double samples = target >= 1.0 ? 0.0 : std::ceil(std::log(target) / std::log(t.rho));
  return t.period_s * (samples + (t.debounce_samples - 1));
}

Result<Design> design_detection_observer(const std::vector<std::unique_ptr<DynModel>>& models, const Robot& robot,
                                         const Spec& spec, const Bounds& b, bool monotone) {
  Spec s = spec;
  s.method = Method::kSampledMaxRate;
  s.beta = 1e-9;  // the fastest rate there is, reported whatever it is (not the compensation's beta)
  const double sigma1 = spec.use_margin ? b.sigma1.bound : b.sigma1.sampled;
  // Every mode's multiplier 1 - dt mu in [0, 1): y <= sigma1 / dt. With one period of delay the
  // unrestricted search is already below sigma1 / dt.
  if (monotone && spec.actuation_delay_periods == 0) {
    const double cap = sigma1 / spec.period_s * (1.0 - 1e-9);
    s.nu = spec.nu > 0.0 ? std::min(spec.nu, cap) : cap;
  }
  Result<Design> d = design_observer(models, robot, s, b);
  if (!d) return d.error();
  sampled_data_check(models, s, b, d.value());
  if (!d.value().sd_ok) return ToolError{"detection design: unstable at the sample rate"};
  return d;
}

Result<DetectionDesign> design_matrix_detection(const std::vector<std::unique_ptr<DynModel>>& models,
                                                const Spec& spec, const Bounds& b, const ContactSpec& c) {
  if (models.empty()) return ToolError{"contact: no model"};
  const int n = models.front()->dof();
  for (const auto& [v, name] : {std::pair<const VectorXd*, const char*>{&c.disturbance_rate, "disturbance_rate"},
                                {&c.encoder_step, "encoder_step"},
                                {&c.noise_amplitude, "noise_amplitude"}}) {
    const std::string e = check_vector(*v, n, name, name == std::string("disturbance_rate"));
    if (!e.empty()) return ToolError{e + " (the detection design trades it against the noise)"};
  }
  if (!(spec.period_s > 0.0)) return ToolError{"contact: the spec's sample period must be > 0"};
  if (spec.actuation_delay_periods != 0)
    return ToolError{"detection design: the matrix certificate is for the loop without actuation delay"};
  const double T = spec.period_s;
  DetectionDesign out;

  // Samples of M^ over the box.
  const int samples = std::max(c.m_samples, 256);
  std::mt19937_64 rng(0x6d6261725f646574ull);
  std::vector<MatrixXd> mass(samples, MatrixXd(n, n)), mass_inv(samples);
  std::vector<VectorXd> qs(samples, VectorXd(n));
  VectorXd q(n);
  double s1 = 1e300, s2 = 0;
  for (int k = 0; k < samples; ++k) {
    box_sample(spec, n, k, rng, q);
    qs[k] = q;
    models.front()->mass(q, mass[k]);
    mass[k] = 0.5 * (mass[k] + mass[k].transpose());
    mass_inv[k] = linalg::inverse(mass[k]);
    const VectorXd e = linalg::symmetric_eigenvalues(mass[k]);
    if (!(e(0) > 0.0)) return ToolError{"detection design: M^ is not positive definite at a sample of the box"};
    s1 = std::min(s1, e(0));
    s2 = std::max(s2, e(n - 1));
  }
  out.samples = samples;
  out.spread_scalar = s2 / s1;

  // Mbar: the box centre or a sample, whichever spreads eig(Mbar M^-1) least over a strided
  // subset (then over every sample for the chosen one).
  auto spread_of = [&](const MatrixXd& mb, int stride, double* lo, double* hi, int* arg_lo, int* arg_hi) {
    double a = 1e300, z = 0;
    for (int k = 0; k < samples; k += stride) {
      const VectorXd e = generalized_eigenvalues(mb, mass[k]);
      if (e(0) < a) {
        a = e(0);
        if (arg_lo) *arg_lo = k;
      }
      if (e(n - 1) > z) {
        z = e(n - 1);
        if (arg_hi) *arg_hi = k;
      }
    }
    if (lo) *lo = a;
    if (hi) *hi = z;
    return z / a;
  };
  const int stride = std::max(1, samples / 512), cand_stride = std::max(1, samples / 64);
  VectorXd centre = 0.5 * (spec.q_min + spec.q_max);
  MatrixXd m_centre(n, n);
  models.front()->mass(centre, m_centre);
  m_centre = 0.5 * (m_centre + m_centre.transpose());
  out.spread_centre = spread_of(m_centre, stride, nullptr, nullptr, nullptr, nullptr);
  out.q_bar = centre;
  out.m_bar = m_centre;
  out.q_bar_is_centre = true;
  double best = out.spread_centre;
  for (int k = 0; k < samples; k += cand_stride) {
    const double sp = spread_of(mass[k], stride, nullptr, nullptr, nullptr, nullptr);
    if (sp < best) {
      best = sp;
      out.m_bar = mass[k];
      out.q_bar_is_centre = false;
      out.q_bar = qs[k];
    }
  }
  // Over every sample: the chosen one against the centre (kept if it is no worse).
  int arg_lo = 0, arg_hi = 0;
  out.spread_centre = spread_of(m_centre, 1, nullptr, nullptr, nullptr, nullptr);
  if (!out.q_bar_is_centre && spread_of(out.m_bar, 1, nullptr, nullptr, nullptr, nullptr) >= out.spread_centre) {
    out.q_bar = centre;
    out.m_bar = m_centre;
    out.q_bar_is_centre = true;
  }
  out.spread = spread_of(out.m_bar, 1, &out.lambda_min, &out.lambda_max, &arg_lo, &arg_hi);

  // G_s = Mbar M^-1(q_s); the LMI's vertices: a strided subset and the extreme samples.
  std::vector<MatrixXd> g(samples);
  for (int k = 0; k < samples; ++k) g[k] = out.m_bar * mass_inv[k];
  std::vector<int> vertex_ids;
  const long nv = std::max<long>(8, std::min<long>(spec.lmi_grid_points, samples));
  for (long k = 0; k < nv - 2; ++k) vertex_ids.push_back(static_cast<int>(k * samples / (nv - 2)));
  vertex_ids.push_back(arg_lo);
  vertex_ids.push_back(arg_hi);
  const double y_cap = (1.0 - kMonotoneMargin) / (T * out.lambda_max);
  const MatrixXd identity = MatrixXd::Identity(n, n);

  ContactSpec cn = c;
  cn.estimator = ContactEstimator::kNldo;
  // The design at y: the certificate (search: vertices only, coarse) and the NLDO's thresholds.
  auto design_at = [&](double y, bool final, MatrixCertificate& cert) -> Result<ContactThresholds> {
    std::vector<MatrixXd> vert, all;
    for (int k : vertex_ids) vert.push_back(identity - T * y * g[k]);
    if (final)
      for (int k = 0; k < samples; ++k) all.push_back(identity - T * y * g[k]);
    cert = sampled_matrix_certificate(vert, final ? all : vert, final ? 1e-10 : 1e-6, final ? 6 : 0);
    Design& d = out.design;
    d = Design{};
    d.method = Method::kSampledMaxRate;
    d.y = y * out.m_bar;
    d.x = linalg::inverse(d.y);
    d.y_norm = linalg::spectral_norm(d.y);
    d.x_norm = linalg::spectral_norm(d.x);
    d.noise_gain = d.y_norm / (spec.use_margin ? b.sigma1.bound : b.sigma1.sampled);
    d.sd_lambda_max = y * out.lambda_max;
    d.sd_bound = d.sd_lambda_max;
    d.sd_limit = 2.0 / T;
    d.sd_ok = T * d.sd_lambda_max < 2.0;
    d.sl_valid = cert.rho < 1.0;
    d.sl_mu_min = y * out.lambda_min;
    d.sl_mu_max = y * out.lambda_max;
    d.sl_rho = cert.rho;
    d.sl_spectral_lower = cert.spectral_lower;
    d.sl_p = cert.p;
    d.sl_lmi_solves = cert.solves;
    d.rate_sampled_lmi = cert.rho < 1.0 ? -std::log(cert.rho) / T : 0.0;
    if (!d.sl_valid) return ToolError{"detection design: no contraction certified"};
    if (final) return derive_contact_thresholds(models, spec, b, d, cn);
    // The search needs only the latency bound: rho, c and the model gain, formed as
    // derive_contact_thresholds forms them (its noise part is the costly one).
    ContactThresholds t;
    t.period_s = T;
    t.debounce_samples = c.debounce_samples;
    t.rho = d.sl_rho;
    const VectorXd ex = linalg::symmetric_eigenvalues(d.sl_p);
    t.coupling = std::sqrt(ex(n - 1) / ex(0));
    const double eps = c.model_error, scale = 1.0 / (1.0 - eps);
    t.level[0].model_gain = VectorXd::Constant(n, c.margin * eps * scale);
    t.latency_bound_s = contact_latency_bound(t, c.excess_factor);
    return t;
  };
  // The least y whose latency bound for excess_factor x the threshold is within the target
  // (bisection on ln y over [1e-3 y_cap, y_cap]; the cap if even it misses the target).
  auto bound_at = [&](double y) {
    MatrixCertificate cert;
    const Result<ContactThresholds> t = design_at(y, false, cert);
    return t ? t.value().latency_bound_s : std::numeric_limits<double>::infinity();
  };
  const double target = c.latency_target_s * (1.0 + 1e-9);
  double ly = std::log(y_cap);
  if (bound_at(y_cap) <= target) {
    double lo = std::log(1e-3 * y_cap), hi = ly;
    for (int i = 0; i < 40 && hi - lo > 1e-3; ++i) {
      const double mid = 0.5 * (lo + hi);
      (bound_at(std::exp(mid)) <= target ? hi : lo) = mid;
    }
    ly = hi;
  }
  out.y = std::exp(ly);
  // The final certificate is over every sample (the search's only over the vertices): if its
  // bound misses the target, y moves up in 1 % steps while the cap allows.
  Result<ContactThresholds> tn = design_at(out.y, true, out.certificate);
  while (tn && tn.value().latency_bound_s > target && out.y < y_cap) {
    out.y = std::min(1.01 * out.y, y_cap);
    tn = design_at(out.y, true, out.certificate);
  }
  if (!tn) return tn.error();
  out.objective = static_objective(tn.value());
  out.latency_bound_s = tn.value().latency_bound_s;
  out.latency_target_s = c.latency_target_s;
  out.latency_excess = c.excess_factor;
  out.rate = out.design.rate_sampled_lmi;
  out.rate_least = out.certificate.rho_least < 1.0 ? -std::log(out.certificate.rho_least) / T : 0.0;

  // The momentum observer, per joint by the same criterion: the scalar lag at rest crosses
  // (1 - 1/k_eff) k th after ceil(ln(1 - 1/k_eff) / ln(1 - T K)) samples (c = 1), so the least
  // K_i within the target is T K = 1 - (1 - 1/k_eff)^(1/n), n = floor(target / T) - (debounce - 1).
  // It is the same on every joint: the bound does not depend on the joint.
  out.momentum_gain = VectorXd(n);
  {
    const double gm = c.margin * c.model_error / (1.0 - c.model_error), k_eff = c.excess_factor * (1.0 - gm);
    const double steps = std::floor(c.latency_target_s / T + 1e-9) - (c.debounce_samples - 1);
    const double tk = k_eff > 1.0 && steps >= 1.0 ? (1.0 + 1e-9) * (1.0 - std::pow(1.0 - 1.0 / k_eff, 1.0 / steps)) : 1.0;
    for (int i = 0; i < n; ++i) out.momentum_gain(i) = std::min(tk, 1.0 - kMonotoneMargin) / T;
  }
  ContactSpec cm = c;
  cm.estimator = ContactEstimator::kMomentum;
  cm.momentum_gain = out.momentum_gain;
  const Result<ContactThresholds> tm = derive_contact_thresholds(models, spec, b, out.design, cm);
  if (!tm) return tm.error();
  out.momentum_objective = static_objective(tm.value());
  out.momentum_latency_bound_s = tm.value().latency_bound_s;
  return out;
}

std::string detection_text(const DetectionDesign& d) {
  std::ostringstream o;
  o << std::setprecision(5);
  const int n = static_cast<int>(d.q_bar.size());
  o << "Detection gain (matrix): Y = y Mbar, y = " << d.y << ", Mbar = M^(q_bar) at "
    << (d.q_bar_is_centre ? "the box centre" : "a sample") << ", q_bar =";
  for (int i = 0; i < n; ++i) o << " " << d.q_bar(i);
  o << "\n  eig(Mbar M^-1(q)) over " << d.samples << " samples in [" << d.lambda_min << ", " << d.lambda_max
    << "], spread " << d.spread << " (Mbar at the box centre " << d.spread_centre << "; Y = y I: sigma2/sigma1 "
    << d.spread_scalar << ")\n  monotone: dt y lambda_max = " << d.y * d.lambda_max * 2.0 / d.design.sd_limit
    << "; modes y lambda in [" << d.design.sl_mu_min << ", " << d.design.sl_mu_max << "] /s\n";
  o << "  certificate (CSDP, " << d.certificate.vertices << " vertices, " << d.certificate.cut_rounds
    << " cut rounds, " << d.certificate.solves << " solves): least rho " << std::setprecision(8)
    << d.certificate.rho_least << std::setprecision(5) << " (rate " << d.rate_least << " /s); used rho "
    << std::setprecision(8) << d.design.sl_rho << std::setprecision(5) << " (rate " << d.rate
    << " /s, over every sample), c = sqrt(cond P) = " << d.certificate.coupling << "\n";
  o << "  criterion: the least gain whose latency bound for " << d.latency_excess << " x the threshold is <= "
    << d.latency_target_s * 1e3 << " ms: NLDO " << d.latency_bound_s * 1e3 << " ms, momentum "
    << d.momentum_latency_bound_s * 1e3 << " ms with K =";
  for (int i = 0; i < d.momentum_gain.size(); ++i) o << " " << d.momentum_gain(i);
  o << "\n";
  return o.str();
}

std::string detection_json(const DetectionDesign& d) {
  json j = {{"y", d.y},
            {"q_bar", to_json(d.q_bar)},
            {"q_bar_is_centre", d.q_bar_is_centre},
            {"spread", d.spread},
            {"spread_centre", d.spread_centre},
            {"spread_scalar", d.spread_scalar},
            {"lambda_min", d.lambda_min},
            {"lambda_max", d.lambda_max},
            {"rho_least", d.certificate.rho_least},
            {"rate_least", d.rate_least},
            {"rho", d.design.sl_rho},
            {"rate", d.rate},
            {"coupling", d.certificate.coupling},
            {"vertices", d.certificate.vertices},
            {"latency_target_s", d.latency_target_s},
            {"latency_bound_s", d.latency_bound_s},
            {"momentum_latency_bound_s", d.momentum_latency_bound_s},
            {"momentum_gain", to_json(d.momentum_gain)},
            {"static_objective", d.objective},
            {"momentum_static_objective", d.momentum_objective}};
  json m = json::array();
  for (int i = 0; i < d.m_bar.rows(); ++i) m.push_back(to_json(d.m_bar.row(i).transpose()));
  j["m_bar"] = m;
  return j.dump();
}

Result<ContactSpec> parse_contact_spec(const std::string& json_text, const std::string& origin, const Robot& robot) {
  return detail::guarded(origin, [&] {
    json j;
    try {
      j = json::parse(json_text);
    } catch (const json::parse_error& e) {
      detail::fail(origin + ": not valid JSON: " + e.what());
    }
    if (!j.is_object()) detail::fail(origin + ": a contact spec is a JSON object");
    const int n = robot.n;
    auto vec = [&](const char* key, bool required) {
      if (!j.contains(key)) {
        if (required) detail::fail(origin + ": " + field_error(key, "missing"));
        return VectorXd();
      }
      const json& a = j.at(key);
      if (!a.is_array() || static_cast<int>(a.size()) != n)
        detail::fail(origin + ": " + field_error(key, "must be an array of " + std::to_string(n) + " numbers"));
      VectorXd v(n);
      for (int i = 0; i < n; ++i) {
        if (!a[i].is_number()) detail::fail(origin + ": " + field_error(std::string(key) + "[" + std::to_string(i) + "]", "not a number"));
        v(i) = a[i].get<double>();
      }
      return v;
    };
    auto num = [&](const char* key, double dflt) {
      if (!j.contains(key)) return dflt;
      if (!j.at(key).is_number()) detail::fail(origin + ": " + field_error(key, "not a number"));
      return j.at(key).get<double>();
    };
    ContactSpec c;
    c.coulomb = vec("coulomb", true);
    c.viscous = vec("viscous", true);
    c.payload_torque = vec("payload_torque", true);
    c.disturbance_rate = vec("disturbance_rate", true);
    c.encoder_step = vec("encoder_step", true);
    c.noise_amplitude = vec("noise_amplitude", true);
    c.momentum_gain = vec("momentum_gain", false);
    c.initial_disturbance = vec("initial_disturbance", false);
    c.model_error = num("model_error", 0.0);
    c.margin = num("margin", 1.0);
    c.collision_factor = num("collision_factor", 1.5);
    const double deb = num("debounce_samples", 3.0);
    if (!(deb >= 1.0 && deb <= 1000.0 && deb == std::floor(deb)))
      detail::fail(origin + ": " + field_error("debounce_samples", "must be a whole number in [1, 1000]"));
    c.debounce_samples = static_cast<int>(deb);
    c.excess_factor = num("excess_factor", 3.0);
    c.latency_target_s = num("latency_target_s", c.latency_target_s);
    if (!(c.latency_target_s > 0.0)) detail::fail(origin + ": " + field_error("latency_target_s", "must be > 0"));
    for (const auto& [key, v] : j.items()) {
      static const char* known[] = {"comment", "coulomb", "viscous", "payload_torque", "disturbance_rate", "encoder_step",
                                    "noise_amplitude", "momentum_gain", "initial_disturbance", "model_error", "margin",
                                    "collision_factor", "debounce_samples", "excess_factor", "latency_target_s"};
      bool ok = false;
      for (const char* k : known) ok = ok || key == k;
      if (!ok) detail::fail(origin + ": unknown field contact." + key);
    }
    return c;
  });
}

std::string contact_text(const ContactThresholds& t) {
  std::ostringstream o;
  o << std::setprecision(4);
  o << "Contact thresholds (" << contact_estimator_name(t.estimator) << "): free motion in the design box cannot cross them\n";
  o << "  contraction rho = " << std::setprecision(8) << t.rho << std::setprecision(4) << " per sample (rate " << t.rate
    << " /s), coupling c = " << t.coupling;
  if (t.estimator == ContactEstimator::kNldo)
    o << ", ||Y|| = " << t.y_norm << ", noise gain ||Y||/sigma1 = " << t.noise_gain
      << "; continuous Theorem 2 tracking ball " << t.theorem2_tracking;
  else {
    o << ", K =";
    for (int i = 0; i < t.n; ++i) o << " " << t.momentum_gain(i);
  }
  o << "\n  joint | friction  payload  tracking reversal noise    | static   velocity model | collision static\n";
  for (int i = 0; i < t.n; ++i) {
    o << "  " << std::setw(5) << i + 1 << " | " << std::setw(9) << t.friction(i) << std::setw(9) << t.payload(i)
      << std::setw(9) << t.tracking(i) << std::setw(9) << t.reversal(i) << std::setw(9) << t.noise(i) << "| "
      << std::setw(9) << t.level[0].static_part(i) << std::setw(9) << t.level[0].velocity_gain(i) << " "
      << std::setw(6) << t.level[0].model_gain(i) << " | " << t.level[1].static_part(i) << "\n";
  }
  o << "  armed after " << t.arming_time_s << " s; latency bound for " << t.latency_excess << " x the threshold: "
    << t.latency_bound_s * 1e3 << " ms (debounce " << t.debounce_samples << ")\n";
  return o.str();
}

std::string contact_json(const ContactThresholds& t) {
  auto level = [](const ContactLevel& l) {
    return json{{"static_part", to_json(l.static_part)}, {"velocity_gain", to_json(l.velocity_gain)},
                {"model_gain", to_json(l.model_gain)}};
  };
  json j = {{"estimator", contact_estimator_name(t.estimator)},
            {"period_s", t.period_s},
            {"parts", {{"friction", to_json(t.friction)}, {"payload", to_json(t.payload)}, {"tracking", to_json(t.tracking)},
                       {"reversal", to_json(t.reversal)}, {"noise", to_json(t.noise)}}},
            {"velocity_noise", to_json(t.velocity_noise)},
            {"noise_lowpass_gain", t.noise_lowpass_gain},
            {"contact", level(t.level[0])},
            {"collision", level(t.level[1])},
            {"rho", t.rho},
            {"coupling", t.coupling},
            {"rate", t.rate},
            {"theorem2_tracking", t.theorem2_tracking},
            {"arming_time_s", t.arming_time_s},
            {"latency_excess", t.latency_excess},
            {"latency_bound_s", t.latency_bound_s},
            {"debounce_samples", t.debounce_samples}};
  if (t.estimator == ContactEstimator::kMomentum) j["momentum_gain"] = to_json(t.momentum_gain);
  else j["y_norm"] = t.y_norm;
  return j.dump();
}

}  // namespace nldo_design
