// The FireWire PHANToM Omni behind the HAL (nldo_hal/hal.hpp): OmniBackend<Transport, Scalar, N>.
// The transport is the seam of omni_transport.hpp: Raw1394Transport (the real libraw1394) or
// host_sim's SimOmniTransport (a simulated device). The backend code is the same for both.
//
// Joints. The device has 3 actuated joints. N = 3: (theta1, theta2, theta3). N = 2: the study
// subset (theta1, theta3) of section 6 with joint 2 LOCKED (clamped): motor 2 gets zero torque
// (the clamp takes the reaction) and theta2 is watched: leaving home_angle[1] +- locked_tol
// is a fault (kLockedJointMoved).
//
// Kinematics (note: 15000 counts/rev, joint 2 negated, joint 3 coupled theta3 = E3 - theta2,
// E = encoder angle):  theta = theta_home + A (E - E_home),  A = [1 0 0; 0 -1 0; 0 1 1].
// Torque by virtual work: tau_motor = A^T tau_joint = (tau1, -tau2 + tau3, tau3); for N = 2
// tau_motor2 = 0. DAC_i = 0x7FF + round(sign_i tau_motor_i / nm_per_count_i), limited to
// +-2047 counts; every limited value is COUNTED (dac_saturations(); never silent).
//
// Encoders are int16 on the wire: the backend unwraps them by the modular difference between
// consecutive packets (a jump larger than max_counts_per_packet x packets elapsed is a glitch:
// fault kEncoderJump). Velocity: backward difference over `velocity_window` packets, using the
// device counter for the elapsed time (lost packets do not bias it).
//
// Homing (host side): whenever the device reports docked (status bit2 = 0) and the motors are
// off, the current encoder values become E_home. enable() is refused (kInvalidConfig, reason
// in last_error()) before homing and without a torque calibration. Every sample carries
// kJointNotHomed until homed.
//
// Faults. Each one FIRST transmits the safe packet (DAC 0x7FF on all motors, motors off), then
// latches fault() and counts; read() then returns its code until reset_fault() (it still takes
// and drops the packets, keeping the device's pace):
//   kShortPacket      packet length != 44                     -> kMalformedInput
//   kCounterJump      more than max_lost_packets lost at once -> kBusError (lost ones counted)
//   kStuckData        identical packets for >= stuck_timeout  -> kDeviceFault (kStaleData before)
//   kNoData           no packet for > no_data_timeout         -> kBusError (kTimeout before)
//   kBusReset         the transport saw a bus reset           -> kBusError
//   kEncoderJump      implausible encoder step                -> kMalformedInput
//   kLockedJointMoved N = 2 and theta2 left its lock          -> kDeviceFault
//   kTransportError   receive/transmit failed                 -> kBusError
//                     (a packet write() cannot transmit latches it too: write() returns
//                     kBusError, after the safe packet has been tried once more)
// reset_fault() re-runs the discovery and start sequence for kBusReset, kNoData, kStuckData and
// kTransportError (it returns kDeviceFault if that fails: the cause persists) and requires a new
// homing after every fault that may have broken encoder continuity (all but kShortPacket and
// kLockedJointMoved).
//
// Cycle cost: read() drains at most kMaxPacketsPerRead packets (one wait of receive_timeout_us,
// the rest without waiting); write() encodes and transmits one packet. No allocation.
#pragma once

#include <cmath>
#include <cstdint>
#include <cstring>

#include "nldo/core/constants.hpp"
#include "nldo/core/error.hpp"
#include "nldo/core/event_count.hpp"
#include "nldo/core/scalar.hpp"
#include "nldo_hal/hal.hpp"
#include "nldo_hal/joint_io.hpp"
#include "nldo_hal/omni/omni_calibration.hpp"
#include "nldo_hal/omni/omni_protocol.hpp"
#include "nldo_hal/omni/omni_transport.hpp"

