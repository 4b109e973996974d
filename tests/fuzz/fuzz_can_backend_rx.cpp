// CanBackend (the CiA 402 master) under arbitrary receive traffic (docs/robustness.md): the
// input is a script that interleaves hostile frames (any id, DLC, flags, FD or classic, error
// frames, stray SDO replies, EMCY, heartbeats, TPDOs of any length) with configure(),
// enable(), cycles with arbitrary torque commands (NaN and Inf included), reset_fault(),
// disable(), drive misbehaviour and transmit failures. The rig is the unit tests' one
// (tests/can): scripted fake drives on a LoopbackBus behind a PumpedTransport, a manual clock;
// a tap endpoint on each bus sees every frame the master sends.
// Properties, checked on every frame the master sends and after every call:
//  1. a non-zero target torque goes out only while the backend is enabled with no fault
//     latched, and never above the configured torque limit (in per mille, as encoded);
//  2. once a fault is latched, the next write() sends zero torque with controlword quick stop
//     to every drive, and the fault is counted (HalCounters::faults, faults_by_code);
//  3. read() reports a latched fault (never kOk), a kOk sample has finite positions, and a
//     non-finite command is refused (kMalformedInput, zero torque sent).
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>

#include "can/fake_cia402_drive.hpp"
#include "nldo_hal/can/can_backend.hpp"
#include "nldo_hal/can/can_config_json.hpp"
#include "nldo_hal/can/can_error_frame.hpp"
#include "nldo_sim/can/pumped_transport.hpp"

#include "fuzz_reader.hpp"

namespace nldo::hal::can {
namespace {

using test::Bus;
using test::FakeDrive;

[[noreturn]] void violated(const char* what, long a = 0, long b = 0) {
  std::fprintf(stderr, "fuzz_can_backend_rx: property violated: %s (%ld, %ld)\n", what, a, b);
  std::fflush(stderr);
  __builtin_trap();
}

// The example machines (hal/src/can/configs), read once; the one that does not fit the
// period is left out (configure() refuses it: the unit tests cover that).
constexpr const char* kConfigFiles[] = {"scara_classic_two_buses.json", "scara_fd.json",
                                        "scara_fd_shared_rpdo.json",
                                        "scara_fd_sync_before_read.json"};
constexpr int kConfigCount = 4;
CanMasterConfig g_configs[kConfigCount];

struct Rig;
struct RigPump {
  Rig* rig = nullptr;
  void operator()(std::uint32_t elapsed_us) noexcept;
};
using Transport = ::nldo::sim::can::PumpedTransport<Bus::Endpoint, RigPump>;
struct RigClock {
  const std::uint64_t* now = nullptr;
  std::uint64_t now_us() const noexcept { return *now; }
};
using Backend = CanBackend<4, double, Transport, RigClock>;

struct Rig {
  CanMasterConfig config;
  std::uint64_t now = 0;
  Bus bus[2];
  Bus::Endpoint master[2], tap[2];
  FakeDrive drive[4];
  Transport tr[2] = {{master[0], RigPump{this}, ::nldo::sim::can::PumpOnSend::kYes},
                     {master[1], RigPump{this}, ::nldo::sim::can::PumpOnSend::kYes}};
  Transport* tp[2] = {&tr[0], &tr[1]};
  std::unique_ptr<Backend> backend;

  // What the tap checks against.
  ResolvedPdos pdo[2];
  int slot[4] = {};
  long permille_limit[4] = {};
  bool expect_quick_stop = false;  // inside the write() that follows a latched fault
  int quick_stops_seen = 0;

  // Hostile frames waiting to be delivered to the master, one per pump (so they interleave
  // with the start-up's SDO exchange and the handshakes).
  CanFrame pending[64];
  int pending_head = 0, pending_count = 0;
  int pending_iface[64] = {};

  explicit Rig(const CanMasterConfig& c) : config(c) {
    for (int b = 0; b < 2; ++b) {
      bus[b].attach(master[b]);
      bus[b].attach(tap[b]);
      master[b].set_fd_enabled(c.interfaces[b < c.interface_count ? b : 0].fd);
      tap[b].set_fd_enabled(true);
    }
    int slots[2] = {};
    for (int d = 0; d < c.drive_count; ++d) {
      drive[d].node = c.drives[d].node_id;
      drive[d].rated_torque_mnm = c.drives[d].rated_torque_mnm;
      drive[d].fd = c.interfaces[c.drives[d].interface].fd;
      drive[d].attach(bus[c.drives[d].interface]);
      slot[d] = slots[c.drives[d].interface]++;
      const DriveScaling s = make_scaling(c.drives[d]);
      permille_limit[d] =
          c.drives[d].torque_limit > 0.0
              ? static_cast<long>(
                    std::nearbyint(c.drives[d].torque_limit * std::fabs(s.permille_per_joint_unit)))
              : 32768;  // no limit: the i16 range
    }
    for (int i = 0; i < c.interface_count; ++i)
      if (!resolve_pdos(c.pdos, c.interfaces[i].fd, pdo[i]).ok())
        violated("example config does not resolve");
    backend = std::make_unique<Backend>(config, tp, config.interface_count, RigClock{&now});
  }

