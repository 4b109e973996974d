// The design spec file (parse_spec, load_spec): its own file so that the readers of the
// design tool's inputs (robot.cpp, spec.cpp, urdf.cpp: nldo_design_files) build without the
// solvers.
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "design.hpp"
#include "failure.hpp"

namespace nldo_design {
namespace {

using json = nlohmann::json;

[[noreturn]] void bad(const std::string& origin, const std::string& field, const std::string& what) {
  detail::fail(origin + ": field '" + field + "': " + what);
}

double num(const json& j, const std::string& key, const std::string& origin) {
  const json& v = j.at(key);
  if (!v.is_number()) bad(origin, key, "expected a number");
  const double d = v.get<double>();
  if (!std::isfinite(d)) bad(origin, key, "not finite");
  return d;
}

VectorXd vec(const json& v, const std::string& field, int n, const std::string& origin) {
  if (!v.is_array() || static_cast<int>(v.size()) != n)
    bad(origin, field, "expected an array of " + std::to_string(n) + " numbers");
  VectorXd out(n);
  for (int i = 0; i < n; ++i) {
    if (!v[static_cast<size_t>(i)].is_number()) bad(origin, field + "[" + std::to_string(i) + "]", "expected a number");
    out(i) = v[static_cast<size_t>(i)].get<double>();
    if (!std::isfinite(out(i))) bad(origin, field + "[" + std::to_string(i) + "]", "not finite");
  }
  return out;
}

bool flag(const json& j, const std::string& key, const std::string& origin) {
  const json& v = j.at(key);
  if (!v.is_boolean()) bad(origin, key, "expected true or false");
  return v.get<bool>();
}

}  // namespace


const char* method_name(Method m) {
  switch (m) {
    case Method::kAnalytical: return "analytical";
    case Method::kLmiMinGain: return "lmi_min_gain";
    case Method::kLmiMaxRate: return "lmi_max_rate";
    case Method::kLmiSampled: return "lmi_sampled";
    case Method::kGiven: return "given";
    case Method::kSampledMaxRate: return "sampled_max_rate";
  }
  return "?";
}

namespace {

Spec read_spec(const std::string& text, const std::string& origin, const Robot& robot) {
  json j;
  try {
    j = json::parse(text);
  } catch (const json::parse_error& e) {
    detail::fail(origin + ": not valid JSON: " + e.what());
  }
  if (!j.is_object()) detail::fail(origin + ": expected a JSON object");
  const int n = robot.n;
  Spec s;
  if (!j.contains("method")) bad(origin, "method", "missing");
  const std::string m = j.at("method").is_string() ? j.at("method").get<std::string>() : "";
  if (m == "analytical") s.method = Method::kAnalytical;
  else if (m == "lmi_min_gain") s.method = Method::kLmiMinGain;
  else if (m == "lmi_max_rate") s.method = Method::kLmiMaxRate;
  else if (m == "lmi_sampled") s.method = Method::kLmiSampled;
  else if (m == "given") s.method = Method::kGiven;
  else if (m == "sampled_max_rate") s.method = Method::kSampledMaxRate;
  else bad(origin, "method", "must be analytical, lmi_min_gain, lmi_max_rate, lmi_sampled, given or sampled_max_rate");
  if (!j.contains("sample_period_s")) bad(origin, "sample_period_s", "missing");
  s.period_s = num(j, "sample_period_s", origin);
  if (!(s.period_s > 0.0 && s.period_s <= 1.0)) bad(origin, "sample_period_s", "must be in (0, 1] s (a period, not a rate in Hz)");
  if (j.contains("actuation_delay_periods")) {
    const double delay = num(j, "actuation_delay_periods", origin);
    if (delay != 0.0 && delay != 1.0)
      bad(origin, "actuation_delay_periods", "must be 0 (zero-order hold) or 1 (CiA 402 CST, SYNC after the RPDOs)");
    s.actuation_delay_periods = static_cast<int>(delay);
  }
  // sampled_max_rate maximises the sampled rate and refuses a maximum below beta.
  const bool needs_beta = s.method != Method::kLmiMaxRate && s.method != Method::kGiven;
  if (j.contains("beta")) s.beta = num(j, "beta", origin);
  else if (needs_beta) bad(origin, "beta", "missing (minimum convergence rate, 1/s)");
  if (!(s.beta > 0.0)) bad(origin, "beta", "must be > 0");
  if (j.contains("nu")) {
    s.nu = num(j, "nu", origin);
    if (!(s.nu > 0.0)) bad(origin, "nu", "must be > 0");
  } else if (s.method == Method::kLmiMaxRate) {
    bad(origin, "nu", "missing (cap Y <= nu I of (54))");
  }
  s.q_min = robot.q_min;
  s.q_max = robot.q_max;
  s.qd_max = robot.qd_max;
  if (j.contains("workspace")) {
    const json& w = j.at("workspace");
    if (!w.contains("q_min")) bad(origin, "workspace.q_min", "missing");
    if (!w.contains("q_max")) bad(origin, "workspace.q_max", "missing");
    s.q_min = vec(w.at("q_min"), "workspace.q_min", n, origin);
    s.q_max = vec(w.at("q_max"), "workspace.q_max", n, origin);
  }
  for (int i = 0; i < n; ++i)
    if (!(s.q_min(i) < s.q_max(i)))
      bad(origin, "workspace.q_min[" + std::to_string(i) + "]", "empty workspace: q_min >= q_max");
  if (j.contains("velocity_max")) s.qd_max = vec(j.at("velocity_max"), "velocity_max", n, origin);
  for (int i = 0; i < n; ++i)
    if (!(s.qd_max(i) > 0.0)) bad(origin, "velocity_max[" + std::to_string(i) + "]", "must be > 0");
  s.disturbance_max = robot.tau_max;
  if (j.contains("disturbance_max")) s.disturbance_max = vec(j.at("disturbance_max"), "disturbance_max", n, origin);
  if (j.contains("grid_points")) {
    s.grid_points = static_cast<long>(num(j, "grid_points", origin));
    if (s.grid_points < 2 || s.grid_points > 5000000) bad(origin, "grid_points", "must be in [2, 5e6]");
  }
  if (j.contains("lmi_grid_points")) {
    s.lmi_grid_points = static_cast<long>(num(j, "lmi_grid_points", origin));
    if (s.lmi_grid_points < 2 || s.lmi_grid_points > 100000) bad(origin, "lmi_grid_points", "must be in [2, 1e5]");
  }
  if (j.contains("use_margin")) s.use_margin = flag(j, "use_margin", origin);
  if (j.contains("parameter_box")) s.parameter_box = flag(j, "parameter_box", origin);
  if (j.contains("kappa")) s.kappa = num(j, "kappa", origin);
  if (j.contains("theta")) {
    s.theta = num(j, "theta", origin);
    if (!(s.theta > 0.0 && s.theta < 1.0)) bad(origin, "theta", "must be in (0, 1)");
  }
  if (j.contains("fixed_point_margin")) {
    s.fixed_point_margin = num(j, "fixed_point_margin", origin);
    if (!(s.fixed_point_margin >= 1.0)) bad(origin, "fixed_point_margin", "must be >= 1");
  }
  if (j.contains("y")) {
    const json& y = j.at("y");
    if (y.is_number()) {
      s.y_given = y.get<double>() * MatrixXd::Identity(n, n);
    } else if (y.is_array() && static_cast<int>(y.size()) == n) {
      s.y_given.resize(n, n);
      for (int r = 0; r < n; ++r) s.y_given.row(r) = vec(y[static_cast<size_t>(r)], "y[" + std::to_string(r) + "]", n, origin).transpose();
    } else {
      bad(origin, "y", "expected a number (Y = y I) or an n x n array");
    }
  } else if (s.method == Method::kGiven) {
    bad(origin, "y", "missing (method given)");
  }
  // Computed torque for the range analysis: defaults are a project choice (stated in the report).
  s.kp = VectorXd::Constant(n, 100.0);
  s.kd = VectorXd::Constant(n, 20.0);
  s.e_max = VectorXd::Constant(n, 0.1);
  s.ed_max = s.qd_max;
  s.qdd_max = 2.0 * s.qd_max;
  if (j.contains("ctc")) {
    const json& c = j.at("ctc");
    if (c.contains("kp")) s.kp = vec(c.at("kp"), "ctc.kp", n, origin);
    if (c.contains("kd")) s.kd = vec(c.at("kd"), "ctc.kd", n, origin);
    if (c.contains("e_max")) s.e_max = vec(c.at("e_max"), "ctc.e_max", n, origin);
    if (c.contains("ed_max")) s.ed_max = vec(c.at("ed_max"), "ctc.ed_max", n, origin);
    if (c.contains("qdd_max")) s.qdd_max = vec(c.at("qdd_max"), "ctc.qdd_max", n, origin);
  }
  return s;
}

}  // namespace

// The field checks above throw detail::Failure from deep inside the parse; guarded() returns it.
Result<Spec> parse_spec(const std::string& text, const std::string& origin, const Robot& robot) {
  return detail::guarded(origin, [&] { return read_spec(text, origin, robot); });
}

Result<Spec> load_spec(const std::string& path, const Robot& robot) {
  std::ifstream f(path);
  if (!f) return ToolError{path + ": cannot open"};
  std::stringstream ss;
  ss << f.rdbuf();
  return parse_spec(ss.str(), path, robot);
}

}  // namespace nldo_design