namespace nldo::hal::omni {

enum class OmniFault : std::uint8_t {
  kNone = 0,
  kShortPacket,
  kCounterJump,
  kStuckData,
  kNoData,
  kBusReset,
  kEncoderJump,
  kLockedJointMoved,
  kTransportError,
  kCount,  // sentinel: the number of kinds (nldo::code_count<OmniFault>())
};

constexpr const char* to_string(OmniFault f) {
  switch (f) {
    case OmniFault::kNone: return "none";
    case OmniFault::kShortPacket: return "malformed packet (length)";
    case OmniFault::kCounterJump: return "packet counter jump (lost packets)";
    case OmniFault::kStuckData: return "stuck data (identical packets)";
    case OmniFault::kNoData: return "no data";
    case OmniFault::kBusReset: return "bus reset";
    case OmniFault::kEncoderJump: return "implausible encoder step";
    case OmniFault::kLockedJointMoved: return "locked joint 2 moved";
    case OmniFault::kTransportError: return "transport error";
    case OmniFault::kCount: break;
  }
  return "unknown";
}

// Why the last configure(), enable() or reset_fault() was refused.
enum class OmniError : std::uint8_t {
  kNone = 0,
  kBadConfig,        // OmniBackendConfig out of range
  kBadCalibration,   // validate(OmniCalibration) failed
  kTransport,        // a transport call failed: see last_io()
  kNoOmni,           // no node with company id 0x000B99 and ID register 0x000B9900
  kSerialMismatch,   // the calibration file belongs to another device
  kNotCalibrated,    // enable() without a torque calibration
  kNotHomed,         // enable() before homing in the inkwell
  kFaultLatched,     // enable() with a latched fault
  kNotConfigured,
};

constexpr const char* to_string(OmniError e) {
  switch (e) {
    case OmniError::kNone: return "none";
    case OmniError::kBadConfig: return "invalid backend configuration";
    case OmniError::kBadCalibration: return "invalid calibration";
    case OmniError::kTransport: return "transport failure";
    case OmniError::kNoOmni: return "no PHANToM Omni on the bus";
    case OmniError::kSerialMismatch: return "calibration serial does not match the device";
    case OmniError::kNotCalibrated: return "no torque calibration";
    case OmniError::kNotHomed: return "not homed (dock the stylus in the inkwell)";
    case OmniError::kFaultLatched: return "fault latched";
    case OmniError::kNotConfigured: return "not configured";
  }
  return "unknown";
}

struct OmniBackendConfig {
  int port = 0;                              // FireWire port (host controller) index
  double period_s = 1e-3;                    // device packet period (not documented: 1 kHz assumed, measure it)
  std::uint32_t receive_timeout_us = 2000;   // longest wait for a packet inside one read()
  std::uint64_t no_data_timeout_us = 100000; // no packet this long -> kNoData (a driver gives up after 1 s)
  std::uint64_t stuck_timeout_us = 50000;    // identical packets this long -> kStuckData (a driver: 100 samples)
  std::uint32_t max_lost_packets = 5;        // more lost in one gap -> kCounterJump
  std::int32_t max_counts_per_packet = 1000; // |encoder step| per elapsed packet (1000 counts/ms = 419 rad/s)
  int velocity_window = 1;                   // packets of the backward difference, 1..kVelocityHistory-1
  double locked_joint_tolerance_rad = 0.05;  // N = 2: |theta2 - home| beyond this -> kLockedJointMoved
  bool write_register_20010 = true;          // uncertain in the sources (breaks two-device setups)
  bool toggle_enable_bit = false;            // uncertain: some drivers toggle bit3 1-0-1 while enabled
};

// Inputs beyond the joint angles, from the newest packet.
struct OmniInputs {
  double gimbal_ratio[3] = {0.0, 0.0, 0.0};  // A / (A + B) of the top 11 bits; hand maps to angles differ
  bool gimbal_valid[3] = {false, false, false};
  bool button1 = false, button2 = false;    // true = pressed
  bool docked = false;
  std::uint32_t counter = 0;                // device packet counter (offset 32)
  std::uint8_t packet_number = 0;
  double theta_rad[3] = {0.0, 0.0, 0.0};    // all three joint angles (also for N = 2)
};

struct OmniCounters {
  EventCount packets = 0;            // packets received and accepted
  EventCount lost_packets = 0;       // counter gaps
  EventCount repeated_packets = 0;   // identical to the previous packet
  EventCount dac_saturations = 0;    // DAC values limited to +-2047 counts
  EventCount transmit_errors = 0;
  EventCount restarts = 0;           // start sequences run by reset_fault()
  EventCount faults_by_kind[code_count<OmniFault>()] = {};
};

template <class Transport, class ScalarT = double, int N = 3>
class OmniBackend {
  static_assert(check_omni_transport<Transport>());
  static_assert(N == 2 || N == 3, "N = 3 (all joints) or 2 (joints 1 and 3, joint 2 locked)");

