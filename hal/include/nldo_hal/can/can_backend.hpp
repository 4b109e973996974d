// The CANopen master for N CiA 402 drives in cyclic synchronous torque (CST), over any CAN
// transport (can_transport.hpp: SocketCAN, LoopbackBus), on one or several interfaces. It is a
// HAL backend (static_assert(check_backend<CanBackend<...>>())).
//
//   CanBackend<N, Scalar, Transport, Clock> backend(config, transports, transport_count, clock);
//     config      CanMasterConfig (can_master_config.hpp; read from JSON by can_config_json.hpp)
//     transports  Transport* per configured interface, in config.interfaces order; owned by
//                 the caller and outliving the backend
//     clock       `std::uint64_t now_us() const noexcept` (nldo::hal::MonotonicClock on Linux)
//
// Three parts: CanMasterLink (can_master_link.hpp) holds the drive records and the frame
// paths; Cia402Setup (cia402_setup.hpp) is the blocking start-up configure() runs (checks,
// NMT reset and boot-up, SDO mapping, NMT start); this class is the HAL surface: enable(),
// disable(), reset_fault() and the noexcept cycle read() / write(). A failed configure(),
// enable() or reset_fault() returns its HalStatus and keeps the reason in last_error()
// (nldo::Error<HalStatus>: the drive, object and abort code in the detail).
//
// enable()  shutdown -> switch on -> enable operation, one step per SYNC period, checked
//     against the statuswords, bounded by timing.enable_timeout_us.
// The cycle (one read() and one write() per period):
//     read()  drains every interface in bounded batches, decodes TPDOs, EMCY, heartbeats and
//             error frames, and judges each drive: a complete TPDO set since the last read is
//             fresh; else the joint is kJointStale and after timing.max_missed_cycles cycles
//             the drive is lost (a fault).
//     write() sends every drive's RPDO (controlword + target torque) and THEN the SYNC. The
//             drives latch synchronous RPDOs and sample their TPDOs on SYNC (docs/can.md), so
//             the torque computed in cycle k is applied at the SYNC that ends write() of cycle
//             k, and the sample read in cycle k was taken at the SYNC of cycle k - 1: from
//             measurement to actuation there is ONE WHOLE PERIOD. For the observer this moves
//             the sampled-data limit from dt lambda_max(Y M^-1) < 2 to < 1 (error recursion
//             e+ = e - a e-, stable for 0 < a < 1): for the SCARA at 1 kHz y < 57 instead of
//             114.8 (CanClosedLoop.TheCstDelayHalvesTheObserverGainLimit: y = 95.8 diverges,
//             y = 40 holds over CAN).
//     timing.cycle = sync_before_read removes that period (can_master_config.hpp, CanCycle):
//     read() first takes what arrived during the period (EMCY, heartbeats, late frames: not
//             a sample), then sends the SYNC and waits, at most timing.tpdo_wait_us (one poll
//             per interface that still misses a TPDO, no busy loop), for the TPDOs sampled at
//             it, then judges the drives as above;
//     write() sends the RPDOs only, configured event-driven (type 255): the drives apply
//             them on reception. Sample to torque = TPDOs + control step + RPDOs: the HAL's
//             zero-order hold, and the observer's limit is dt lambda_max < 2 again
//             (CanClosedLoop.SyncBeforeReadRemovesTheCstDelay: y = 95.8 holds).
//
// What a drive (or the drive emulator) must implement for this master is listed in
// docs/can.md: NMT reset communication / start, the boot-up heartbeat, expedited SDO of
// 0x6076, 0x6060, 0x605A, 0x1017 and the PDO communication and mapping objects, the dummy objects
// 0x0005..0x0007 in a shared RPDO, SYNC-latched RPDOs and SYNC-triggered TPDOs.
//
// Fault handling (errors as values, every path counted in CanCounters::faults_by_code):
//   | cause                                   | code                | read() returns |
//   | no complete TPDO set for K cycles       | kTpdoTimeout        | kDeviceFault   |
//   | EMCY with a non-zero error code         | kEmcy               | kDeviceFault   |
//   | statusword fault / fault reaction       | kDriveFault         | kDeviceFault   |
//   | enabled drive left operation enabled    | kDriveLeftOperation | kDeviceFault   |
//   | heartbeat older than the timeout        | kHeartbeatLost      | kDeviceFault   |
//   | heartbeat not operational (reboot ...)  | kNmtStateLost       | kDeviceFault   |
//   | error frame: bus-off                    | kBusOff             | kBusError      |
//   | error frame: error passive (*)          | kErrorPassive       | kBusError      |
//   | frames not sent for M cycles (ENOBUFS)  | kTxFailure          | kBusError      |
// (*) with the default on_error_passive = "fault"; "warn" only counts it (can_master_config.hpp).
// Reaction, the same for all: the fault latches in the read() that detects it; from then on
// every write() sends target torque 0 with controlword QUICK STOP to every drive, followed by
// the SYNC that makes the drives act on it (so the reaction is on the bus within the cycle
// that detected the fault), and the backend is disabled. A frame with a wrong length, an
// unknown id, an unexpected SDO reply: counted and ignored (never a fault by itself; the
// missing TPDO it may hide is caught by the timeout). A single cycle whose frames did not all
// go out is counted (tx_failures); the remaining frames of that cycle are dropped, not queued
// (an old torque is worse than none). reset_fault() sends the fault-reset rising edge, checks
// that every drive answers and is out of fault, and clears the latch; it never re-enables.
#pragma once

