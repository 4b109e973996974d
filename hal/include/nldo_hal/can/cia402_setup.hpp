// The CiA 402 master's start-up (CanBackend::configure()): blocking, bounded by the configured
// timeouts, run before the cycle. In order:
//   1. the description is checked: validate(), one transport per interface, FD where
//      configured, the worst-case bus load of a cycle (bus_load.hpp);
//   2. NMT reset communication to every drive and the wait for every boot-up heartbeat
//      (reset_communication; else the drives are expected pre-operational);
//   3. per drive, by SDO while pre-operational: 0x6076 (motor rated torque) read and compared
//      with the configuration, 0x6060 = 10 (cyclic synchronous torque), 0x605A (quick stop
//      option code, config.quick_stop_option_code), the PDO mapping and
//      communication parameters (transmission type 1 = every SYNC, 255 = event-driven for the
//      RPDOs with sync_before_read; unused PDOs disabled), 0x1017 heartbeat producer time;
//   4. NMT start and the first cycle's frames (zero torque, shutdown) so read() has data.
// Each failure is an nldo::Error<HalStatus> whose detail names the drive, node, object and SDO
// abort code. The CANopen rules it follows (a PDO mapping changes only while the PDO is
// invalid; a client aborts a timed-out transfer) are summarised in docs/can.md.
#pragma once

#include <cstdint>

#include "nldo/core/error.hpp"
#include "nldo_hal/can/bus_load.hpp"
#include "nldo_hal/can/can_master_config.hpp"
#include "nldo_hal/can/can_master_link.hpp"
#include "nldo_hal/can/canopen.hpp"
#include "nldo_hal/can/canopen_codec.hpp"
#include "nldo_hal/can/cia402.hpp"
#include "nldo_hal/can/format_error.hpp"
#include "nldo_hal/joint_io.hpp"

namespace nldo::hal::can {

// A CANopen object dictionary entry.
struct SdoObject {
  std::uint16_t index = 0;
  std::uint8_t subindex = 0;
};

// A value to download, with its size on the wire.
struct SdoValue {
  std::uint32_t value = 0;
  int size = 4;  // bytes: 1, 2 or 4
  static constexpr SdoValue u8(std::uint32_t v) { return SdoValue{v, 1}; }
  static constexpr SdoValue u16(std::uint32_t v) { return SdoValue{v, 2}; }
  static constexpr SdoValue u32(std::uint32_t v) { return SdoValue{v, 4}; }
};

// Link: CanMasterLink<...> (can_master_link.hpp), the state the cycle then runs on.
template <class Link>
class Cia402Setup {
 public:
  using Result = Error<HalStatus>;

  explicit Cia402Setup(Link& link) : link_(link) {}

  Result run() {
    link_.reset();
    sdo_abort_ = 0;
    Result e = check_description();
    if (!e.ok()) return e;
    prepare_drive_records();
    link_.drain_all();
    if (link_.config.reset_communication) {
      e = reset_and_wait_for_boot_up();
      if (!e.ok()) return e;
    }
    for (int d = 0; d < Link::kDrives; ++d) {
      e = configure_drive(d);
      if (!e.ok()) return e;
    }
    return start();
  }

  // The abort code of the SDO transfer that failed the last run() (0: none).
  std::uint32_t sdo_abort_code() const { return sdo_abort_; }

  Result sdo_write(int d, SdoObject object, SdoValue value) { return transfer(d, /*write=*/true, object, value, nullptr); }
  Result sdo_read(int d, SdoObject object, std::uint32_t& value) { return transfer(d, /*write=*/false, object, SdoValue{}, &value); }

 private:
  Result check_description() {
    const CanMasterConfig& c = link_.config;
    const ConfigError ve = validate(c, Link::kDrives);
    if (!ve.ok()) return Result::make(HalStatus::kInvalidConfig, ve.detail.c_str());
    if (link_.transport_count != c.interface_count)
      return format_error(HalStatus::kInvalidConfig, "interfaces: %d configured but %d transports given", c.interface_count,
                          link_.transport_count);
    for (int i = 0; i < c.interface_count; ++i) {
      if (link_.transports[i] == nullptr) return format_error(HalStatus::kInvalidConfig, "interfaces[%d]: no transport", i);
      if (c.interfaces[i].fd && !link_.transports[i]->fd_enabled())
        return format_error(HalStatus::kInvalidConfig, "interfaces[%d] (%s).fd: the interface does not accept CAN FD frames", i,
                            c.interfaces[i].name);
    }
    link_.load = compute_bus_load(c);
    if (!link_.load.fits) return Result::make(HalStatus::kInvalidConfig, bus_load_error(c, link_.load).detail.c_str());
    for (int i = 0; i < c.interface_count; ++i) {
      const ConfigError pe = resolve_pdos(c.pdos, c.interfaces[i].fd, link_.pdo[i]);
      if (!pe.ok()) return Result::make(HalStatus::kInvalidConfig, pe.detail.c_str());
    }
    return Result::success();
  }

