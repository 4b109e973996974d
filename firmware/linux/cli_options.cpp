// nldo_joint_controller's command line (nldo_fw/linux/cli_options.hpp).
#include "nldo_fw/linux/cli_options.hpp"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>

namespace nldo::fw::linux_app {

const char* cli_usage() {
  return "usage: nldo_joint_controller[_can|_omni] --config FILE [--duration S | --cycles N] [--allow-non-rt]\n"
         "                             [--telemetry PATH] [--help]\n"
         "  --config FILE    JSON configuration (period_us, realtime, run, controller, loop, telemetry,\n"
         "                   reference, backend); the backend section is the binary's: sim, can or omni\n"
         "  --duration S     run S seconds of cycles (0: until SIGINT/SIGTERM); overrides run.duration_s\n"
         "  --cycles N       run N cycles (0: until SIGINT/SIGTERM); overrides run.cycles\n"
         "  --allow-non-rt   continue with SCHED_OTHER if SCHED_FIFO / mlockall are refused (default: refuse)\n"
         "  --telemetry PATH write the telemetry CSV to PATH instead of telemetry.path\n"
         "exit status: 0 ok, 1 usage, 2 configuration (file, or the device does not match it), 3 real-time\n"
         "  setup refused, 4 fault (named on stderr; torque zeroed, drives disabled), 5 telemetry I/O,\n"
         "  6 hardware missing or not answering (CAN interface, drives, FireWire port, Omni)\n";
}

CliStatus parse_cli(int argc, const char* const* argv, CliOptions& out) {
  CliOptions o;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    std::string name = a, value;
    bool has_value = false;
    if (const std::size_t eq = a.find('='); a.rfind("--", 0) == 0 && eq != std::string::npos) {
      name = a.substr(0, eq);
      value = a.substr(eq + 1);
      has_value = true;
    }
    const auto take = [&](std::string& v) -> bool {
      if (has_value) {
        v = value;
        return true;
      }
      if (i + 1 >= argc) return false;
      v = argv[++i];
      return true;
    };
    if (name == "--help" || name == "-h") {
      o.help = true;
    } else if (name == "--allow-non-rt") {
      o.allow_non_rt = true;
    } else if (name == "--config" || name == "--telemetry") {
      std::string v;
      if (!take(v) || v.empty()) return {false, name + " needs a path"};
      (name == "--config" ? o.config_path : o.telemetry_path) = v;
    } else if (name == "--duration") {
      std::string v;
      if (!take(v)) return {false, "--duration needs seconds"};
      char* end = nullptr;
      errno = 0;
      const double d = std::strtod(v.c_str(), &end);
      if (end == v.c_str() || *end != '\0' || errno != 0 || !std::isfinite(d) || d < 0.0 || d > 1e9)
        return {false, "--duration: expected seconds in [0, 1e9], got '" + v + "'"};
      o.has_duration = true;
      o.duration_s = d;
    } else if (name == "--cycles") {
      std::string v;
      if (!take(v)) return {false, "--cycles needs a count"};
      char* end = nullptr;
      errno = 0;
      const unsigned long long n = std::strtoull(v.c_str(), &end, 10);
      if (v.empty() || v[0] == '-' || end == v.c_str() || *end != '\0' || errno != 0)
        return {false, "--cycles: expected a non-negative integer, got '" + v + "'"};
      o.has_cycles = true;
      o.cycles = n;
    } else {
      return {false, "unknown option '" + a + "'"};
    }
  }
  if (o.has_duration && o.has_cycles) return {false, "give --duration or --cycles, not both"};
  if (!o.help && o.config_path.empty()) return {false, "--config FILE is required"};
  out = o;
  return {};
}

}  // namespace nldo::fw::linux_app