#include <cmath>
#include <cstdint>
#include <cstdio>

#include "nldo/core/error.hpp"
#include "nldo_hal/can/bus_load.hpp"
#include "nldo_hal/can/can_counters.hpp"
#include "nldo_hal/can/can_fault.hpp"
#include "nldo_hal/can/can_master_config.hpp"
#include "nldo_hal/can/can_master_link.hpp"
#include "nldo_hal/can/canopen.hpp"
#include "nldo_hal/can/cia402.hpp"
#include "nldo_hal/can/cia402_setup.hpp"
#include "nldo_hal/can/format_error.hpp"
#include "nldo_hal/hal.hpp"
#include "nldo_hal/joint_io.hpp"

namespace nldo::hal::can {

template <int N, class ScalarT, class Transport, class Clock>
class CanBackend {
  using Link = CanMasterLink<N, ScalarT, Transport, Clock>;

 public:
  using Scalar = ScalarT;
  static constexpr int kDof = N;
  using State = JointState<Scalar, kDof>;
  using Command = TorqueCommand<Scalar, kDof>;
  static constexpr int kRxBatch = Link::kRxBatch;
  static constexpr int kMaxRxBatches = Link::kMaxRxBatches;

  CanBackend(const CanMasterConfig& config, Transport* const* transports, int transport_count, Clock clock = Clock{})
      : link_(config, transports, transport_count, clock), setup_(link_) {}
  CanBackend(const CanBackend&) = delete;
  CanBackend& operator=(const CanBackend&) = delete;

  // ---- lifecycle --------------------------------------------------------------------------------
  HalStatus configure() {
    last_error_ = Error<HalStatus>::success();
    return fail(setup_.run());
  }

