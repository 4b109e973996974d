// Every configuration and data parser of the project (docs/robustness.md), one target with a
// selector: byte 0 chooses the parser (and a variant), the rest is the text.
//   0  CAN machine file        nldo::hal::can::parse_can_config
//   1  design-tool robot JSON  nldo_design::parse_robot
//   2  design-tool spec JSON   nldo_design::parse_spec (for one of the four example robots)
//   3  Linux application file  nldo::fw::linux_app::parse_app_config ("sim", "can", "omni")
//   4  Omni calibration file   nldo::hal::omni::parse_omni_calibration
//   5  URDF import             nldo_design::robot_from_urdf
//   6  identification log CSV  nldo::sim::ident::parse_log
// Properties: no exception leaves a parser (libFuzzer reports one as a crash); a success is a
// value that passes the type's own validation or invariants (below); a failure carries a
// message, which for the host tools starts with the origin given (the file name) and names
// the field. Any violation prints the parser and traps.
// Why one target: the parsers share nlohmann::json and the same failure rules, the selector
// is a single compare that libFuzzer's value profile learns at once, and one target keeps the
// CI step's five minutes for depth instead of start-up; the seed corpus has every example
// file of each format behind its selector.
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>

#include "design.hpp"
#include "nldo_fw/linux/app_config.hpp"
#include "nldo_hal/can/can_config_json.hpp"
#include "nldo_hal/omni/omni_calibration_file.hpp"
#include "nldo_sim/ident/log.hpp"

