// A simulated FireWire PHANToM Omni behind the Omni transport seam
// (nldo_hal/omni/omni_transport.hpp): SimOmniTransport<Plant> answers the same calls as the
// real libraw1394 transport the way the device does per the protocol of docs/omni.md:
// a bus with the host and the Omni node, the config ROM (company id 0x000B99), the ID register,
// the serial register, the channel and stream registers of the start sequence, 44-byte packets
// built from a plant state (encoders with the joint-2 sign and joint-3 coupling, quantised to
// 15000 counts/rev and wrapping as int16), and 16-byte packets taken back (DAC -> motor torque
// through the device's TRUE scale and sign, motors-on bit) and held on the plant.
//
// Plant (a template parameter, as for hal::SimBackend): kDof = 2 -> (theta1, theta3) with
// joint 2 locked at theta2_locked_rad (the study's arm); kDof = 3 -> (theta1, theta2, theta3).
//   state() -> .q (Vec<double, kDof>);  advance(const Vec<double, kDof>& joint_torque, double period_s).
//
// Timing model (the same as hal::SimBackend): when streaming starts the device queues the packet
// of the current state; afterwards every receive() with a non-zero timeout that finds the queue
// empty is one device period: the plant advances by period_s under the HELD torque, then the
// device emits the next packet (unless an injection suppresses it). receive() with timeout 0
// only pops queued packets. now_us() = periods * period_us.
//
// Everything the host does is appended to a log (preallocated; overflow counted), so tests can
// check the ORDER of writes (e.g. the safe packet before a register write).
//
// Host only: allocates in the constructor (the log), nothing afterwards.
#pragma once

#include <cmath>
#include <cstdint>
#include <cstring>
#include <vector>

#include "nldo/core/constants.hpp"
#include "nldo/core/types.hpp"
#include "nldo_hal/omni/omni_protocol.hpp"
#include "nldo_hal/omni/omni_transport.hpp"

namespace nldo::sim::omni {

namespace proto = nldo::hal::omni;
using hal::omni::OmniIo;

enum class SimOmniFault : std::uint8_t {
  kDrop,          // the device sends the packet (counter advances) but it never arrives
  kBadLength,     // the packet arrives with `length` bytes (short or long)
  kRepeat,        // the previous packet's bytes arrive again (a frozen device)
  kBusReset,      // a bus reset: streaming stops, the registers clear, the host is notified
  kEncoderGlitch, // encoder `motor` reads +`counts` off for these packets
  kTransmitFail,  // transmit() fails (kIsoError)
  kExtraPacket,   // a second packet in the same period (the backend must drain and use the newest)
};

struct SimOmniInjection {
  SimOmniFault kind = SimOmniFault::kDrop;
  std::uint64_t first_period = 0;  // device period of the first affected packet (0 = the first configure)
  std::uint32_t count = 1;
  std::uint32_t length = 20;       // kBadLength
  int motor = 0;                   // kEncoderGlitch
  int counts = 5000;               // kEncoderGlitch
};

struct SimOmniConfig {
  double period_s = 1e-3;
  int node_count = 2;  // host at index 0, Omni at omni_node_index
  int omni_node_index = 1;
  std::uint32_t company_id = proto::kSensableCompanyId;
  std::uint32_t id_register = proto::kIdRegisterValue;
  std::uint32_t serial_register = proto::encode_serial(1, 2, 31, 5, 678);  // "10231500678"
  std::uint64_t channels_available = 0x7FFFFFFFFFFFFFFFull;  // bit c = channel c free (0..62)
  // The device's true torque constants (what the calibration file must match).
  double nm_per_count[3] = {2.2e-4, 2.2e-4, 2.2e-4};
  int sign[3] = {1, -1, 1};
  // Raw encoder counts when the arm is at home_angle_rad (arbitrary: the counters start wherever
  // the device was powered on; 30000: motor 3 crosses the int16 wrap 1.16 rad from home).
  int encoder_home_counts[3] = {1234, -4321, 30000};
  double home_angle_rad[3] = {0.0, 0.0, 0.0};  // joint angles of the inkwell pose
  double theta2_locked_rad = 0.0;              // kDof = 2: where joint 2 is clamped
  std::uint32_t docked_packets = 1;            // packets of periods < this report docked (status bit2 = 0)
  std::uint16_t pot_a[3] = {0x8000, 0x4000, 0xC000};
  std::size_t log_capacity = 1u << 16;
  // The packet counter's value at power-on. It is a free-running 32-bit count on the wire that
  // wraps after 49.7 days at 1 kHz; wrap-around tests start it just before 2^32.
  std::uint32_t first_packet_counter = 0;
};

struct SimOmniLogEntry {
  enum Kind : std::uint8_t { kOpen, kClose, kRead, kWrite, kAllocate, kFree, kIsoStart, kIsoStop, kTransmit };
  Kind kind = kOpen;
  std::uint64_t period = 0;  // device period when it happened
  std::uint64_t addr = 0;    // kRead/kWrite address; kAllocate/kFree channel
  std::uint8_t bytes[16] = {};
  std::uint32_t len = 0;
};

template <class Plant>
class SimOmniTransport {
 public:
  static constexpr int kDof = Plant::kDof;
  static_assert(kDof == 2 || kDof == 3, "plant: (theta1, theta3) with joint 2 locked, or all 3 joints");
  using Vector = Vec<double, kDof>;
  static constexpr int kMaxInjections = 16;
  static constexpr int kQueue = 4;
  static constexpr double kRadPerCount = kTwoPi / static_cast<double>(proto::kCountsPerRevolution);

