// The member definitions of DriveEmulator (drive_emulator.hpp, which documents the behaviour).
// Included by the source files that instantiate it: can_emulator/drive_emulator_*.cpp for the
// library's instances, or one source file of a program that needs another instance.
#pragma once

#include <cstdint>
#include <cstring>

#include "nldo_sim/can/drive_emulator.hpp"

namespace nldo::sim::can {

template <int N, class Transport, int MaxBuses>
Error<EmulatorError> DriveEmulator<N, Transport, MaxBuses>::configure(const Config& config, Transport* const* buses, int n_buses) {
  using Result = Error<EmulatorError>;
  if (n_buses < 1 || n_buses > MaxBuses) return Result::make(EmulatorError::kBadBusCount, to_string(EmulatorError::kBadBusCount));
  for (int b = 0; b < n_buses; ++b) {
    if (buses[b] == nullptr || (config.fd && !buses[b]->fd_enabled())) {
      const EmulatorError code = buses[b] == nullptr ? EmulatorError::kBadBusCount : EmulatorError::kNoFdOnBus;
      Result r = Result::make(code, "buses[");
      r.detail.append_int(b).append("]: ").append(to_string(code));
      return r;
    }
  }
  for (int i = 0; i < N; ++i) {
    DriveConfigError e = validate(config.drive[i], n_buses);
    for (int j = 0; j < i && e == DriveConfigError::kNone; ++j)
      if (config.drive[j].node_id == config.drive[i].node_id && config.drive[j].bus == config.drive[i].bus)
        e = DriveConfigError::kDuplicateNodeId;
    if (e != DriveConfigError::kNone) {
      Result r = Result::make(EmulatorError::kBadDrive, "drives[");
      r.detail.append_int(i).append("]: ").append(to_string(e));
      return r;
    }
  }
  config_ = config;
  n_buses_ = n_buses;
  for (int b = 0; b < n_buses; ++b) {
    bus_[b] = buses[b];
    bus_counters_[b] = BusCounters{};
    outbox_n_[b] = 0;
    sync_count_[b] = 0;
  }
  n_late_ = 0;
  periods_ = 0;
  for (int i = 0; i < N; ++i) {
    Drive& d = drive_[i];
    d = Drive{};
    d.cfg = config.drive[i];
    d.scale = DriveScaling(d.cfg);
    reset_application(d);
    reset_communication(d);
    sample(d);
  }
  configured_ = true;
  return Result::success();
}

template <int N, class Transport, int MaxBuses>
void DriveEmulator<N, Transport, MaxBuses>::power_on() noexcept {
  for (int i = 0; i < N; ++i) boot(drive_[i]);
}

template <int N, class Transport, int MaxBuses>
int DriveEmulator<N, Transport, MaxBuses>::poll(std::uint64_t now_us) noexcept {
  return poll(now_us, [](DriveEmulator&) {});
}

template <int N, class Transport, int MaxBuses>
void DriveEmulator<N, Transport, MaxBuses>::emcy(int i, std::uint16_t code) noexcept {
  drive_[i].warning = true;
  send_emcy(drive_[i], code);
}

template <int N, class Transport, int MaxBuses>
void DriveEmulator<N, Transport, MaxBuses>::fault(int i, std::uint16_t code, std::uint32_t persist_syncs) noexcept {
  Drive& d = drive_[i];
  d.cause_syncs = persist_syncs;
  d.power.raise_fault(persist_syncs != 0);
  d.error_register = static_cast<std::uint8_t>(d.error_register | 0x01u);
  update_applied(d);
  send_emcy(d, code);
}

template <int N, class Transport, int MaxBuses>
void DriveEmulator<N, Transport, MaxBuses>::stop_heartbeat(int i, std::uint32_t ms) noexcept {
  drive_[i].heartbeat_stopped_until_us =
      ms == kForever ? ~std::uint64_t{0} : now_us_ + static_cast<std::uint64_t>(ms) * 1000u;
}

template <int N, class Transport, int MaxBuses>
void DriveEmulator<N, Transport, MaxBuses>::garbage(int i) noexcept {
  Drive& d = drive_[i];
  CanFrame f;
  const Pdo& p = d.tpdo[0];
  f.id = p.valid() ? p.id() : hal::can::canopen::kCobTpdoBase[0] + d.cfg.node_id;
  f.len = static_cast<std::uint8_t>(p.length_bytes() > 0 ? p.length_bytes() - 1 : 1);
  enqueue(d.cfg.bus, f);
  CanFrame u;
  u.id = 0x100u + d.cfg.node_id;  // between TIME (0x100) and TPDO1 (0x181): unused by CiA 301
  u.len = 8;
  for (int k = 0; k < 8; ++k) u.data[k] = static_cast<std::uint8_t>(0xA0 + k);
  enqueue(d.cfg.bus, u);
}

template <int N, class Transport, int MaxBuses>
void DriveEmulator<N, Transport, MaxBuses>::reset_application(Drive& d) noexcept {
  d.power = PowerStateMachine{};
  d.controlword = 0;
  d.mode = 0;
  d.target = 0;
  d.max_torque = d.cfg.max_torque_permille;
  d.torque_actual = 0;
  d.applied_joint = 0.0;
  d.limited = false;
  d.warning = false;
  d.error_register = 0;
  d.cause_syncs = 0;
}

template <int N, class Transport, int MaxBuses>
void DriveEmulator<N, Transport, MaxBuses>::reset_communication(Drive& d) noexcept {
  namespace co = hal::can::canopen;
  namespace c4 = hal::can::cia402;
  const std::uint32_t id = d.cfg.node_id;
  for (int n = 0; n < kPdoCount; ++n) {
    d.rpdo[n] = Pdo{};
    d.rpdo[n].cob_id = co::kCobRpdoBase[n] + id + (n == 0 ? 0u : co::kPdoCobIdInvalid);
    d.tpdo[n] = Pdo{};
    d.tpdo[n].cob_id = co::kCobTpdoBase[n] + id + (n <= 1 ? 0u : co::kPdoCobIdInvalid);
    d.rpdo_pending[n] = false;
  }
  d.rpdo[0].count = 2;
  d.rpdo[0].map[0] = co::mapping_entry(c4::kControlword, 0, 16);
  d.rpdo[0].map[1] = co::mapping_entry(c4::kTargetTorque, 0, 16);
  d.tpdo[0].count = 2;
  d.tpdo[0].map[0] = co::mapping_entry(c4::kStatusword, 0, 16);
  d.tpdo[0].map[1] = co::mapping_entry(c4::kPositionActual, 0, 32);
  d.tpdo[1].count = 2;
  d.tpdo[1].map[0] = co::mapping_entry(c4::kVelocityActual, 0, 32);
  d.tpdo[1].map[1] = co::mapping_entry(c4::kTorqueActual, 0, 16);
  d.sync_cob = co::kCobSync;
  d.heartbeat_ms = 0;
}

template <int N, class Transport, int MaxBuses>
void DriveEmulator<N, Transport, MaxBuses>::boot(Drive& d) noexcept {
  if (!d.powered) d.power.power_on();
  d.powered = true;
  d.nmt = NmtState::kPreOperational;
  d.last_heartbeat_us = now_us_;
  CanFrame f;
  f.id = hal::can::canopen::kCobHeartbeatBase + d.cfg.node_id;
  f.len = 1;
  f.data[0] = static_cast<std::uint8_t>(NmtState::kBootUp);
  enqueue(d.cfg.bus, f);
}

template <int N, class Transport, int MaxBuses>
typename DriveEmulator<N, Transport, MaxBuses>::Received DriveEmulator<N, Transport, MaxBuses>::handle(int b, const CanFrame& f) noexcept {
  namespace co = hal::can::canopen;
  BusCounters& bc = bus_counters_[b];
  ++bc.rx_frames;
  if (f.flags & hal::can::kFrameError) {
    ++bc.rx_error_frames;
    return Received::kOther;
  }
  if (!hal::can::is_well_formed(f) || (f.flags & (hal::can::kFrameExtended | hal::can::kFrameRtr))) {
    ++bc.rx_malformed;
    return Received::kOther;
  }
  if (f.id == co::kCobNmt) {
    if (f.len != 2) {
      ++bc.rx_malformed;
      return Received::kOther;
    }
    bool any = false;
    for (int i = 0; i < N; ++i) {
      Drive& d = drive_[i];
      if (d.cfg.bus != b || !d.powered || (f.data[1] != 0 && f.data[1] != d.cfg.node_id)) continue;
      any = true;
      nmt(d, f.data[0]);
    }
    if (!any) ++bc.rx_ignored;
    return Received::kOther;
  }
  bool is_sync = false;
  for (int i = 0; i < N && !is_sync; ++i)
    is_sync = drive_[i].cfg.bus == b && drive_[i].sync_cob == f.id;
  if (is_sync) {
    if (f.len > 1) {
      ++bc.rx_malformed;
      return Received::kOther;
    }
    ++bc.syncs;
    if (++sync_count_[b] <= periods_) return Received::kSync;
    periods_ = sync_count_[b];
    return Received::kSyncNewPeriod;
  }
  for (int i = 0; i < N; ++i) {
    Drive& d = drive_[i];
    if (d.cfg.bus != b || !d.powered) continue;
    if (f.id == co::kCobSdoRxBase + d.cfg.node_id) {
      sdo(d, f);
      return Received::kOther;
    }
    for (int n = 0; n < kPdoCount; ++n) {
      if (d.rpdo[n].valid() && d.rpdo[n].id() == f.id) {
        rpdo(d, n, f);
        return Received::kOther;
      }
    }
  }
  ++bc.rx_ignored;
  return Received::kOther;
}

template <int N, class Transport, int MaxBuses>
void DriveEmulator<N, Transport, MaxBuses>::nmt(Drive& d, std::uint8_t command) noexcept {
  namespace co = hal::can::canopen;
  ++d.counters.nmt_commands;
  switch (static_cast<co::NmtCommand>(command)) {
    case co::NmtCommand::kStart: d.nmt = NmtState::kOperational; break;
    case co::NmtCommand::kStop: d.nmt = NmtState::kStopped; break;
    case co::NmtCommand::kEnterPreOperational: d.nmt = NmtState::kPreOperational; break;
    case co::NmtCommand::kResetNode:
      reset_application(d);
      reset_communication(d);
      d.powered = false;
      boot(d);
      break;
    case co::NmtCommand::kResetCommunication:
      reset_communication(d);
      boot(d);
      break;
    default: ++bus_counters_[d.cfg.bus].rx_malformed; break;
  }
}

template <int N, class Transport, int MaxBuses>
void DriveEmulator<N, Transport, MaxBuses>::sync_drives(int b) noexcept {
  for (int i = 0; i < N; ++i) {
    Drive& d = drive_[i];
    if (d.cfg.bus != b || !d.powered) continue;
    ++d.counters.syncs;
    if (d.cause_syncs != 0 && d.cause_syncs != kForever && --d.cause_syncs == 0) d.power.clear_cause();
    for (int n = 0; n < kPdoCount; ++n) {
      if (d.rpdo_pending[n]) {
        unpack(d, d.rpdo[n], d.rpdo_latched[n]);
        d.rpdo_pending[n] = false;
      }
    }
    update_applied(d);
    if (d.limited) ++d.counters.torque_limited_syncs;
    if (d.nmt == NmtState::kOperational) send_tpdos(d);
    d.power.complete_fault_reaction();
    if (d.silence_syncs != 0 && d.silence_syncs != kForever) --d.silence_syncs;
    if (d.late_syncs != 0 && d.late_syncs != kForever) --d.late_syncs;
  }
}

template <int N, class Transport, int MaxBuses>
void DriveEmulator<N, Transport, MaxBuses>::rpdo(Drive& d, int n, const CanFrame& f) noexcept {
  if (d.nmt != NmtState::kOperational) {
    ++d.counters.rpdos_not_operational;
    return;
  }
  const Pdo& p = d.rpdo[n];
  if (f.len < p.length_bytes()) {
    ++d.counters.rpdos_malformed;
    send_emcy(d, emcy::kPdoLength);
    return;
  }
  ++d.counters.rpdos_received;
  if (is_synchronous(p.transmission)) {
    std::memcpy(d.rpdo_latched[n], f.data, hal::can::kFdMaxLen);
    d.rpdo_pending[n] = true;  // the latest before the SYNC wins
  } else {
    unpack(d, p, f.data);
    update_applied(d);
  }
}

template <int N, class Transport, int MaxBuses>
void DriveEmulator<N, Transport, MaxBuses>::update_applied(Drive& d) noexcept {
  int permille = 0;
  d.limited = false;
  if (d.power.torque_enabled() && d.mode == hal::can::cia402::kModeCyclicSynchronousTorque) {
    const int limit = d.max_torque;
    permille = d.target;
    if (permille > limit) permille = limit;
    if (permille < -limit) permille = -limit;
    d.limited = permille != d.target;
  }
  d.torque_actual = static_cast<std::int16_t>(permille);
  d.applied_joint = d.scale.joint_torque(permille);
}

template <int N, class Transport, int MaxBuses>
void DriveEmulator<N, Transport, MaxBuses>::sample(Drive& d) noexcept {
  std::int32_t p = 0, v = 0;
  if (d.scale.position_counts(d.q, p) && d.scale.velocity_counts(d.qd, v)) {
    d.position_counts = p;
    d.velocity_counts = v;
  } else {
    ++d.counters.position_overflows;
  }
}

template <int N, class Transport, int MaxBuses>
void DriveEmulator<N, Transport, MaxBuses>::send_tpdos(Drive& d) noexcept {
  for (int n = 0; n < kPdoCount; ++n) {
    Pdo& p = d.tpdo[n];
    if (!p.valid() || p.count == 0) continue;
    const std::uint32_t every = p.transmission == 0 ? 1u : p.transmission;
    if (++p.sync_counter < every) continue;
    p.sync_counter = 0;
    if (d.silence_syncs != 0) {
      ++d.counters.tpdos_suppressed;
      continue;
    }
    CanFrame f;
    f.id = p.id();
    pack(d, p, f.data);
    f.len = static_cast<std::uint8_t>(p.length_bytes());
    if (config_.fd) {
      f.flags = hal::can::kFrameFd | hal::can::kFrameBrs;
      f.len = hal::can::fd_padded_length(f.len);
    }
    ++d.counters.tpdos_sent;
    if (d.late_syncs != 0) {
      ++d.counters.tpdos_delayed;
      if (n_late_ == kLateCapacity) {
        ++bus_counters_[d.cfg.bus].tx_dropped;
      } else {
        late_[n_late_++] = LateFrame{f, d.cfg.bus, now_us_ + d.late_delay_us};
      }
    } else {
      enqueue(d.cfg.bus, f);
    }
  }
}

template <int N, class Transport, int MaxBuses>
void DriveEmulator<N, Transport, MaxBuses>::send_emcy(Drive& d, std::uint16_t code) noexcept {
  CanFrame f;
  f.id = hal::can::canopen::kCobEmcyBase + d.cfg.node_id;
  f.len = 8;
  hal::can::put_u16(f.data, code);
  f.data[2] = d.error_register;
  ++d.counters.emcy_sent;
  enqueue(d.cfg.bus, f);
}

template <int N, class Transport, int MaxBuses>
void DriveEmulator<N, Transport, MaxBuses>::heartbeats() noexcept {
  for (int i = 0; i < N; ++i) {
    Drive& d = drive_[i];
    if (!d.powered || d.heartbeat_ms == 0) continue;
    const std::uint64_t period = static_cast<std::uint64_t>(d.heartbeat_ms) * 1000u;
    if (now_us_ < d.last_heartbeat_us + period) continue;
    // Keep the producer's schedule (beat k due at start + k*period, sent at the first poll
    // after it) so that poll granularity does not stretch the period. After a gap of a whole
    // period or more (the process was not scheduled) there is no burst: one beat now, the
    // schedule restarts from here, and the beats that were due in the gap are counted.
    const std::uint64_t late_us = now_us_ - (d.last_heartbeat_us + period);
    if (late_us >= period) {
      d.counters.heartbeats_missed += static_cast<std::uint32_t>(late_us / period);
      d.last_heartbeat_us = now_us_;
    } else {
      d.last_heartbeat_us += period;
    }
    if (now_us_ < d.heartbeat_stopped_until_us) continue;
    CanFrame f;
    f.id = hal::can::canopen::kCobHeartbeatBase + d.cfg.node_id;
    f.len = 1;
    f.data[0] = static_cast<std::uint8_t>(d.nmt);
    ++d.counters.heartbeats_sent;
    enqueue(d.cfg.bus, f);
  }
}

template <int N, class Transport, int MaxBuses>
int DriveEmulator<N, Transport, MaxBuses>::object_size(std::uint16_t index, bool& writable) {
  namespace c4 = hal::can::cia402;
  writable = false;
  switch (index) {
    case c4::kControlword: writable = true; return 2;
    case c4::kTargetTorque: writable = true; return 2;
    case c4::kMaxTorque: writable = true; return 2;
    case c4::kQuickStopOptionCode: writable = true; return 2;
    case c4::kModesOfOperation: writable = true; return 1;
    case c4::kStatusword: return 2;
    case c4::kModesOfOperationDisplay: return 1;
    case c4::kPositionActual: return 4;
    case c4::kVelocityActual: return 4;
    case c4::kTorqueActual: return 2;
    case c4::kMotorRatedTorque: return 4;
    default: return 0;
  }
}

template <int N, class Transport, int MaxBuses>
typename DriveEmulator<N, Transport, MaxBuses>::ObjectRead DriveEmulator<N, Transport, MaxBuses>::read_object(const Drive& d, std::uint16_t index, std::uint8_t sub) const {
  namespace co = hal::can::canopen;
  namespace c4 = hal::can::cia402;
  using namespace co::sdo;
  if (index >= 0x1400 && index < 0x1C00 && (index & 0x1FFu) < kPdoCount) {
    const int n = index & 0x3;
    const bool mapping = (index & 0x200u) != 0;
    const Pdo& p = index >= 0x1800 ? d.tpdo[n] : d.rpdo[n];
    if (mapping) {
      if (sub == 0) return {kAbortNone, p.count, 1};
      if (sub > kPdoMaxEntries) return {kAbortNoSubindex};
      return {kAbortNone, p.map[sub - 1], 4};
    }
    if (sub == 0) return {kAbortNone, 2, 1};
    if (sub == 1) return {kAbortNone, p.cob_id, 4};
    if (sub == 2) return {kAbortNone, p.transmission, 1};
    return {kAbortNoSubindex};
  }
  if (index >= 0x1400 && index < 0x1C00) return {kAbortNoObject};
  switch (index) {
    case 0x1000: return sub ? ObjectRead{kAbortNoSubindex} : ObjectRead{kAbortNone, kDeviceTypeServo, 4};
    case 0x1001: return sub ? ObjectRead{kAbortNoSubindex} : ObjectRead{kAbortNone, d.error_register, 1};
    case 0x1005: return sub ? ObjectRead{kAbortNoSubindex} : ObjectRead{kAbortNone, d.sync_cob, 4};
    case co::kProducerHeartbeatTime: return sub ? ObjectRead{kAbortNoSubindex} : ObjectRead{kAbortNone, d.heartbeat_ms, 2};
    default: break;
  }
  if (sub != 0 && object_size_known(index)) return {kAbortNoSubindex};
  switch (index) {
    case c4::kControlword: return {kAbortNone, d.controlword, 2};
    case c4::kStatusword: return {kAbortNone, statusword_of(d), 2};
    case c4::kModesOfOperation:
    case c4::kModesOfOperationDisplay: return {kAbortNone, static_cast<std::uint8_t>(d.mode), 1};
    case c4::kPositionActual: return {kAbortNone, static_cast<std::uint32_t>(d.position_counts), 4};
    case c4::kVelocityActual: return {kAbortNone, static_cast<std::uint32_t>(d.velocity_counts), 4};
    case c4::kTargetTorque: return {kAbortNone, static_cast<std::uint16_t>(d.target), 2};
    case c4::kMaxTorque: return {kAbortNone, d.max_torque, 2};
    case c4::kQuickStopOptionCode:
      return {kAbortNone, static_cast<std::uint16_t>(d.power.quick_stop_option()), 2};
    case c4::kMotorRatedTorque: return {kAbortNone, d.cfg.rated_torque_mnm, 4};
    case c4::kTorqueActual: return {kAbortNone, static_cast<std::uint16_t>(d.torque_actual), 2};
    default: return {kAbortNoObject};
  }
}

template <int N, class Transport, int MaxBuses>
bool DriveEmulator<N, Transport, MaxBuses>::object_size_known(std::uint16_t index) {
  bool w = false;
  return object_size(index, w) != 0;
}

template <int N, class Transport, int MaxBuses>
std::uint32_t DriveEmulator<N, Transport, MaxBuses>::write_object(Drive& d, std::uint16_t index, std::uint8_t sub, const std::uint8_t* data, int size_given) {
  namespace co = hal::can::canopen;
  namespace c4 = hal::can::cia402;
  using namespace co::sdo;
  const ObjectRead current = read_object(d, index, sub);
  if (current.abort != kAbortNone) return current.abort;
  const int size = current.size;
  if (!writable(index, sub)) return kAbortReadOnly;
  if (size_given != 0 && size_given != size) return kAbortLengthMismatch;
  std::uint32_t v = 0;
  for (int k = 0; k < size; ++k) v |= static_cast<std::uint32_t>(data[k]) << (8 * k);

  if (index >= 0x1400 && index < 0x1C00) {
    if (d.nmt == NmtState::kOperational) return kAbortDeviceState;
    const int n = index & 0x3;
    const bool tx = index >= 0x1800;
    Pdo& p = tx ? d.tpdo[n] : d.rpdo[n];
    if ((index & 0x200u) != 0) {  // mapping
      if (p.valid()) return kAbortUnsupportedAccess;
      if (sub == 0) {
        if (v > kPdoMaxEntries) return kAbortValueRange;
        int bits = 0;
        for (std::uint32_t k = 0; k < v; ++k) bits += entry_bits(p.map[k]);
        if (bits > 8 * (config_.fd ? hal::can::kFdMaxLen : hal::can::kClassicMaxLen)) return kAbortPdoLength;
        for (std::uint32_t k = 0; k < v; ++k)
          if (!mappable(p.map[k], tx)) return kAbortCannotMap;
        p.count = static_cast<std::uint8_t>(v);
        return kAbortNone;
      }
      if (p.count != 0) return kAbortUnsupportedAccess;
      if (!mappable(v, tx)) return kAbortCannotMap;
      p.map[sub - 1] = v;
      return kAbortNone;
    }
    if (sub == 1) {
      if ((v & (1u << 29)) != 0 || (v & 0x1FFFF800u) != 0) return kAbortValueRange;  // 11-bit ids only
      const bool becomes_valid = (v & co::kPdoCobIdInvalid) == 0;
      if (p.valid() && becomes_valid && (v & 0x7FFu) != p.id()) return kAbortValueRange;
      p.cob_id = v & (co::kPdoCobIdInvalid | 0x7FFu);
      p.sync_counter = 0;
      if (!tx) d.rpdo_pending[n] = false;
      return kAbortNone;
    }
    const std::uint8_t t = static_cast<std::uint8_t>(v);
    if (tx ? !valid_tpdo_transmission(t) : !valid_rpdo_transmission(t)) return kAbortValueRange;
    p.transmission = t;
    p.sync_counter = 0;
    return kAbortNone;
  }
  switch (index) {
    case 0x1005:
      if ((v & 0x7FFu) == 0 || (v & ~0x7FFu) != 0) return kAbortValueRange;
      d.sync_cob = v;
      return kAbortNone;
    case co::kProducerHeartbeatTime:
      d.heartbeat_ms = static_cast<std::uint16_t>(v);
      d.last_heartbeat_us = now_us_;
      return kAbortNone;
    case c4::kControlword:
      d.controlword = static_cast<std::uint16_t>(v);
      on_controlword(d);
      return kAbortNone;
    case c4::kTargetTorque:
      d.target = static_cast<std::int16_t>(static_cast<std::uint16_t>(v));
      return kAbortNone;
    case c4::kQuickStopOptionCode:
      d.power.set_quick_stop_option(static_cast<std::int16_t>(static_cast<std::uint16_t>(v)));
      return kAbortNone;
    case c4::kMaxTorque:
      if (v > 0x7FFFu) return kAbortValueRange;
      d.max_torque = static_cast<std::uint16_t>(v);
      return kAbortNone;
    case c4::kModesOfOperation: {
      const auto m = static_cast<std::int8_t>(static_cast<std::uint8_t>(v));
      if (m != 0 && m != c4::kModeCyclicSynchronousTorque) return kAbortValueRange;  // CST only
      d.mode = m;
      update_applied(d);
      return kAbortNone;
    }
    default: return kAbortReadOnly;  // not reached: writable() said so
  }
}

template <int N, class Transport, int MaxBuses>
bool DriveEmulator<N, Transport, MaxBuses>::writable(std::uint16_t index, std::uint8_t sub) {
  if (index >= 0x1400 && index < 0x1C00) return (index & 0x200u) != 0 || sub != 0;  // comm. sub 0 is ro
  if (index == 0x1005 || index == hal::can::canopen::kProducerHeartbeatTime) return true;
  bool w = false;
  object_size(index, w);
  return w;
}

template <int N, class Transport, int MaxBuses>
bool DriveEmulator<N, Transport, MaxBuses>::mappable(std::uint32_t entry, bool tx) const {
  bool writable = false;
  const int size = object_size(entry_index(entry), writable);
  if (size == 0 || entry_sub(entry) != 0 || entry_bits(entry) != 8 * size) return false;
  return tx || writable;  // a TPDO may carry any of them, an RPDO only writable ones
}

template <int N, class Transport, int MaxBuses>
void DriveEmulator<N, Transport, MaxBuses>::on_controlword(Drive& d) noexcept {
  const bool was_fault = d.power.state() == DriveState::kFault;
  d.power.on_controlword(d.controlword);
  if (was_fault && d.power.state() != DriveState::kFault) {  // fault reset accepted
    d.error_register = 0;
    d.warning = false;
    send_emcy(d, emcy::kErrorReset);
  }
  update_applied(d);
}

template <int N, class Transport, int MaxBuses>
void DriveEmulator<N, Transport, MaxBuses>::pack(const Drive& d, const Pdo& p, std::uint8_t* out) const {
  int at = 0;
  for (int k = 0; k < p.count; ++k) {
    const ObjectRead o = read_object(d, entry_index(p.map[k]), entry_sub(p.map[k]));
    for (int b = 0; b < o.size && at < hal::can::kFdMaxLen; ++b) out[at++] = static_cast<std::uint8_t>(o.value >> (8 * b));
  }
}

template <int N, class Transport, int MaxBuses>
void DriveEmulator<N, Transport, MaxBuses>::unpack(Drive& d, const Pdo& p, const std::uint8_t* in) {
  int at = 0;
  for (int k = 0; k < p.count; ++k) {
    const int size = entry_bits(p.map[k]) / 8;
    if (at + size > hal::can::kFdMaxLen) return;
    write_object(d, entry_index(p.map[k]), entry_sub(p.map[k]), in + at, size);
    at += size;
  }
}

template <int N, class Transport, int MaxBuses>
void DriveEmulator<N, Transport, MaxBuses>::sdo(Drive& d, const CanFrame& f) noexcept {
  namespace co = hal::can::canopen;
  using namespace co::sdo;
  if (d.nmt == NmtState::kStopped || f.len != 8) {
    ++d.counters.sdo_ignored;
    return;
  }
  ++d.counters.sdo_requests;
  const std::uint8_t cmd = f.data[0];
  const std::uint16_t index = hal::can::get_u16(f.data + 1);
  const std::uint8_t sub = f.data[3];
  CanFrame r;
  r.id = co::kCobSdoTxBase + d.cfg.node_id;
  r.len = 8;
  hal::can::put_u16(r.data + 1, index);
  r.data[3] = sub;
  std::uint32_t abort = kAbortNone;
  const std::uint8_t ccs = static_cast<std::uint8_t>(cmd & 0xE0u);
  if (ccs == kCcsDownloadInitiate) {
    if ((cmd & kExpedited) == 0) {
      abort = kAbortUnsupportedAccess;  // segmented download: no object here needs it
    } else {
      const int size = (cmd & kSizeIndicated) ? expedited_size(cmd) : 0;
      abort = write_object(d, index, sub, f.data + 4, size);
      if (abort == kAbortNone) r.data[0] = kScsDownloadInitiate;
    }
  } else if (ccs == kCcsUploadInitiate) {
    const ObjectRead o = read_object(d, index, sub);
    abort = o.abort;
    if (abort == kAbortNone) {
      r.data[0] = static_cast<std::uint8_t>(kScsUploadInitiate | kExpedited | kSizeIndicated | expedited_size_bits(o.size));
      hal::can::put_u32(r.data + 4, o.value);
    }
  } else if (ccs == kCsAbort) {
    return;  // the client gave up: nothing to answer
  } else {
    abort = kAbortCommandSpecifier;
  }
  if (abort != kAbortNone) {
    ++d.counters.sdo_aborts;
    r.data[0] = kCsAbort;
    hal::can::put_u32(r.data + 4, abort);
  }
  enqueue(d.cfg.bus, r);
}

template <int N, class Transport, int MaxBuses>
void DriveEmulator<N, Transport, MaxBuses>::enqueue(int b, const CanFrame& f) noexcept {
  if (outbox_n_[b] == kOutboxCapacity) {
    ++bus_counters_[b].tx_dropped;
    return;
  }
  outbox_[b][outbox_n_[b]++] = f;
}

template <int N, class Transport, int MaxBuses>
void DriveEmulator<N, Transport, MaxBuses>::release_late() noexcept {
  int kept = 0;
  for (int k = 0; k < n_late_; ++k) {
    if (late_[k].due_us <= now_us_) enqueue(late_[k].bus, late_[k].frame);
    else late_[kept++] = late_[k];
  }
  n_late_ = kept;
}

template <int N, class Transport, int MaxBuses>
void DriveEmulator<N, Transport, MaxBuses>::flush() noexcept {
  for (int b = 0; b < n_buses_; ++b) {
    if (outbox_n_[b] == 0) continue;
    const hal::can::CanIoResult r = bus_[b]->send(outbox_[b], outbox_n_[b]);
    const int sent = r.frames < 0 ? 0 : r.frames;
    bus_counters_[b].tx_frames += static_cast<std::uint32_t>(sent);
    const int left = outbox_n_[b] - sent;
    if (left > 0 && (r.status == hal::can::CanIoStatus::kWouldBlock || r.status == hal::can::CanIoStatus::kNoBuffers)) {
      ++bus_counters_[b].tx_retries;  // keep them, in order, for the next poll
      std::memmove(outbox_[b], outbox_[b] + sent, static_cast<std::size_t>(left) * sizeof(CanFrame));
      outbox_n_[b] = left;
    } else {
      if (left > 0) bus_counters_[b].tx_dropped += static_cast<std::uint32_t>(left);
      outbox_n_[b] = 0;
    }
  }
}

}  // namespace nldo::sim::can