  HalStatus enable() {
    if (!link_.configured) return HalStatus::kNotConfigured;
    if (link_.fault != CanFault::kNone)
      return fail(format_error(HalStatus::kDeviceFault, "enable refused: fault latched (%s, drives[%d])", to_string(link_.fault),
                               link_.fault_drive));
    const CanTimingConfig& timing = link_.config.timing;
    const std::uint64_t deadline = link_.clock.now_us() + timing.enable_timeout_us;
    for (;;) {
      bool all = true;
      for (int d = 0; d < N; ++d) {
        CanDriveRecord& v = link_.drives[d];
        const cia402::DriveState st = v.have_sample ? cia402::decode_statusword(v.statusword) : cia402::DriveState::kNotReadyToSwitchOn;
        switch (st) {
          case cia402::DriveState::kSwitchOnDisabled: v.controlword = cia402::kCwShutdown; break;
          case cia402::DriveState::kReadyToSwitchOn: v.controlword = cia402::kCwSwitchOn; break;
          case cia402::DriveState::kSwitchedOn: v.controlword = cia402::kCwEnableOperation; break;
          case cia402::DriveState::kOperationEnabled: v.controlword = cia402::kCwEnableOperation; break;
          case cia402::DriveState::kQuickStopActive: v.controlword = cia402::kCwDisableVoltage; break;
          case cia402::DriveState::kFault:
          case cia402::DriveState::kFaultReactionActive:
            disable();
            return fail(format_error(HalStatus::kDeviceFault, "enable: drives[%d] (node %d) is in %s (statusword 0x%04X): reset the fault first",
                                     d, v.cfg.node_id, cia402::to_string(st), v.statusword));
          default: v.controlword = cia402::kCwShutdown; break;
        }
        if (st != cia402::DriveState::kOperationEnabled) all = false;
      }
      if (all) {
        link_.enabled = true;  // torque stays zero until the next write()
        link_.send_cycle(nullptr, link_.sync_in_write());  // sync_after_write: a SYNC whose TPDOs the first read() finds
        return HalStatus::kOk;
      }
      if (link_.clock.now_us() >= deadline) {
        for (int d = 0; d < N; ++d) {
          const CanDriveRecord& v = link_.drives[d];
          const cia402::DriveState st = cia402::decode_statusword(v.statusword);
          if (st != cia402::DriveState::kOperationEnabled) {
            disable();
            return fail(format_error(HalStatus::kTimeout, "enable: drives[%d] (node %d) still in %s (statusword 0x%04X) after %u us", d,
                                     v.cfg.node_id, v.have_sample ? cia402::to_string(st) : "no TPDO", v.statusword,
                                     timing.enable_timeout_us));
          }
        }
      }
      if (!link_.handshake_period()) {
        disable();
        return fail(format_error(is_bus_fault(link_.fault) ? HalStatus::kBusError : HalStatus::kDeviceFault, "enable: %s (drives[%d])",
                                 to_string(link_.fault), link_.fault_drive));
      }
    }
  }

  // Zero torque and controlword quick stop from the next write() on (with 0x605A = 0, the
  // default, a stop category 0: every drive's power stage off at that write's SYNC, switch on
  // disabled); with a ramped quick stop option, shutdown unless a fault is latched
  // (CanMasterLink::disable()). Any state, idempotent, no allocation, no I/O.
  HalStatus disable() noexcept {
    link_.disable();
    return HalStatus::kOk;
  }

