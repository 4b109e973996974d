// The CANopen master for N CiA 402 drives in cyclic synchronous torque (CST), over any CAN
// transport (can_transport.hpp: SocketCAN, LoopbackBus), on one or several interfaces. It is a
// HAL backend (static_assert(check_backend<CanBackend<...>>())).
//
//   CanBackend<N, Scalar, Transport, Clock> backend(config, transports, clock);
//     config      CanMasterConfig (can_master_config.hpp; read from JSON by can_config_json.hpp)
//     transports  Transport* per configured interface, in config.interfaces order; owned by
//                 the caller and outliving the backend
//     clock       `std::uint64_t now_us() const noexcept` (MonotonicClock on Linux)
//
// configure()  (blocking, bounded by the configured timeouts): validation and the bus-load
//     check (refuses with the text in error_text()), NMT reset communication and boot-up of
//     every drive, SDO check of 0x6076 against the configured rated torque, SDO writes of mode
//     10 (CST), the PDO mapping and communication parameters (transmission type 1 = every
//     SYNC; unused PDOs disabled), the heartbeat producer time, then NMT start and a first
//     SYNC so that the first read() has data. Errors name the drive, object and abort code.
// enable()  shutdown -> switch on -> enable operation, one step per SYNC period, checked
//     against the statuswords, bounded by timing.enable_timeout_us.
// The cycle (one read() and one write() per period):
//     read()  drains every interface in batches (no per-frame call), decodes TPDOs, EMCY,
//             heartbeats and error frames, and judges each drive: a complete TPDO set since
//             the last read is fresh; else the joint is kJointStale and after
//             timing.max_missed_cycles cycles the drive is lost (a fault).
//     write() sends every drive's RPDO (controlword + target torque) and THEN the SYNC: in CST
//             the drives latch synchronous RPDOs and sample their TPDOs on SYNC, so the torque
//             computed in cycle k is applied at the SYNC that ends write() of cycle k; the TPDOs
//             answering that SYNC are what the next read() finds. The sample read in cycle k
//             was taken at the SYNC of cycle k - 1: from measurement to actuation there is ONE
//             WHOLE PERIOD (inherent to synchronous RPDOs: sample and apply at the same SYNC).
//             For the observer this moves the sampled-data limit from dt lambda_max(Y M^-1) < 2
//             to < 1 (error recursion e+ = e - a e-, stable for 0 < a < 1): for the SCARA at
//             1 kHz y < 57 instead of 114.8; the drive emulator's closed-loop test shows
//             y = 95.8 diverging and y = 40 holding over CAN
//             (CanClosedLoop.TheCstDelayHalvesTheObserverGainLimit).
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
// What a drive (or the drive emulator) must implement for this master: NMT reset communication
// -> boot-up heartbeat 0x700+id [0x00]; NMT start; SDO expedited upload of 0x6076:0 (u32) and
// downloads of 0x6060:0 (i8 = 10), 0x1017:0 (u16), 0x1400..0x1403 / 0x1800..0x1803 sub 1
// (COB-ID, bit 31 = invalid) and sub 2 (transmission type 1; RPDOs 255 with sync_before_read),
// 0x1600.. / 0x1A00.. sub 0..8
// (written only while the PDO is invalid, as CiA 301 requires), with the dummy objects
// 0x0005..0x0007 in RPDO mappings when `shared_rpdo` is on (RPDO COB-ID 0x200, a frame longer
// than the mapping); RPDOs latched and applied at the next SYNC; TPDOs sent on every SYNC
// (classic: the exact mapped length; FD: padded to the next FD length); heartbeats at 0x1017.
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
#include <cstdarg>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <type_traits>
#include <utility>

#include "nldo_hal/can/bus_load.hpp"
#include "nldo_hal/can/can_error_frame.hpp"
#include "nldo_hal/can/can_frame.hpp"
#include "nldo_hal/can/can_master_config.hpp"
#include "nldo_hal/can/can_transport.hpp"
#include "nldo_hal/can/canopen.hpp"
#include "nldo_hal/can/canopen_codec.hpp"
#include "nldo_hal/can/cia402.hpp"
#include "nldo_hal/can/drive_scaling.hpp"
#include "nldo_hal/hal.hpp"
#include "nldo_hal/joint_io.hpp"

namespace nldo::hal::can {

enum class CanFault : std::uint8_t {
  kNone = 0,
  kTpdoTimeout,
  kEmcy,
  kDriveFault,
  kDriveLeftOperation,
  kHeartbeatLost,
  kNmtStateLost,
  kBusOff,
  kErrorPassive,
  kTxFailure,
};
inline constexpr int kCanFaultCount = 10;

constexpr const char* to_string(CanFault f) {
  switch (f) {
    case CanFault::kNone: return "none";
    case CanFault::kTpdoTimeout: return "drive stopped sending TPDOs";
    case CanFault::kEmcy: return "EMCY from drive";
    case CanFault::kDriveFault: return "drive statusword in fault";
    case CanFault::kDriveLeftOperation: return "drive left operation enabled";
    case CanFault::kHeartbeatLost: return "heartbeat lost";
    case CanFault::kNmtStateLost: return "drive NMT state not operational";
    case CanFault::kBusOff: return "bus-off";
    case CanFault::kErrorPassive: return "controller error passive";
    case CanFault::kTxFailure: return "frames could not be sent";
  }
  return "unknown";
}

constexpr bool is_bus_fault(CanFault f) {
  return f == CanFault::kBusOff || f == CanFault::kErrorPassive || f == CanFault::kTxFailure;
}

struct CanCounters {
  std::uint32_t rx_frames = 0, tx_frames = 0;
  std::uint32_t tpdos = 0;                // well-formed TPDOs decoded
  std::uint32_t complete_samples = 0;     // drive-cycles with a complete TPDO set
  std::uint32_t missed_tpdo_cycles = 0;   // drive-cycles without one
  std::uint32_t emcy = 0, emcy_resets = 0;
  std::uint32_t heartbeats = 0;
  std::uint32_t stale_heartbeats = 0;     // pre-operational, after NMT start, before the drive's first
                                          // operational one: sent before it acted on the start (not judged)
  std::uint32_t unknown_ids = 0;          // ids routed to nothing: ignored
  std::uint32_t wrong_length = 0;         // known id, wrong DLC / malformed payload: ignored
  std::uint32_t unexpected_frames = 0;    // e.g. an SDO reply or RTR in the cycle: ignored
  std::uint32_t error_frames = 0, error_passive = 0, bus_off = 0, controller_rx_overflow = 0;
  std::uint32_t error_active_recoveries = 0;  // error-passive -> error-active again (kCtrlActive)
  std::uint32_t rx_backlog = 0;           // read() hit its batch bound; the rest waits a cycle
  std::uint32_t kernel_rx_dropped = 0;    // transports with rx_dropped() (SocketCAN SO_RXQ_OVFL): sum
  std::uint32_t tx_failures = 0;          // cycles whose frames did not all go out
  std::uint32_t tx_no_buffers = 0;        // of which ENOBUFS / EAGAIN
  std::uint32_t torque_saturations = 0;   // i16 target torque clamped
  std::uint32_t torque_limited = 0;       // joint torque limit clamped
  std::uint32_t sdo_requests = 0, sdo_aborts = 0, sdo_timeouts = 0;
  std::uint32_t faults_by_code[kCanFaultCount] = {};
  std::uint32_t fault_count(CanFault f) const { return faults_by_code[static_cast<int>(f)]; }
};

namespace detail {
template <class T, class = void>
struct has_rx_dropped : std::false_type {};
template <class T>
struct has_rx_dropped<T, std::void_t<decltype(std::declval<const T&>().rx_dropped())>> : std::true_type {};
}  // namespace detail

template <int N, class ScalarT, class Transport, class Clock>
class CanBackend {
  static_assert(is_can_transport_v<Transport>, "Transport does not implement can_transport.hpp");
  static_assert(N >= 1 && N <= kMaxDrives, "1..32 drives");

