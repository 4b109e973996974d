// N emulated CiA 402 servo drives (cyclic synchronous torque) on one or more CAN transports
// (nldo_hal/can/can_transport.hpp: LoopbackBus in-process, SocketCAN on vcan/can). Drive i is
// joint i. Host-only, but allocation-free and exception-free after construction, and without
// Eigen: the plant is coupled from outside (set_actual / applied_torque, see scara_coupling.hpp).
//
// What each drive implements (CiA 301 / CiA 402; the protocol facts are summarised in docs/can.md):
//  - NMT: power_on() sends the boot-up message (0x700 + id, [0x00]) and enters
//    pre-operational; start / stop / enter pre-operational / reset node / reset communication
//    (node 0 = all). Reset node restores the whole object dictionary and the power state
//    machine, reset communication the 0x1xxx objects; both send the boot-up message again.
//  - SDO server (0x600 + id -> 0x580 + id), expedited transfers only (every object is at most
//    4 bytes). Aborts: unknown object 0x06020000, unknown sub-index 0x06090011, write to a
//    read-only object 0x06010002, size indicated != object size 0x06070010, segmented
//    transfer or an unknown command 0x05040001 / 0x06010000, PDO parameter writes while
//    operational 0x08000022 (CiA 301: PDOs are configured in pre-operational), mapping rules
//    below. In NMT stopped the SDO server is silent (CiA 301).
//  - PDOs: RPDO1..4 (0x1400.. / 0x1600..) and TPDO1..4 (0x1800.. / 0x1A00..) honour the COB-ID
//    (bit 31 = not valid), the transmission type and the mapping the master writes. Mapping
//    rules (CiA 301): entries and sub 0 are writable only while the PDO is not valid and (for
//    entries) sub 0 = 0; an entry must name a mappable object of the right direction and bit
//    length (0x06040041); sub 0 = n checks the total length against 8 bytes (classic) or 64
//    bytes (CAN FD) (0x06040042). A valid PDO's COB-ID can only be changed through not-valid
//    (0x06090030). Synchronous RPDOs (type 0..240) are latched and applied at the next SYNC;
//    event-driven ones (254/255) on reception. TPDOs are synchronous (type n: every n-th
//    SYNC; 0 is treated as 1). An RPDO shorter than its mapping is not processed: EMCY 0x8210.
//  - On each SYNC (COB-ID 0x1005, default 0x080): (1) the plant hook runs once per period (see
//    poll()), (2) latched synchronous RPDOs are applied, (3) the torque is recomputed: the target
//    torque 0x6071 limited to +-0x6072 per mille (limiting is counted and sets statusword bit 11)
//    if the drive is in operation enabled and mode 10 (CST), else zero, (4) the TPDOs are sent
//    (operational only), (5) a fault reaction in progress completes (-> fault).
//  - 0x605A quick stop option code (i16, reset value 6): 0 makes the quick stop a stop
//    category 0 (operation enabled straight to switch on disabled, no torque); any other code
//    holds quick stop active with zero torque (cia402_power.hpp).
//  - Heartbeat (0x1017, ms, default 0 = off) at the producer period, from the clock given to
//    poll(), on a fixed schedule (no drift by the poll interval; beats due during a gap longer
//    than a period are counted as missed, not sent in a burst). EMCY (0x080 + id) on every fault and on a fault reset (code 0x0000).
//  - Faults a test or the CLI injects (they act from the next poll()):
//      silence(k)        no TPDO for the next k SYNCs (kForever: never again)
//      emcy(code)        an EMCY frame, no state change (a warning: statusword bit 7)
//      fault(code, k)    fault reaction -> fault with EMCY; a fault reset is refused for the
//                        next k SYNCs (the cause persists), kForever: until reset node
//      stop_heartbeat(ms) no heartbeat for ms milliseconds (kForever: never again)
//      garbage()         one TPDO1 frame one byte short (wrong DLC) and one frame on an id
//                        no predefined CANopen object uses (0x100 + node id)
//      late(k, us)       the TPDOs of the next k SYNCs are held back `us` microseconds
//
// Time: the emulator has no clock of its own. poll(now_us) is given the time: simulated time in
// the in-process closed loop (the master's SYNC period times the cycle count), the host's
// monotonic clock in real-time runs (the CLI). Heartbeats and late frames use that time; the
// plant is stepped by the SYNC (scara_coupling.hpp documents how much time each SYNC advances).
//
// This header declares; the member definitions are in drive_emulator_impl.hpp, compiled once in
// nldo::can_emulator for the instances the programs use (extern template below): 4 drives on
// LoopbackBus<1024, 4> endpoints (the in-process closed loop) and 4 drives on SocketCAN (the
// CLI). A source file that needs another instance includes drive_emulator_impl.hpp. Only poll()
// stays here: it is a template over the period hook.
#pragma once