 public:
  using Scalar = ScalarT;
  static constexpr int kDof = N;
  using State = JointState<Scalar, kDof>;
  using Command = TorqueCommand<Scalar, kDof>;
  static constexpr int kMaxPacketsPerRead = 8;
  static constexpr int kVelocityHistory = 16;
  static constexpr double kRadPerCount = kTwoPi / static_cast<double>(kCountsPerRevolution);

  OmniBackend(Transport& transport, const OmniBackendConfig& config, const OmniCalibration& calibration)
      : t_(transport), config_(config), cal_(calibration) {}
  ~OmniBackend() { shutdown(); }
  OmniBackend(const OmniBackend&) = delete;
  OmniBackend& operator=(const OmniBackend&) = delete;

  // Opens the transport, finds the Omni, allocates channels, runs the start sequence.
  HalStatus configure() {
    shutdown();
    counters_ = HalCounters{};
    omni_counters_ = OmniCounters{};
    fault_ = OmniFault::kNone;
    homed_ = false;
    error_ = OmniError::kNone;
    if (!config_ok()) return refuse(OmniError::kBadConfig, HalStatus::kInvalidConfig);
    if (validate(cal_)[0] != '\0') return refuse(OmniError::kBadCalibration, HalStatus::kInvalidConfig);
    const HalStatus s = start();
    if (s != HalStatus::kOk) return s;
    configured_ = true;
    return HalStatus::kOk;
  }

  HalStatus enable() {
    if (!configured_) return refuse(OmniError::kNotConfigured, HalStatus::kNotConfigured);
    if (fault_ != OmniFault::kNone) return refuse(OmniError::kFaultLatched, HalStatus::kDeviceFault);
    if (!cal_.torque_calibrated) return refuse(OmniError::kNotCalibrated, HalStatus::kInvalidConfig);
    if (!homed_) return refuse(OmniError::kNotHomed, HalStatus::kInvalidConfig);
    enabled_ = true;  // motors come on with the next write()
    error_ = OmniError::kNone;
    return HalStatus::kOk;
  }

  HalStatus disable() noexcept {
    enabled_ = false;
    if (streaming_) send_safe();
    return HalStatus::kOk;
  }

  HalStatus reset_fault() {
    if (!configured_) return refuse(OmniError::kNotConfigured, HalStatus::kNotConfigured);
    const OmniFault f = fault_;
    if (f == OmniFault::kNone) return HalStatus::kOk;
    if (f != OmniFault::kShortPacket && f != OmniFault::kLockedJointMoved) homed_ = false;
    if (f == OmniFault::kBusReset || f == OmniFault::kNoData || f == OmniFault::kStuckData ||
        f == OmniFault::kTransportError) {
      stop_stream();
      const HalStatus s = start();
      if (s != HalStatus::kOk) return HalStatus::kDeviceFault;  // the cause persists (reason in last_error())
      ++omni_counters_.restarts;
    }
    restart_tracking();
    fault_ = OmniFault::kNone;
    error_ = OmniError::kNone;
    return HalStatus::kOk;
  }

  HalStatus read(State& out) noexcept {
    if (!configured_) return HalStatus::kNotConfigured;
    ++counters_.reads;
    if (fault_ != OmniFault::kNone) {
      discard_packets();
      return read_error(fault_status(fault_));
    }
    if (t_.take_bus_reset()) return fail(OmniFault::kBusReset);

    bool got = false;
    for (int i = 0; i < kMaxPacketsPerRead; ++i) {
      std::size_t len = 0;
      const OmniIo io = t_.receive(buf_, sizeof buf_, len, i == 0 ? config_.receive_timeout_us : 0u);
      if (io == OmniIo::kTimeout) break;
      if (io == OmniIo::kBusReset) return fail(OmniFault::kBusReset);
      if (io == OmniIo::kBufferTooSmall) {
        ++counters_.malformed;
        return fail(OmniFault::kShortPacket);
      }
      if (io != OmniIo::kOk) {
        last_io_ = io;
        return fail(OmniFault::kTransportError);
      }
      const HalStatus s = accept(buf_, len);
      if (s != HalStatus::kOk) return s;
      got = true;
    }
    const std::uint64_t now = t_.now_us();
    if (!got) {
      if (now - last_packet_us_ > config_.no_data_timeout_us) return fail(OmniFault::kNoData);
      ++counters_.lost_samples;
      return read_error(HalStatus::kTimeout);
    }
    last_packet_us_ = now;
    if (repeat_run_ > 0) {  // the newest packet repeats the one before
      if (now - first_repeat_us_ >= config_.stuck_timeout_us) return fail(OmniFault::kStuckData);
      ++counters_.stale_samples;
      return read_error(HalStatus::kStaleData);
    }
    fill_state(now);
    out = state_;
    return HalStatus::kOk;
  }