  SimOmniTransport(Plant& plant, const SimOmniConfig& config) : plant_(plant), c_(config), counter_(config.first_packet_counter) {
    log_.reserve(c_.log_capacity);
    period_us_ = static_cast<std::uint64_t>(std::llround(c_.period_s * 1e6));
  }

  bool inject(const SimOmniInjection& j) {
    if (n_injections_ >= kMaxInjections) return false;
    injections_[n_injections_++] = j;
    return true;
  }
  void set_docked(bool docked) { docked_override_ = docked ? 1 : 0; }
  void set_available(bool present) { present_ = present; }  // false: the Omni is unplugged
  // A bus reset now (between cycles), as an injection would do at its period.
  void bus_reset() { do_bus_reset(); }

  // ---- the seam ----
  OmniIo open(int port) {
    log(SimOmniLogEntry::kOpen, 0, nullptr, 0);
    if (port != 0) return OmniIo::kNoPort;
    open_ = true;
    return OmniIo::kOk;
  }
  void close() noexcept {
    if (open_) log(SimOmniLogEntry::kClose, 0, nullptr, 0);
    stop_iso();
    open_ = false;
  }
  int node_count() const { return open_ ? c_.node_count : 0; }
  std::uint16_t local_node() const { return static_cast<std::uint16_t>(proto::kLocalBusNodeBase | 0); }

  OmniIo read_quadlet(std::uint16_t node, std::uint64_t addr, std::uint32_t& value) {
    if (!open_) return OmniIo::kNotOpen;
    const OmniIo r = read_impl(node, addr, value);
    std::uint8_t b[4] = {static_cast<std::uint8_t>(value >> 24), static_cast<std::uint8_t>(value >> 16),
                         static_cast<std::uint8_t>(value >> 8), static_cast<std::uint8_t>(value)};
    log(SimOmniLogEntry::kRead, addr, b, r == OmniIo::kOk ? 4 : 0);
    return r;
  }

  OmniIo write_bytes(std::uint16_t node, std::uint64_t addr, const std::uint8_t* data, std::size_t len) {
    if (!open_) return OmniIo::kNotOpen;
    if (data == nullptr || len == 0 || len > 4) return OmniIo::kBadArgument;
    log(SimOmniLogEntry::kWrite, addr, data, static_cast<std::uint32_t>(len));
    if (!omni_node(node)) return OmniIo::kIoError;
    if (addr == proto::kHostTxChannelRegister && len == 1) {
      reg_1000_ = data[0];
    } else if (addr == proto::kOmniTxChannelRegister && len == 1) {
      reg_1001_ = data[0];
    } else if (addr == proto::kRegister20010 && len == 4) {
      reg_20010_written_ = std::memcmp(data, proto::kRegister20010Bytes, 4) == 0;
    } else if (addr == proto::kStreamRegister && len == 1) {
      const bool on = data[0] == proto::kStreamOn;
      if (on && !streaming_) start_stream();
      streaming_ = on;
      if (!on) queued_ = 0;
    } else {
      return OmniIo::kIoError;  // no such register (an address-error rcode)
    }
    return OmniIo::kOk;
  }

