// JSON -> AppConfig (nldo_fw/linux/app_config.hpp). Runs once, before the loop; nlohmann's
// parse error is the only exception and it is turned into a value here.
#include "nldo_fw/linux/app_config.hpp"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <initializer_list>
#include <limits>
#include <sstream>

#include <nlohmann/json.hpp>

namespace nldo::fw::linux_app {
namespace {

using nlohmann::json;

// Collects the first error; every reader returns false once an error is set.
class Reader {
 public:
  bool failed() const { return !error_.empty(); }
  const std::string& error() const { return error_; }
  bool fail(const std::string& path, const std::string& what) {
    if (error_.empty()) error_ = path + ": " + what;
    return false;
  }

  // The object at `path` has only the listed keys.
  bool only_keys(const json& obj, const std::string& path, std::initializer_list<const char*> keys) {
    if (!obj.is_object()) return fail(path.empty() ? "(top level)" : path, "expected an object");
    for (auto it = obj.begin(); it != obj.end(); ++it) {
      bool known = false;
      for (const char* k : keys) known = known || it.key() == k;
      if (!known) return fail(join(path, it.key()), "unknown field (allowed: " + list(keys) + ")");
    }
    return true;
  }

  const json* child(const json& obj, const std::string& path, const char* key, bool required) {
    const auto it = obj.find(key);
    if (it == obj.end()) {
      if (required) fail(join(path, key), "missing (required)");
      return nullptr;
    }
    return &*it;
  }

  bool number(const json& obj, const std::string& path, const char* key, bool required, double lo, double hi,
              double& out) {
    const json* v = child(obj, path, key, required);
    if (v == nullptr) return !failed();
    return number_value(*v, join(path, key), lo, hi, out);
  }

