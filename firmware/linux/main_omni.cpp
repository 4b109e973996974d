// nldo_joint_controller_omni: the PHANToM Omni of section 6 (joints 1 and 3, joint 2 clamped:
// OmniBackend<Raw1394Transport, double, 2>, model::Phantom with the Table 5 central values)
// over FireWire (libraw1394 2.x), run in real time by the Linux application. The backend.omni
// section names the port, the calibration and the fault thresholds (omni_section.hpp); the
// reference starts at the first measured position (section 6: sinusoids about it).
//
// Exit status: the application's (cli_options.hpp); here 6 when there is no FireWire port or
// no Omni on it (the message names the cause, e.g. libraw1394 finding 0 ports).
#include <cinttypes>
#include <cstdio>
#include <cstring>
#include <memory>

#include "nldo/model/phantom.hpp"
#include "nldo_fw/linux/app_config.hpp"
#include "nldo_fw/linux/arm_reference.hpp"
#include "nldo_fw/linux/cli_options.hpp"
#include "nldo_fw/linux/joint_controller_app.hpp"
#include "nldo_fw/linux/omni_section.hpp"
#include "nldo_hal/omni/omni_backend.hpp"
#include "nldo_hal/omni/raw1394_transport.hpp"

namespace {

namespace app = nldo::fw::linux_app;
namespace omni = nldo::hal::omni;
using Backend = omni::OmniBackend<omni::Raw1394Transport, double, 2>;
constexpr const char* kName = "nldo_joint_controller_omni";

struct OmniReport {
  const Backend& backend;
  const omni::Raw1394Transport& transport;
  int port;
  void config_failure(std::FILE* out) const {
    std::fprintf(out, "%s: backend.omni: %s", kName, omni::to_string(backend.last_error()));
    if (backend.last_error() == omni::OmniError::kTransport) {
      const int e = transport.last_errno();
      std::fprintf(out, ": FireWire port %d: %s (libraw1394 found %d port%s; errno %d: %s)", port,
                   omni::to_string(backend.last_io()), transport.ports_found(), transport.ports_found() == 1 ? "" : "s", e,
                   e != 0 ? std::strerror(e) : "none");
    }
    std::fputc('\n', out);
    std::fprintf(out, "  needs the firewire-ohci driver, an Omni on the bus and read/write access to /dev/fw* "
                      "(udev rule: firmware/linux/README.md)\n");
  }
  void fault(std::FILE* out) const {
    std::fprintf(out, "%s: Omni: fault %s, last refusal %s\n", kName, omni::to_string(backend.fault()),
                 omni::to_string(backend.last_error()));
  }
  void summary(std::FILE* out) const {
    const omni::OmniCounters& c = backend.omni_counters();
    std::fprintf(out, "omni_packets %" PRIu64 " lost=%" PRIu64 " repeated=%" PRIu64 "\n", c.packets, c.lost_packets, c.repeated_packets);
    std::fprintf(out, "omni_dac_saturations %" PRIu64 "\n", c.dac_saturations);
    std::fprintf(out, "omni_transmit_errors %" PRIu64 "\n", c.transmit_errors);
    std::fprintf(out, "omni_fault %s\n", omni::to_string(backend.fault()));
  }
};

}  // namespace

int main(int argc, char** argv) {
  app::CliOptions cli;
  app::AppConfig config;
  static const char* const kBackendHelp =
      "backend.omni: port, calibration_file (or calibration inline), fault thresholds; example:\n"
      "  firmware/linux/config/omni.json. Joints (q1, q3), joint 2 clamped at its home angle.\n";
  if (const int exit_status = app::load_cli_and_config(argc, argv, kName, "omni", 2, kBackendHelp, cli, config); exit_status >= 0)
    return exit_status;
  app::OmniSection section;
  if (const app::ConfigStatus s = app::parse_omni_section(config, cli.config_path, section); !s.ok) {
    std::fprintf(stderr, "%s: %s: %s\n", kName, cli.config_path.c_str(), s.error.c_str());
    return app::kExitConfig;
  }
  auto transport = std::make_unique<omni::Raw1394Transport>();  // holds the receive ring
  auto backend = std::make_unique<Backend>(*transport, section.backend, section.calibration);
  const nldo::model::Phantom<double> model;  // Table 5 central values (2 DOF: q1, q3)
  const app::ArmReference<2> reference(config.reference);
  return app::run_joint_controller(config, cli, *backend, model, reference, "omni",
                                   OmniReport{*backend, *transport, section.backend.port});
}