#include <cstdint>

#include "nldo/core/error.hpp"
#include "nldo_hal/can/can_frame.hpp"
#include "nldo_hal/can/can_transport.hpp"
#include "nldo_hal/can/canopen.hpp"
#include "nldo_hal/can/cia402.hpp"
#include "nldo_hal/can/loopback_bus.hpp"
#include "nldo_hal/can/socketcan_transport.hpp"
#include "nldo_sim/can/cia402_power.hpp"
#include "nldo_sim/can/drive_config.hpp"
#include "nldo_sim/can/pdo.hpp"

namespace nldo::sim::can {

inline constexpr std::uint32_t kForever = 0xFFFFFFFFu;

// EMCY error codes the emulator sends (CiA 301 / CiA 402 tables).
namespace emcy {
inline constexpr std::uint16_t kErrorReset = 0x0000;
inline constexpr std::uint16_t kGeneric = 0x1000;
inline constexpr std::uint16_t kOverCurrent = 0x2310;         // continuous over-current
inline constexpr std::uint16_t kTemperatureWarning = 0x4210;  // excess ambient temperature
inline constexpr std::uint16_t kPdoLength = 0x8210;           // PDO not processed: length error
}  // namespace emcy

inline constexpr std::uint32_t kDeviceTypeServo = 0x00020192;  // 0x1000: CiA 402, servo drive

struct DriveCounters {
  std::uint32_t syncs = 0;
  std::uint32_t tpdos_sent = 0;
  std::uint32_t tpdos_suppressed = 0;  // by silence()
  std::uint32_t tpdos_delayed = 0;     // by late()
  std::uint32_t rpdos_received = 0;
  std::uint32_t rpdos_malformed = 0;   // shorter than the mapping (EMCY 0x8210)
  std::uint32_t rpdos_not_operational = 0;
  std::uint32_t sdo_requests = 0;
  std::uint32_t sdo_aborts = 0;
  std::uint32_t sdo_ignored = 0;       // NMT stopped, or not 8 bytes
  std::uint32_t emcy_sent = 0;
  std::uint32_t heartbeats_sent = 0;
  std::uint32_t heartbeats_missed = 0;  // due during a gap in poll() longer than a period
  std::uint32_t nmt_commands = 0;
  std::uint32_t torque_limited_syncs = 0;  // SYNCs at which |target| > max torque
  std::uint32_t position_overflows = 0;    // actual value outside i32: last value kept
};

struct BusCounters {
  std::uint32_t rx_frames = 0;
  std::uint32_t rx_ignored = 0;      // well formed, not for any emulated drive
  std::uint32_t rx_malformed = 0;    // bad length, RTR or extended id on a CANopen id
  std::uint32_t rx_error_frames = 0;
  std::uint32_t tx_frames = 0;
  std::uint32_t tx_retries = 0;      // send() queued fewer than asked (kept for the next poll)
  std::uint32_t tx_dropped = 0;      // outbox full or the interface failed
  std::uint32_t syncs = 0;
};

enum class EmulatorError : std::uint8_t { kNone = 0, kBadDrive, kBadBusCount, kNoFdOnBus, kNotConfigured, kCount };

constexpr const char* to_string(EmulatorError e) {
  switch (e) {
    case EmulatorError::kNone: return "ok";
    case EmulatorError::kBadDrive: return "a drive's configuration is invalid";
    case EmulatorError::kBadBusCount: return "bus count out of range or a bus missing";
    case EmulatorError::kNoFdOnBus: return "CAN FD configured but a bus does not accept FD frames";
    case EmulatorError::kNotConfigured: return "not configured";
    case EmulatorError::kCount: break;
  }
  return "unknown";
}

template <int N, class Transport, int MaxBuses = 4>
class DriveEmulator {
  static_assert(N >= 1 && N <= 32, "1..32 drives");
  static_assert(hal::can::is_can_transport_v<Transport>, "Transport must satisfy can_transport.hpp");