  HalStatus write(const Command& command) noexcept {
    if (!configured_) return HalStatus::kNotConfigured;
    ++counters_.writes;
    bool finite = true;
    for (int i = 0; i < kDof; ++i) finite = finite && is_finite(command.torque(i));
    if (!finite) {
      ++counters_.malformed;
      ++counters_.write_errors;
      send_safe();
      return HalStatus::kMalformedInput;
    }
    TxPacket p;
    const bool on = enabled_ && fault_ == OmniFault::kNone;
    if (on) {
      double tau[3] = {0.0, 0.0, 0.0};  // joint torques theta1..3
      for (int i = 0; i < kDof; ++i)
        if (((command.enable_mask >> i) & 1u) != 0u) tau[joint_index(i)] = to_double(command.torque(i));
      const double motor[3] = {tau[0], kDof == 3 ? tau[2] - tau[1] : 0.0, tau[2]};  // A^T tau
      for (int m = 0; m < kMotors; ++m) p.dac[m] = dac_value(m, motor[m]);
      bool bit3 = true;
      if (config_.toggle_enable_bit) bit3 = (enabled_writes_ % 3u) != 1u;  // 1, 0, 1, 1, 0, 1, ...
      ++enabled_writes_;
      p.control = control_word(bit3, DockLed::kOff);
    } else {
      p.control = control_word(false, homed_ ? DockLed::kSolid : DockLed::kFastFlash);
    }
    if (!transmit(p)) {
      ++counters_.write_errors;
      if (fault_ == OmniFault::kNone) latch(OmniFault::kTransportError);
      return HalStatus::kBusError;
    }
    return HalStatus::kOk;
  }

  std::uint64_t now_us() const noexcept { return t_.now_us(); }
  const HalCounters& counters() const { return counters_; }

  // Safe packet, streaming off, iso stop, channels freed, transport closed. Idempotent.
  void shutdown() noexcept {
    enabled_ = false;
    if (streaming_) send_safe();
    stop_stream();
    t_.close();
    configured_ = false;
  }

  bool homed() const { return homed_; }
  bool enabled() const { return enabled_; }
  bool configured() const { return configured_; }
  OmniFault fault() const { return fault_; }
  OmniError last_error() const { return error_; }
  OmniIo last_io() const { return last_io_; }
  std::uint16_t node() const { return node_; }
  const SerialNumber& serial() const { return serial_; }
  int rx_channel() const { return rx_channel_; }
  int tx_channel() const { return tx_channel_; }
  const OmniInputs& inputs() const { return inputs_; }
  const OmniCounters& omni_counters() const { return omni_counters_; }
  const OmniCalibration& calibration() const { return cal_; }

  static constexpr int joint_index(int i) { return kDof == 3 ? i : (i == 0 ? 0 : 2); }

 private:
  bool config_ok() const {
    const OmniBackendConfig& c = config_;
    return c.port >= 0 && c.period_s > 0.0 && c.period_s <= 0.1 && c.receive_timeout_us > 0 &&
           c.receive_timeout_us <= 1000000 && c.no_data_timeout_us > 0 && c.stuck_timeout_us > 0 &&
           c.max_counts_per_packet > 0 && c.max_counts_per_packet < 32768 && c.velocity_window >= 1 &&
           c.velocity_window < kVelocityHistory && std::isfinite(c.locked_joint_tolerance_rad) &&
           c.locked_joint_tolerance_rad > 0.0;
  }

  HalStatus refuse(OmniError e, HalStatus s) {
    error_ = e;
    return s;
  }
  HalStatus io_refuse(OmniIo io) {
    last_io_ = io;
    error_ = OmniError::kTransport;
    return HalStatus::kBusError;
  }

