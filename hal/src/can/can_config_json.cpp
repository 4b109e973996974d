// JSON -> CanMasterConfig (see the header and configs/README.md).
#include "nldo_hal/can/can_config_json.hpp"

#include <cstdio>
#include <cstring>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "nldo_hal/can/bus_load.hpp"

namespace nldo::hal::can {
namespace {

using nlohmann::json;

struct ParseError {
  std::string text;
};

[[noreturn]] void fail(const std::string& path, const std::string& what) { throw ParseError{path + ": " + what}; }

void check_keys(const json& j, const std::string& path, std::initializer_list<const char*> allowed) {
  if (!j.is_object()) fail(path, "must be an object");
  for (auto it = j.begin(); it != j.end(); ++it) {
    bool ok = false;
    for (const char* a : allowed) ok = ok || it.key() == a;
    if (!ok) fail(path + "." + it.key(), "unknown key");
  }
}

double get_number(const json& j, const std::string& path) {
  if (!j.is_number()) fail(path, "must be a number");
  return j.get<double>();
}

// An integer, given as a JSON integer or a "0x..." string.
long long get_int(const json& j, const std::string& path, long long lo, long long hi) {
  long long v = 0;
  if (j.is_number_integer()) {
    v = j.get<long long>();
  } else if (j.is_string()) {
    const std::string s = j.get<std::string>();
    char* end = nullptr;
    v = std::strtoll(s.c_str(), &end, 0);
    if (s.empty() || *end != '\0') fail(path, "must be an integer (got \"" + s + "\")");
  } else {
    fail(path, "must be an integer");
  }
  if (v < lo || v > hi) fail(path, "must be in " + std::to_string(lo) + " .. " + std::to_string(hi) + " (got " + std::to_string(v) + ")");
  return v;
}

bool get_bool(const json& j, const std::string& path) {
  if (!j.is_boolean()) fail(path, "must be true or false");
  return j.get<bool>();
}

template <class T>
void opt_int(const json& j, const char* key, const std::string& path, T& out, long long lo, long long hi) {
  if (j.contains(key)) out = static_cast<T>(get_int(j.at(key), path + "." + key, lo, hi));
}
void opt_number(const json& j, const char* key, const std::string& path, double& out) {
  if (j.contains(key)) out = get_number(j.at(key), path + "." + key);
}

PdoMap parse_map(const json& j, const std::string& path) {
  if (!j.is_array() || j.empty() || j.size() > kMaxPdoEntries) fail(path, "must be an array of 1..8 mapped objects");
  PdoMap m;
  m.count = static_cast<int>(j.size());
  for (std::size_t e = 0; e < j.size(); ++e) {
    const std::string p = path + "[" + std::to_string(e) + "]";
    check_keys(j[e], p, {"index", "sub", "bits"});
    if (!j[e].contains("index") || !j[e].contains("bits")) fail(p, "needs index and bits");
    m.entries[e].index = static_cast<std::uint16_t>(get_int(j[e].at("index"), p + ".index", 1, 0xFFFF));
    m.entries[e].sub = static_cast<std::uint8_t>(j[e].contains("sub") ? get_int(j[e].at("sub"), p + ".sub", 0, 255) : 0);
    m.entries[e].bits = static_cast<std::uint8_t>(get_int(j[e].at("bits"), p + ".bits", 8, 32));
  }
  return m;
}

void parse(const json& root, CanMasterConfig& c) {
  c = CanMasterConfig{};
  check_keys(root, "config", {"description", "period_us", "max_bus_load", "interfaces", "drives", "pdo", "timing", "allowance", "reset_communication", "shared_rpdo", "on_error_passive",
                                 "quick_stop_option_code"});
  if (root.contains("period_us")) c.timing.period_us = static_cast<std::uint32_t>(get_int(root.at("period_us"), "period_us", 1, 100000000));
  opt_number(root, "max_bus_load", "config", c.max_bus_load);
  opt_int(root, "quick_stop_option_code", "config", c.quick_stop_option_code, 0, 8);
  if (root.contains("reset_communication")) c.reset_communication = get_bool(root.at("reset_communication"), "reset_communication");
  if (root.contains("on_error_passive")) {
    const json& e = root.at("on_error_passive");
    const std::string v = e.is_string() ? e.get<std::string>() : std::string();
    if (v == "fault") c.on_error_passive = ErrorPassivePolicy::kFault;
    else if (v == "warn") c.on_error_passive = ErrorPassivePolicy::kWarn;
    else fail("on_error_passive", "expected \"fault\" or \"warn\"");
  }

  if (!root.contains("interfaces")) fail("interfaces", "missing");
  const json& ifs = root.at("interfaces");
  if (!ifs.is_array() || ifs.empty() || ifs.size() > kMaxInterfaces) fail("interfaces", "must be an array of 1..4 interfaces");
  c.interface_count = static_cast<int>(ifs.size());
  for (std::size_t i = 0; i < ifs.size(); ++i) {
    const std::string p = "interfaces[" + std::to_string(i) + "]";
    const json& f = ifs[i];
    check_keys(f, p, {"name", "bitrate", "fd", "data_bitrate"});
    if (!f.contains("name") || !f.at("name").is_string()) fail(p + ".name", "missing or not a string");
    const std::string name = f.at("name").get<std::string>();
    if (name.empty() || name.size() >= sizeof c.interfaces[i].name) fail(p + ".name", "1..15 characters (got \"" + name + "\")");
    std::memcpy(c.interfaces[i].name, name.c_str(), name.size() + 1);
    opt_int(f, "bitrate", p, c.interfaces[i].bitrate, 1, 100000000);
    if (f.contains("fd")) c.interfaces[i].fd = get_bool(f.at("fd"), p + ".fd");
    opt_int(f, "data_bitrate", p, c.interfaces[i].data_bitrate, 0, 100000000);
  }

  c.pdos = classic_pdo_set();
  bool any_fd = false;
  for (int i = 0; i < c.interface_count; ++i) any_fd = any_fd || c.interfaces[i].fd;
  if (any_fd) c.pdos = fd_pdo_set();
  if (root.contains("pdo")) {
    const json& p = root.at("pdo");
    if (p.is_string()) {
      const std::string s = p.get<std::string>();
      if (s == "classic") c.pdos = classic_pdo_set();
      else if (s == "fd") c.pdos = fd_pdo_set();
      else fail("pdo", "\"classic\", \"fd\" or an object with rpdo / tpdo lists (got \"" + s + "\")");
    } else {
      check_keys(p, "pdo", {"rpdo", "tpdo"});
      for (int dir = 0; dir < 2; ++dir) {
        const char* key = dir == 0 ? "rpdo" : "tpdo";
        if (!p.contains(key)) fail(std::string("pdo.") + key, "missing");
        const json& list = p.at(key);
        if (!list.is_array() || list.empty() || list.size() > kMaxPdos) fail(std::string("pdo.") + key, "must be an array of 1..4 PDOs");
        int& count = dir == 0 ? c.pdos.rpdo_count : c.pdos.tpdo_count;
        PdoMap* maps = dir == 0 ? c.pdos.rpdo : c.pdos.tpdo;
        count = static_cast<int>(list.size());
        for (std::size_t k = 0; k < list.size(); ++k) maps[k] = parse_map(list[k], std::string("pdo.") + key + "[" + std::to_string(k) + "]");
      }
    }
  }

  if (root.contains("shared_rpdo")) c.pdos.shared_rpdo = get_bool(root.at("shared_rpdo"), "shared_rpdo");
  if (root.contains("timing")) {
    const json& t = root.at("timing");
    check_keys(t, "timing", {"boot_timeout_us", "sdo_timeout_us", "enable_timeout_us", "fault_reset_timeout_us", "max_missed_cycles",
                             "max_tx_failure_cycles", "heartbeat_producer_ms", "heartbeat_timeout_us", "cycle", "tpdo_wait_us"});
    if (t.contains("cycle")) {
      const json& cy = t.at("cycle");
      const std::string v = cy.is_string() ? cy.get<std::string>() : std::string();
      if (v == "sync_after_write") c.timing.cycle = CanCycle::kSyncAfterWrite;
      else if (v == "sync_before_read") c.timing.cycle = CanCycle::kSyncBeforeRead;
      else fail("timing.cycle", "expected \"sync_after_write\" or \"sync_before_read\"");
    }
    const long long big = 100000000;
    opt_int(t, "boot_timeout_us", "timing", c.timing.boot_timeout_us, 1, big);
    opt_int(t, "sdo_timeout_us", "timing", c.timing.sdo_timeout_us, 1, big);
    opt_int(t, "enable_timeout_us", "timing", c.timing.enable_timeout_us, 1, big);
    opt_int(t, "fault_reset_timeout_us", "timing", c.timing.fault_reset_timeout_us, 1, big);
    opt_int(t, "max_missed_cycles", "timing", c.timing.max_missed_cycles, 1, 1000);
    opt_int(t, "max_tx_failure_cycles", "timing", c.timing.max_tx_failure_cycles, 1, 1000);
    opt_int(t, "heartbeat_producer_ms", "timing", c.timing.heartbeat_producer_ms, 0, 65535);
    opt_int(t, "heartbeat_timeout_us", "timing", c.timing.heartbeat_timeout_us, 1, big);
    opt_int(t, "tpdo_wait_us", "timing", c.timing.tpdo_wait_us, 1, big);
  }
  if (root.contains("allowance")) {
    check_keys(root.at("allowance"), "allowance", {"emcy_per_s_per_drive"});
    opt_number(root.at("allowance"), "emcy_per_s_per_drive", "allowance", c.allowance.emcy_per_s_per_drive);
  }

  if (!root.contains("drives")) fail("drives", "missing");
  const json& ds = root.at("drives");
  if (!ds.is_array() || ds.empty() || ds.size() > kMaxDrives) fail("drives", "must be an array of 1..32 drives");
  c.drive_count = static_cast<int>(ds.size());
  for (std::size_t d = 0; d < ds.size(); ++d) {
    const std::string p = "drives[" + std::to_string(d) + "]";
    const json& j = ds[d];
    CanDriveConfig& v = c.drives[d];
    check_keys(j, p, {"name", "node_id", "interface", "joint", "type", "encoder_increments_per_rev", "gear_ratio", "lead_m_per_rev",
                      "rated_torque_mnm", "direction", "offset", "torque_limit", "position_min", "position_max"});
    for (const char* req : {"node_id", "interface", "joint", "encoder_increments_per_rev", "gear_ratio", "rated_torque_mnm"})
      if (!j.contains(req)) fail(p + "." + req, "missing");
    v.node_id = static_cast<std::uint8_t>(get_int(j.at("node_id"), p + ".node_id", 1, 127));
    const json& iface = j.at("interface");
    if (iface.is_string()) {
      const std::string name = iface.get<std::string>();
      int found = -1;
      for (int i = 0; i < c.interface_count; ++i)
        if (name == c.interfaces[i].name) found = i;
      if (found < 0) fail(p + ".interface", "no interface named \"" + name + "\"");
      v.interface = static_cast<std::uint8_t>(found);
    } else {
      v.interface = static_cast<std::uint8_t>(get_int(iface, p + ".interface", 0, c.interface_count - 1));
    }
    v.joint = static_cast<std::uint8_t>(get_int(j.at("joint"), p + ".joint", 0, kMaxDrives - 1));
    if (j.contains("type")) {
      const std::string t = j.at("type").is_string() ? j.at("type").get<std::string>() : "";
      if (t == "revolute") v.type = DriveJointType::kRevolute;
      else if (t == "prismatic") v.type = DriveJointType::kPrismatic;
      else fail(p + ".type", "\"revolute\" or \"prismatic\"");
    }
    v.encoder_increments_per_rev = get_number(j.at("encoder_increments_per_rev"), p + ".encoder_increments_per_rev");
    v.gear_ratio = get_number(j.at("gear_ratio"), p + ".gear_ratio");
    opt_number(j, "lead_m_per_rev", p, v.lead_m_per_rev);
    v.rated_torque_mnm = static_cast<std::uint32_t>(get_int(j.at("rated_torque_mnm"), p + ".rated_torque_mnm", 1, 0xFFFFFFFFll));
    opt_int(j, "direction", p, v.direction, -1, 1);
    opt_number(j, "offset", p, v.offset);
    opt_number(j, "torque_limit", p, v.torque_limit);
    opt_number(j, "position_min", p, v.position_min);
    opt_number(j, "position_max", p, v.position_max);
  }
}

}  // namespace

ConfigError parse_can_config(const char* json_text, CanMasterConfig& out) {
  try {
    const json root = json::parse(json_text);
    parse(root, out);
  } catch (const ParseError& err) {
    return ConfigError::make(CanConfigCode::kSyntax, err.text.c_str());
  } catch (const json::exception& err) {
    ConfigError e = ConfigError::make(CanConfigCode::kSyntax, "JSON: ");
    e.detail.append(err.what());
    return e;
  }
  return validate(out, out.drive_count);
}

ConfigError load_can_config(const char* path, CanMasterConfig& out) {
  std::ifstream in(path);
  if (!in) {
    ConfigError e = ConfigError::make(CanConfigCode::kCannotOpen, path);
    e.detail.append(": cannot open");
    return e;
  }
  std::stringstream ss;
  ss << in.rdbuf();
  return parse_can_config(ss.str().c_str(), out);
}

bool format_bus_load_report(const CanMasterConfig& c, char* buf, std::size_t size) {
  const BusLoadReport r = compute_bus_load(c);
  std::string s;
  char line[512];
  std::snprintf(line, sizeof line, "period %u us, %d drives, %d interfaces, max_bus_load %.0f %%, cycle %s\n", c.timing.period_us,
                c.drive_count, c.interface_count, 100.0 * c.max_bus_load, to_string(c.timing.cycle));
  s += line;
  for (int i = 0; i < r.interface_count; ++i) {
    const CanInterfaceConfig& f = c.interfaces[i];
    const InterfaceLoad& L = r.interfaces[i];
    char rate[64];
    if (f.fd) std::snprintf(rate, sizeof rate, "CAN FD %u/%u kbit/s", f.bitrate / 1000, (f.data_bitrate ? f.data_bitrate : f.bitrate) / 1000);
    else std::snprintf(rate, sizeof rate, "classic %u kbit/s", f.bitrate / 1000);
    std::snprintf(line, sizeof line,
                  "  %-8s %-24s %d drives, %2d frames/cycle: SYNC %6.1f + RPDO %6.1f + TPDO %6.1f + EMCY/heartbeat %5.1f = %7.1f us  "
                  "load %5.1f %%  %s\n",
                  f.name, rate, L.drives, L.frames_per_cycle, L.sync_us, L.rpdo_us, L.tpdo_us, L.acyclic_us, L.cycle_us, 100.0 * L.load,
                  L.drives == 0 ? "(unused)" : (L.fits ? "fits" : "DOES NOT FIT"));
    s += line;
    if (c.timing.cycle == CanCycle::kSyncBeforeRead && L.drives > 0) {
      std::snprintf(line, sizeof line, "           SYNC to last TPDO (+ one EMCY) %.1f us of tpdo_wait_us %u  %s\n", L.response_us,
                    c.timing.tpdo_wait_us, L.response_fits ? "fits" : "DOES NOT FIT");
      s += line;
    }
  }
  s += r.fits ? "verdict: fits the period\n" : "verdict: REFUSED\n";
  if (!r.fits) {
    s += bus_load_error(c, r).detail.c_str();
    s += "\n";
  }
  if (size > 0) std::snprintf(buf, size, "%s", s.c_str());
  return r.fits;
}

}  // namespace nldo::hal::can