 public:
  static constexpr int kDrives = N;
  static constexpr int kOutboxCapacity = 128;
  static constexpr int kLateCapacity = 64;
  using CanFrame = hal::can::CanFrame;
  using DriveState = hal::can::cia402::DriveState;
  using NmtState = hal::can::canopen::NmtState;

  struct Config {
    DriveConfig drive[N];
    bool fd = false;   // send PDOs as CAN FD frames (BRS) and allow mappings up to 64 bytes
  };

  DriveEmulator() = default;
  DriveEmulator(const DriveEmulator&) = delete;
  DriveEmulator& operator=(const DriveEmulator&) = delete;

  // Binds the drives to the transports (buses[d.bus]); the transports must outlive the use.
  // The drives stay unpowered until power_on().
  // The error's detail names the bus or the drive and what is wrong with it
  // ("drives[1]: two drives share a node id on one bus").
  Error<EmulatorError> configure(const Config& config, Transport* const* buses, int n_buses);

  // Powers every drive: boot-up message, NMT pre-operational, CiA 402 switch on disabled.
  void power_on() noexcept;

  // Processes everything pending on every bus, releases late frames that are due, produces
  // heartbeats and sends what that produced. on_period(DriveEmulator&) is called once per
  // SYNC period, at the first SYNC of the period on any bus and before any drive acts on it:
  // that is where the plant advances and calls set_actual(). Returns the frames received.
  template <class OnPeriod>
  int poll(std::uint64_t now_us, OnPeriod&& on_period) noexcept {
    if (!configured_) return 0;
    now_us_ = now_us;
    release_late();
    int received = 0;
    for (int b = 0; b < n_buses_; ++b) {
      for (int batch = 0; batch < kMaxBatchesPerPoll; ++batch) {
        CanFrame rx[kBatch];
        const hal::can::CanIoResult r = bus_[b]->receive(rx, kBatch);
        for (int k = 0; k < r.frames; ++k) {
          const Received what = handle(b, rx[k]);
          if (what == Received::kSyncNewPeriod) on_period(*this);
          if (what != Received::kOther) sync_drives(b);
        }
        received += r.frames;
        if (r.frames < kBatch) break;
      }
    }
    heartbeats();
    flush();
    return received;
  }
  int poll(std::uint64_t now_us) noexcept;

  // --- plant side (joint i = drive i) -------------------------------------------------------
  // The joint's position and velocity now (rad or m, rad/s or m/s), converted to increments
  // at once: TPDOs and SDO reads of 0x6064 / 0x606C report the last value set.
  void set_actual(int i, double q, double qd) noexcept {
    drive_[i].q = q;
    drive_[i].qd = qd;
    sample(drive_[i]);
  }
  double applied_torque(int i) const noexcept { return drive_[i].applied_joint; }  // N.m or N
  bool operation_enabled(int i) const noexcept { return drive_[i].power.torque_enabled(); }
  bool all_operation_enabled() const noexcept {
    for (int i = 0; i < N; ++i)
      if (!drive_[i].power.torque_enabled()) return false;
    return true;
  }