  HalStatus reset_fault() {
    if (!link_.configured) return HalStatus::kNotConfigured;
    link_.enabled = false;
    const CanTimingConfig& timing = link_.config.timing;
    const std::uint64_t deadline = link_.clock.now_us() + timing.fault_reset_timeout_us;
    // Controlword bit 7 low for one period, then high: the rising edge resets the drives'
    // faults (docs/can.md, CiA 402 state machine).
    for (int d = 0; d < N; ++d) link_.drives[d].controlword = cia402::kCwDisableVoltage;
    link_.bus_clear = true;  // an error frame during the exchange sets it back
    bool edge = false, answered = false;
    while (link_.clock.now_us() < deadline) {
      link_.handshake_period(/*ignore_faults=*/true);
      bool all_fresh = true, none_faulted = true;
      for (int d = 0; d < N; ++d) {
        if (!link_.drives[d].fresh) all_fresh = false;
        const cia402::DriveState st = cia402::decode_statusword(link_.drives[d].statusword);
        if (st == cia402::DriveState::kFault || st == cia402::DriveState::kFaultReactionActive) none_faulted = false;
      }
      if (!edge) {
        for (int d = 0; d < N; ++d) link_.drives[d].controlword = cia402::kCwFaultReset;
        edge = true;
        continue;
      }
      if (all_fresh && none_faulted && link_.bus_clear) {
        answered = true;
        break;
      }
    }
    link_.disable();  // quick stop while the fault stays latched (every failure below)
    if (!answered) {
      for (int d = 0; d < N; ++d) {
        const CanDriveRecord& v = link_.drives[d];
        if (!v.fresh) return fail(format_error(HalStatus::kDeviceFault, "reset_fault: drives[%d] (node %d) sends no TPDOs", d, v.cfg.node_id));
        if (cia402::decode_statusword(v.statusword) == cia402::DriveState::kFault)
          return fail(format_error(HalStatus::kDeviceFault, "reset_fault: drives[%d] (node %d) stays in fault (last EMCY 0x%04X)", d,
                                   v.cfg.node_id, v.emcy_code));
      }
      return fail(format_error(HalStatus::kBusError, "reset_fault: the bus reports errors (%s)", to_string(link_.fault)));
    }
    const std::uint64_t now = link_.clock.now_us();
    for (int d = 0; d < N; ++d) {
      CanDriveRecord& v = link_.drives[d];
      v.missed = 0;
      v.faulted = false;
      if (v.last_heartbeat_us + timing.heartbeat_timeout_us < now && timing.heartbeat_producer_ms != 0)
        return fail(format_error(HalStatus::kDeviceFault, "reset_fault: drives[%d] (node %d) sends no heartbeat", d, v.cfg.node_id));
      if (v.nmt != canopen::NmtState::kOperational && v.seen_heartbeat)
        return fail(format_error(HalStatus::kDeviceFault, "reset_fault: drives[%d] (node %d) is not NMT operational: configure again", d,
                                 v.cfg.node_id));
    }
    link_.clear_tx_failures();
    link_.fault = CanFault::kNone;
    link_.fault_drive = -1;
    link_.fault_interface = -1;
    link_.disable();  // the fault is cleared: quick stop with option code 0, else shutdown
    link_.send_cycle(nullptr, link_.sync_in_write());  // as after enable(): the next read() has data
    return HalStatus::kOk;
  }

  // ---- the cycle ----------------------------------------------------------------------------------
  HalStatus read(State& out) noexcept {
    if (!link_.configured) return HalStatus::kNotConfigured;
    ++link_.counters.reads;
    const std::uint64_t now = link_.clock.now_us();
    if (link_.sync_in_write()) link_.receive_and_judge(now, /*in_cycle=*/true);
    else link_.sync_and_collect(now);
    if (link_.fault != CanFault::kNone) {
      ++link_.counters.read_errors;
      if (is_bus_fault(link_.fault)) return HalStatus::kBusError;
      for (int d = 0; d < N; ++d) {
        const int j = link_.drives[d].cfg.joint;
        out.status[j] = static_cast<std::uint8_t>(link_.drives[d].faulted ? (out.status[j] | kJointFault) : out.status[j]);
      }
      return HalStatus::kDeviceFault;
    }
    int fresh = 0;
    for (int d = 0; d < N; ++d) fresh += link_.drives[d].fresh ? 1 : 0;
    if (fresh == 0) {
      ++link_.counters.read_errors;
      ++link_.counters.lost_samples;
      return HalStatus::kTimeout;
    }
    bool stale = false;
    for (int d = 0; d < N; ++d) {
      const CanDriveRecord& v = link_.drives[d];
      const int j = v.cfg.joint;
      const double q = increments_to_position(v.scale, v.position);
      out.q(j) = Eigen::internal::cast<double, Scalar>(q);
      out.qd(j) = Eigen::internal::cast<double, Scalar>(increments_to_velocity(v.scale, v.velocity));
      std::uint8_t bits = v.have_sample ? kJointValid : 0;
      if (!v.fresh) {
        bits = static_cast<std::uint8_t>(bits | kJointStale);
        stale = true;
      }
      if (q < v.scale.position_min || q > v.scale.position_max) bits = static_cast<std::uint8_t>(bits | kJointLimit);
      out.status[j] = bits;
    }
    if (stale) ++link_.counters.stale_samples;
    out.timestamp_us = now;
    out.sample_counter = ++link_.sample_counter;
    return HalStatus::kOk;
  }