  OmniIo allocate_channel(int& channel) {
    if (!open_) return OmniIo::kNotOpen;
    for (int ch = 0; ch <= proto::kMaxIsoChannel; ++ch)
      if (((c_.channels_available >> ch) & 1u) != 0u) {
        c_.channels_available &= ~(1ull << ch);
        channel = ch;
        log(SimOmniLogEntry::kAllocate, static_cast<std::uint64_t>(ch), nullptr, 0);
        return OmniIo::kOk;
      }
    return OmniIo::kNoChannel;
  }
  void free_channel(int channel) noexcept {
    if (channel < 0 || channel > proto::kMaxIsoChannel) return;
    c_.channels_available |= 1ull << channel;
    log(SimOmniLogEntry::kFree, static_cast<std::uint64_t>(channel), nullptr, 0);
  }

  OmniIo start_iso(int rx_channel, int tx_channel) {
    if (!open_) return OmniIo::kNotOpen;
    const std::uint8_t ch[2] = {static_cast<std::uint8_t>(rx_channel), static_cast<std::uint8_t>(tx_channel)};
    log(SimOmniLogEntry::kIsoStart, 0, ch, 2);
    if (rx_channel < 0 || rx_channel > 62 || tx_channel < 0 || tx_channel > 62) return OmniIo::kBadArgument;
    iso_ = true;
    host_rx_channel_ = rx_channel;
    host_tx_channel_ = tx_channel;
    return OmniIo::kOk;
  }
  void stop_iso() noexcept {
    if (iso_) log(SimOmniLogEntry::kIsoStop, 0, nullptr, 0);
    iso_ = false;
  }

  OmniIo receive(std::uint8_t* buffer, std::size_t capacity, std::size_t& len, std::uint32_t timeout_us) noexcept {
    if (!open_ || !iso_) return OmniIo::kNotOpen;
    if (queued_ == 0 && timeout_us > 0) next_period();
    if (host_rx_channel_ != reg_1001_) queued_ = 0;  // the host listens on another channel
    if (queued_ == 0) return OmniIo::kTimeout;
    const Slot& s = queue_[q_tail_];
    q_tail_ = (q_tail_ + 1) % kQueue;
    --queued_;
    len = s.len;
    if (s.len > capacity) return OmniIo::kBufferTooSmall;
    std::memcpy(buffer, s.bytes, s.len);
    return OmniIo::kOk;
  }

  OmniIo transmit(const std::uint8_t* data, std::size_t len) noexcept {
    if (!open_ || !iso_) return OmniIo::kNotOpen;
    if (data == nullptr || len == 0 || len > 16) return OmniIo::kBadArgument;
    log(SimOmniLogEntry::kTransmit, 0, data, static_cast<std::uint32_t>(len));
    if (active(SimOmniFault::kTransmitFail, period_)) return OmniIo::kIsoError;
    ++transmitted_;
    // The Omni listens on the channel written to 0x1000; anything else it never sees.
    if (!streaming_ || host_tx_channel_ != reg_1000_) return OmniIo::kOk;
    proto::TxPacket p;
    if (!proto::decode_tx(data, len, p)) {
      ++rejected_tx_;
      return OmniIo::kOk;
    }
    last_tx_ = p;
    ++accepted_tx_;
    double motor[3] = {0.0, 0.0, 0.0};
    if (p.motors_on())
      for (int m = 0; m < 3; ++m)
        motor[m] = c_.sign[m] * (static_cast<int>(p.dac[m]) - static_cast<int>(proto::kDacZero)) * c_.nm_per_count[m];
    // Joint torques from motor torques: tau_motor = A^T tau_joint inverted.
    const double tau1 = motor[0], tau3 = motor[2], tau2 = motor[2] - motor[1];
    if constexpr (kDof == 2) {
      held_ = Vector(tau1, tau3);  // the clamp on joint 2 takes tau2
      lock_torque_nm_ = tau2;
    } else {
      held_ = Vector(tau1, tau2, tau3);
    }
    return OmniIo::kOk;
  }