  // Discovery and the start sequence (note: steps 1-7). May block; not in the cycle.
  HalStatus start() {
    OmniIo io = t_.open(config_.port);
    if (io != OmniIo::kOk) return io_refuse(io);
    const std::uint16_t local = t_.local_node();
    bool found = false;
    for (int n = 0; n < t_.node_count() && n < 63 && !found; ++n) {
      const std::uint16_t node = static_cast<std::uint16_t>(kLocalBusNodeBase | n);
      if (node == local) continue;
      std::uint32_t vendor = 0, id = 0;
      if (t_.read_quadlet(node, kConfigRomVendorQuadlet, vendor) != OmniIo::kOk) continue;  // node without ROM
      if ((vendor >> 8) != kSensableCompanyId) continue;
      if (t_.read_quadlet(node, kIdRegister, id) != OmniIo::kOk || id != kIdRegisterValue) continue;
      node_ = node;
      found = true;
    }
    if (!found) return refuse(OmniError::kNoOmni, HalStatus::kDeviceFault);
    std::uint32_t serial_reg = 0;
    io = t_.read_quadlet(node_, kSerialRegister, serial_reg);
    if (io != OmniIo::kOk) return io_refuse(io);
    serial_ = decode_serial(serial_reg);
    if (cal_.serial[0] != '\0' && (!serial_.valid || std::strncmp(cal_.serial, serial_.digits, 12) != 0))
      return refuse(OmniError::kSerialMismatch, HalStatus::kInvalidConfig);
    if ((io = t_.allocate_channel(tx_channel_)) != OmniIo::kOk) return io_refuse(io);
    if ((io = t_.allocate_channel(rx_channel_)) != OmniIo::kOk) {
      t_.free_channel(tx_channel_);
      tx_channel_ = -1;
      return io_refuse(io);
    }
    const std::uint8_t txc = static_cast<std::uint8_t>(tx_channel_), rxc = static_cast<std::uint8_t>(rx_channel_);
    if ((io = t_.write_bytes(node_, kHostTxChannelRegister, &txc, 1)) != OmniIo::kOk ||
        (io = t_.write_bytes(node_, kOmniTxChannelRegister, &rxc, 1)) != OmniIo::kOk ||
        (config_.write_register_20010 &&
         (io = t_.write_bytes(node_, kRegister20010, kRegister20010Bytes, 4)) != OmniIo::kOk) ||
        (io = t_.write_bytes(node_, kStreamRegister, &kStreamOn, 1)) != OmniIo::kOk ||
        (io = t_.start_iso(rx_channel_, tx_channel_)) != OmniIo::kOk) {
      stop_stream();
      return io_refuse(io);
    }
    streaming_ = true;
    (void)t_.take_bus_reset();  // resets before or during the start sequence are covered by it
    restart_tracking();
    send_safe();  // the first packet the Omni receives: zero torque, motors off
    return HalStatus::kOk;
  }

  void stop_stream() noexcept {
    if (streaming_) (void)t_.write_bytes(node_, kStreamRegister, &kStreamOff, 1);
    streaming_ = false;
    t_.stop_iso();
    if (tx_channel_ >= 0) t_.free_channel(tx_channel_);
    if (rx_channel_ >= 0) t_.free_channel(rx_channel_);
    tx_channel_ = rx_channel_ = -1;
  }

  void restart_tracking() noexcept {
    have_packet_ = false;
    repeat_run_ = 0;
    history_count_ = 0;
    last_packet_us_ = t_.now_us();
    enabled_writes_ = 0;
  }

  static HalStatus fault_status(OmniFault f) noexcept {
    switch (f) {
      case OmniFault::kShortPacket:
      case OmniFault::kEncoderJump: return HalStatus::kMalformedInput;
      case OmniFault::kStuckData:
      case OmniFault::kLockedJointMoved: return HalStatus::kDeviceFault;
      default: return HalStatus::kBusError;
    }
  }

  // While a fault is latched read() still takes the packets (one wait, then what is queued)
  // and drops them: it keeps the device's pace, so the safe packet of the next write() goes
  // out in the next period, and it leaves no backlog of old packets for after the reset.
  void discard_packets() noexcept {
    for (int i = 0; i < kMaxPacketsPerRead; ++i) {
      std::size_t len = 0;
      if (t_.receive(buf_, sizeof buf_, len, i == 0 ? config_.receive_timeout_us : 0u) != OmniIo::kOk)
        break;
    }
  }