  // Property 1 (and 2's frames): every RPDO the master put on a bus.
  void check_tap(int b) noexcept {
    CanFrame f[64];
    for (;;) {
      const int n = tap[b].receive(f, 64).frames;
      for (int k = 0; k < n; ++k) check_sent(b, f[k]);
      if (n < 64) break;
    }
  }
  void check_sent(int b, const CanFrame& f) noexcept {
    const ResolvedPdos& m = pdo[b];
    for (int d = 0; d < config.drive_count; ++d) {
      if (config.drives[d].interface != b) continue;
      int base;
      if (config.pdos.shared_rpdo) {
        if (f.id != kSharedRpdoCobId) continue;
        base = slot[d] * m.rpdo_bytes[0];
      } else {
        if (f.id != canopen::kCobRpdoBase[m.rpdo] + config.drives[d].node_id) continue;
        base = 0;
      }
      if (base + m.torque_offset + 2 > f.len || base + m.cw_offset + 2 > f.len)
        violated("RPDO shorter than its mapping", f.len, d);
      const std::int16_t torque = get_i16(f.data + base + m.torque_offset);
      const std::uint16_t cw = get_u16(f.data + base + m.cw_offset);
      if (torque != 0 && (!backend->enabled() || backend->fault() != CanFault::kNone))
        violated("torque sent while disabled or faulted", torque,
                 static_cast<long>(backend->fault()));
      if (std::labs(torque) > permille_limit[d])
        violated("torque above the configured limit", torque, permille_limit[d]);
      if (expect_quick_stop) {
        if (torque != 0) violated("non-zero torque after a fault", torque, d);
        if (cw != cia402::kCwQuickStop) violated("no quick stop after a fault", cw, d);
        ++quick_stops_seen;
      }
    }
  }

