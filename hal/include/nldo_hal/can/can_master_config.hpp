// The description of a CAN machine for the CiA 402 master (CanBackend): interfaces, drives,
// PDO mapping, timing and fault limits. Plain fixed-size data (no heap), filled by the JSON
// reader (can_config_json.hpp, host) or written in code (firmware, tests). validate() checks it
// and names the offending field.
#pragma once

#include <cmath>
#include <cstdarg>
#include <cstdint>
#include <cstdio>

#include "nldo/core/error.hpp"
#include "nldo_hal/can/can_frame.hpp"
#include "nldo_hal/can/canopen.hpp"
#include "nldo_hal/can/cia402.hpp"

namespace nldo::hal::can {

inline constexpr int kMaxInterfaces = 4;
inline constexpr int kMaxDrives = 32;
inline constexpr int kMaxPdos = 4;         // RPDO1..4 / TPDO1..4 per drive
inline constexpr int kMaxPdoEntries = 8;   // mapping sub-indices 1..8

struct CanInterfaceConfig {
  char name[16] = {};                 // "can0", "vcan0" (IFNAMSIZ = 16)
  std::uint32_t bitrate = 1000000;    // nominal (arbitration) bit rate, bit/s
  bool fd = false;                    // CAN FD frames on this interface
  std::uint32_t data_bitrate = 0;     // FD data phase bit rate (BRS), bit/s; 0 = no BRS
};

enum class DriveJointType : std::uint8_t { kRevolute, kPrismatic };

struct CanDriveConfig {
  std::uint8_t node_id = 1;
  std::uint8_t interface = 0;        // index into CanMasterConfig::interfaces
  std::uint8_t joint = 0;            // joint index in JointState / TorqueCommand
  DriveJointType type = DriveJointType::kRevolute;
  double encoder_increments_per_rev = 4096;  // motor shaft increments per motor revolution
  double gear_ratio = 1.0;           // motor revolutions per joint revolution (or per screw rev)
  double lead_m_per_rev = 0.0;       // prismatic only: joint travel per screw revolution, m
  std::uint32_t rated_torque_mnm = 1000;  // 0x6076, mN.m (checked against the drive by SDO)
  int direction = 1;                 // +1 or -1: joint axis against motor axis
  double offset = 0.0;               // joint position at motor increment 0, rad or m
  double torque_limit = 0.0;         // joint N.m or N; |command| above it is clamped AND counted (0 = none)
  double position_min = -1e300;      // rad or m: a sample outside sets kJointLimit
  double position_max = 1e300;
};

struct PdoEntry {
  std::uint16_t index = 0;
  std::uint8_t sub = 0;
  std::uint8_t bits = 0;
};

struct PdoMap {
  int count = 0;
  PdoEntry entries[kMaxPdoEntries] = {};
  constexpr int bytes() const {
    int b = 0;
    for (int i = 0; i < count; ++i) b += entries[i].bits;
    return b / 8;
  }
};

// The PDO set of every drive (the same for all drives of a machine).
//
// shared_rpdo: one RPDO frame per interface (COB-ID kSharedRpdoCobId) carries the RPDO1 data of
// every drive on it, drive slot s at byte s * rpdo[0].bytes(); each drive maps dummy objects
// (CiA 301 0x0005/0x0006/0x0007 = u8/u16/u32) over the bytes before its own and ignores the
// bytes after them (CiA 301: a PDO longer than its mapping is used from its first bytes). It
// saves one frame header per drive: what brings the 4-axis SCARA under 50 % on CAN FD.
struct PdoSet {
  int rpdo_count = 1;
  PdoMap rpdo[kMaxPdos] = {};
  int tpdo_count = 2;
  PdoMap tpdo[kMaxPdos] = {};
  bool shared_rpdo = false;
};

// RPDO1 of node 0, which no node owns: free for the shared RPDO.
inline constexpr std::uint32_t kSharedRpdoCobId = 0x200;
inline constexpr std::uint16_t kDummyU8 = 0x0005, kDummyU16 = 0x0006, kDummyU32 = 0x0007;

// The mapping drive slot `slot` writes for a shared RPDO: dummies over the earlier slots, then
// its own entries. False if it needs more than 8 entries.
inline bool shared_rpdo_mapping(const PdoMap& own, int slot, PdoMap& out) {
  out = PdoMap{};
  int skip = slot * own.bytes();
  while (skip > 0) {
    if (out.count == kMaxPdoEntries) return false;
    const int b = skip >= 4 ? 4 : (skip >= 2 ? 2 : 1);
    out.entries[out.count++] = {static_cast<std::uint16_t>(b == 4 ? kDummyU32 : (b == 2 ? kDummyU16 : kDummyU8)), 0,
                                static_cast<std::uint8_t>(8 * b)};
    skip -= b;
  }
  for (int e = 0; e < own.count; ++e) {
    if (out.count == kMaxPdoEntries) return false;
    out.entries[out.count++] = own.entries[e];
  }
  return true;
}

// RPDO1: controlword + target torque (4 bytes).
constexpr PdoMap standard_rpdo() {
  PdoMap m;
  m.count = 2;
  m.entries[0] = {cia402::kControlword, 0, 16};
  m.entries[1] = {cia402::kTargetTorque, 0, 16};
  return m;
}

// Classic CAN: TPDO1 statusword + position (6 bytes), TPDO2 velocity (4 bytes); 10 bytes do
// not fit one classic frame.
constexpr PdoSet classic_pdo_set() {
  PdoSet s;
  s.rpdo_count = 1;
  s.rpdo[0] = standard_rpdo();
  s.tpdo_count = 2;
  s.tpdo[0].count = 2;
  s.tpdo[0].entries[0] = {cia402::kStatusword, 0, 16};
  s.tpdo[0].entries[1] = {cia402::kPositionActual, 0, 32};
  s.tpdo[1].count = 1;
  s.tpdo[1].entries[0] = {cia402::kVelocityActual, 0, 32};
  return s;
}

// CAN FD: one TPDO with statusword + position + velocity (10 bytes, sent in a 12-byte frame).
constexpr PdoSet fd_pdo_set() {
  PdoSet s;
  s.rpdo_count = 1;
  s.rpdo[0] = standard_rpdo();
  s.tpdo_count = 1;
  s.tpdo[0].count = 3;
  s.tpdo[0].entries[0] = {cia402::kStatusword, 0, 16};
  s.tpdo[0].entries[1] = {cia402::kPositionActual, 0, 32};
  s.tpdo[0].entries[2] = {cia402::kVelocityActual, 0, 32};
  return s;
}

// When the SYNC goes out in the cycle, and so how long from measurement to actuation:
//   kSyncAfterWrite  write() sends the RPDOs, then the SYNC; synchronous RPDOs (transmission
//                    type 1) are applied at that SYNC and the TPDOs sampled at it are what the
//                    NEXT read() finds: ONE WHOLE PERIOD from sample to torque (the sampled-data
//                    limit of the observer halves: dt lambda_max(Y M^-1) < 1). Works with every
//                    CiA 402 drive in CST; the cycle never waits.
//   kSyncBeforeRead  read() sends the SYNC and waits (bounded by tpdo_wait_us) for the TPDOs
//                    sampled at it; write() sends event-driven RPDOs (transmission type 255:
//                    applied on reception). From sample to torque: the TPDO frames + the
//                    control step + the RPDO frames, a fraction of the period: the loop is the
//                    simulation's zero-order hold and dt lambda_max < 2 holds again. Needs drives
//                    that accept RPDO type 255 in CST (most do; some apply the target only at
//                    SYNC: then use kSyncAfterWrite). The bus-load check also requires SYNC +
//                    all TPDOs + one acyclic frame to fit in tpdo_wait_us.
enum class CanCycle : std::uint8_t { kSyncAfterWrite = 0, kSyncBeforeRead = 1 };

constexpr const char* to_string(CanCycle c) { return c == CanCycle::kSyncBeforeRead ? "sync_before_read" : "sync_after_write"; }

struct CanTimingConfig {
  std::uint32_t period_us = 1000;            // control period = SYNC period
  CanCycle cycle = CanCycle::kSyncAfterWrite;
  std::uint32_t tpdo_wait_us = 400;          // kSyncBeforeRead: read() waits at most this for the TPDOs
  std::uint32_t boot_timeout_us = 2000000;   // reset communication -> boot-up of every drive
  std::uint32_t sdo_timeout_us = 100000;     // one SDO request -> reply
  std::uint32_t enable_timeout_us = 500000;  // shutdown -> operation enabled, all drives
  std::uint32_t fault_reset_timeout_us = 200000;
  std::uint32_t max_missed_cycles = 3;       // cycles without a TPDO set before the drive is lost
  std::uint32_t max_tx_failure_cycles = 2;   // consecutive cycles whose frames did not all go out
  std::uint16_t heartbeat_producer_ms = 100;  // 0x1017 written to every drive
  std::uint32_t heartbeat_timeout_us = 350000;  // heartbeat consumer: > 3 producer periods
};

// Rates of the acyclic traffic the bus-load budget reserves room for (worst case per drive).
struct CanTrafficAllowance {
  double emcy_per_s_per_drive = 10.0;
};

// What an error-passive report (a controller's error counter >= 128, SocketCAN error frame
// CAN_ERR_CRTL_{RX,TX}_PASSIVE) does. The node still sends and receives, but a passive error
// flag cannot destroy a frame and it waits 8 bit times after each of its transmissions, so the
// bus is degrading. kFault (the default): latched like bus-off (quick stop). kWarn: counted
// (CanCounters::error_passive) and the cycle goes on; bus-off, and the TPDO timeout if frames
// stop arriving, still fault.
enum class ErrorPassivePolicy : std::uint8_t { kFault = 0, kWarn = 1 };

struct CanMasterConfig {
  int interface_count = 1;
  CanInterfaceConfig interfaces[kMaxInterfaces] = {};
  int drive_count = 0;
  CanDriveConfig drives[kMaxDrives] = {};
  PdoSet pdos = classic_pdo_set();
  CanTimingConfig timing{};
  CanTrafficAllowance allowance{};
  double max_bus_load = 1.0;   // configure() refuses a worst-case cycle above this fraction of the period
  bool reset_communication = true;  // NMT reset communication at configure() (else: expect pre-operational)
  ErrorPassivePolicy on_error_passive = ErrorPassivePolicy::kFault;
  // 0x605A written to every drive at configure(). 0 (the default): the quick stop is a stop
  // category 0 (cia402.hpp), and disable() sends it; 1..8: the drive's own ramp, so disable()
  // sends shutdown instead (torque off at once) and the quick stop is kept for a latched fault.
  std::int16_t quick_stop_option_code = cia402::kQuickStopDisableDrive;
  // The sample counter before the first sample (JointState::sample_counter counts from here,
  // modulo 2^32: the loop compares it for equality only). Tests start it just before its wrap.
  std::uint32_t first_sample_counter = 0;
};

// ---- validation -----------------------------------------------------------------------------------
// What a check of the description found; the detail names the field and the value, e.g.
// "drives[2].gear_ratio: must be finite and non-zero".
enum class CanConfigCode : std::uint8_t {
  kNone = 0,
  kInvalidField,   // a field out of range or inconsistent with another
  kBusLoad,        // the worst-case cycle does not fit the bus (bus_load.hpp)
  kSyntax,         // the JSON text: a parse error, an unknown key, a wrong type
  kCannotOpen,     // the file could not be read
  kCount,
};

constexpr const char* to_string(CanConfigCode c) {
  switch (c) {
    case CanConfigCode::kNone: return "ok";
    case CanConfigCode::kInvalidField: return "invalid field";
    case CanConfigCode::kBusLoad: return "the cycle does not fit the bus";
    case CanConfigCode::kSyntax: return "syntax";
    case CanConfigCode::kCannotOpen: return "cannot open";
    case CanConfigCode::kCount: break;
  }
  return "unknown";
}

using ConfigError = Error<CanConfigCode>;

namespace detail {
__attribute__((format(printf, 1, 2))) inline ConfigError config_error(const char* fmt, ...) {
  char text[ErrorDetail::capacity() + 2] = {};
  va_list args;
  va_start(args, fmt);
  std::vsnprintf(text, sizeof text, fmt, args);
  va_end(args);
  return ConfigError::make(CanConfigCode::kInvalidField, text);
}
inline bool positive_finite(double v) { return std::isfinite(v) && v > 0.0; }
}  // namespace detail

// What the cycle needs to find in the mapping: where each object sits.
struct ResolvedPdos {
  int rpdo = -1, cw_offset = -1, torque_offset = -1;  // RPDO number (0..3) and byte offsets
  int status_pdo = -1, status_offset = -1;
  int position_pdo = -1, position_offset = -1;
  int velocity_pdo = -1, velocity_offset = -1;
  int tpdo_bytes[kMaxPdos] = {};
  int rpdo_bytes[kMaxPdos] = {};
};

inline ConfigError resolve_pdos(const PdoSet& s, bool fd, ResolvedPdos& out) {
  using detail::config_error;
  out = ResolvedPdos{};
  int cw_pdo = -1, torque_pdo = -1;
  const int max_bytes = fd ? kFdMaxLen : kClassicMaxLen;
  if (s.rpdo_count < 1 || s.rpdo_count > kMaxPdos) return config_error("pdo.rpdo: 1..4 RPDOs (got %d)", s.rpdo_count);
  if (s.tpdo_count < 1 || s.tpdo_count > kMaxPdos) return config_error("pdo.tpdo: 1..4 TPDOs (got %d)", s.tpdo_count);
  for (int dir = 0; dir < 2; ++dir) {
    const bool rx = dir == 0;
    const int n = rx ? s.rpdo_count : s.tpdo_count;
    for (int p = 0; p < n; ++p) {
      const PdoMap& m = rx ? s.rpdo[p] : s.tpdo[p];
      const char* what = rx ? "rpdo" : "tpdo";
      if (m.count < 1 || m.count > kMaxPdoEntries) return config_error("pdo.%s[%d]: 1..8 mapped objects (got %d)", what, p, m.count);
      int offset_bits = 0;
      for (int e = 0; e < m.count; ++e) {
        const PdoEntry& en = m.entries[e];
        if (en.bits != 8 && en.bits != 16 && en.bits != 32)
          return config_error("pdo.%s[%d][%d].bits: 8, 16 or 32 (got %d)", what, p, e, en.bits);
        const int off = offset_bits / 8;
        offset_bits += en.bits;
        auto place = [&](int& pdo, int& offset, int need_bits, const char* name) -> ConfigError {
          if (en.bits != need_bits) return config_error("pdo.%s[%d][%d]: %s must be %d bits", what, p, e, name, need_bits);
          if (pdo >= 0) return config_error("pdo.%s[%d][%d]: %s mapped twice", what, p, e, name);
          pdo = p;
          offset = off;
          return ConfigError{};
        };
        ConfigError r;
        if (rx && en.index == cia402::kControlword) r = place(cw_pdo, out.cw_offset, 16, "controlword 0x6040");
        if (rx && en.index == cia402::kTargetTorque) r = place(torque_pdo, out.torque_offset, 16, "target torque 0x6071");
        if (!rx && en.index == cia402::kStatusword) r = place(out.status_pdo, out.status_offset, 16, "statusword 0x6041");
        if (!rx && en.index == cia402::kPositionActual) r = place(out.position_pdo, out.position_offset, 32, "position actual 0x6064");
        if (!rx && en.index == cia402::kVelocityActual) r = place(out.velocity_pdo, out.velocity_offset, 32, "velocity actual 0x606C");
        if (!r.ok()) return r;
      }
      const int bytes = offset_bits / 8;
      if (bytes > max_bytes)
        return config_error("pdo.%s[%d]: %d bytes do not fit a %s frame (max %d)", what, p, bytes, fd ? "CAN FD" : "classic CAN", max_bytes);
      (rx ? out.rpdo_bytes : out.tpdo_bytes)[p] = bytes;
    }
  }
  if (out.cw_offset < 0) return config_error("pdo.rpdo: controlword 0x6040 is not mapped");
  if (out.torque_offset < 0) return config_error("pdo.rpdo: target torque 0x6071 is not mapped");
  if (cw_pdo != torque_pdo) return config_error("pdo.rpdo: controlword and target torque must share one RPDO");
  out.rpdo = cw_pdo;
  if (out.status_pdo < 0) return config_error("pdo.tpdo: statusword 0x6041 is not mapped");
  if (out.position_pdo < 0) return config_error("pdo.tpdo: position actual 0x6064 is not mapped");
  if (out.velocity_pdo < 0) return config_error("pdo.tpdo: velocity actual 0x606C is not mapped");
  return ConfigError{};
}

// Structural checks of the whole description for a backend with `dof` joints.
inline ConfigError validate(const CanMasterConfig& c, int dof) {
  using detail::config_error;
  using detail::positive_finite;
  if (c.interface_count < 1 || c.interface_count > kMaxInterfaces)
    return config_error("interfaces: 1..%d interfaces (got %d)", kMaxInterfaces, c.interface_count);
  for (int i = 0; i < c.interface_count; ++i) {
    const CanInterfaceConfig& f = c.interfaces[i];
    if (f.name[0] == '\0') return config_error("interfaces[%d].name: empty", i);
    if (f.bitrate < 10000 || f.bitrate > 1000000) return config_error("interfaces[%d].bitrate: 10 kbit/s .. 1 Mbit/s (got %u)", i, f.bitrate);
    if (f.data_bitrate != 0 && !f.fd) return config_error("interfaces[%d].data_bitrate: needs fd = true", i);
    if (f.fd && f.data_bitrate != 0 && (f.data_bitrate < f.bitrate || f.data_bitrate > 12000000))
      return config_error("interfaces[%d].data_bitrate: bitrate .. 12 Mbit/s (got %u)", i, f.data_bitrate);
  }
  if (c.drive_count != dof) return config_error("drives: the backend has %d joints, the file describes %d drives", dof, c.drive_count);
  std::uint32_t joints_seen = 0;
  for (int d = 0; d < c.drive_count; ++d) {
    const CanDriveConfig& v = c.drives[d];
    if (!canopen::is_valid_node_id(v.node_id)) return config_error("drives[%d].node_id: 1..127 (got %d)", d, v.node_id);
    if (v.interface >= c.interface_count) return config_error("drives[%d].interface: no interface %d", d, v.interface);
    if (v.joint >= dof) return config_error("drives[%d].joint: 0..%d (got %d)", d, dof - 1, v.joint);
    if (joints_seen & (1u << v.joint)) return config_error("drives[%d].joint: joint %d has two drives", d, v.joint);
    joints_seen |= 1u << v.joint;
    for (int o = 0; o < d; ++o)
      if (c.drives[o].interface == v.interface && c.drives[o].node_id == v.node_id)
        return config_error("drives[%d].node_id: node %d already used on interface %d by drives[%d]", d, v.node_id, v.interface, o);
    if (!positive_finite(v.encoder_increments_per_rev)) return config_error("drives[%d].encoder_increments_per_rev: must be finite and > 0", d);
    if (!std::isfinite(v.gear_ratio) || v.gear_ratio == 0.0) return config_error("drives[%d].gear_ratio: must be finite and non-zero", d);
    if (v.type == DriveJointType::kPrismatic && !positive_finite(v.lead_m_per_rev))
      return config_error("drives[%d].lead_m_per_rev: a prismatic joint needs a lead > 0", d);
    if (v.rated_torque_mnm == 0) return config_error("drives[%d].rated_torque_mnm: must be > 0", d);
    if (v.direction != 1 && v.direction != -1) return config_error("drives[%d].direction: +1 or -1 (got %d)", d, v.direction);
    if (!std::isfinite(v.offset)) return config_error("drives[%d].offset: must be finite", d);
    if (!(v.torque_limit >= 0.0) || !std::isfinite(v.torque_limit)) return config_error("drives[%d].torque_limit: must be finite and >= 0", d);
    if (!(v.position_min < v.position_max)) return config_error("drives[%d].position_min/max: min must be < max", d);
  }
  const CanTimingConfig& t = c.timing;
  if (t.period_us < 100 || t.period_us > 100000) return config_error("timing.period_us: 100 .. 100000 (got %u)", t.period_us);
  if (t.max_missed_cycles < 1) return config_error("timing.max_missed_cycles: must be >= 1");
  // The wait is taken from the period: what is left is the control step and the RPDOs.
  if (t.cycle == CanCycle::kSyncBeforeRead && (t.tpdo_wait_us == 0 || t.tpdo_wait_us >= t.period_us))
    return config_error("timing.tpdo_wait_us: with cycle sync_before_read it must be > 0 and below the period (%u us), got %u",
                        t.period_us, t.tpdo_wait_us);
  if (t.max_tx_failure_cycles < 1) return config_error("timing.max_tx_failure_cycles: must be >= 1");
  if (t.sdo_timeout_us == 0 || t.boot_timeout_us == 0 || t.enable_timeout_us == 0 || t.fault_reset_timeout_us == 0)
    return config_error("timing: timeouts must be > 0");
  if (t.heartbeat_producer_ms != 0 && t.heartbeat_timeout_us <= 1000u * t.heartbeat_producer_ms)
    return config_error("timing.heartbeat_timeout_us: must exceed the producer time (%u ms)", t.heartbeat_producer_ms);
  if (!(c.max_bus_load > 0.0 && c.max_bus_load <= 1.0)) return config_error("max_bus_load: (0, 1] (got %g)", c.max_bus_load);
  if (!(c.allowance.emcy_per_s_per_drive >= 0.0)) return config_error("allowance.emcy_per_s_per_drive: must be >= 0");
  if (c.quick_stop_option_code < 0 || c.quick_stop_option_code > 8)
    return config_error("quick_stop_option_code: 0..8, the CiA 402 codes (got %d)", c.quick_stop_option_code);
  for (int i = 0; i < c.interface_count; ++i) {
    ResolvedPdos r;
    const ConfigError e = resolve_pdos(c.pdos, c.interfaces[i].fd, r);
    if (!e.ok()) return e;
    if (!c.pdos.shared_rpdo) continue;
    if (c.pdos.rpdo_count != 1) return config_error("pdo.shared_rpdo: needs exactly one RPDO per drive (got %d)", c.pdos.rpdo_count);
    int slots = 0;
    for (int d = 0; d < c.drive_count; ++d) slots += c.drives[d].interface == i ? 1 : 0;
    const int bytes = slots * c.pdos.rpdo[0].bytes();
    const int max_bytes = c.interfaces[i].fd ? kFdMaxLen : kClassicMaxLen;
    if (bytes > max_bytes)
      return config_error("pdo.shared_rpdo: interfaces[%d] has %d drives x %d bytes = %d bytes, more than one %s frame (%d)", i, slots,
                          c.pdos.rpdo[0].bytes(), bytes, c.interfaces[i].fd ? "CAN FD" : "classic", max_bytes);
    PdoMap m;
    if (slots > 0 && !shared_rpdo_mapping(c.pdos.rpdo[0], slots - 1, m))
      return config_error("pdo.shared_rpdo: interfaces[%d]: the last of %d drives needs more than 8 mapping entries", i, slots);
  }
  return ConfigError{};
}

}  // namespace nldo::hal::can
