// backend.omni -> OmniBackendConfig + OmniCalibration (nldo_fw/linux/omni_section.hpp). Configure time.
#include "nldo_fw/linux/omni_section.hpp"

#include <cmath>
#include <cstdint>
#include <initializer_list>

#include <nlohmann/json.hpp>

#include "nldo_hal/omni/omni_calibration_file.hpp"
#include "nldo_hal/omni/raw1394_transport.hpp"

namespace nldo::fw::linux_app {

namespace {
using nlohmann::json;

std::string folder_of(const std::string& path) {
  const std::size_t slash = path.rfind('/');
  return slash == std::string::npos ? std::string() : path.substr(0, slash + 1);
}

// Reads optional fields of `s`, the first error kept in `error` (named "backend.omni.<key>").
struct Fields {
  const json& s;
  std::string error;
  bool ok() const { return error.empty(); }
  bool fail(const std::string& key, const std::string& what) {
    if (error.empty()) error = "backend.omni." + key + ": " + what;
    return false;
  }
  template <class Int>
  void integer(const char* key, std::int64_t lo, std::int64_t hi, Int& out) {
    if (!s.contains(key) || !ok()) return;
    const json& v = s[key];
    if (!v.is_number_integer()) return (void)fail(key, "expected an integer");
    const std::int64_t x = v.get<std::int64_t>();
    if (x < lo || x > hi || (v.is_number_unsigned() && v.get<std::uint64_t>() > static_cast<std::uint64_t>(hi)))
      return (void)fail(key, "out of range [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
    out = static_cast<Int>(x);
  }
  void number(const char* key, double lo, double hi, double& out) {
    if (!s.contains(key) || !ok()) return;
    const json& v = s[key];
    if (!v.is_number() || !std::isfinite(v.get<double>()) || v.get<double>() < lo || v.get<double>() > hi)
      return (void)fail(key, "expected a number in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
    out = v.get<double>();
  }
  void boolean(const char* key, bool& out) {
    if (!s.contains(key) || !ok()) return;
    if (!s[key].is_boolean()) return (void)fail(key, "expected true or false");
    out = s[key].get<bool>();
  }
};
}  // namespace

ConfigStatus parse_omni_section(const AppConfig& config, const std::string& config_path, OmniSection& out) {
  if (config.backend != "omni") return {false, "backend: expected an \"omni\" section"};
  const json s = json::parse(config.backend_section_json, nullptr, false);
  if (!s.is_object()) return {false, "backend.omni: expected an object"};
  Fields f{s, {}};
  const std::initializer_list<const char*> keys = {"port", "calibration_file", "calibration", "receive_timeout_us",
                                                   "no_data_timeout_us", "stuck_timeout_us", "max_lost_packets",
                                                   "max_counts_per_packet", "velocity_window", "locked_joint_tolerance_rad",
                                                   "write_register_20010", "toggle_enable_bit"};
  for (auto it = s.begin(); it != s.end(); ++it) {
    bool known = false;
    for (const char* k : keys) known = known || it.key() == k;
    if (!known) return {false, "backend.omni." + it.key() + ": unknown field"};
  }
  OmniSection o;
  o.backend.period_s = static_cast<double>(config.period_us) * 1e-6;
  f.integer("port", 0, 63, o.backend.port);
  f.integer("receive_timeout_us", 1, 1000000, o.backend.receive_timeout_us);
  f.integer("no_data_timeout_us", 1, 10000000, o.backend.no_data_timeout_us);
  f.integer("stuck_timeout_us", 1, 10000000, o.backend.stuck_timeout_us);
  f.integer("max_lost_packets", 0, 1000000, o.backend.max_lost_packets);
  f.integer("max_counts_per_packet", 1, 32767, o.backend.max_counts_per_packet);
  f.integer("velocity_window", 1, hal::omni::OmniBackend<hal::omni::Raw1394Transport, double, 2>::kVelocityHistory - 1,
            o.backend.velocity_window);
  f.number("locked_joint_tolerance_rad", 1e-6, 3.2, o.backend.locked_joint_tolerance_rad);
  f.boolean("write_register_20010", o.backend.write_register_20010);
  f.boolean("toggle_enable_bit", o.backend.toggle_enable_bit);
  if (!f.ok()) return {false, f.error};

  const bool has_file = s.contains("calibration_file"), has_inline = s.contains("calibration");
  if (has_file == has_inline) return {false, "backend.omni: give exactly one of calibration_file and calibration"};
  std::string err;
  if (has_file) {
    if (!s["calibration_file"].is_string() || s["calibration_file"].get<std::string>().empty())
      return {false, "backend.omni.calibration_file: expected a non-empty string"};
    std::string file = s["calibration_file"].get<std::string>();
    if (file[0] != '/') file = folder_of(config_path) + file;
    if (!hal::omni::load_omni_calibration(file, o.calibration, err))
      return {false, "backend.omni.calibration_file (" + file + "): " + err};
    o.calibration_source = file;
  } else {
    if (!hal::omni::parse_omni_calibration(s["calibration"].dump(), o.calibration, err))
      return {false, "backend.omni.calibration: " + err};
    o.calibration_source = "inline";
  }
  out = o;
  return {};
}

}  // namespace nldo::fw::linux_app