 public:
  using Scalar = ScalarT;
  static constexpr int kDof = N;
  using State = JointState<Scalar, kDof>;
  using Command = TorqueCommand<Scalar, kDof>;
  static constexpr int kRxBatch = 64;      // frames per receive() call
  static constexpr int kMaxRxBatches = 8;  // per interface per read(): bounds the cycle's work

  CanBackend(const CanMasterConfig& config, Transport* const* transports, int transport_count, Clock clock = Clock{})
      : config_(config), clock_(clock) {
    for (int i = 0; i < kMaxInterfaces; ++i) tx_[i] = (i < transport_count) ? transports[i] : nullptr;
    transport_count_ = transport_count;
  }
  CanBackend(const CanBackend&) = delete;
  CanBackend& operator=(const CanBackend&) = delete;

  // ---- lifecycle --------------------------------------------------------------------------------
  HalStatus configure() {
    configured_ = false;
    enabled_ = false;
    fault_ = CanFault::kNone;
    counters_ = HalCounters{};
    can_ = CanCounters{};
    sample_counter_ = 0;
    text_[0] = '\0';
    for (int i = 0; i < kMaxInterfaces; ++i) {
      tx_fail_run_[i] = 0;
      tx_short_[i] = tx_no_buffers_[i] = false;
    }
    const ConfigError ve = validate(config_, N);
    if (!ve.ok) return fail(HalStatus::kInvalidConfig, "%s", ve.text);
    if (transport_count_ != config_.interface_count)
      return fail(HalStatus::kInvalidConfig, "interfaces: %d configured but %d transports given", config_.interface_count, transport_count_);
    for (int i = 0; i < config_.interface_count; ++i) {
      if (tx_[i] == nullptr) return fail(HalStatus::kInvalidConfig, "interfaces[%d]: no transport", i);
      if (config_.interfaces[i].fd && !tx_[i]->fd_enabled())
        return fail(HalStatus::kInvalidConfig, "interfaces[%d] (%s).fd: the interface does not accept CAN FD frames", i, config_.interfaces[i].name);
    }
    load_ = compute_bus_load(config_);
    if (!load_.fits) {
      const ConfigError le = bus_load_error(config_, load_);
      return fail(HalStatus::kInvalidConfig, "%s", le.text);
    }
    for (int i = 0; i < config_.interface_count; ++i) {
      const ConfigError pe = resolve_pdos(config_.pdos, config_.interfaces[i].fd, pdo_[i]);
      if (!pe.ok) return fail(HalStatus::kInvalidConfig, "%s", pe.text);
    }
    build_routes();
    int slots[kMaxInterfaces] = {};
    for (int d = 0; d < N; ++d) {
      Drive& v = drive_[d];
      v = Drive{};
      v.cfg = config_.drives[d];
      v.slot = slots[v.cfg.interface]++;
      v.scale = make_scaling(v.cfg);
      v.parts_needed = static_cast<std::uint8_t>((1u << config_.pdos.tpdo_count) - 1u);
      v.controlword = cia402::kCwShutdown;
    }
    drain_all();

    // NMT reset communication, then every drive's boot-up message.
    if (config_.reset_communication) {
      for (int d = 0; d < N; ++d) {
        const CanFrame f = canopen::nmt_frame(canopen::NmtCommand::kResetCommunication, drive_[d].cfg.node_id);
        if (!send_blocking(drive_[d].cfg.interface, f)) return fail(HalStatus::kBusError, "drives[%d]: NMT reset could not be sent (%s)", d, to_string(last_io_.status));
      }
      const std::uint64_t deadline = clock_.now_us() + config_.timing.boot_timeout_us;
      const bool all = poll_until(deadline, [&] {
        for (int d = 0; d < N; ++d)
          if (!drive_[d].booted) return false;
        return true;
      });
      if (!all) {
        for (int d = 0; d < N; ++d)
          if (!drive_[d].booted)
            return fail(HalStatus::kTimeout, "drives[%d] (node %d on %s): no boot-up within %u us after NMT reset communication", d,
                        drive_[d].cfg.node_id, iface_name(d), config_.timing.boot_timeout_us);
      }
    }

    // SDO set-up while pre-operational.
    for (int d = 0; d < N; ++d) {
      const HalStatus s = configure_drive(d);
      if (s != HalStatus::kOk) return s;
    }

    // NMT start, then the first cycle's frames (zero torque, shutdown) so read() has data.
    for (int d = 0; d < N; ++d) {
      const CanFrame f = canopen::nmt_frame(canopen::NmtCommand::kStart, drive_[d].cfg.node_id);
      if (!send_blocking(drive_[d].cfg.interface, f)) return fail(HalStatus::kBusError, "drives[%d]: NMT start could not be sent", d);
    }
    const std::uint64_t now = clock_.now_us();
    for (int d = 0; d < N; ++d) {
      drive_[d].last_heartbeat_us = now;
      drive_[d].started = true;
      drive_[d].operational_seen = false;
    }
    counters_ = HalCounters{};
    can_ = CanCounters{};
    configured_ = true;
    send_cycle(nullptr, sync_in_write());  // sync_after_write: a SYNC whose TPDOs the first read() finds
    return HalStatus::kOk;
  }