  // A fault found by read(): latched, and read() returns its code.
  HalStatus fail(OmniFault f) noexcept {
    latch(f);
    return read_error(fault_status(f));
  }

  // The fault reaction: safe packet FIRST, then the bookkeeping.
  void latch(OmniFault f) noexcept {
    send_safe();
    enabled_ = false;
    fault_ = f;
    ++omni_counters_.faults_by_kind[static_cast<int>(f)];
    ++counters_.faults;
    if (f == OmniFault::kBusReset || f == OmniFault::kNoData || f == OmniFault::kCounterJump ||
        f == OmniFault::kTransportError)
      ++counters_.bus_errors;
  }

  HalStatus read_error(HalStatus s) noexcept {
    ++counters_.read_errors;
    return s;
  }

  void send_safe() noexcept { (void)transmit(safe_tx_packet()); }

  bool transmit(const TxPacket& p) noexcept {
    std::uint8_t bytes[kTxPacketBytes];
    encode_tx(p, bytes);
    const OmniIo io = t_.transmit(bytes, sizeof bytes);
    if (io != OmniIo::kOk) {
      ++omni_counters_.transmit_errors;
      last_io_ = io;
      return false;
    }
    return true;
  }

  std::uint16_t dac_value(int m, double torque_nm) noexcept {
    const MotorCalibration& c = cal_.motor[m];
    const double counts = std::round(static_cast<double>(c.sign) * torque_nm / c.nm_per_count);
    long offset = 0;
    if (counts > kDacHalfRange) {
      offset = kDacHalfRange;
      ++omni_counters_.dac_saturations;
    } else if (counts < -kDacHalfRange) {
      offset = -kDacHalfRange;
      ++omni_counters_.dac_saturations;
    } else {
      offset = static_cast<long>(counts);
    }
    return static_cast<std::uint16_t>(kDacZero + offset);
  }

  // Validates and tracks one packet (all packets of a read() in order); the newest one wins.
  HalStatus accept(const std::uint8_t* data, std::size_t len) noexcept {
    RxPacket p;
    if (!decode_rx(data, len, p)) {
      ++counters_.malformed;
      return fail(OmniFault::kShortPacket);
    }
    const std::uint64_t now = t_.now_us();
    if (have_packet_) {
      const std::uint32_t d = p.counter - last_.counter;  // modular
      if (std::memcmp(data, last_bytes_, kRxPacketBytes) == 0 || d == 0) {
        if (repeat_run_ == 0) first_repeat_us_ = now;
        ++repeat_run_;
        ++omni_counters_.repeated_packets;
        return HalStatus::kOk;
      }
      if (d - 1u > config_.max_lost_packets) {
        counters_.lost_samples += d - 1u;
        omni_counters_.lost_packets += d - 1u;
        return fail(OmniFault::kCounterJump);
      }
      counters_.lost_samples += d - 1u;
      omni_counters_.lost_packets += d - 1u;
      const std::int64_t limit = static_cast<std::int64_t>(config_.max_counts_per_packet) * d;
      std::int64_t step[kMotors];
      for (int m = 0; m < kMotors; ++m) {
        // Modular int16 difference: wraps at +-32768 are continuous.
        const int raw = static_cast<int>(from_int16(p.encoder[m])) - static_cast<int>(from_int16(last_.encoder[m]));
        step[m] = raw > 32767 ? raw - 65536 : (raw < -32768 ? raw + 65536 : raw);
        if (step[m] > limit || step[m] < -limit) return fail(OmniFault::kEncoderJump);
      }
      for (int m = 0; m < kMotors; ++m) position_[m] += step[m];
      elapsed_packets_ += d;
    } else {
      for (int m = 0; m < kMotors; ++m) position_[m] = p.encoder[m];
      elapsed_packets_ = 0;
    }
    have_packet_ = true;
    repeat_run_ = 0;
    last_ = p;
    std::memcpy(last_bytes_, data, kRxPacketBytes);
    ++omni_counters_.packets;
    if (p.docked() && !enabled_) {
      for (int m = 0; m < kMotors; ++m) home_[m] = position_[m];
      homed_ = true;
    }
    update_angles();
    if (kDof == 2 && homed_ && std::fabs(theta_[1] - cal_.home_angle_rad[1]) > config_.locked_joint_tolerance_rad)
      return fail(OmniFault::kLockedJointMoved);
    return HalStatus::kOk;
  }

