// nldo_joint_controller_can: the SCARA of section 5 on four CiA 402 servo drives in cyclic
// synchronous torque over SocketCAN (CanBackend, nldo_hal/can/can_backend.hpp), run in real
// time by the Linux application. The machine description is the configuration's backend.can
// section (can_section.hpp); the reference starts at the first measured position (the
// "reference" section, arm_reference.hpp). Try it against the drive emulator on vcan0:
// firmware/linux/README.md ("CAN: two terminals on vcan0").
//
// Exit status: the application's (cli_options.hpp); here 6 when an interface cannot be opened
// (missing, no SocketCAN in the kernel, no CAN FD) or the drives do not answer at configure.
#include <cerrno>
#include <cinttypes>
#include <cstdio>
#include <cstring>
#include <memory>

#include "nldo/model/scara.hpp"
#include "nldo_fw/linux/app_config.hpp"
#include "nldo_fw/linux/arm_reference.hpp"
#include "nldo_fw/linux/can_section.hpp"
#include "nldo_fw/linux/cli_options.hpp"
#include "nldo_fw/linux/joint_controller_app.hpp"
#include "nldo_hal/can/can_backend.hpp"
#include "nldo_hal/monotonic_clock.hpp"
#include "nldo_hal/can/socketcan_transport.hpp"

namespace {

namespace app = nldo::fw::linux_app;
namespace can = nldo::hal::can;
using Backend = can::CanBackend<4, double, can::SocketCanTransport, nldo::hal::MonotonicClock>;
constexpr const char* kName = "nldo_joint_controller_can";

// The CAN master's own words for the runner's report.
struct CanReport {
  const Backend& backend;
  void config_failure(std::FILE* out) const { std::fprintf(out, "%s: backend.can: %s\n", kName, backend.last_error().detail.c_str()); }
  void fault(std::FILE* out) const {
    char text[256];
    backend.format_fault(text, sizeof text);
    std::fprintf(out, "%s: CAN fault: %s\n", kName, text);
  }
  void summary(std::FILE* out) const {
    const can::CanCounters& c = backend.can_counters();
    nldo::EventCount faults = 0;
    for (const nldo::EventCount n : c.faults_by_code) faults += n;
    std::fprintf(out, "can_frames rx=%" PRIu64 " tx=%" PRIu64 "\n", c.rx_frames, c.tx_frames);
    std::fprintf(out, "can_tpdos %" PRIu64 "\n", c.tpdos);
    std::fprintf(out, "can_complete_samples %" PRIu64 "\n", c.complete_samples);
    std::fprintf(out, "can_missed_tpdo_cycles %" PRIu64 "\n", c.missed_tpdo_cycles);
    std::fprintf(out, "can_heartbeats %" PRIu64 " stale=%" PRIu64 "\n", c.heartbeats, c.stale_heartbeats);
    std::fprintf(out, "can_ignored unknown_ids=%" PRIu64 " wrong_length=%" PRIu64 " unexpected=%" PRIu64 "\n", c.unknown_ids, c.wrong_length,
                 c.unexpected_frames);
    std::fprintf(out, "can_errors error_frames=%" PRIu64 " bus_off=%" PRIu64 " error_passive=%" PRIu64 " tx_failures=%" PRIu64 " kernel_rx_dropped=%" PRIu64 "\n",
                 c.error_frames, c.bus_off, c.error_passive, c.tx_failures, c.kernel_rx_dropped);
    int passive_now = 0;
    for (int i = 0; i < can::kMaxInterfaces; ++i) passive_now += backend.error_passive_now(i) ? 1 : 0;
    std::fprintf(out, "can_error_passive interfaces_passive_now=%d recoveries=%" PRIu64 "\n", passive_now, c.error_active_recoveries);
    std::fprintf(out, "can_limits torque_saturations=%" PRIu64 " torque_limited=%" PRIu64 "\n", c.torque_saturations, c.torque_limited);
    std::fprintf(out, "can_emcy %" PRIu64 "\n", c.emcy);
    std::fprintf(out, "can_faults %" PRIu64 "\n", faults);
    std::fprintf(out, "can_fault %s\n", can::to_string(backend.fault()));
  }
};

}  // namespace

int main(int argc, char** argv) {
  app::CliOptions cli;
  app::AppConfig config;
  static const char* const kBackendHelp =
      "backend.can: the CAN machine description (hal/src/can/configs/README.md) inline, or\n"
      "  {\"machine_file\": \"path\"} relative to the configuration's folder. Example:\n"
      "  firmware/linux/config/scara_can.json (vcan0, the defaults of nldo_can_emulator).\n";
  if (const int exit_status = app::load_cli_and_config(argc, argv, kName, "can", 4, kBackendHelp, cli, config); exit_status >= 0)
    return exit_status;
  auto machine = std::make_unique<can::CanMasterConfig>();
  if (const app::ConfigStatus s = app::parse_can_section(config, cli.config_path, 4, *machine); !s.ok) {
    std::fprintf(stderr, "%s: %s: %s\n", kName, cli.config_path.c_str(), s.error.c_str());
    return app::kExitConfig;
  }

  // One raw socket per interface, opened before anything is sent: a missing interface is
  // reported by name before any drive is touched.
  const int n = machine->interface_count;
  auto transports = std::make_unique<can::SocketCanTransport[]>(static_cast<std::size_t>(n));
  can::SocketCanTransport* ptrs[can::kMaxInterfaces] = {};
  for (int i = 0; i < n; ++i) {
    can::SocketCanOptions so;
    so.fd = machine->interfaces[i].fd;
    const can::SocketCanOpenResult r = transports[i].open(machine->interfaces[i].name, so);
    if (!r.ok()) {
      std::fprintf(stderr, "%s: backend.can.interfaces[%d] (%s): cannot open: %s (errno %d: %s)\n", kName, i,
                   machine->interfaces[i].name, can::to_string(r.error), r.os_errno, std::strerror(r.os_errno));
      if (r.error == can::SocketCanOpenError::kNoSuchInterface)
        std::fprintf(stderr, "  a virtual bus: sudo modprobe vcan && sudo ip link add dev %s type vcan && sudo ip link set up %s\n",
                     machine->interfaces[i].name, machine->interfaces[i].name);
      return app::kExitDevice;
    }
    ptrs[i] = &transports[i];
  }

  auto backend = std::make_unique<Backend>(*machine, ptrs, n);
  const nldo::model::Scara<double> model;  // Table 2 parameters: the model of the controller
  const app::ArmReference<4> reference(config.reference);
  return app::run_joint_controller(config, cli, *backend, model, reference, "can", CanReport{*backend});
}