  HalStatus enable() {
    if (!configured_) return HalStatus::kNotConfigured;
    if (fault_ != CanFault::kNone) return fail(HalStatus::kDeviceFault, "enable refused: fault latched (%s, drives[%d])", to_string(fault_), fault_drive_);
    const std::uint64_t deadline = clock_.now_us() + config_.timing.enable_timeout_us;
    for (;;) {
      bool all = true;
      for (int d = 0; d < N; ++d) {
        Drive& v = drive_[d];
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
            return fail(HalStatus::kDeviceFault, "enable: drives[%d] (node %d) is in %s (statusword 0x%04X): reset the fault first", d,
                        v.cfg.node_id, cia402::to_string(st), v.statusword);
          default: v.controlword = cia402::kCwShutdown; break;
        }
        if (st != cia402::DriveState::kOperationEnabled) all = false;
      }
      if (all) {
        enabled_ = true;  // torque stays zero until the next write()
        send_cycle(nullptr, sync_in_write());  // sync_after_write: a SYNC whose TPDOs the first read() finds
        return HalStatus::kOk;
      }
      if (clock_.now_us() >= deadline) {
        for (int d = 0; d < N; ++d) {
          const cia402::DriveState st = cia402::decode_statusword(drive_[d].statusword);
          if (st != cia402::DriveState::kOperationEnabled) {
            disable();
            return fail(HalStatus::kTimeout, "enable: drives[%d] (node %d) still in %s (statusword 0x%04X) after %u us", d,
                        drive_[d].cfg.node_id, drive_[d].have_sample ? cia402::to_string(st) : "no TPDO", drive_[d].statusword,
                        config_.timing.enable_timeout_us);
          }
        }
      }
      if (!handshake_period()) {
        disable();
        return fail(is_bus_fault(fault_) ? HalStatus::kBusError : HalStatus::kDeviceFault, "enable: %s (drives[%d])", to_string(fault_), fault_drive_);
      }
    }
  }

  // Zero torque and controlword shutdown (quick stop while a fault is latched) from the next
  // write() on. Any state, idempotent, no allocation, no I/O.
  HalStatus disable() noexcept {
    enabled_ = false;
    for (int d = 0; d < N; ++d)
      drive_[d].controlword = fault_ != CanFault::kNone ? cia402::kCwQuickStop : cia402::kCwShutdown;
    return HalStatus::kOk;
  }

  HalStatus reset_fault() {
    if (!configured_) return HalStatus::kNotConfigured;
    enabled_ = false;
    const std::uint64_t deadline = clock_.now_us() + config_.timing.fault_reset_timeout_us;
    // Bit 7 low for one period, then high: the rising edge resets the drives' faults.
    for (int d = 0; d < N; ++d) drive_[d].controlword = cia402::kCwDisableVoltage;
    bus_clear_ = true;  // an error frame during the exchange sets it back
    bool edge = false, answered = false;
    while (clock_.now_us() < deadline) {
      handshake_period(/*ignore_faults=*/true);
      bool all_fresh = true, none_faulted = true;
      for (int d = 0; d < N; ++d) {
        if (!drive_[d].fresh) all_fresh = false;
        const cia402::DriveState st = cia402::decode_statusword(drive_[d].statusword);
        if (st == cia402::DriveState::kFault || st == cia402::DriveState::kFaultReactionActive) none_faulted = false;
      }
      if (!edge) {
        for (int d = 0; d < N; ++d) drive_[d].controlword = cia402::kCwFaultReset;
        edge = true;
        continue;
      }
      if (all_fresh && none_faulted && bus_clear_) {
        answered = true;
        break;
      }
    }
    for (int d = 0; d < N; ++d) drive_[d].controlword = cia402::kCwShutdown;
    if (!answered) {
      for (int d = 0; d < N; ++d) {
        if (!drive_[d].fresh) return fail(HalStatus::kDeviceFault, "reset_fault: drives[%d] (node %d) sends no TPDOs", d, drive_[d].cfg.node_id);
        if (cia402::decode_statusword(drive_[d].statusword) == cia402::DriveState::kFault)
          return fail(HalStatus::kDeviceFault, "reset_fault: drives[%d] (node %d) stays in fault (last EMCY 0x%04X)", d, drive_[d].cfg.node_id, drive_[d].emcy_code);
      }
      return fail(HalStatus::kBusError, "reset_fault: the bus reports errors (%s)", to_string(fault_));
    }
    const std::uint64_t now = clock_.now_us();
    for (int d = 0; d < N; ++d) {
      drive_[d].missed = 0;
      drive_[d].faulted = false;
      if (drive_[d].last_heartbeat_us + config_.timing.heartbeat_timeout_us < now && config_.timing.heartbeat_producer_ms != 0)
        return fail(HalStatus::kDeviceFault, "reset_fault: drives[%d] (node %d) sends no heartbeat", d, drive_[d].cfg.node_id);
      if (drive_[d].nmt != canopen::NmtState::kOperational && drive_[d].seen_heartbeat)
        return fail(HalStatus::kDeviceFault, "reset_fault: drives[%d] (node %d) is not NMT operational: configure again", d, drive_[d].cfg.node_id);
    }
    for (int i = 0; i < kMaxInterfaces; ++i) {
      tx_fail_run_[i] = 0;
      tx_short_[i] = tx_no_buffers_[i] = false;
    }
    fault_ = CanFault::kNone;
    fault_drive_ = -1;
    fault_interface_ = -1;
    send_cycle(nullptr, sync_in_write());  // as after enable(): the next read() has data
    return HalStatus::kOk;
  }