  void prepare_drive_records() {
    link_.build_routes();
    int slots[kMaxInterfaces] = {};
    for (int d = 0; d < Link::kDrives; ++d) {
      CanDriveRecord& v = link_.drives[d];
      v = CanDriveRecord{};
      v.cfg = link_.config.drives[d];
      v.slot = slots[v.cfg.interface]++;
      v.scale = make_scaling(v.cfg);
      v.parts_needed = static_cast<std::uint8_t>((1u << link_.config.pdos.tpdo_count) - 1u);
      v.controlword = cia402::kCwShutdown;
    }
  }

  Result reset_and_wait_for_boot_up() {
    for (int d = 0; d < Link::kDrives; ++d) {
      const CanFrame f = canopen::nmt_frame(canopen::NmtCommand::kResetCommunication, link_.drives[d].cfg.node_id);
      if (!link_.send_blocking(link_.drives[d].cfg.interface, f))
        return format_error(HalStatus::kBusError, "drives[%d]: NMT reset could not be sent (%s)", d, to_string(link_.last_io.status));
    }
    const std::uint64_t deadline = link_.clock.now_us() + link_.config.timing.boot_timeout_us;
    const bool all = link_.poll_until(deadline, [&] {
      for (int d = 0; d < Link::kDrives; ++d)
        if (!link_.drives[d].booted) return false;
      return true;
    });
    if (!all) {
      for (int d = 0; d < Link::kDrives; ++d)
        if (!link_.drives[d].booted)
          return format_error(HalStatus::kTimeout, "drives[%d] (node %d on %s): no boot-up within %u us after NMT reset communication", d,
                              link_.drives[d].cfg.node_id, link_.interface_name(d), link_.config.timing.boot_timeout_us);
    }
    return Result::success();
  }

  Result start() {
    // A fault latched during the start-up (an error frame: bus-off, error passive) fails it;
    // the counters, reset below, would otherwise lose it while it stays latched.
    if (link_.fault != CanFault::kNone)
      return format_error(is_bus_fault(link_.fault) ? HalStatus::kBusError : HalStatus::kDeviceFault,
                          "start-up: %s on interfaces[%d] during configure()", to_string(link_.fault), link_.fault_interface);
    for (int d = 0; d < Link::kDrives; ++d) {
      const CanFrame f = canopen::nmt_frame(canopen::NmtCommand::kStart, link_.drives[d].cfg.node_id);
      if (!link_.send_blocking(link_.drives[d].cfg.interface, f))
        return format_error(HalStatus::kBusError, "drives[%d]: NMT start could not be sent", d);
    }
    const std::uint64_t now = link_.clock.now_us();
    for (int d = 0; d < Link::kDrives; ++d) {
      link_.drives[d].last_heartbeat_us = now;
      link_.drives[d].started = true;
      link_.drives[d].operational_seen = false;
    }
    link_.counters = HalCounters{};
    link_.can = CanCounters{};
    link_.configured = true;
    link_.send_cycle(nullptr, link_.sync_in_write());  // sync_after_write: a SYNC whose TPDOs the first read() finds
    return Result::success();
  }

  // One expedited SDO transfer with drive d, bounded by timing.sdo_timeout_us.
  Result transfer(int d, bool write, SdoObject object, SdoValue value, std::uint32_t* read_value) {
    CanDriveRecord& v = link_.drives[d];
    const std::uint8_t node = v.cfg.node_id;
    const std::uint16_t index = object.index;
    const std::uint8_t sub = object.subindex;
    const CanFrame req =
        write ? canopen::sdo_download_request(node, index, sub, value.value, value.size) : canopen::sdo_upload_request(node, index, sub);
    v.sdo_index = index;
    v.sdo_sub = sub;
    v.sdo_waiting = true;
    ++link_.can.sdo_requests;
    if (!link_.send_blocking(v.cfg.interface, req)) {
      v.sdo_waiting = false;
      return format_error(HalStatus::kBusError, "drives[%d] (node %d): SDO request 0x%04X:%d could not be sent (%s)", d, node, index, sub,
                          to_string(link_.last_io.status));
    }
    const bool answered = link_.poll_until(link_.clock.now_us() + link_.config.timing.sdo_timeout_us, [&] { return !v.sdo_waiting; });
    if (!answered) {
      v.sdo_waiting = false;
      ++link_.can.sdo_timeouts;
      sdo_abort_ = canopen::sdo::kAbortTimeout;
      // A client aborts the transfer it gave up on (docs/can.md, SDO).
      const CanFrame abort = canopen::sdo_abort_frame(canopen::kCobSdoRxBase + node, index, sub, canopen::sdo::kAbortTimeout);
      link_.send_blocking(v.cfg.interface, abort);
      return format_error(HalStatus::kTimeout, "drives[%d] (node %d on %s): SDO %s 0x%04X:%d: no reply within %u us", d, node,
                          link_.interface_name(d), write ? "write" : "read", index, sub, link_.config.timing.sdo_timeout_us);
    }
    const canopen::SdoResponse& r = v.sdo_reply;
    if (r.kind == canopen::SdoReply::kAbort) {
      ++link_.can.sdo_aborts;
      sdo_abort_ = r.abort_code;
      return format_error(HalStatus::kDeviceFault, "drives[%d] (node %d on %s): SDO %s 0x%04X:%d aborted: 0x%08X %s", d, node,
                          link_.interface_name(d), write ? "write" : "read", index, sub, r.abort_code, canopen::sdo::abort_text(r.abort_code));
    }
    if (write != (r.kind == canopen::SdoReply::kDownloadConfirmed))
      return format_error(HalStatus::kDeviceFault, "drives[%d] (node %d): SDO 0x%04X:%d: reply of the wrong kind", d, node, index, sub);
    if (read_value != nullptr) *read_value = r.value;
    return Result::success();
  }

