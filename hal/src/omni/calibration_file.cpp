// JSON calibration file of the Omni (omni_calibration_file.hpp), with nlohmann-json.
#include "nldo_hal/omni/omni_calibration_file.hpp"

#include <cstring>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

namespace nldo::hal::omni {
namespace {

using nlohmann::json;

bool number(const json& j, const char* what, double& out, std::string& error) {
  if (!j.is_number()) {
    error = std::string(what) + " must be a number";
    return false;
  }
  out = j.get<double>();
  return true;
}

}  // namespace

bool parse_omni_calibration(const std::string& json_text, OmniCalibration& out, std::string& error) {
  const json j = json::parse(json_text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) {
    error = "not valid JSON";
    return false;
  }
  if (!j.is_object()) {
    error = "the top level must be an object";
    return false;
  }
  for (auto it = j.begin(); it != j.end(); ++it) {
    const std::string& k = it.key();
    if (k != "format" && k != "version" && k != "serial" && k != "home_angle_rad" && k != "motors") {
      error = "unknown key '" + k + "'";
      return false;
    }
  }
  if (!j.contains("format") || j["format"] != "nldo-omni-calibration") {
    error = "format must be \"nldo-omni-calibration\"";
    return false;
  }
  if (!j.contains("version") || !j["version"].is_number_integer() || j["version"].get<int>() != 1) {
    error = "version must be 1";
    return false;
  }
  OmniCalibration c;
  if (j.contains("serial")) {
    if (!j["serial"].is_string()) {
      error = "serial must be a string";
      return false;
    }
    const std::string s = j["serial"].get<std::string>();
    bool digits = s.size() == 11 || s.empty();
    for (char ch : s) digits = digits && ch >= '0' && ch <= '9';
    if (!digits) {
      error = "serial must be 11 digits (or empty)";
      return false;
    }
    std::memcpy(c.serial, s.c_str(), s.size() + 1);
  }
  if (!j.contains("home_angle_rad") || !j["home_angle_rad"].is_array() || j["home_angle_rad"].size() != 3) {
    error = "home_angle_rad must be an array of 3 numbers";
    return false;
  }
  for (int i = 0; i < 3; ++i)
    if (!number(j["home_angle_rad"][static_cast<std::size_t>(i)], "home_angle_rad[i]", c.home_angle_rad[i], error))
      return false;
  if (j.contains("motors")) {
    const json& m = j["motors"];
    if (!m.is_array() || m.size() != 3) {
      error = "motors must be an array of 3 objects";
      return false;
    }
    for (std::size_t i = 0; i < 3; ++i) {
      const json& mi = m[i];
      const std::string name = "motors[" + std::to_string(i) + "]";
      if (!mi.is_object() || mi.size() != 2 || !mi.contains("nm_per_count") || !mi.contains("sign")) {
        error = name + " must be {\"nm_per_count\": x, \"sign\": +-1}";
        return false;
      }
      if (!number(mi["nm_per_count"], (name + ".nm_per_count").c_str(), c.motor[i].nm_per_count, error)) return false;
      if (!mi["sign"].is_number_integer()) {
        error = name + ".sign must be 1 or -1";
        return false;
      }
      c.motor[i].sign = mi["sign"].get<int>();
    }
    c.torque_calibrated = true;
  }
  if (const char* why = validate(c); why[0] != '\0') {
    error = why;
    return false;
  }
  out = c;
  return true;
}

bool load_omni_calibration(const std::string& path, OmniCalibration& out, std::string& error) {
  std::ifstream f(path);
  if (!f) {
    error = "cannot open " + path;
    return false;
  }
  std::ostringstream ss;
  ss << f.rdbuf();
  if (!parse_omni_calibration(ss.str(), out, error)) {
    error = path + ": " + error;
    return false;
  }
  return true;
}

std::string omni_calibration_to_json(const OmniCalibration& c) {
  json j;
  j["format"] = "nldo-omni-calibration";
  j["version"] = 1;
  j["serial"] = std::string(c.serial);
  j["home_angle_rad"] = {c.home_angle_rad[0], c.home_angle_rad[1], c.home_angle_rad[2]};
  if (c.torque_calibrated) {
    j["motors"] = json::array();
    for (const MotorCalibration& m : c.motor) j["motors"].push_back({{"nm_per_count", m.nm_per_count}, {"sign", m.sign}});
  }
  return j.dump(2) + "\n";
}

}  // namespace nldo::hal::omni