  void update_angles() noexcept {
    double e[kMotors];
    for (int m = 0; m < kMotors; ++m)
      e[m] = static_cast<double>(position_[m] - (homed_ ? home_[m] : 0)) * kRadPerCount;
    theta_[0] = cal_.home_angle_rad[0] + e[0];
    theta_[1] = cal_.home_angle_rad[1] - e[1];
    theta_[2] = cal_.home_angle_rad[2] + e[2] + e[1];  // theta3 = E3 - theta2
    // Velocity history, indexed by the device's packet count.
    History& h = history_[history_head_];
    h.packets = elapsed_packets_;
    for (int j = 0; j < 3; ++j) h.theta[j] = theta_[j];
    history_head_ = (history_head_ + 1) % kVelocityHistory;
    if (history_count_ < kVelocityHistory) ++history_count_;

    OmniInputs& in = inputs_;
    for (int g = 0; g < 3; ++g) {
      const unsigned a = last_.pot_a[g] >> 5u, b = last_.pot_b[g] >> 5u;  // top 11 bits
      in.gimbal_valid[g] = (a + b) != 0u;
      in.gimbal_ratio[g] = in.gimbal_valid[g] ? static_cast<double>(a) / static_cast<double>(a + b) : 0.0;
    }
    in.button1 = last_.button1_pressed();
    in.button2 = last_.button2_pressed();
    in.docked = last_.docked();
    in.counter = last_.counter;
    in.packet_number = last_.packet_number;
    for (int j = 0; j < 3; ++j) in.theta_rad[j] = theta_[j];
  }

  void fill_state(std::uint64_t now) noexcept {
    double qd[3] = {0.0, 0.0, 0.0};
    const int w = history_count_ - 1 < config_.velocity_window ? history_count_ - 1 : config_.velocity_window;
    if (w >= 1) {
      const History& a = history_[(history_head_ + kVelocityHistory - 1) % kVelocityHistory];
      const History& b = history_[(history_head_ + kVelocityHistory - 1 - w) % kVelocityHistory];
      const double dt = static_cast<double>(a.packets - b.packets) * config_.period_s;
      for (int j = 0; j < 3; ++j) qd[j] = (a.theta[j] - b.theta[j]) / dt;
    }
    const std::uint8_t bits = static_cast<std::uint8_t>(homed_ ? kJointValid : (kJointValid | kJointNotHomed));
    for (int i = 0; i < kDof; ++i) {
      state_.q(i) = from_double<Scalar>(theta_[joint_index(i)]);
      state_.qd(i) = from_double<Scalar>(qd[joint_index(i)]);
      state_.status[i] = bits;
    }
    state_.timestamp_us = now;
    state_.sample_counter = last_.counter;
  }

  struct History {
    std::uint64_t packets = 0;
    double theta[3] = {0.0, 0.0, 0.0};
  };

  Transport& t_;
  OmniBackendConfig config_;
  OmniCalibration cal_;
  HalCounters counters_{};
  OmniCounters omni_counters_{};
  OmniFault fault_ = OmniFault::kNone;
  OmniError error_ = OmniError::kNone;
  OmniIo last_io_ = OmniIo::kOk;
  bool configured_ = false, streaming_ = false, enabled_ = false, homed_ = false;
  std::uint16_t node_ = 0;
  SerialNumber serial_{};
  int tx_channel_ = -1, rx_channel_ = -1;
  std::uint8_t buf_[kRxMaxPacketBytes] = {};
  std::uint8_t last_bytes_[kRxPacketBytes] = {};
  RxPacket last_{};
  bool have_packet_ = false;
  std::uint32_t repeat_run_ = 0;
  std::uint64_t first_repeat_us_ = 0, last_packet_us_ = 0;
  std::int64_t position_[kMotors] = {}, home_[kMotors] = {};
  std::uint64_t elapsed_packets_ = 0;
  double theta_[3] = {0.0, 0.0, 0.0};
  History history_[kVelocityHistory] = {};
  int history_head_ = 0, history_count_ = 0;
  std::uint32_t enabled_writes_ = 0;
  OmniInputs inputs_{};
  State state_{};
};

}  // namespace nldo::hal::omni