  bool take_bus_reset() noexcept {
    const bool r = reset_pending_;
    reset_pending_ = false;
    return r;
  }
  std::uint64_t now_us() const noexcept { return period_ * period_us_; }

  // ---- observation (tests) ----
  const std::vector<SimOmniLogEntry>& log_entries() const { return log_; }
  std::uint32_t log_dropped() const { return log_dropped_; }
  void clear_log() { log_.clear(); }
  bool streaming() const { return streaming_; }
  std::uint8_t reg_1000() const { return reg_1000_; }
  std::uint8_t reg_1001() const { return reg_1001_; }
  bool reg_20010_written() const { return reg_20010_written_; }
  const proto::TxPacket& last_tx() const { return last_tx_; }
  std::uint32_t accepted_tx() const { return accepted_tx_; }
  std::uint32_t rejected_tx() const { return rejected_tx_; }
  const Vector& held_torque() const { return held_; }
  double lock_torque_nm() const { return lock_torque_nm_; }
  std::uint64_t period() const { return period_; }
  std::uint32_t counter() const { return counter_; }
  // The raw counts the device reports for joint angles theta (for tests).
  void encoder_counts(const double (&theta)[3], int (&counts)[3]) const {
    const double d1 = theta[0] - c_.home_angle_rad[0], d2 = theta[1] - c_.home_angle_rad[1],
                 d3 = theta[2] - c_.home_angle_rad[2];
    const double de[3] = {d1, -d2, d3 + d2};  // E = A^-1 theta
    for (int m = 0; m < 3; ++m)
      counts[m] = c_.encoder_home_counts[m] + static_cast<int>(std::llround(de[m] / kRadPerCount));
  }

 private:
  struct Slot {
    std::uint8_t bytes[proto::kRxMaxPacketBytes] = {};
    std::size_t len = 0;
  };

  bool omni_node(std::uint16_t node) const {
    return present_ && node == static_cast<std::uint16_t>(proto::kLocalBusNodeBase | c_.omni_node_index);
  }

  OmniIo read_impl(std::uint16_t node, std::uint64_t addr, std::uint32_t& value) const {
    value = 0;
    if ((node & 0xFFC0u) != proto::kLocalBusNodeBase || (node & 0x3Fu) >= static_cast<unsigned>(c_.node_count))
      return OmniIo::kIoError;  // no such node: no ack
    if (!omni_node(node)) {
      if (addr == proto::kConfigRomVendorQuadlet) {
        value = 0x00112200u;  // the host controller's own vendor
        return OmniIo::kOk;
      }
      return OmniIo::kIoError;
    }
    if (addr == proto::kConfigRomVendorQuadlet) value = c_.company_id << 8;
    else if (addr == proto::kIdRegister) value = c_.id_register;
    else if (addr == proto::kSerialRegister) value = c_.serial_register;
    else return OmniIo::kIoError;
    return OmniIo::kOk;
  }

  const SimOmniInjection* active(SimOmniFault kind, std::uint64_t p) const noexcept {
    for (int i = 0; i < n_injections_; ++i) {
      const SimOmniInjection& j = injections_[i];
      if (j.kind == kind && p >= j.first_period && p - j.first_period < j.count) return &j;
    }
    return nullptr;
  }

  void log(SimOmniLogEntry::Kind k, std::uint64_t addr, const std::uint8_t* data, std::uint32_t len) noexcept {
    if (log_.size() >= log_.capacity()) {  // never reallocates
      ++log_dropped_;
      return;
    }
    SimOmniLogEntry e;
    e.kind = k;
    e.period = period_;
    e.addr = addr;
    e.len = len;
    if (data != nullptr) std::memcpy(e.bytes, data, len < 16 ? len : 16);
    log_.push_back(e);
  }

  void do_bus_reset() noexcept {
    streaming_ = false;
    reg_1000_ = reg_1001_ = 0;
    reg_20010_written_ = false;
    queued_ = 0;
    held_.setZero();  // assumption: the device drops its output with the stream
    reset_pending_ = true;
  }

  void start_stream() noexcept { emit(); }

  void next_period() noexcept {
    plant_.advance(held_, c_.period_s);
    ++period_;
    if (active(SimOmniFault::kBusReset, period_) != nullptr && streaming_) do_bus_reset();
    if (!streaming_ || !present_) return;
    emit();
    if (active(SimOmniFault::kExtraPacket, period_) != nullptr) emit();
  }