namespace {

[[noreturn]] void violated(const char* parser, const std::string& what) {
  std::fprintf(stderr, "fuzz_parsers: %s: property violated: %s\n", parser, what.c_str());
  std::fflush(stderr);
  __builtin_trap();
}

std::string read_text(const std::string& path) {
  std::ifstream f(path);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

constexpr const char* kRobots[] = {"scara", "phantom", "puma560", "rpr_arm"};
nldo_design::Robot* g_robots[4] = {};

bool finite_or_nan_limits_ordered(const Eigen::VectorXd& lo, const Eigen::VectorXd& hi) {
  for (Eigen::Index i = 0; i < lo.size(); ++i)
    if (std::isfinite(lo[i]) && std::isfinite(hi[i]) && !(lo[i] <= hi[i])) return false;
  return true;
}

// The invariants a returned Robot keeps (what make_model and the design rely on).
void check_robot(const char* parser, const nldo_design::Robot& r) {
  const auto n = static_cast<Eigen::Index>(r.n);
  if (r.n < 1) violated(parser, "robot with n < 1");
  if (static_cast<int>(r.joint_types.size()) != r.n) violated(parser, "joint_types size");
  for (const std::string& t : r.joint_types)
    if (t != "revolute" && t != "prismatic") violated(parser, "joint type '" + t + "'");
  if (r.q_min.size() != n || r.q_max.size() != n || r.qd_max.size() != n || r.tau_max.size() != n)
    violated(parser, "limit sizes");
  if (!finite_or_nan_limits_ordered(r.q_min, r.q_max)) violated(parser, "q_min > q_max");
  if (r.kind == nldo_design::RobotKind::kChain && static_cast<int>(r.links.size()) != r.n)
    violated(parser, "links size");
  for (const auto& l : r.links) {
    if (!std::isfinite(l.mass) || l.mass < 0) violated(parser, "link mass not finite and >= 0");
    for (double v : l.inertia)
      if (!std::isfinite(v)) violated(parser, "non-finite inertia");
  }
}

void check_error_names_origin(const char* parser, const std::string& message,
                              const std::string& origin) {
  if (message.empty()) violated(parser, "empty error message");
  if (message.compare(0, origin.size(), origin) != 0)
    violated(parser, "error does not start with the origin: " + message);
}

void fuzz_can(const std::string& text) {
  nldo::hal::can::CanMasterConfig c;
  const nldo::hal::can::ConfigError e = nldo::hal::can::parse_can_config(text.c_str(), c);
  if (e.ok()) {
    const nldo::hal::can::ConfigError v = nldo::hal::can::validate(c, c.drive_count);
    if (!v.ok())
      violated("can",
               std::string("accepted a configuration validate() refuses: ") + v.detail.c_str());
    char report[4096];
    nldo::hal::can::format_bus_load_report(c, report, sizeof report);
  } else if (e.detail.c_str()[0] == '\0') {
    violated("can", "error without a detail");
  }
}

void fuzz_robot(const std::string& text) {
  // A "urdf" model reads the file it names: left to selector 5, so that a mutated path never
  // makes the target read an arbitrary file (/dev/zero) of this machine.
  if (text.find("urdf") != std::string::npos) return;
  const auto r = nldo_design::parse_robot(text, "fuzz.json");
  if (r.ok()) {
    check_robot("robot", r.value());
    const auto model = nldo_design::make_model(r.value());
    if (model == nullptr || model->dof() != r.value().n) violated("robot", "make_model");
  } else {
    check_error_names_origin("robot", r.error().message, "fuzz.json");
  }
}

void fuzz_spec(const std::string& text, int robot) {
  const nldo_design::Robot& rb = *g_robots[robot];
  const auto s = nldo_design::parse_spec(text, "spec.json", rb);
  if (s.ok()) {
    const auto n = static_cast<Eigen::Index>(rb.n);
    const nldo_design::Spec& v = s.value();
    if (v.q_min.size() != 0 && v.q_min.size() != n) violated("spec", "q_min size");
    if (v.q_max.size() != 0 && v.q_max.size() != n) violated("spec", "q_max size");
    if (v.y_given.size() != 0 && (v.y_given.rows() != n || v.y_given.cols() != n))
      violated("spec", "y size");
  } else {
    check_error_names_origin("spec", s.error().message, "spec.json");
  }
}

void fuzz_app(const std::string& text, int backend) {
  constexpr const char* kBackends[] = {"sim", "can", "omni"};
  nldo::fw::linux_app::AppConfig c;
  const nldo::fw::linux_app::ConfigStatus st =
      nldo::fw::linux_app::parse_app_config(text, kBackends[backend], c);
  if (st.ok) {
    if (c.backend != kBackends[backend])
      violated("app", "accepted a file for backend '" + c.backend + "'");
  } else if (st.error.empty()) {
    violated("app", "error without a message");
  }
}

void fuzz_omni(const std::string& text) {
  nldo::hal::omni::OmniCalibration c;
  std::string error;
  if (nldo::hal::omni::parse_omni_calibration(text, c, error)) {
    const char* invalid = nldo::hal::omni::validate(c);
    if (invalid[0] != '\0')
      violated("omni", std::string("accepted a calibration validate() refuses: ") + invalid);
    // What a calibration tool writes back must read as the same calibration.
    nldo::hal::omni::OmniCalibration again;
    std::string error2;
    const std::string written = nldo::hal::omni::omni_calibration_to_json(c);
    if (!nldo::hal::omni::parse_omni_calibration(written, again, error2))
      violated("omni", "written calibration does not parse: " + error2);
    if (nldo::hal::omni::omni_calibration_to_json(again) != written)
      violated("omni", "calibration does not round-trip");
  } else if (error.empty()) {
    violated("omni", "error without a message");
  }
}

void fuzz_urdf(const std::string& text, int variant) {
  constexpr const char* kBase[] = {"base_link", "pedestal", "link1", "base_link"};
  constexpr const char* kTip[] = {"tool0", "link6", "link3", "wrist_camera"};
  const auto r = nldo_design::robot_from_urdf(text, "fuzz.urdf", kBase[variant], kTip[variant],
                                              Eigen::Vector3d(0, 0, -9.81));
  if (r.ok()) {
    const nldo_design::Robot& rb = r.value();
    if (rb.n < 1 || static_cast<int>(rb.links.size()) != rb.n ||
        static_cast<int>(rb.joint_types.size()) != rb.n ||
        static_cast<int>(rb.joint_names.size()) != rb.n)
      violated("urdf", "sizes");
    for (const auto& l : rb.links) {
      if (!std::isfinite(l.mass) || l.mass < 0) violated("urdf", "link mass");
      if (!std::isfinite(l.alpha) || !std::isfinite(l.a) || !std::isfinite(l.d) ||
          !std::isfinite(l.theta))
        violated("urdf", "DH parameter");
    }
  } else {
    check_error_names_origin("urdf", r.error().message, "fuzz.urdf");
  }
}

void fuzz_log(const std::string& text) {
  const auto r = nldo::sim::ident::parse_log(text, "log.csv");
  if (r.ok()) {
    for (const auto& row : r.value().rows)
      if (!std::isfinite(row.t_s) || !std::isfinite(row.q1_rad) || !std::isfinite(row.q3_rad) ||
          !std::isfinite(row.tau1_nm) || !std::isfinite(row.tau3_nm))
        violated("log", "non-finite value accepted");
  } else {
    check_error_names_origin("log", r.error().message, "log.csv");
  }
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  for (int i = 0; i < 4; ++i) {
    const std::string path = std::string(NLDO_DESIGN_ROBOTS) + "/" + kRobots[i] + ".json";
    auto r = nldo_design::parse_robot(read_text(path), path);
    if (!r.ok()) {
      std::fprintf(stderr, "fuzz_parsers: %s\n", r.error().message.c_str());
      std::abort();
    }
    g_robots[i] = new nldo_design::Robot(r.value());
  }
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const int selector = data[0] % 7, variant = data[0] / 7;
  const std::string text(reinterpret_cast<const char*>(data + 1), size - 1);
  switch (selector) {
    case 0: fuzz_can(text); break;
    case 1: fuzz_robot(text); break;
    case 2: fuzz_spec(text, variant % 4); break;
    case 3: fuzz_app(text, variant % 3); break;
    case 4: fuzz_omni(text); break;
    case 5: fuzz_urdf(text, variant % 4); break;
    default: fuzz_log(text); break;
  }
  return 0;
}
