// nldo_omni_probe: talks to a real FireWire PHANToM Omni through libraw1394 with the motors OFF
// (it never enables them): discovery, serial number, the start sequence, then N packets with
// the measured packet rate (device counter vs the host clock), lost/repeated packets, encoder
// angles, gimbal ratios, buttons and the dock bit. The first thing to run on new hardware.
//
//   nldo_omni_probe [--port P] [--packets N] [--calibration FILE] [--no-20010]
// Exit status: 0 ok, 2 bad option or calibration file, 3 configure failed, 4 streaming failed.
#include <cinttypes>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

#include "nldo_hal/omni/omni_backend.hpp"
#include "nldo_hal/omni/omni_calibration_file.hpp"
#include "nldo_hal/omni/raw1394_transport.hpp"

namespace po = nldo::hal::omni;

int main(int argc, char** argv) {
  po::OmniBackendConfig config;
  po::OmniCalibration calibration;  // default: no torque calibration (enable() impossible)
  long packets = 2000;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const bool has_value = i + 1 < argc;
    if (a == "--port" && has_value) {
      config.port = std::atoi(argv[++i]);
    } else if (a == "--packets" && has_value) {
      packets = std::atol(argv[++i]);
    } else if (a == "--calibration" && has_value) {
      std::string error;
      if (!po::load_omni_calibration(argv[++i], calibration, error)) {
        std::fprintf(stderr, "nldo_omni_probe: %s\n", error.c_str());
        return 2;
      }
    } else if (a == "--no-20010") {
      config.write_register_20010 = false;
    } else {
      std::fprintf(stderr, "usage: nldo_omni_probe [--port P] [--packets N] [--calibration FILE] [--no-20010]\n");
      return a == "--help" ? 0 : 2;
    }
  }
  if (packets < 1) packets = 1;
  po::Raw1394Transport transport;
  nldo::hal::omni::OmniBackend<po::Raw1394Transport, double, 3> omni(transport, config, calibration);
  const nldo::hal::HalStatus s = omni.configure();
  if (s != nldo::hal::HalStatus::kOk) {
    std::fprintf(stderr, "configure: %s (%s; transport: %s, errno %d, ports found %d)\n", nldo::hal::to_string(s),
                 po::to_string(omni.last_error()), po::to_string(omni.last_io()), transport.last_errno(),
                 transport.ports_found());
    return 3;
  }
  std::printf("Omni at node 0x%04X, serial %s, host tx channel %d, rx channel %d\n", omni.node(),
              omni.serial().valid ? omni.serial().digits : "(invalid)", omni.tx_channel(), omni.rx_channel());
  nldo::hal::JointState<double, 3> state;
  long ok = 0;
  std::uint64_t t0 = 0, t1 = 0;
  std::uint32_t c0 = 0, c1 = 0;
  for (long k = 0; k < packets * 3 && ok < packets; ++k) {
    const nldo::hal::HalStatus r = omni.read(state);
    (void)omni.write({});  // zero torque, motors off
    if (r == nldo::hal::HalStatus::kOk) {
      if (ok == 0) {
        t0 = state.timestamp_us;
        c0 = state.sample_counter;
      }
      t1 = state.timestamp_us;
      c1 = state.sample_counter;
      ++ok;
    } else if (omni.fault() != po::OmniFault::kNone) {
      std::fprintf(stderr, "streaming fault: %s\n", po::to_string(omni.fault()));
      return 4;
    }
  }
  const po::OmniInputs& in = omni.inputs();
  const double seconds = static_cast<double>(t1 - t0) * 1e-6;
  std::printf("%ld packets; device counter advanced %u in %.3f s: %.1f packets/s\n", ok, c1 - c0, seconds,
              seconds > 0.0 ? static_cast<double>(c1 - c0) / seconds : 0.0);
  std::printf("lost %" PRIu64 ", repeated %" PRIu64 ", malformed %" PRIu64 "\n", omni.omni_counters().lost_packets,
              omni.omni_counters().repeated_packets, omni.counters().malformed);
  std::printf("theta (rad) %.4f %.4f %.4f  %s\n", in.theta_rad[0], in.theta_rad[1], in.theta_rad[2],
              omni.homed() ? "(homed)" : "(NOT homed: dock the stylus)");
  std::printf("gimbal A/(A+B) %.4f %.4f %.4f  buttons %d %d  docked %d\n", in.gimbal_ratio[0], in.gimbal_ratio[1],
              in.gimbal_ratio[2], in.button1 ? 1 : 0, in.button2 ? 1 : 0, in.docked ? 1 : 0);
  omni.shutdown();
  return 0;
}