  // --- fault injection (see the header comment) ---------------------------------------------
  void silence(int i, std::uint32_t syncs) noexcept { drive_[i].silence_syncs = syncs; }
  void emcy(int i, std::uint16_t code) noexcept;
  void fault(int i, std::uint16_t code, std::uint32_t persist_syncs) noexcept;
  void stop_heartbeat(int i, std::uint32_t ms) noexcept;
  void garbage(int i) noexcept;
  void late(int i, std::uint32_t syncs, std::uint32_t delay_us) noexcept {
    drive_[i].late_syncs = syncs;
    drive_[i].late_delay_us = delay_us;
  }

  // --- observation ---------------------------------------------------------------------------
  DriveState drive_state(int i) const noexcept { return drive_[i].power.state(); }
  NmtState nmt_state(int i) const noexcept { return drive_[i].nmt; }
  std::uint16_t statusword(int i) const noexcept { return statusword_of(drive_[i]); }
  std::int16_t target_torque_permille(int i) const noexcept { return drive_[i].target; }
  std::int16_t torque_actual_permille(int i) const noexcept { return drive_[i].torque_actual; }
  std::int8_t mode_display(int i) const noexcept { return drive_[i].mode; }
  const Pdo& rpdo(int i, int n) const noexcept { return drive_[i].rpdo[n]; }
  const Pdo& tpdo(int i, int n) const noexcept { return drive_[i].tpdo[n]; }
  std::uint16_t heartbeat_ms(int i) const noexcept { return drive_[i].heartbeat_ms; }
  std::uint32_t fault_resets_refused(int i) const noexcept { return drive_[i].power.fault_resets_refused(); }
  std::uint32_t faults(int i) const noexcept { return drive_[i].power.faults(); }
  std::uint16_t controlword(int i) const noexcept { return drive_[i].controlword; }
  std::int16_t quick_stop_option(int i) const noexcept { return drive_[i].power.quick_stop_option(); }
  std::uint32_t quick_stops(int i) const noexcept { return drive_[i].power.quick_stops(); }
  const DriveCounters& counters(int i) const noexcept { return drive_[i].counters; }
  const BusCounters& bus_counters(int b) const noexcept { return bus_counters_[b]; }
  const DriveConfig& drive_config(int i) const noexcept { return drive_[i].cfg; }
  const DriveScaling& scaling(int i) const noexcept { return drive_[i].scale; }
  std::uint32_t periods() const noexcept { return periods_; }
  std::uint64_t now_us() const noexcept { return now_us_; }  // the time of the current poll()
  int buses() const noexcept { return n_buses_; }
  int pending_late() const noexcept { return n_late_; }
  int pending_outbox(int b) const noexcept { return outbox_n_[b]; }

 private:
  static constexpr int kBatch = 32;
  static constexpr int kMaxBatchesPerPoll = 16;  // bounded work per poll (a flooding peer)

  struct Drive {
    DriveConfig cfg{};
    DriveScaling scale{};
    NmtState nmt = NmtState::kBootUp;
    bool powered = false;
    PowerStateMachine power{};
    Pdo rpdo[kPdoCount]{}, tpdo[kPdoCount]{};
    std::uint8_t rpdo_latched[kPdoCount][hal::can::kFdMaxLen] = {};
    bool rpdo_pending[kPdoCount] = {};
    std::uint32_t sync_cob = hal::can::canopen::kCobSync;
    std::uint16_t heartbeat_ms = 0;
    std::uint64_t last_heartbeat_us = 0;
    std::uint8_t error_register = 0;
    std::uint16_t controlword = 0;
    std::int8_t mode = 0;
    std::int16_t target = 0;
    std::uint16_t max_torque = 1000;
    std::int16_t torque_actual = 0;
    bool limited = false;
    bool warning = false;
    double q = 0.0, qd = 0.0, applied_joint = 0.0;
    std::int32_t position_counts = 0, velocity_counts = 0;
    std::uint32_t silence_syncs = 0, late_syncs = 0, late_delay_us = 0, cause_syncs = 0;
    std::uint64_t heartbeat_stopped_until_us = 0;
    DriveCounters counters{};
  };

  struct LateFrame {
    CanFrame frame;
    int bus = 0;
    std::uint64_t due_us = 0;
  };