  // Builds the packet of the current plant state and queues it (or drops/garbles it).
  void emit() noexcept {
    const std::uint64_t k = period_;
    const auto q = plant_.state().q;
    double theta[3];
    if constexpr (kDof == 2) {
      theta[0] = q(0);
      theta[1] = c_.theta2_locked_rad;
      theta[2] = q(1);
    } else {
      for (int j = 0; j < 3; ++j) theta[j] = q(j);
    }
    int counts[3];
    encoder_counts(theta, counts);
    proto::RxPacket p;
    p.magic = 0x001E0000u;
    for (int m = 0; m < 3; ++m) {
      int c = counts[m];
      if (const SimOmniInjection* g = active(SimOmniFault::kEncoderGlitch, k); g != nullptr && g->motor == m) c += g->counts;
      const int wrapped = ((c % 65536) + 65536) % 65536;  // int16 on the wire
      p.encoder[m] = proto::to_int16(static_cast<std::uint16_t>(wrapped));
    }
    for (int g = 0; g < 3; ++g) {
      p.pot_a[g] = c_.pot_a[g];
      p.pot_b[g] = static_cast<std::uint16_t>(0xFFFFu - c_.pot_a[g]);
    }
    ++counter_;
    p.counter = counter_;
    p.packet_number = static_cast<std::uint8_t>(counter_ & 0xFFu);
    p.slow_counter = counter_ / 1000u;
    const bool docked = docked_override_ >= 0 ? docked_override_ == 1 : k < c_.docked_packets;
    p.status = static_cast<std::uint8_t>(0x03u | (docked ? 0x00u : 0x04u));  // buttons released
    std::uint8_t bytes[proto::kRxPacketBytes];
    proto::encode_rx(p, bytes);

    if (active(SimOmniFault::kDrop, k) != nullptr) return;
    if (queued_ >= kQueue) return;
    Slot& s = queue_[(q_tail_ + queued_) % kQueue];
    if (active(SimOmniFault::kRepeat, k) != nullptr && have_last_) {
      std::memcpy(s.bytes, last_bytes_, proto::kRxPacketBytes);
      s.len = proto::kRxPacketBytes;
      --counter_;  // the frozen device does not count either
    } else {
      std::memcpy(s.bytes, bytes, proto::kRxPacketBytes);
      s.len = proto::kRxPacketBytes;
      std::memcpy(last_bytes_, bytes, proto::kRxPacketBytes);
      have_last_ = true;
    }
    if (const SimOmniInjection* b = active(SimOmniFault::kBadLength, k)) {
      s.len = b->length <= proto::kRxMaxPacketBytes ? b->length : proto::kRxMaxPacketBytes;
      for (std::size_t i = proto::kRxPacketBytes; i < s.len; ++i) s.bytes[i] = 0xAA;
    }
    ++queued_;
  }

  Plant& plant_;
  SimOmniConfig c_;
  std::uint64_t period_us_ = 1000;
  std::vector<SimOmniLogEntry> log_;
  std::uint32_t log_dropped_ = 0;
  SimOmniInjection injections_[kMaxInjections] = {};
  int n_injections_ = 0;
  bool open_ = false, iso_ = false, streaming_ = false, present_ = true, reset_pending_ = false;
  int docked_override_ = -1;
  std::uint8_t reg_1000_ = 0, reg_1001_ = 0;
  bool reg_20010_written_ = false;
  int host_rx_channel_ = -1, host_tx_channel_ = -1;
  std::uint64_t period_ = 0;  // device periods since power-on: the clock, 64-bit (no wrap)
  std::uint32_t counter_ = 0;  // the packet counter on the wire: modular, as on the device
  Slot queue_[kQueue] = {};
  int q_tail_ = 0, queued_ = 0;
  std::uint8_t last_bytes_[proto::kRxPacketBytes] = {};
  bool have_last_ = false;
  proto::TxPacket last_tx_{};
  std::uint32_t accepted_tx_ = 0, rejected_tx_ = 0, transmitted_ = 0;
  Vector held_ = Vector::Zero();
  double lock_torque_nm_ = 0.0;
};

}  // namespace nldo::sim::omni