  HalStatus write(const Command& command) noexcept {
    if (!link_.configured) return HalStatus::kNotConfigured;
    ++link_.counters.writes;
    bool finite = true;
    for (int j = 0; j < N; ++j)
      if (!std::isfinite(Eigen::internal::cast<Scalar, double>(command.torque(j)))) finite = false;
    link_.send_cycle(finite ? &command : nullptr, link_.sync_in_write());
    if (!finite) {
      ++link_.counters.malformed;
      ++link_.counters.write_errors;
      return HalStatus::kMalformedInput;
    }
    if (is_bus_fault(link_.fault)) {
      ++link_.counters.write_errors;
      return HalStatus::kBusError;
    }
    return HalStatus::kOk;
  }

  std::uint64_t now_us() const noexcept { return link_.clock.now_us(); }
  const HalCounters& counters() const { return link_.counters; }

  // ---- diagnostics --------------------------------------------------------------------------------
  const CanCounters& can_counters() const { return link_.can; }
  CanFault fault() const { return link_.fault; }
  int fault_drive() const { return link_.fault_drive; }  // drive index of the latched fault, -1 for a bus
  int fault_interface() const { return link_.fault_interface; }
  // Interface i's controller reported error passive and has not reported error active since
  // (with on_error_passive = "warn" the cycle goes on in that state).
  bool error_passive_now(int i) const { return i >= 0 && i < kMaxInterfaces && link_.passive_now[i]; }
  // Why the last configure() / enable() / reset_fault() failed (code kOk: none did since
  // configure() began).
  const Error<HalStatus>& last_error() const { return last_error_; }
  // The latched fault as text (not for the cycle: snprintf).
  void format_fault(char* buf, std::size_t size) const {
    if (link_.fault == CanFault::kNone) {
      std::snprintf(buf, size, "no fault");
    } else if (link_.fault_drive >= 0) {
      const CanDriveRecord& v = link_.drives[link_.fault_drive];
      std::snprintf(buf, size, "%s: drives[%d] (node %d, joint %d): statusword 0x%04X, EMCY 0x%04X (%s)", to_string(link_.fault),
                    link_.fault_drive, v.cfg.node_id, v.cfg.joint, v.statusword, v.emcy_code, canopen::emcy_class_text(v.emcy_code));
    } else {
      std::snprintf(buf, size, "%s on interfaces[%d] (%s)", to_string(link_.fault), link_.fault_interface,
                    link_.fault_interface >= 0 ? link_.config.interfaces[link_.fault_interface].name : "?");
    }
  }
  const BusLoadReport& bus_load() const { return link_.load; }
  bool enabled() const { return link_.enabled; }
  bool configured() const { return link_.configured; }
  std::uint16_t statusword(int drive) const { return link_.drives[drive].statusword; }
  std::uint16_t controlword(int drive) const { return link_.drives[drive].controlword; }
  std::uint16_t emcy_code(int drive) const { return link_.drives[drive].emcy_code; }
  std::uint32_t sdo_abort_code() const { return setup_.sdo_abort_code(); }  // of the failed configure()

 private:
  HalStatus fail(const Error<HalStatus>& e) {
    if (!e.ok()) last_error_ = e;
    return e.code;
  }

  Link link_;
  Cia402Setup<Link> setup_;
  Error<HalStatus> last_error_{};
};

}  // namespace nldo::hal::can