  bool integer(const json& obj, const std::string& path, const char* key, bool required, std::int64_t lo,
               std::int64_t hi, std::int64_t& out) {
    const json* v = child(obj, path, key, required);
    if (v == nullptr) return !failed();
    const std::string p = join(path, key);
    if (!v->is_number_integer()) return fail(p, "expected an integer");
    if (v->is_number_unsigned() && v->get<std::uint64_t>() > static_cast<std::uint64_t>(hi))
      return fail(p, "out of range [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
    const std::int64_t x = v->get<std::int64_t>();
    if (x < lo || x > hi) return fail(p, "out of range [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
    out = x;
    return true;
  }

  bool boolean(const json& obj, const std::string& path, const char* key, bool& out) {
    const json* v = child(obj, path, key, false);
    if (v == nullptr) return !failed();
    if (!v->is_boolean()) return fail(join(path, key), "expected true or false");
    out = v->get<bool>();
    return true;
  }

  bool string(const json& obj, const std::string& path, const char* key, bool required, std::string& out) {
    const json* v = child(obj, path, key, required);
    if (v == nullptr) return !failed();
    if (!v->is_string() || v->get<std::string>().empty()) return fail(join(path, key), "expected a non-empty string");
    out = v->get<std::string>();
    return true;
  }

  // A number or an array of numbers (scalar_ok) / an array of numbers.
  bool numbers(const json& obj, const std::string& path, const char* key, bool required, bool scalar_ok, double lo,
               double hi, std::vector<double>& out) {
    const json* v = child(obj, path, key, required);
    if (v == nullptr) return !failed();
    const std::string p = join(path, key);
    out.clear();
    if (v->is_number() && scalar_ok) {
      double x = 0.0;
      if (!number_value(*v, p, lo, hi, x)) return false;
      out.push_back(x);
      return true;
    }
    if (!v->is_array() || v->empty()) return fail(p, scalar_ok ? "expected a number or a non-empty array of numbers"
                                                               : "expected a non-empty array of numbers");
    for (std::size_t i = 0; i < v->size(); ++i) {
      double x = 0.0;
      if (!number_value((*v)[i], p + "[" + std::to_string(i) + "]", lo, hi, x)) return false;
      out.push_back(x);
    }
    return true;
  }

  static std::string join(const std::string& path, const std::string& key) { return path.empty() ? key : path + "." + key; }

 private:
  bool number_value(const json& v, const std::string& p, double lo, double hi, double& out) {
    if (!v.is_number()) return fail(p, "expected a number");
    const double x = v.get<double>();
    if (!std::isfinite(x) || x < lo || x > hi) {
      std::ostringstream s;
      s << "out of range [" << lo << ", " << hi << "] (got " << x << ")";
      return fail(p, s.str());
    }
    out = x;
    return true;
  }
  static std::string list(std::initializer_list<const char*> keys) {
    std::string s;
    for (const char* k : keys) s += (s.empty() ? "" : ", ") + std::string(k);
    return s;
  }
  std::string error_;
};

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kMax = std::numeric_limits<double>::max();

void parse_sim(Reader& r, const json& s, const std::string& path, SimSection& out) {
  if (!r.only_keys(s, path, {"substeps", "payload_n", "friction", "trajectory_s", "homed"})) return;
  std::int64_t substeps = out.substeps;
  r.integer(s, path, "substeps", false, 10, 100000, substeps);
  out.substeps = static_cast<int>(substeps);
  r.number(s, path, "payload_n", false, 0.0, 1e4, out.payload_n);
  r.boolean(s, path, "friction", out.friction);
  r.number(s, path, "trajectory_s", false, 1e-3, 1e6, out.trajectory_s);
  r.boolean(s, path, "homed", out.homed);
}

void parse_reference(Reader& r, const json& s, ReferenceSection& out) {
  const std::string path = "reference";
  if (!s.is_object()) {
    r.fail(path, "expected an object");
    return;
  }
  std::string kind;
  if (!r.string(s, path, "kind", true, kind)) return;
  if (kind == "hold") {
    if (!r.only_keys(s, path, {"kind"})) return;
    out.kind = ReferenceKind::kHold;
  } else if (kind == "move") {
    if (!r.only_keys(s, path, {"kind", "target", "duration_s"})) return;
    out.kind = ReferenceKind::kMove;
    r.numbers(s, path, "target", true, false, -1e6, 1e6, out.target);
    r.number(s, path, "duration_s", true, 1e-3, 1e6, out.duration_s);
  } else if (kind == "sinusoid") {
    if (!r.only_keys(s, path, {"kind", "amplitude", "frequency_hz", "ramp_s"})) return;
    out.kind = ReferenceKind::kSinusoid;
    r.numbers(s, path, "amplitude", true, false, -1e3, 1e3, out.amplitude);
    r.numbers(s, path, "frequency_hz", true, false, 0.0, 1e3, out.frequency_hz);
    r.number(s, path, "ramp_s", false, 0.0, 1e6, out.ramp_s);
  } else {
    r.fail("reference.kind", "expected \"hold\", \"move\" or \"sinusoid\" (got \"" + kind + "\")");
  }
}

}  // namespace

ConfigStatus parse_app_config(const std::string& json_text, const std::string& expected_backend, AppConfig& out) {
  json j;
  try {
    j = json::parse(json_text, nullptr, true, /*ignore_comments=*/true);
  } catch (const json::exception& e) {  // parse_error, and out_of_range for a number beyond double
    return {false, std::string("not valid JSON: ") + e.what()};
  }
  AppConfig c;
  Reader r;
  r.only_keys(j, "", {"period_us", "realtime", "run", "controller", "loop", "telemetry", "reference", "contact", "backend"});

  std::int64_t i64 = 0;
  if (r.integer(j, "", "period_us", true, 50, 1000000, i64)) c.period_us = static_cast<std::uint32_t>(i64);

  if (const json* rt = r.child(j, "", "realtime", true); rt != nullptr && r.only_keys(*rt, "realtime", {"priority", "lock_memory", "cpu"})) {
    i64 = c.rt_priority;
    if (r.integer(*rt, "realtime", "priority", true, 1, 99, i64)) c.rt_priority = static_cast<int>(i64);
    r.boolean(*rt, "realtime", "lock_memory", c.lock_memory);
    i64 = c.cpu;
    if (r.integer(*rt, "realtime", "cpu", false, -1, 1023, i64)) c.cpu = static_cast<int>(i64);
  }

  if (const json* run = r.child(j, "", "run", false); run != nullptr && r.only_keys(*run, "run", {"duration_s", "cycles", "auto_enable", "exit_on_fault"})) {
    r.number(*run, "run", "duration_s", false, 0.0, 1e9, c.duration_s);
    i64 = 0;
    if (r.integer(*run, "run", "cycles", false, 0, std::numeric_limits<std::int64_t>::max(), i64)) c.cycles = static_cast<std::uint64_t>(i64);
    r.boolean(*run, "run", "auto_enable", c.auto_enable);
    r.boolean(*run, "run", "exit_on_fault", c.exit_on_fault);
  }

  if (const json* ctl = r.child(j, "", "controller", true);
      ctl != nullptr && r.only_keys(*ctl, "controller", {"kp", "kv", "observer", "compensation", "torque_limit_nm", "q_min", "q_max", "qd_abs_max"})) {
    const std::string p = "controller";
    r.numbers(*ctl, p, "kp", true, false, 0.0, 1e9, c.kp);
    r.numbers(*ctl, p, "kv", true, false, 0.0, 1e9, c.kv);
    if (const json* obs = r.child(*ctl, p, "observer", true); obs != nullptr && r.only_keys(*obs, "controller.observer", {"y"}))
      r.numbers(*obs, "controller.observer", "y", true, true, -1e9, 1e9, c.observer_y);
    std::string comp = "shared_model";
    if (r.string(*ctl, p, "compensation", false, comp)) {
      if (comp == "shared_model") c.compensation = true;
      else if (comp == "none") c.compensation = false;
      else r.fail("controller.compensation", "expected \"shared_model\" or \"none\" (got \"" + comp + "\")");
    }
    r.numbers(*ctl, p, "torque_limit_nm", false, false, 1e-9, kInf, c.torque_limit_nm);
    r.numbers(*ctl, p, "q_min", false, false, -kMax, kMax, c.q_min);
    r.numbers(*ctl, p, "q_max", false, false, -kMax, kMax, c.q_max);
    r.numbers(*ctl, p, "qd_abs_max", false, false, 1e-9, kMax, c.qd_abs_max);
  }

  if (const json* loop = r.child(j, "", "loop", false);
      loop != nullptr && r.only_keys(*loop, "loop", {"timeout_us", "max_stale_cycles", "enable_mask", "require_homed"})) {
    i64 = static_cast<std::int64_t>(c.timeout_us);
    if (r.integer(*loop, "loop", "timeout_us", false, 1, 60000000, i64)) c.timeout_us = static_cast<std::uint64_t>(i64);
    i64 = c.max_stale_cycles;
    if (r.integer(*loop, "loop", "max_stale_cycles", false, 1, 1000000, i64)) c.max_stale_cycles = static_cast<std::uint32_t>(i64);
    i64 = 0;
    if (r.integer(*loop, "loop", "enable_mask", false, 1, 0xFFFFFFFF, i64)) c.enable_mask = static_cast<std::uint32_t>(i64);
    r.boolean(*loop, "loop", "require_homed", c.require_homed);
  }

  if (const json* tel = r.child(j, "", "telemetry", true); tel != nullptr && r.only_keys(*tel, "telemetry", {"path"}))
    r.string(*tel, "telemetry", "path", true, c.telemetry_path);

  if (const json* ref = r.child(j, "", "reference", false); ref != nullptr) parse_reference(r, *ref, c.reference);

  if (const json* ct = r.child(j, "", "contact", false);
      ct != nullptr && r.only_keys(*ct, "contact", {"contact_nm", "collision_nm", "velocity_gain", "model_gain", "debounce_samples",
                                                    "release_samples", "release_ratio", "reaction", "stop_time_s"})) {
    const std::string p = "contact";
    ContactSection& k = c.contact;
    k.enabled = true;
    r.numbers(*ct, p, "contact_nm", true, false, 1e-9, kMax, k.contact_nm);
    r.numbers(*ct, p, "collision_nm", true, false, 1e-9, kMax, k.collision_nm);
    r.numbers(*ct, p, "velocity_gain", false, false, 0.0, kMax, k.velocity_gain);
    r.numbers(*ct, p, "model_gain", false, false, 0.0, kMax, k.model_gain);
    i64 = k.debounce_samples;
    if (r.integer(*ct, p, "debounce_samples", false, 1, 100000, i64)) k.debounce_samples = static_cast<int>(i64);
    i64 = k.release_samples;
    if (r.integer(*ct, p, "release_samples", false, 1, 100000, i64)) k.release_samples = static_cast<int>(i64);
    r.number(*ct, p, "release_ratio", false, 1e-9, 1.0, k.release_ratio);
    std::string reaction = "none";
    if (r.string(*ct, p, "reaction", false, reaction)) {
      if (reaction == "none") k.reaction = ContactReaction::kNone;
      else if (reaction == "stop0") k.reaction = ContactReaction::kStop0;
      else if (reaction == "stop1") k.reaction = ContactReaction::kStop1;
      else if (reaction == "reflex_hold") k.reaction = ContactReaction::kReflexHold;
      else r.fail("contact.reaction", "expected \"none\", \"stop0\", \"stop1\" or \"reflex_hold\" (got \"" + reaction + "\")");
    }
    r.number(*ct, p, "stop_time_s", false, 1e-6, 1000.0, k.stop_time_s);
  }

  if (const json* be = r.child(j, "", "backend", true); be != nullptr) {
    if (!be->is_object() || be->size() != 1) {
      r.fail("backend", "expected an object with exactly one key, the backend (\"" + expected_backend + "\")");
    } else {
      c.backend = be->begin().key();
      const std::string p = "backend." + c.backend;
      if (c.backend != expected_backend) {
        r.fail(p, "this binary is built for the \"" + expected_backend + "\" backend");
      } else {
        // Kept as text for the backend's own parser (hal/can: parse_can_config; hal/omni:
        // parse_omni_calibration), which the backend's main calls and prefixes with `p`.
        c.backend_section_json = be->begin().value().dump();
        if (c.backend == "sim") parse_sim(r, be->begin().value(), p, c.sim);
        else if (c.backend != "can" && c.backend != "omni") r.fail(p, "unknown backend (sim, can, omni)");
        else if (c.reference.kind == ReferenceKind::kNone)
          r.fail("reference", "missing (required for the " + c.backend +
                                  " backend: a real arm must start from its first measured position; "
                                  "e.g. {\"kind\": \"hold\"})");
      }
    }
  }

  if (r.failed()) return {false, r.error()};
  out = c;
  return {};
}

ConfigStatus load_app_config(const std::string& path, const std::string& expected_backend, AppConfig& out) {
  std::ifstream in(path);
  if (!in) return {false, path + ": cannot open"};
  std::ostringstream text;
  text << in.rdbuf();
  ConfigStatus s = parse_app_config(text.str(), expected_backend, out);
  if (!s.ok) s.error = path + ": " + s.error;
  return s;
}

ConfigStatus check_joint_count(const AppConfig& c, int dof) {
  const std::size_t n = static_cast<std::size_t>(dof);
  const auto need = [&](const std::vector<double>& v, const char* name, bool optional) -> ConfigStatus {
    if ((optional && v.empty()) || v.size() == n) return {};
    return {false, std::string(name) + ": expected " + std::to_string(n) + " values (one per joint), got " +
                       std::to_string(v.size())};
  };
  for (const ConfigStatus& s : {need(c.kp, "controller.kp", false), need(c.kv, "controller.kv", false),
                                need(c.torque_limit_nm, "controller.torque_limit_nm", true),
                                need(c.q_min, "controller.q_min", true), need(c.q_max, "controller.q_max", true),
                                need(c.qd_abs_max, "controller.qd_abs_max", true)})
    if (!s.ok) return s;
  const std::size_t ny = c.observer_y.size();
  if (ny != 1 && ny != n && ny != n * n)
    return {false, "controller.observer.y: expected 1 (y I), " + std::to_string(n) + " (diagonal) or " +
                       std::to_string(n * n) + " (row-major) values, got " + std::to_string(ny)};
  if (!c.q_min.empty() && !c.q_max.empty())
    for (std::size_t i = 0; i < n; ++i)
      if (!(c.q_min[i] < c.q_max[i]))
        return {false, "controller.q_min[" + std::to_string(i) + "]: must be below controller.q_max[" + std::to_string(i) + "]"};
  const ReferenceSection& ref = c.reference;
  for (const ConfigStatus& s : {need(ref.target, "reference.target", true), need(ref.amplitude, "reference.amplitude", true),
                                need(ref.frequency_hz, "reference.frequency_hz", true)})
    if (!s.ok) return s;
  if (!ref.target.empty())
    for (std::size_t i = 0; i < n; ++i)
      if ((!c.q_min.empty() && ref.target[i] < c.q_min[i]) || (!c.q_max.empty() && ref.target[i] > c.q_max[i]))
        return {false, "reference.target[" + std::to_string(i) + "]: outside controller.q_min/q_max"};
  const ContactSection& ct = c.contact;
  for (const ConfigStatus& s : {need(ct.contact_nm, "contact.contact_nm", true), need(ct.collision_nm, "contact.collision_nm", true),
                                need(ct.velocity_gain, "contact.velocity_gain", true),
                                need(ct.model_gain, "contact.model_gain", true)})
    if (!s.ok) return s;
  if (ct.enabled)
    for (std::size_t i = 0; i < n; ++i)
      if (ct.collision_nm[i] < ct.contact_nm[i])
        return {false, "contact.collision_nm[" + std::to_string(i) + "]: must be >= contact.contact_nm[" + std::to_string(i) + "]"};
  if (dof < 32 && c.enable_mask >= (1u << dof))
    return {false, "loop.enable_mask: has bits beyond joint " + std::to_string(dof - 1)};
  return {};
}

int load_cli_and_config(int argc, const char* const* argv, const char* program, const char* backend, int dof,
                        const char* backend_help, CliOptions& cli, AppConfig& config) {
  if (const CliStatus s = parse_cli(argc, argv, cli); !s.ok) {
    std::fprintf(stderr, "%s: %s\n%s", program, s.error.c_str(), cli_usage());
    return kExitUsage;
  }
  if (cli.help) {
    std::fputs(cli_usage(), stdout);
    if (backend_help != nullptr) std::fputs(backend_help, stdout);
    return kExitOk;
  }
  if (const ConfigStatus s = load_app_config(cli.config_path, backend, config); !s.ok) {
    std::fprintf(stderr, "%s: %s\n", program, s.error.c_str());
    return kExitConfig;
  }
  if (const ConfigStatus s = check_joint_count(config, dof); !s.ok) {
    std::fprintf(stderr, "%s: %s: %s\n", program, cli.config_path.c_str(), s.error.c_str());
    return kExitConfig;
  }
  return -1;
}

}  // namespace nldo::fw::linux_app
