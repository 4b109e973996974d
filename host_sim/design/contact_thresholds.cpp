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

// max over sampled q of |(M^(q) delta)_i| per joint, +10 % for the points between samples.
VectorXd mass_times_delta_max(const DynModel& m, const Spec& s, const VectorXd& delta, int samples) {
  const int n = m.dof();
  std::mt19937_64 rng(0x6d6173735f6d6178ull);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  VectorXd best = VectorXd::Zero(n), q(n);
  MatrixXd mass(n, n);
  for (int k = 0; k < samples; ++k) {
    for (int i = 0; i < n; ++i) {
      const double lo = s.q_min(i), hi = s.q_max(i);
      // corners first (k < 2^n), then uniform points
      q(i) = k < (1 << std::min(n, 12)) ? ((k >> i) & 1 ? hi : lo) : lo + (hi - lo) * u(rng);
    }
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
    const VectorXd ex = linalg::symmetric_eigenvalues(d.x);
    t.coupling = std::sqrt(ex(n - 1) / ex(0));
    t.tracking = VectorXd::Constant(n, t.coupling * c.disturbance_rate.norm() * T / (1.0 - t.rho));
    t.reversal = VectorXd::Constant(n, t.coupling * 2.0 * scale * c.coulomb.norm());
    // Low-pass gain of the filtered copy: the l1 norm of a scalar mode's response,
    // dt mu / (1 - |1 - dt mu|): 1 for a monotone mode, dt mu / (2 - dt mu) for a ringing one.
    double lowpass = 1.0;
    for (double mu : {d.sl_mu_min, d.sl_mu_max}) {
      const double a = T * mu;
      if (a > 1.0) lowpass = std::max(lowpass, a / (2.0 - a));
    }
    t.noise_lowpass_gain = lowpass;
    const VectorXd y_delta = d.y * t.velocity_noise;
    t.noise = y_delta.cwiseAbs().array() + lowpass * (d.y.cwiseAbs() * t.velocity_noise).norm();
    // The continuous Theorem 2 ball for ||kappa||, in the 2-norm (W's level set): reported only.
    const double sigma1 = spec.use_margin ? b.sigma1.bound : b.sigma1.sampled;
    const double sigma2 = spec.use_margin ? b.sigma2.bound : b.sigma2.sampled;
    const double xn2 = d.x_norm * d.x_norm;
    const double xtx_min = linalg::symmetric_eigenvalues(d.x.transpose() * d.x)(0);
    const double ball = 2.0 * c.disturbance_rate.norm() * sigma2 * xn2 / (spec.theta * std::max(d.gamma_scalar, 1e-300));
    t.theorem2_tracking = ball * std::sqrt(sigma2 * xn2 / (sigma1 * xtx_min));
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
    for (const auto& [key, v] : j.items()) {
      static const char* known[] = {"comment", "coulomb", "viscous", "payload_torque", "disturbance_rate", "encoder_step",
                                    "noise_amplitude", "momentum_gain", "initial_disturbance", "model_error", "margin",
                                    "collision_factor", "debounce_samples", "excess_factor"};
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