  void pump() noexcept {
    for (int b = 0; b < 2; ++b) check_tap(b);
    if (pending_count > 0) {
      const int i = pending_iface[pending_head];
      master[i < config.interface_count ? i : 0].inject_received(pending[pending_head]);
      pending_head = (pending_head + 1) % 64;
      --pending_count;
    }
    for (int d = 0; d < config.drive_count; ++d) drive[d].process(now);
  }
};

void RigPump::operator()(std::uint32_t elapsed_us) noexcept {
  rig->now += elapsed_us;
  rig->pump();
}

using nldo::fuzz::Reader;

void check_fault_counted(const Backend& b) {
  if (b.fault() == CanFault::kNone) return;
  if (b.counters().faults == 0) violated("fault latched but HalCounters::faults is 0");
  if (b.can_counters().fault_count(b.fault()) == 0)
    violated("fault latched but not in faults_by_code", static_cast<long>(b.fault()));
}

void cycle(Rig& rig, Reader& in) {
  Backend& b = *rig.backend;
  Backend::State s;
  Backend::Command cmd;
  for (int j = 0; j < 4; ++j) {
    const std::int16_t raw = static_cast<std::int16_t>(in.u16());
    cmd.torque(j) = raw == INT16_MIN ? std::nan("") : (raw == INT16_MAX ? HUGE_VAL : raw / 64.0);
  }
  cmd.enable_mask = in.u8();
  const HalStatus r = b.read(s);
  check_fault_counted(b);
  if (b.configured() && b.fault() != CanFault::kNone && r == HalStatus::kOk)
    violated("read() kOk with a fault latched");
  if (r == HalStatus::kOk)
    for (int j = 0; j < 4; ++j)
      if ((s.status[j] & kJointValid) && !std::isfinite(s.q(j)))
        violated("non-finite position in a kOk sample", j);
  const bool faulted = b.configured() && b.fault() != CanFault::kNone;
  rig.expect_quick_stop = faulted;
  rig.quick_stops_seen = 0;
  bool finite = true;
  for (int j = 0; j < 4; ++j) finite = finite && std::isfinite(cmd.torque(j));
  const HalStatus w = b.write(cmd);
  rig.pump();  // the tap sees the cycle's frames even when the transport did not pump
  rig.expect_quick_stop = false;
  if (b.configured() && !finite && w != HalStatus::kMalformedInput)
    violated("non-finite command accepted", static_cast<long>(w));
  rig.now += rig.config.timing.period_us;
  rig.pump();
}

void run(Reader in) {
  const std::uint8_t head = in.u8();
  CanMasterConfig c = g_configs[head % kConfigCount];
  // Torque limits: none, or 0.5..7.5 N.m on every drive (the examples' own otherwise).
  const int limit_code = (head >> 2) & 0x0F;
  if (limit_code != 0)
    for (int d = 0; d < c.drive_count; ++d)
      c.drives[d].torque_limit = limit_code == 15 ? 0.0 : 0.5 * limit_code;
  // Short start-up timeouts: the same code paths, fewer 1 ms poll slices per execution.
  c.timing.boot_timeout_us = 20000;
  c.timing.sdo_timeout_us = 5000;
  c.timing.enable_timeout_us = 20000;
  c.timing.fault_reset_timeout_us = 10000;
  Rig rig(c);
  Backend& b = *rig.backend;
  int steps = 0, startups = 0, handshakes = 0;
  static const bool trace =
      std::getenv("NLDO_FUZZ_TRACE") != nullptr;  // prints the script as it runs
  while (!in.empty() && steps++ < 200) {
    const std::uint8_t op = in.u8();
    if (trace)
      std::fprintf(stderr, "op %d at t=%llu: enabled %d fault %s cw0 0x%04X\n", op % 12,
                   static_cast<unsigned long long>(rig.now), b.enabled(), to_string(b.fault()),
                   b.controlword(0));
    switch (op % 12) {
      case 0:
      case 1:
      case 2: {  // a hostile frame, delivered at the next pump
        CanFrame f;
        const std::uint8_t flags = in.u8();
        f.flags = static_cast<std::uint8_t>(
            flags & (kFrameFd | kFrameBrs | kFrameRtr | kFrameExtended | kFrameError));
        const std::uint16_t id = in.u16();
        // Mostly ids near the drives' COB-IDs (function code + node 1..4), sometimes anything.
        f.id = (flags & 0x80)
                   ? (static_cast<std::uint32_t>(id) | (static_cast<std::uint32_t>(in.u16()) << 16))
                   : ((id & 0x780u) | (1u + (id >> 11) % 4u));
        if (f.flags & kFrameError) f.id = id;  // CAN_ERR_* class bits
        f.len = static_cast<std::uint8_t>(in.u8() % 65);
        for (int k = 0; k < f.len && !in.empty(); ++k) f.data[k] = in.u8();
        if (rig.pending_count < 64) {
          const int at = (rig.pending_head + rig.pending_count) % 64;
          rig.pending[at] = f;
          rig.pending_iface[at] = (flags >> 5) & 1;
          ++rig.pending_count;
        }
        break;
      }
      // A start-up is some 120 SDO transfers: a few per input keep the executions fast.
      case 3:
        if (++startups <= 3) b.configure();
        break;
      case 4:
        if (++handshakes <= 8) b.enable();
        break;
      case 5:
      case 6:
      case 7: cycle(rig, in); break;
      case 8: {
        if (++handshakes > 8) break;
        const HalStatus r = b.reset_fault();
        if (r == HalStatus::kOk && b.fault() != CanFault::kNone)
          violated("reset_fault() kOk with a fault latched");
        if (r == HalStatus::kOk && b.enabled()) violated("reset_fault() re-enabled");
        break;
      }
      case 9: {  // a drive misbehaves
        const std::uint8_t k = in.u8();
        FakeDrive& d = rig.drive[k & 3];
        switch ((k >> 2) % 8) {
          case 0: d.enter_fault(true, in.u16()); break;
          case 1: d.enter_fault(false); break;
          case 2: d.silent = !d.silent; break;
          case 3: d.heartbeat_silent = !d.heartbeat_silent; break;
          case 4: d.refuses_enable = !d.refuses_enable; break;
          case 5: d.fault_persists = !d.fault_persists; break;
          case 6: d.answers_sdo = !d.answers_sdo; break;
          default: d.boots = !d.boots; break;
        }
        break;
      }
      case 10: {  // the master's next sends fail
        const std::uint8_t k = in.u8();
        rig.master[k & 1].fail_next_sends(
            1 + ((k >> 1) & 7), (k & 0x10) ? CanIoStatus::kNoBuffers : CanIoStatus::kError);
        break;
      }
      default: {
        const std::uint8_t k = in.u8();
        if (k & 0x80) b.disable();
        rig.now += 100u * (k & 0x7F) * (k & 0x7F);  // up to 1.6 s: heartbeat and SDO timeouts
        rig.pump();
        break;
      }
    }
    check_fault_counted(b);
    if (b.enabled() && b.fault() != CanFault::kNone)
      violated("enabled with a fault latched", static_cast<long>(b.fault()));
  }
}

}  // namespace
}  // namespace nldo::hal::can

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  using namespace nldo::hal::can;
  for (int i = 0; i < kConfigCount; ++i) {
    const std::string path = std::string(NLDO_CAN_CONFIG_DIR) + "/" + kConfigFiles[i];
    const ConfigError e = load_can_config(path.c_str(), g_configs[i]);
    if (!e.ok()) {
      std::fprintf(stderr, "fuzz_can_backend_rx: %s: %s\n", path.c_str(), e.detail.c_str());
      std::abort();
    }
  }
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  nldo::hal::can::run(nldo::hal::can::Reader{data, size});
  return 0;
}