  // ---- resets and boot ----
  void reset_application(Drive& d) noexcept;
  // The 0x1xxx objects at their defaults: RPDO1 = controlword + target torque, TPDO1 =
  // statusword + position, TPDO2 = velocity + torque actual, all synchronous (type 1); the
  // other PDOs not valid at their predefined COB-IDs; no heartbeat; SYNC on 0x080.
  void reset_communication(Drive& d) noexcept;
  void boot(Drive& d) noexcept;

  // ---- receive dispatch ----
  // A received frame: counted and acted on, except for what a SYNC does to the drives
  // (sync_drives()), which poll() runs after the period hook when the SYNC starts a period.
  enum class Received : std::uint8_t { kOther, kSync, kSyncNewPeriod };
  Received handle(int b, const CanFrame& f) noexcept;
  void nmt(Drive& d, std::uint8_t command) noexcept;

  // The drives on bus b at a SYNC: latched RPDOs, torque, TPDOs, fault reaction, counters.
  void sync_drives(int b) noexcept;
  void rpdo(Drive& d, int n, const CanFrame& f) noexcept;

  // ---- the drive's outputs ----
  void update_applied(Drive& d) noexcept;
  void sample(Drive& d) noexcept;

  std::uint16_t statusword_of(const Drive& d) const noexcept { return d.power.statusword(d.limited, d.warning); }

  void send_tpdos(Drive& d) noexcept;
  void send_emcy(Drive& d, std::uint16_t code) noexcept;
  void heartbeats() noexcept;

  // ---- object dictionary ----
  // Size in bytes of a mappable CiA 402 object, and whether the master may write it (RPDO)
  // or read it (TPDO). 0 = not mappable.
  static int object_size(std::uint16_t index, bool& writable);

  // An object read by the SDO server or packed into a TPDO: the SDO abort code (kAbortNone:
  // the object exists) and, if it does, its value as an unsigned number of `size` bytes.
  struct ObjectRead {
    std::uint32_t abort = 0;
    std::uint32_t value = 0;
    int size = 0;
  };
  ObjectRead read_object(const Drive& d, std::uint16_t index, std::uint8_t sub) const;
  static bool object_size_known(std::uint16_t index);

  // Writes object (index, sub) from `size_given` bytes (0: the client did not say, the
  // object's own size is used), with the SDO server's access rules (RPDOs map only writable
  // objects, so the same path serves them). Returns the abort code.
  std::uint32_t write_object(Drive& d, std::uint16_t index, std::uint8_t sub, const std::uint8_t* data, int size_given);

  // Existing objects only: which ones the master may write.
  static bool writable(std::uint16_t index, std::uint8_t sub);

  bool mappable(std::uint32_t entry, bool tx) const;
  void on_controlword(Drive& d) noexcept;
  void pack(const Drive& d, const Pdo& p, std::uint8_t* out) const;
  void unpack(Drive& d, const Pdo& p, const std::uint8_t* in);
  void sdo(Drive& d, const CanFrame& f) noexcept;

  // ---- sending ----
  void enqueue(int b, const CanFrame& f) noexcept;
  void release_late() noexcept;
  void flush() noexcept;

  Config config_{};
  bool configured_ = false;
  int n_buses_ = 0;
  Transport* bus_[MaxBuses] = {};
  BusCounters bus_counters_[MaxBuses] = {};
  CanFrame outbox_[MaxBuses][kOutboxCapacity];
  int outbox_n_[MaxBuses] = {};
  std::uint32_t sync_count_[MaxBuses] = {};
  std::uint32_t periods_ = 0;
  LateFrame late_[kLateCapacity];
  int n_late_ = 0;
  Drive drive_[N];
  std::uint64_t now_us_ = 0;
};

// The instances nldo::can_emulator compiles (can_emulator/drive_emulator_*.cpp).
extern template class DriveEmulator<4, hal::can::LoopbackBus<1024, 4>::Endpoint>;
extern template class DriveEmulator<4, hal::can::SocketCanTransport>;

}  // namespace nldo::sim::can