  Result configure_drive(int d) {
    const CanDriveRecord& v = link_.drives[d];
    const CanMasterConfig& c = link_.config;
    const std::uint8_t node = v.cfg.node_id;
    std::uint32_t rated = 0;
    Result e = sdo_read(d, {cia402::kMotorRatedTorque, 0}, rated);
    if (!e.ok()) return e;
    if (rated != v.cfg.rated_torque_mnm)
      return format_error(HalStatus::kInvalidConfig, "drives[%d].rated_torque_mnm: configured %u mN.m but node %d reports %u mN.m (0x6076)",
                          d, v.cfg.rated_torque_mnm, node, rated);
    e = sdo_write(d, {cia402::kModesOfOperation, 0}, SdoValue::u8(static_cast<std::uint8_t>(cia402::kModeCyclicSynchronousTorque)));
    if (!e.ok()) return e;
    e = sdo_write(d, {cia402::kQuickStopOptionCode, 0}, SdoValue::u16(static_cast<std::uint16_t>(c.quick_stop_option_code)));
    if (!e.ok()) return e;
    for (const bool rx : {true, false}) {
      const int used = rx ? c.pdos.rpdo_count : c.pdos.tpdo_count;
      for (int p = 0; p < kMaxPdos; ++p) {
        e = configure_pdo(d, rx, p, p < used);
        if (!e.ok()) return e;
      }
    }
    return sdo_write(d, {canopen::kProducerHeartbeatTime, 0}, SdoValue::u16(c.timing.heartbeat_producer_ms));
  }

  // RPDO / TPDO p of drive d: disabled first (its mapping may change only while it is
  // invalid), then, when used, mapped, given its transmission type and enabled.
  Result configure_pdo(int d, bool rx, int p, bool used) {
    const CanMasterConfig& c = link_.config;
    const CanDriveRecord& v = link_.drives[d];
    const std::uint16_t comm = static_cast<std::uint16_t>((rx ? canopen::kRpdoCommunicationBase : canopen::kTpdoCommunicationBase) + p);
    const std::uint16_t map = static_cast<std::uint16_t>((rx ? canopen::kRpdoMappingBase : canopen::kTpdoMappingBase) + p);
    const std::uint32_t cob = (rx ? canopen::kCobRpdoBase[p] : canopen::kCobTpdoBase[p]) + v.cfg.node_id;
    constexpr std::uint8_t kCommCobId = 1, kCommTransmissionType = 2, kMapCount = 0;
    Result e = sdo_write(d, {comm, kCommCobId}, SdoValue::u32(cob | canopen::kPdoCobIdInvalid));
    if (!e.ok() || !used) return e;
    PdoMap m = rx ? c.pdos.rpdo[p] : c.pdos.tpdo[p];
    const bool shared = rx && c.pdos.shared_rpdo;
    if (shared) shared_rpdo_mapping(c.pdos.rpdo[p], v.slot, m);  // fits: checked by validate()
    const std::uint32_t own_cob = shared ? kSharedRpdoCobId : cob;
    if (!(e = sdo_write(d, {map, kMapCount}, SdoValue::u8(0))).ok()) return e;
    for (int k = 0; k < m.count; ++k) {
      const std::uint32_t entry = canopen::mapping_entry(m.entries[k].index, m.entries[k].sub, m.entries[k].bits);
      if (!(e = sdo_write(d, {map, static_cast<std::uint8_t>(k + 1)}, SdoValue::u32(entry))).ok()) return e;
    }
    if (!(e = sdo_write(d, {map, kMapCount}, SdoValue::u8(static_cast<std::uint32_t>(m.count)))).ok()) return e;
    const std::uint8_t transmission = rx && !link_.sync_in_write() ? canopen::kTransmissionEventDevice : canopen::kTransmissionSyncEvery;
    if (!(e = sdo_write(d, {comm, kCommTransmissionType}, SdoValue::u8(transmission))).ok()) return e;
    return sdo_write(d, {comm, kCommCobId}, SdoValue::u32(own_cob));
  }

  Link& link_;
  std::uint32_t sdo_abort_ = 0;
};

}  // namespace nldo::hal::can