  // ---- the cycle ----------------------------------------------------------------------------------
  HalStatus read(State& out) noexcept {
    if (!configured_) return HalStatus::kNotConfigured;
    ++counters_.reads;
    const std::uint64_t now = clock_.now_us();
    if (sync_in_write()) receive_and_judge(now, /*in_cycle=*/true);
    else sync_and_collect(now);
    if (fault_ != CanFault::kNone) {
      ++counters_.read_errors;
      if (is_bus_fault(fault_)) return HalStatus::kBusError;
      for (int d = 0; d < N; ++d) {
        const int j = drive_[d].cfg.joint;
        out.status[j] = static_cast<std::uint8_t>(drive_[d].faulted ? (out.status[j] | kJointFault) : out.status[j]);
      }
      return HalStatus::kDeviceFault;
    }
    int fresh = 0;
    for (int d = 0; d < N; ++d) fresh += drive_[d].fresh ? 1 : 0;
    if (fresh == 0) {
      ++counters_.read_errors;
      ++counters_.lost_samples;
      return HalStatus::kTimeout;
    }
    bool stale = false;
    for (int d = 0; d < N; ++d) {
      const Drive& v = drive_[d];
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
    if (stale) ++counters_.stale_samples;
    out.timestamp_us = now;
    out.sample_counter = ++sample_counter_;
    return HalStatus::kOk;
  }

  HalStatus write(const Command& command) noexcept {
    if (!configured_) return HalStatus::kNotConfigured;
    ++counters_.writes;
    bool finite = true;
    for (int j = 0; j < N; ++j)
      if (!std::isfinite(Eigen::internal::cast<Scalar, double>(command.torque(j)))) finite = false;
    send_cycle(finite ? &command : nullptr, sync_in_write());
    if (!finite) {
      ++counters_.malformed;
      ++counters_.write_errors;
      return HalStatus::kMalformedInput;
    }
    if (is_bus_fault(fault_)) {
      ++counters_.write_errors;
      return HalStatus::kBusError;
    }
    return HalStatus::kOk;
  }

  std::uint64_t now_us() const noexcept { return clock_.now_us(); }
  const HalCounters& counters() const { return counters_; }

  // ---- diagnostics --------------------------------------------------------------------------------
  const CanCounters& can_counters() const { return can_; }
  CanFault fault() const { return fault_; }
  int fault_drive() const { return fault_drive_; }  // drive index of the latched fault, -1 for a bus
  int fault_interface() const { return fault_interface_; }
  // Interface i's controller reported error passive and has not reported error active since
  // (with on_error_passive = "warn" the cycle goes on in that state).
  bool error_passive_now(int i) const { return i >= 0 && i < kMaxInterfaces && passive_now_[i]; }
  // The message of the last failed configure() / enable() / reset_fault().
  const char* error_text() const { return text_; }
  // The latched fault as text (not for the cycle: snprintf).
  void format_fault(char* buf, std::size_t size) const {
    if (fault_ == CanFault::kNone) {
      std::snprintf(buf, size, "no fault");
    } else if (fault_drive_ >= 0) {
      const Drive& v = drive_[fault_drive_];
      std::snprintf(buf, size, "%s: drives[%d] (node %d, joint %d): statusword 0x%04X, EMCY 0x%04X (%s)", to_string(fault_), fault_drive_,
                    v.cfg.node_id, v.cfg.joint, v.statusword, v.emcy_code, canopen::emcy_class_text(v.emcy_code));
    } else {
      std::snprintf(buf, size, "%s on interfaces[%d] (%s)", to_string(fault_), fault_interface_,
                    fault_interface_ >= 0 ? config_.interfaces[fault_interface_].name : "?");
    }
  }
  const BusLoadReport& bus_load() const { return load_; }
  bool enabled() const { return enabled_; }
  bool configured() const { return configured_; }
  std::uint16_t statusword(int drive) const { return drive_[drive].statusword; }
  std::uint16_t controlword(int drive) const { return drive_[drive].controlword; }
  std::uint16_t emcy_code(int drive) const { return drive_[drive].emcy_code; }
  std::uint32_t sdo_abort_code() const { return sdo_abort_; }  // of the failed configure()

 private:
  struct Drive {
    CanDriveConfig cfg{};
    DriveScaling scale{};
    std::uint16_t statusword = 0, controlword = 0;
    std::int32_t position = 0, velocity = 0;
    std::uint8_t parts_seen = 0, parts_needed = 1;
    int slot = 0;  // position among the drives of its interface (shared RPDO)
    bool fresh = false, have_sample = false;
    std::uint32_t missed = 0;
    std::uint64_t last_heartbeat_us = 0;
    canopen::NmtState nmt = canopen::NmtState::kPreOperational;
    bool seen_heartbeat = false, booted = false, started = false, faulted = false;
    bool operational_seen = false;  // an operational heartbeat since NMT start
    std::uint16_t emcy_code = 0;
    // SDO exchange in progress (configure time).
    bool sdo_waiting = false;
    canopen::SdoResponse sdo_reply{};
    std::uint16_t sdo_index = 0;
    std::uint8_t sdo_sub = 0;
  };

  enum RouteKind : std::uint8_t { kRouteNone = 0, kRouteTpdo0 = 1, kRouteEmcy = 5, kRouteHeartbeat = 6, kRouteSdo = 7 };

  __attribute__((format(printf, 3, 4))) HalStatus fail(HalStatus s, const char* fmt, ...) {
    va_list args;
    va_start(args, fmt);
    std::vsnprintf(text_, sizeof text_, fmt, args);
    va_end(args);
    return s;
  }
  const char* iface_name(int d) const { return config_.interfaces[drive_[d].cfg.interface].name; }

  void build_routes() {
    std::memset(route_, 0, sizeof route_);
    for (int d = 0; d < N; ++d) {
      const CanDriveConfig& c = config_.drives[d];
      std::uint8_t* r = route_[c.interface];
      for (int p = 0; p < config_.pdos.tpdo_count; ++p) r[canopen::kCobTpdoBase[p] + c.node_id] = route(kRouteTpdo0 + p, d);
      r[canopen::kCobEmcyBase + c.node_id] = route(kRouteEmcy, d);
      r[canopen::kCobHeartbeatBase + c.node_id] = route(kRouteHeartbeat, d);
      r[canopen::kCobSdoTxBase + c.node_id] = route(kRouteSdo, d);
    }
  }
  static std::uint8_t route(int kind, int drive) { return static_cast<std::uint8_t>((kind << 5) | drive); }

  void latch(CanFault f, int drive, int iface) noexcept {
    ++can_.faults_by_code[static_cast<int>(f)];
    if (drive >= 0) drive_[drive].faulted = true;
    if (fault_ != CanFault::kNone) return;  // the first cause is the one reported
    fault_ = f;
    fault_drive_ = drive;
    fault_interface_ = iface;
    ++counters_.faults;
    if (is_bus_fault(f)) ++counters_.bus_errors;
    disable();  // from the next write(): zero torque + quick stop + SYNC
  }

  // ---- receive path ------------------------------------------------------------------------------
  void drain_all() {
    CanFrame buf[kRxBatch];
    for (int i = 0; i < config_.interface_count; ++i)
      for (int k = 0; k < 64; ++k)
        if (tx_[i]->receive(buf, kRxBatch).frames < kRxBatch) break;
  }

  // Drains every interface (bounded), then judges each drive. In the cycle a missing TPDO set,
  // lost heartbeat or bad state latches a fault; outside it (handshakes) `in_cycle` = false
  // only updates the drive records.
  void receive_and_judge(std::uint64_t now, bool in_cycle) noexcept {
    for (int d = 0; d < N; ++d) drive_[d].parts_seen = 0;
    receive_pending(now, in_cycle);
    judge(now, in_cycle);
  }

  bool sync_in_write() const noexcept { return config_.timing.cycle == CanCycle::kSyncAfterWrite; }

  // read() with cycle sync_before_read: the period's frames, then SYNC, then the TPDOs sampled
  // at it (bounded wait), then the same judgement as receive_and_judge().
  void sync_and_collect(std::uint64_t start) noexcept {
    receive_pending(start, /*in_cycle=*/true);  // EMCY, heartbeats, late TPDOs: not this sample
    for (int d = 0; d < N; ++d) drive_[d].parts_seen = 0;
    for (int i = 0; i < config_.interface_count; ++i) {
      const CanFrame sync = canopen::sync_frame();
      account_send(i, tx_[i]->send(&sync, 1), 1, /*cycle_ends=*/false);
    }
    const std::uint64_t deadline = start + config_.timing.tpdo_wait_us;
    // Each pass either completes, finds the deadline passed, or waits for a frame; the pass
    // bound keeps a clock that does not advance (a test's) from looping forever.
    for (int pass = 0; pass < 4 * kMaxRxBatches; ++pass) {
      receive_pending(clock_.now_us(), /*in_cycle=*/true);
      int waiting_on = -1;
      for (int d = 0; d < N && waiting_on < 0; ++d)
        if (drive_[d].parts_seen != drive_[d].parts_needed) waiting_on = drive_[d].cfg.interface;
      if (waiting_on < 0) break;
      const std::uint64_t now = clock_.now_us();
      if (now >= deadline) break;
      tx_[waiting_on]->wait_readable(static_cast<std::uint32_t>(deadline - now));
    }
    judge(clock_.now_us(), /*in_cycle=*/true);
  }

  void receive_pending(std::uint64_t now, bool in_cycle) noexcept {
    for (int i = 0; i < config_.interface_count; ++i) {
      for (int b = 0; b < kMaxRxBatches; ++b) {
        const CanIoResult r = tx_[i]->receive(rx_buf_, kRxBatch);
        for (int k = 0; k < r.frames; ++k) dispatch(i, rx_buf_[k], now, in_cycle);
        can_.rx_frames += static_cast<std::uint32_t>(r.frames);
        if (r.frames < kRxBatch) break;
        if (b == kMaxRxBatches - 1) ++can_.rx_backlog;
      }
    }
    if constexpr (detail::has_rx_dropped<Transport>::value) {
      std::uint32_t dropped = 0;
      for (int i = 0; i < config_.interface_count; ++i) dropped += static_cast<std::uint32_t>(tx_[i]->rx_dropped());
      can_.kernel_rx_dropped = dropped;
    }
  }

  void judge(std::uint64_t now, bool in_cycle) noexcept {
    for (int d = 0; d < N; ++d) {
      Drive& v = drive_[d];
      v.fresh = v.parts_seen == v.parts_needed;
      if (v.fresh) {
        v.have_sample = true;
        v.missed = 0;
        ++can_.complete_samples;
      } else {
        ++v.missed;
        ++can_.missed_tpdo_cycles;
      }
      if (!in_cycle) continue;
      if (!v.fresh && v.missed >= config_.timing.max_missed_cycles) latch(CanFault::kTpdoTimeout, d, v.cfg.interface);
      if (config_.timing.heartbeat_producer_ms != 0 && now > v.last_heartbeat_us &&
          now - v.last_heartbeat_us > config_.timing.heartbeat_timeout_us)
        latch(CanFault::kHeartbeatLost, d, v.cfg.interface);
      if (v.fresh) {
        const cia402::DriveState st = cia402::decode_statusword(v.statusword);
        if (st == cia402::DriveState::kFault || st == cia402::DriveState::kFaultReactionActive)
          latch(CanFault::kDriveFault, d, v.cfg.interface);
        else if (enabled_ && st != cia402::DriveState::kOperationEnabled)
          latch(CanFault::kDriveLeftOperation, d, v.cfg.interface);
      }
    }
  }

  void dispatch(int iface, const CanFrame& f, std::uint64_t now, bool in_cycle) noexcept {
    if (f.flags & kFrameError) {
      on_error_frame(iface, f);
      return;
    }
    if ((f.flags & kFrameExtended) || f.id > 0x7FF) {
      ++can_.unknown_ids;
      return;
    }
    const std::uint8_t r = route_[iface][f.id];
    const int kind = r >> 5, d = r & 0x1F;
    if (kind == kRouteNone) {
      ++can_.unknown_ids;
      return;
    }
    if (f.flags & kFrameRtr) {
      ++can_.unexpected_frames;
      return;
    }
    Drive& v = drive_[d];
    if (kind >= kRouteTpdo0 && kind < kRouteTpdo0 + kMaxPdos) {
      const int p = kind - kRouteTpdo0;
      const ResolvedPdos& m = pdo_[iface];
      const bool fd = config_.interfaces[iface].fd;
      const int bytes = m.tpdo_bytes[p];
      const int expected = fd ? fd_padded_length(static_cast<std::uint8_t>(bytes)) : bytes;
      if (f.len != expected || (!fd && (f.flags & kFrameFd))) {
        ++can_.wrong_length;
        ++counters_.malformed;
        return;
      }
      if (m.status_pdo == p) v.statusword = get_u16(f.data + m.status_offset);
      if (m.position_pdo == p) v.position = get_i32(f.data + m.position_offset);
      if (m.velocity_pdo == p) v.velocity = get_i32(f.data + m.velocity_offset);
      v.parts_seen = static_cast<std::uint8_t>(v.parts_seen | (1u << p));
      ++can_.tpdos;
      return;
    }
    if (kind == kRouteEmcy) {
      const canopen::Emcy e = canopen::decode_emcy(f);
      if (!e.valid) {
        ++can_.wrong_length;
        ++counters_.malformed;
        return;
      }
      ++can_.emcy;
      if (e.error_code == 0) {
        ++can_.emcy_resets;
        return;
      }
      v.emcy_code = e.error_code;
      if (in_cycle) latch(CanFault::kEmcy, d, iface);
      return;
    }
    if (kind == kRouteHeartbeat) {
      const canopen::Heartbeat h = canopen::decode_heartbeat(f);
      if (!h.valid) {
        ++can_.wrong_length;
        ++counters_.malformed;
        return;
      }
      ++can_.heartbeats;
      v.seen_heartbeat = true;
      v.last_heartbeat_us = now;
      v.nmt = h.state;
      if (h.state == canopen::NmtState::kBootUp) v.booted = true;
      if (!v.started) return;
      // A heartbeat carries the state when it was sent: one the drive sent before it acted on
      // NMT start can arrive after it (in the master's receive queue, or overtaken by higher-
      // priority frames in the drive's mailboxes). So the NMT state is judged from the drive's
      // first operational heartbeat on; a boot-up always means a reboot (configure() waited for
      // the boot-ups of the reset). A drive that never becomes operational sends no TPDOs: the
      // TPDO timeout catches it.
      if (h.state == canopen::NmtState::kOperational) {
        v.operational_seen = true;
      } else if (h.state != canopen::NmtState::kBootUp && !v.operational_seen) {
        ++can_.stale_heartbeats;
        return;
      }
      if (in_cycle && h.state != canopen::NmtState::kOperational) latch(CanFault::kNmtStateLost, d, iface);
      return;
    }
    if (kind == kRouteSdo && v.sdo_waiting) {
      const canopen::SdoResponse s = canopen::decode_sdo_response(f, v.sdo_index, v.sdo_sub);
      if (s.kind == canopen::SdoReply::kMalformed) {
        ++can_.wrong_length;
        return;
      }
      if (s.kind == canopen::SdoReply::kOtherObject) {
        ++can_.unexpected_frames;
        return;
      }
      v.sdo_reply = s;
      v.sdo_waiting = false;
      return;
    }
    ++can_.unexpected_frames;  // an SDO reply nobody asked for
  }

  void on_error_frame(int iface, const CanFrame& f) noexcept {
    ++can_.error_frames;
    if (f.id & error_frame::kBusOff) {
      bus_clear_ = false;
      ++can_.bus_off;
      latch(CanFault::kBusOff, -1, iface);
    }
    if (f.id & error_frame::kController) {
      const std::uint8_t c = f.data[1];
      if ((c & error_frame::kCtrlActive) && passive_now_[iface]) {
        passive_now_[iface] = false;
        ++can_.error_active_recoveries;
      }
      if (c & (error_frame::kCtrlRxPassive | error_frame::kCtrlTxPassive)) {
        ++can_.error_passive;
        passive_now_[iface] = true;
        if (config_.on_error_passive == ErrorPassivePolicy::kFault) {
          bus_clear_ = false;
          latch(CanFault::kErrorPassive, -1, iface);
        }
      }
      if (c & error_frame::kCtrlRxOverflow) ++can_.controller_rx_overflow;
    }
  }

  // ---- transmit path -----------------------------------------------------------------------------
  // RPDOs of every drive, then (with_sync) the SYNC, per interface; one send() per interface.
  // cmd == nullptr: zero torque. Torque only while enabled, fault-free and in the enable mask.
  void send_cycle(const Command* cmd, bool with_sync = true) noexcept {
    int count[kMaxInterfaces] = {};
    const bool shared = config_.pdos.shared_rpdo;
    if (shared) {
      for (int i = 0; i < config_.interface_count; ++i) {
        CanFrame& f = frames_[i][count[i]++];
        f = CanFrame{};
        f.id = kSharedRpdoCobId;
        const bool fd = config_.interfaces[i].fd;
        const int bytes = load_.interfaces[i].drives * pdo_[i].rpdo_bytes[0];
        f.len = static_cast<std::uint8_t>(fd ? fd_padded_length(static_cast<std::uint8_t>(bytes)) : bytes);
        if (fd) f.flags = static_cast<std::uint8_t>(kFrameFd | (config_.interfaces[i].data_bitrate ? kFrameBrs : 0));
      }
    }
    for (int d = 0; d < N; ++d) {
      Drive& v = drive_[d];
      const int i = v.cfg.interface;
      const ResolvedPdos& m = pdo_[i];
      const bool fd = config_.interfaces[i].fd;
      double torque = 0.0;
      if (cmd != nullptr && enabled_ && fault_ == CanFault::kNone && ((cmd->enable_mask >> v.cfg.joint) & 1u) != 0u)
        torque = Eigen::internal::cast<Scalar, double>(cmd->torque(v.cfg.joint));
      const TorqueEncoding t = torque_to_permille(v.scale, torque);
      if (t.saturated) ++can_.torque_saturations;
      if (t.limited) ++can_.torque_limited;
      if (shared) {
        std::uint8_t* base = frames_[i][0].data + v.slot * m.rpdo_bytes[0];
        put_u16(base + m.cw_offset, v.controlword);
        put_i16(base + m.torque_offset, t.permille);
        continue;
      }
      for (int p = 0; p < config_.pdos.rpdo_count; ++p) {
        CanFrame& f = frames_[i][count[i]++];
        f = CanFrame{};
        f.id = canopen::kCobRpdoBase[p] + v.cfg.node_id;
        const int bytes = m.rpdo_bytes[p];
        f.len = static_cast<std::uint8_t>(fd ? fd_padded_length(static_cast<std::uint8_t>(bytes)) : bytes);
        if (fd) f.flags = static_cast<std::uint8_t>(kFrameFd | (config_.interfaces[i].data_bitrate ? kFrameBrs : 0));
        if (p == m.rpdo) {
          put_u16(f.data + m.cw_offset, v.controlword);
          put_i16(f.data + m.torque_offset, t.permille);
        }
      }
    }
    for (int i = 0; i < config_.interface_count; ++i) {
      if (with_sync) frames_[i][count[i]++] = canopen::sync_frame();
      account_send(i, tx_[i]->send(frames_[i], count[i]), count[i]);
    }
  }

  // A send on interface i. A cycle is short when any of its sends was (with sync_before_read
  // a cycle sends twice: the SYNC in read(), the RPDOs in write(); the cycle ends at write()):
  // counted once per cycle, and max_tx_failure_cycles short cycles in a row latch kTxFailure.
  void account_send(int i, const CanIoResult& r, int count, bool cycle_ends = true) noexcept {
    can_.tx_frames += static_cast<std::uint32_t>(r.frames);
    if (r.frames < count) {
      tx_short_[i] = true;
      if (r.status == CanIoStatus::kNoBuffers || r.status == CanIoStatus::kWouldBlock) tx_no_buffers_[i] = true;
    }
    if (!cycle_ends) return;
    if (tx_short_[i]) {
      ++can_.tx_failures;
      if (tx_no_buffers_[i]) ++can_.tx_no_buffers;
      ++counters_.bus_errors;
      if (++tx_fail_run_[i] >= config_.timing.max_tx_failure_cycles) latch(CanFault::kTxFailure, -1, i);
    } else {
      tx_fail_run_[i] = 0;
    }
    tx_short_[i] = tx_no_buffers_[i] = false;
  }

  // ---- configure-time helpers (blocking, bounded) --------------------------------------------------
  bool send_blocking(int iface, const CanFrame& f) {
    const std::uint64_t deadline = clock_.now_us() + config_.timing.sdo_timeout_us;
    for (;;) {
      last_io_ = tx_[iface]->send(&f, 1);
      if (last_io_.frames == 1) return true;
      if (last_io_.status != CanIoStatus::kNoBuffers && last_io_.status != CanIoStatus::kWouldBlock) return false;
      if (clock_.now_us() >= deadline) return false;
      tx_[iface]->wait_readable(200);  // lets the queue drain (no writable wait in the seam)
      drain_into_records(clock_.now_us());
    }
  }

  void drain_into_records(std::uint64_t now) {
    for (int i = 0; i < config_.interface_count; ++i)
      for (int b = 0; b < kMaxRxBatches; ++b) {
        const CanIoResult r = tx_[i]->receive(rx_buf_, kRxBatch);
        for (int k = 0; k < r.frames; ++k) dispatch(i, rx_buf_[k], now, false);
        if (r.frames < kRxBatch) break;
      }
  }

  template <class Done>
  bool poll_until(std::uint64_t deadline, Done done) {
    for (;;) {
      drain_into_records(clock_.now_us());
      if (done()) return true;
      const std::uint64_t now = clock_.now_us();
      if (now >= deadline) return false;
      const std::uint64_t left = deadline - now;
      const std::uint32_t slice = static_cast<std::uint32_t>(left < 1000 ? left : 1000);
      for (int i = 0; i < config_.interface_count; ++i)
        if (tx_[i]->wait_readable(slice / static_cast<std::uint32_t>(config_.interface_count))) break;
    }
  }

  // One SYNC period of the enable / fault-reset handshakes: RPDOs (zero torque) + SYNC, then
  // wait for the TPDO sets. False if a fault latched (unless ignored).
  bool handshake_period(bool ignore_faults = false) {
    const std::uint64_t start = clock_.now_us();
    send_cycle(nullptr);
    for (int d = 0; d < N; ++d) drive_[d].parts_seen = 0;
    const std::uint64_t deadline = start + config_.timing.period_us;
    std::uint8_t seen[N] = {};
    poll_until(deadline, [&] {
      bool all = true;
      for (int d = 0; d < N; ++d) {
        seen[d] = static_cast<std::uint8_t>(seen[d] | drive_[d].parts_seen);
        drive_[d].parts_seen = 0;
        if (seen[d] != drive_[d].parts_needed) all = false;
      }
      return all;
    });
    for (int d = 0; d < N; ++d) {
      drive_[d].fresh = seen[d] == drive_[d].parts_needed;
      if (drive_[d].fresh) drive_[d].have_sample = true;
    }
    // Wait out the rest of the period so SYNCs keep their spacing.
    poll_until(deadline, [] { return false; });
    return ignore_faults || fault_ == CanFault::kNone;
  }

  HalStatus sdo(int d, bool write, std::uint16_t index, std::uint8_t sub, std::uint32_t value, int size, std::uint32_t* read_value) {
    Drive& v = drive_[d];
    const std::uint8_t node = v.cfg.node_id;
    const CanFrame req = write ? canopen::sdo_download_request(node, index, sub, value, size) : canopen::sdo_upload_request(node, index, sub);
    v.sdo_index = index;
    v.sdo_sub = sub;
    v.sdo_waiting = true;
    ++can_.sdo_requests;
    if (!send_blocking(v.cfg.interface, req)) {
      v.sdo_waiting = false;
      return fail(HalStatus::kBusError, "drives[%d] (node %d): SDO request 0x%04X:%d could not be sent (%s)", d, node, index, sub, to_string(last_io_.status));
    }
    const bool answered = poll_until(clock_.now_us() + config_.timing.sdo_timeout_us, [&] { return !v.sdo_waiting; });
    if (!answered) {
      v.sdo_waiting = false;
      ++can_.sdo_timeouts;
      sdo_abort_ = canopen::sdo::kAbortTimeout;
      const CanFrame abort = canopen::sdo_abort_frame(canopen::kCobSdoRxBase + node, index, sub, canopen::sdo::kAbortTimeout);
      send_blocking(v.cfg.interface, abort);  // CiA 301: the client aborts a timed-out transfer
      return fail(HalStatus::kTimeout, "drives[%d] (node %d on %s): SDO %s 0x%04X:%d: no reply within %u us", d, node, iface_name(d),
                  write ? "write" : "read", index, sub, config_.timing.sdo_timeout_us);
    }
    const canopen::SdoResponse& r = v.sdo_reply;
    if (r.kind == canopen::SdoReply::kAbort) {
      ++can_.sdo_aborts;
      sdo_abort_ = r.abort_code;
      return fail(HalStatus::kDeviceFault, "drives[%d] (node %d on %s): SDO %s 0x%04X:%d aborted: 0x%08X %s", d, node, iface_name(d),
                  write ? "write" : "read", index, sub, r.abort_code, canopen::sdo::abort_text(r.abort_code));
    }
    if (write != (r.kind == canopen::SdoReply::kDownloadConfirmed))
      return fail(HalStatus::kDeviceFault, "drives[%d] (node %d): SDO 0x%04X:%d: reply of the wrong kind", d, node, index, sub);
    if (read_value != nullptr) *read_value = r.value;
    return HalStatus::kOk;
  }

  HalStatus configure_drive(int d) {
    const Drive& v = drive_[d];
    const std::uint8_t node = v.cfg.node_id;
    HalStatus s = HalStatus::kOk;
    std::uint32_t rated = 0;
    if ((s = sdo(d, false, cia402::kMotorRatedTorque, 0, 0, 4, &rated)) != HalStatus::kOk) return s;
    if (rated != v.cfg.rated_torque_mnm)
      return fail(HalStatus::kInvalidConfig, "drives[%d].rated_torque_mnm: configured %u mN.m but node %d reports %u mN.m (0x6076)", d,
                  v.cfg.rated_torque_mnm, node, rated);
    if ((s = sdo(d, true, cia402::kModesOfOperation, 0, static_cast<std::uint8_t>(cia402::kModeCyclicSynchronousTorque), 1, nullptr)) != HalStatus::kOk) return s;
    for (int dir = 0; dir < 2; ++dir) {
      const bool rx = dir == 0;
      const int used = rx ? config_.pdos.rpdo_count : config_.pdos.tpdo_count;
      for (int p = 0; p < kMaxPdos; ++p) {
        const std::uint16_t comm = static_cast<std::uint16_t>((rx ? canopen::kRpdoCommunicationBase : canopen::kTpdoCommunicationBase) + p);
        const std::uint16_t map = static_cast<std::uint16_t>((rx ? canopen::kRpdoMappingBase : canopen::kTpdoMappingBase) + p);
        const std::uint32_t cob = (rx ? canopen::kCobRpdoBase[p] : canopen::kCobTpdoBase[p]) + node;
        // Disable first (CiA 301: the mapping may only change while the PDO is invalid).
        if ((s = sdo(d, true, comm, 1, cob | canopen::kPdoCobIdInvalid, 4, nullptr)) != HalStatus::kOk) return s;
        if (p >= used) continue;
        PdoMap m = rx ? config_.pdos.rpdo[p] : config_.pdos.tpdo[p];
        const bool shared = rx && config_.pdos.shared_rpdo;
        if (shared) shared_rpdo_mapping(config_.pdos.rpdo[p], v.slot, m);  // fits: checked by validate()
        const std::uint32_t own_cob = shared ? kSharedRpdoCobId : cob;
        if ((s = sdo(d, true, map, 0, 0, 1, nullptr)) != HalStatus::kOk) return s;
        for (int e = 0; e < m.count; ++e) {
          const std::uint32_t entry = canopen::mapping_entry(m.entries[e].index, m.entries[e].sub, m.entries[e].bits);
          if ((s = sdo(d, true, map, static_cast<std::uint8_t>(e + 1), entry, 4, nullptr)) != HalStatus::kOk) return s;
        }
        if ((s = sdo(d, true, map, 0, static_cast<std::uint32_t>(m.count), 1, nullptr)) != HalStatus::kOk) return s;
        const std::uint8_t transmission = rx && !sync_in_write() ? canopen::kTransmissionEventDevice : canopen::kTransmissionSyncEvery;
        if ((s = sdo(d, true, comm, 2, transmission, 1, nullptr)) != HalStatus::kOk) return s;
        if ((s = sdo(d, true, comm, 1, own_cob, 4, nullptr)) != HalStatus::kOk) return s;
      }
    }
    if ((s = sdo(d, true, canopen::kProducerHeartbeatTime, 0, config_.timing.heartbeat_producer_ms, 2, nullptr)) != HalStatus::kOk) return s;
    return HalStatus::kOk;
  }

  CanMasterConfig config_;
  Clock clock_;
  Transport* tx_[kMaxInterfaces] = {};
  int transport_count_ = 0;
  ResolvedPdos pdo_[kMaxInterfaces] = {};
  BusLoadReport load_{};
  std::uint8_t route_[kMaxInterfaces][0x800] = {};
  Drive drive_[N] = {};
  CanFrame rx_buf_[kRxBatch] = {};
  CanFrame frames_[kMaxInterfaces][N * kMaxPdos + 1] = {};
  std::uint32_t tx_fail_run_[kMaxInterfaces] = {};
  bool tx_short_[kMaxInterfaces] = {}, tx_no_buffers_[kMaxInterfaces] = {};
  HalCounters counters_{};
  CanCounters can_{};
  CanFault fault_ = CanFault::kNone;
  int fault_drive_ = -1, fault_interface_ = -1;
  bool configured_ = false, enabled_ = false, bus_clear_ = true;
  bool passive_now_[kMaxInterfaces] = {};
  std::uint32_t sample_counter_ = 0;
  std::uint32_t sdo_abort_ = 0;
  CanIoResult last_io_{};
  char text_[kErrorTextSize + 64] = {};
};

}  // namespace nldo::hal::can
