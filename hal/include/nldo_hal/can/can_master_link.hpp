// The CiA 402 master's link to its drives: the state shared by the start-up (Cia402Setup) and
// the cycle (CanBackend), and the frame paths both use.
//   - per-drive records (configuration, scaling, last statusword / position / velocity, the
//     TPDO parts seen this cycle, heartbeat and NMT state, an SDO exchange in progress);
//   - the routing table (interface, COB-ID) -> (kind of frame, drive), built once;
//   - the receive path: bounded batches per interface, decoding TPDOs, EMCY, heartbeats, SDO
//     replies and error frames; judge() decides per drive whether the sample is fresh and
//     latches the cycle's faults;
//   - the transmit path: every drive's RPDOs and the SYNC, one send() per interface;
//   - the fault latch (the first cause is the one reported; every cause is counted);
//   - the bounded blocking waits of the start-up and the enable / fault-reset handshakes.
// Everything is preallocated; the cycle's functions are noexcept and allocation-free. The
// members are public for its two users; applications see only CanBackend's interface.
#pragma once

#include <cmath>
#include <cstdint>
#include <cstring>
#include <type_traits>
#include <utility>

#include "nldo/core/error.hpp"
#include "nldo_hal/can/bus_load.hpp"
#include "nldo_hal/can/can_counters.hpp"
#include "nldo_hal/can/can_error_frame.hpp"
#include "nldo_hal/can/can_fault.hpp"
#include "nldo_hal/can/can_frame.hpp"
#include "nldo_hal/can/can_master_config.hpp"
#include "nldo_hal/can/can_transport.hpp"
#include "nldo_hal/can/canopen.hpp"
#include "nldo_hal/can/canopen_codec.hpp"
#include "nldo_hal/can/cia402.hpp"
#include "nldo_hal/can/drive_scaling.hpp"
#include "nldo_hal/joint_io.hpp"

namespace nldo::hal::can {

namespace detail {
template <class T, class = void>
struct has_rx_dropped : std::false_type {};
template <class T>
struct has_rx_dropped<T, std::void_t<decltype(std::declval<const T&>().rx_dropped())>> : std::true_type {};
}  // namespace detail

// What the master knows about one drive.
struct CanDriveRecord {
  CanDriveConfig cfg{};
  DriveScaling scale{};
  std::uint16_t statusword = 0, controlword = 0;
  std::int32_t position = 0, velocity = 0;
  std::uint8_t parts_seen = 0, parts_needed = 1;  // bit p: TPDO p of the current sample
  int slot = 0;  // position among the drives of its interface (shared RPDO)
  bool fresh = false, have_sample = false;
  std::uint32_t missed = 0;
  std::uint64_t last_heartbeat_us = 0;
  canopen::NmtState nmt = canopen::NmtState::kPreOperational;
  bool seen_heartbeat = false, booted = false, started = false, faulted = false;
  bool operational_seen = false;  // an operational heartbeat since NMT start
  std::uint16_t emcy_code = 0;
  // The SDO exchange in progress (start-up only).
  bool sdo_waiting = false;
  canopen::SdoResponse sdo_reply{};
  std::uint16_t sdo_index = 0;
  std::uint8_t sdo_sub = 0;
};

template <int N, class ScalarT, class Transport, class Clock>
class CanMasterLink {
  static_assert(is_can_transport_v<Transport>, "Transport does not implement can_transport.hpp");
  static_assert(N >= 1 && N <= kMaxDrives, "1..32 drives");

 public:
  using Scalar = ScalarT;
  using Command = TorqueCommand<Scalar, N>;
  static constexpr int kDrives = N;
  static constexpr int kRxBatch = 64;        // frames per receive() call
  static constexpr int kMaxRxBatches = 8;    // per interface per read(): bounds the cycle's work
  static constexpr int kMaxDrainBatches = 64;  // stale frames discarded before the start-up, per interface
  static constexpr int kMaxFramesPerSend = N * kMaxPdos + 1;  // every drive's RPDOs and the SYNC
  // sync_before_read's bounded wait for the TPDOs: each pass completes, finds the deadline
  // passed or waits for a frame; the bound keeps a clock that does not advance (a test's) from
  // looping forever.
  static constexpr int kMaxCollectPasses = 4 * kMaxRxBatches;
  static constexpr std::uint32_t kPollSliceUs = 1000;    // longest single wait of a blocking poll
  static constexpr std::uint32_t kSendRetryWaitUs = 200;  // lets a full transmit queue drain

  CanMasterLink(const CanMasterConfig& cfg, Transport* const* transport_list, int count, Clock c) : config(cfg), clock(c) {
    for (int i = 0; i < kMaxInterfaces; ++i) transports[i] = (i < count) ? transport_list[i] : nullptr;
    transport_count = count;
  }

  // ---- state ----------------------------------------------------------------------------------
  CanMasterConfig config;
  Clock clock;
  Transport* transports[kMaxInterfaces] = {};
  int transport_count = 0;
  ResolvedPdos pdo[kMaxInterfaces] = {};
  BusLoadReport load{};
  CanDriveRecord drives[N] = {};
  HalCounters counters{};
  CanCounters can{};
  CanFault fault = CanFault::kNone;
  int fault_drive = -1, fault_interface = -1;
  bool configured = false, enabled = false, bus_clear = true;
  bool passive_now[kMaxInterfaces] = {};
  std::uint32_t sample_counter = 0;
  CanIoResult last_io{};

  bool sync_in_write() const noexcept { return config.timing.cycle == CanCycle::kSyncAfterWrite; }
  const char* interface_name(int d) const { return config.interfaces[drives[d].cfg.interface].name; }

  // Back to the state before any start-up: no fault, counters zero, nothing configured.
  void reset() {
    configured = false;
    enabled = false;
    fault = CanFault::kNone;
    counters = HalCounters{};
    can = CanCounters{};
    sample_counter = config.first_sample_counter;
    clear_tx_failures();
  }

  void clear_tx_failures() noexcept {
    for (int i = 0; i < kMaxInterfaces; ++i) {
      tx_fail_run_[i] = 0;
      tx_short_[i] = tx_no_buffers_[i] = false;
    }
  }

  // Zero torque from the next write(): controlword quick stop while a fault is latched or when
  // the drives' quick stop is a stop category 0 (quick_stop_option_code 0: power off at once,
  // switch on disabled); else shutdown (a ramped quick stop is not a stop category 0).
  void disable() noexcept {
    enabled = false;
    const bool quick = fault != CanFault::kNone || config.quick_stop_option_code == cia402::kQuickStopDisableDrive;
    for (int d = 0; d < N; ++d) drives[d].controlword = quick ? cia402::kCwQuickStop : cia402::kCwShutdown;
  }

  void latch(CanFault f, int drive, int iface) noexcept {
    can.count_fault(f);
    if (drive >= 0) drives[drive].faulted = true;
    if (fault != CanFault::kNone) return;  // the first cause is the one reported
    fault = f;
    fault_drive = drive;
    fault_interface = iface;
    ++counters.faults;
    if (is_bus_fault(f)) ++counters.bus_errors;
    disable();  // from the next write(): zero torque + quick stop + SYNC
  }

  // ---- routing ----------------------------------------------------------------------------------
  void build_routes() {
    std::memset(route_, 0, sizeof route_);
    for (int d = 0; d < N; ++d) {
      const CanDriveConfig& c = config.drives[d];
      std::uint8_t* r = route_[c.interface];
      for (int p = 0; p < config.pdos.tpdo_count; ++p) r[canopen::kCobTpdoBase[p] + c.node_id] = route(kRouteTpdo0 + p, d);
      r[canopen::kCobEmcyBase + c.node_id] = route(kRouteEmcy, d);
      r[canopen::kCobHeartbeatBase + c.node_id] = route(kRouteHeartbeat, d);
      r[canopen::kCobSdoTxBase + c.node_id] = route(kRouteSdo, d);
    }
  }

  // ---- receive path -----------------------------------------------------------------------------
  // Discards whatever the interfaces hold from before the start-up (bounded).
  void drain_all() {
    for (int i = 0; i < config.interface_count; ++i)
      for (int k = 0; k < kMaxDrainBatches; ++k)
        if (transports[i]->receive(rx_buf_, kRxBatch).frames < kRxBatch) break;
  }

  // Drains every interface (bounded), then judges each drive. In the cycle a missing TPDO set,
  // lost heartbeat or bad state latches a fault; outside it (handshakes) `in_cycle` = false
  // only updates the drive records.
  void receive_and_judge(std::uint64_t now, bool in_cycle) noexcept {
    for (int d = 0; d < N; ++d) drives[d].parts_seen = 0;
    receive_pending(now, in_cycle);
    judge(now, in_cycle);
  }

  // read() with cycle sync_before_read: the period's frames, then SYNC, then the TPDOs sampled
  // at it (bounded wait), then the same judgement as receive_and_judge().
  void sync_and_collect(std::uint64_t start) noexcept {
    receive_pending(start, /*in_cycle=*/true);  // EMCY, heartbeats, late TPDOs: not this sample
    for (int d = 0; d < N; ++d) drives[d].parts_seen = 0;
    for (int i = 0; i < config.interface_count; ++i) {
      const CanFrame sync = canopen::sync_frame();
      account_send(i, transports[i]->send(&sync, 1), 1, /*cycle_ends=*/false);
    }
    const std::uint64_t deadline = start + config.timing.tpdo_wait_us;
    for (int pass = 0; pass < kMaxCollectPasses; ++pass) {
      receive_pending(clock.now_us(), /*in_cycle=*/true);
      int waiting_on = -1;
      for (int d = 0; d < N && waiting_on < 0; ++d)
        if (drives[d].parts_seen != drives[d].parts_needed) waiting_on = drives[d].cfg.interface;
      if (waiting_on < 0) break;
      const std::uint64_t now = clock.now_us();
      if (now >= deadline) break;
      transports[waiting_on]->wait_readable(static_cast<std::uint32_t>(deadline - now));
    }
    judge(clock.now_us(), /*in_cycle=*/true);
  }

  void receive_pending(std::uint64_t now, bool in_cycle) noexcept {
    for (int i = 0; i < config.interface_count; ++i) {
      for (int b = 0; b < kMaxRxBatches; ++b) {
        const CanIoResult r = transports[i]->receive(rx_buf_, kRxBatch);
        for (int k = 0; k < r.frames; ++k) dispatch(i, rx_buf_[k], now, in_cycle);
        can.rx_frames += static_cast<std::uint32_t>(r.frames);
        if (r.frames < kRxBatch) break;
        if (b == kMaxRxBatches - 1) ++can.rx_backlog;
      }
    }
    if constexpr (detail::has_rx_dropped<Transport>::value) {
      std::uint32_t dropped = 0;
      for (int i = 0; i < config.interface_count; ++i) dropped += static_cast<std::uint32_t>(transports[i]->rx_dropped());
      can.kernel_rx_dropped = dropped;
    }
  }

  void judge(std::uint64_t now, bool in_cycle) noexcept {
    for (int d = 0; d < N; ++d) {
      CanDriveRecord& v = drives[d];
      v.fresh = v.parts_seen == v.parts_needed;
      if (v.fresh) {
        v.have_sample = true;
        v.missed = 0;
        ++can.complete_samples;
      } else {
        ++v.missed;
        ++can.missed_tpdo_cycles;
      }
      if (!in_cycle) continue;
      if (!v.fresh && v.missed >= config.timing.max_missed_cycles) latch(CanFault::kTpdoTimeout, d, v.cfg.interface);
      if (config.timing.heartbeat_producer_ms != 0 && now > v.last_heartbeat_us &&
          now - v.last_heartbeat_us > config.timing.heartbeat_timeout_us)
        latch(CanFault::kHeartbeatLost, d, v.cfg.interface);
      if (v.fresh) {
        const cia402::DriveState st = cia402::decode_statusword(v.statusword);
        if (st == cia402::DriveState::kFault || st == cia402::DriveState::kFaultReactionActive)
          latch(CanFault::kDriveFault, d, v.cfg.interface);
        else if (enabled && st != cia402::DriveState::kOperationEnabled)
          latch(CanFault::kDriveLeftOperation, d, v.cfg.interface);
      }
    }
  }

  void dispatch(int iface, const CanFrame& f, std::uint64_t now, bool in_cycle) noexcept {
    if (f.flags & kFrameError) {
      on_error_frame(iface, f);
      return;
    }
    if ((f.flags & kFrameExtended) || f.id > kMaxStandardId) {
      ++can.unknown_ids;
      return;
    }
    const std::uint8_t r = route_[iface][f.id];
    const int kind = r >> kRouteKindShift, d = r & kRouteDriveMask;
    if (kind == kRouteNone) {
      ++can.unknown_ids;
      return;
    }
    if (f.flags & kFrameRtr) {
      ++can.unexpected_frames;
      return;
    }
    CanDriveRecord& v = drives[d];
    if (kind >= kRouteTpdo0 && kind < kRouteTpdo0 + kMaxPdos) {
      const int p = kind - kRouteTpdo0;
      const ResolvedPdos& m = pdo[iface];
      const bool fd = config.interfaces[iface].fd;
      const int bytes = m.tpdo_bytes[p];
      const int expected = fd ? fd_padded_length(static_cast<std::uint8_t>(bytes)) : bytes;
      if (f.len != expected || (!fd && (f.flags & kFrameFd))) {
        ++can.wrong_length;
        ++counters.malformed;
        return;
      }
      if (m.status_pdo == p) v.statusword = get_u16(f.data + m.status_offset);
      if (m.position_pdo == p) v.position = get_i32(f.data + m.position_offset);
      if (m.velocity_pdo == p) v.velocity = get_i32(f.data + m.velocity_offset);
      v.parts_seen = static_cast<std::uint8_t>(v.parts_seen | (1u << p));
      ++can.tpdos;
      return;
    }
    if (kind == kRouteEmcy) {
      const canopen::Emcy e = canopen::decode_emcy(f);
      if (!e.valid) {
        ++can.wrong_length;
        ++counters.malformed;
        return;
      }
      ++can.emcy;
      if (e.error_code == 0) {
        ++can.emcy_resets;
        return;
      }
      v.emcy_code = e.error_code;
      if (in_cycle) latch(CanFault::kEmcy, d, iface);
      return;
    }
    if (kind == kRouteHeartbeat) {
      const canopen::Heartbeat h = canopen::decode_heartbeat(f);
      if (!h.valid) {
        ++can.wrong_length;
        ++counters.malformed;
        return;
      }
      ++can.heartbeats;
      v.seen_heartbeat = true;
      v.last_heartbeat_us = now;
      v.nmt = h.state;
      if (h.state == canopen::NmtState::kBootUp) v.booted = true;
      if (!v.started) return;
      // A heartbeat carries the state when it was sent: one the drive sent before it acted on
      // NMT start can arrive after it (in the master's receive queue, or overtaken by higher-
      // priority frames in the drive's mailboxes). So the NMT state is judged from the drive's
      // first operational heartbeat on; a boot-up always means a reboot (the start-up waited
      // for the boot-ups of the reset). A drive that never becomes operational sends no TPDOs:
      // the TPDO timeout catches it.
      if (h.state == canopen::NmtState::kOperational) {
        v.operational_seen = true;
      } else if (h.state != canopen::NmtState::kBootUp && !v.operational_seen) {
        ++can.stale_heartbeats;
        return;
      }
      if (in_cycle && h.state != canopen::NmtState::kOperational) latch(CanFault::kNmtStateLost, d, iface);
      return;
    }
    if (kind == kRouteSdo && v.sdo_waiting) {
      const canopen::SdoResponse s = canopen::decode_sdo_response(f, v.sdo_index, v.sdo_sub);
      if (s.kind == canopen::SdoReply::kMalformed) {
        ++can.wrong_length;
        return;
      }
      if (s.kind == canopen::SdoReply::kOtherObject) {
        ++can.unexpected_frames;
        return;
      }
      v.sdo_reply = s;
      v.sdo_waiting = false;
      return;
    }
    ++can.unexpected_frames;  // an SDO reply nobody asked for
  }

  void on_error_frame(int iface, const CanFrame& f) noexcept {
    ++can.error_frames;
    if (f.id & error_frame::kBusOff) {
      bus_clear = false;
      ++can.bus_off;
      latch(CanFault::kBusOff, -1, iface);
    }
    if (f.id & error_frame::kController) {
      const std::uint8_t c = f.data[1];
      if ((c & error_frame::kCtrlActive) && passive_now[iface]) {
        passive_now[iface] = false;
        ++can.error_active_recoveries;
      }
      if (c & (error_frame::kCtrlRxPassive | error_frame::kCtrlTxPassive)) {
        ++can.error_passive;
        passive_now[iface] = true;
        if (config.on_error_passive == ErrorPassivePolicy::kFault) {
          bus_clear = false;
          latch(CanFault::kErrorPassive, -1, iface);
        }
      }
      if (c & error_frame::kCtrlRxOverflow) ++can.controller_rx_overflow;
    }
  }

  // ---- transmit path ----------------------------------------------------------------------------
  // RPDOs of every drive, then (with_sync) the SYNC, per interface; one send() per interface.
  // cmd == nullptr: zero torque. Torque only while enabled, fault-free and in the enable mask.
  // Each interface's frames are built just before its send, so a fault that an earlier
  // interface's send latches (kTxFailure) already zeroes the torque of the later ones.
  void send_cycle(const Command* cmd, bool with_sync = true) noexcept {
    const bool shared = config.pdos.shared_rpdo;
    for (int i = 0; i < config.interface_count; ++i) {
      int count = 0;
      const ResolvedPdos& m = pdo[i];
      if (shared) {
        CanFrame& f = frames_[i][count++];
        f = CanFrame{};
        f.id = kSharedRpdoCobId;
        const int bytes = load.interfaces[i].drives * m.rpdo_bytes[0];
        shape_frame(i, bytes, f);
      }
      for (int d = 0; d < N; ++d) {
        CanDriveRecord& v = drives[d];
        if (v.cfg.interface != i) continue;
        double torque = 0.0;
        if (cmd != nullptr && enabled && fault == CanFault::kNone && ((cmd->enable_mask >> v.cfg.joint) & 1u) != 0u)
          torque = Eigen::internal::cast<Scalar, double>(cmd->torque(v.cfg.joint));
        const TorqueEncoding t = torque_to_permille(v.scale, torque);
        if (t.saturated) ++can.torque_saturations;
        if (t.limited) ++can.torque_limited;
        if (shared) {
          std::uint8_t* base = frames_[i][0].data + v.slot * m.rpdo_bytes[0];
          put_u16(base + m.cw_offset, v.controlword);
          put_i16(base + m.torque_offset, t.permille);
          continue;
        }
        for (int p = 0; p < config.pdos.rpdo_count; ++p) {
          CanFrame& f = frames_[i][count++];
          f = CanFrame{};
          f.id = canopen::kCobRpdoBase[p] + v.cfg.node_id;
          shape_frame(i, m.rpdo_bytes[p], f);
          if (p == m.rpdo) {
            put_u16(f.data + m.cw_offset, v.controlword);
            put_i16(f.data + m.torque_offset, t.permille);
          }
        }
      }
      if (with_sync) frames_[i][count++] = canopen::sync_frame();
      account_send(i, transports[i]->send(frames_[i], count), count);
    }
  }

  // A send on interface i. A cycle is short when any of its sends was (with sync_before_read
  // a cycle sends twice: the SYNC in read(), the RPDOs in write(); the cycle ends at write()):
  // counted once per cycle, and max_tx_failure_cycles short cycles in a row latch kTxFailure.
  void account_send(int i, const CanIoResult& r, int count, bool cycle_ends = true) noexcept {
    can.tx_frames += static_cast<std::uint32_t>(r.frames);
    if (r.frames < count) {
      tx_short_[i] = true;
      if (r.status == CanIoStatus::kNoBuffers || r.status == CanIoStatus::kWouldBlock) tx_no_buffers_[i] = true;
    }
    if (!cycle_ends) return;
    if (tx_short_[i]) {
      ++can.tx_failures;
      if (tx_no_buffers_[i]) ++can.tx_no_buffers;
      ++counters.bus_errors;
      if (++tx_fail_run_[i] >= config.timing.max_tx_failure_cycles) latch(CanFault::kTxFailure, -1, i);
    } else {
      tx_fail_run_[i] = 0;
    }
    tx_short_[i] = tx_no_buffers_[i] = false;
  }

  // ---- blocking waits (start-up and handshakes; bounded by the configured timeouts) --------------
  // One frame, retried while the transmit queue is full, until the SDO timeout. The outcome of
  // the last attempt is in last_io.
  bool send_blocking(int iface, const CanFrame& f) {
    const std::uint64_t deadline = clock.now_us() + config.timing.sdo_timeout_us;
    for (;;) {
      last_io = transports[iface]->send(&f, 1);
      if (last_io.frames == 1) return true;
      if (last_io.status != CanIoStatus::kNoBuffers && last_io.status != CanIoStatus::kWouldBlock) return false;
      if (clock.now_us() >= deadline) return false;
      transports[iface]->wait_readable(kSendRetryWaitUs);  // the transport seam has no writable wait
      drain_into_records(clock.now_us());
    }
  }

  void drain_into_records(std::uint64_t now) {
    for (int i = 0; i < config.interface_count; ++i)
      for (int b = 0; b < kMaxRxBatches; ++b) {
        const CanIoResult r = transports[i]->receive(rx_buf_, kRxBatch);
        for (int k = 0; k < r.frames; ++k) dispatch(i, rx_buf_[k], now, false);
        if (r.frames < kRxBatch) break;
      }
  }

  // Receives until done() or the deadline, waiting at most kPollSliceUs at a time.
  template <class Done>
  bool poll_until(std::uint64_t deadline, Done done) {
    for (;;) {
      drain_into_records(clock.now_us());
      if (done()) return true;
      const std::uint64_t now = clock.now_us();
      if (now >= deadline) return false;
      const std::uint64_t left = deadline - now;
      const std::uint32_t slice = static_cast<std::uint32_t>(left < kPollSliceUs ? left : kPollSliceUs);
      for (int i = 0; i < config.interface_count; ++i)
        if (transports[i]->wait_readable(slice / static_cast<std::uint32_t>(config.interface_count))) break;
    }
  }

  // One SYNC period of the enable / fault-reset handshakes: RPDOs (zero torque) + SYNC, then
  // wait for the TPDO sets. False if a fault latched (unless ignored).
  bool handshake_period(bool ignore_faults = false) {
    const std::uint64_t start = clock.now_us();
    send_cycle(nullptr);
    for (int d = 0; d < N; ++d) drives[d].parts_seen = 0;
    const std::uint64_t deadline = start + config.timing.period_us;
    std::uint8_t seen[N] = {};
    poll_until(deadline, [&] {
      bool all = true;
      for (int d = 0; d < N; ++d) {
        seen[d] = static_cast<std::uint8_t>(seen[d] | drives[d].parts_seen);
        drives[d].parts_seen = 0;
        if (seen[d] != drives[d].parts_needed) all = false;
      }
      return all;
    });
    for (int d = 0; d < N; ++d) {
      drives[d].fresh = seen[d] == drives[d].parts_needed;
      if (drives[d].fresh) drives[d].have_sample = true;
    }
    // Wait out the rest of the period so SYNCs keep their spacing.
    poll_until(deadline, [] { return false; });
    return ignore_faults || fault == CanFault::kNone;
  }

 private:
  // Route byte: kind in the top 3 bits, drive index (< kMaxDrives = 32) in the low 5.
  enum RouteKind : std::uint8_t { kRouteNone = 0, kRouteTpdo0 = 1, kRouteEmcy = 5, kRouteHeartbeat = 6, kRouteSdo = 7 };
  static constexpr int kRouteKindShift = 5;
  static constexpr int kRouteDriveMask = 0x1F;
  static constexpr std::uint32_t kMaxStandardId = 0x7FF;
  static_assert(kMaxDrives <= kRouteDriveMask + 1, "the drive index fits the route byte");
  static_assert(kRouteTpdo0 + kMaxPdos <= kRouteEmcy, "the TPDO kinds precede the others");

  static std::uint8_t route(int kind, int drive) { return static_cast<std::uint8_t>((kind << kRouteKindShift) | drive); }

  // Length and FD flags of a PDO of `bytes` on interface i (FD: padded to the next FD length).
  void shape_frame(int i, int bytes, CanFrame& f) const noexcept {
    const bool fd = config.interfaces[i].fd;
    f.len = static_cast<std::uint8_t>(fd ? fd_padded_length(static_cast<std::uint8_t>(bytes)) : bytes);
    if (fd) f.flags = static_cast<std::uint8_t>(kFrameFd | (config.interfaces[i].data_bitrate ? kFrameBrs : 0));
  }

  std::uint8_t route_[kMaxInterfaces][kMaxStandardId + 1] = {};
  CanFrame rx_buf_[kRxBatch] = {};
  CanFrame frames_[kMaxInterfaces][kMaxFramesPerSend] = {};
  std::uint32_t tx_fail_run_[kMaxInterfaces] = {};
  bool tx_short_[kMaxInterfaces] = {}, tx_no_buffers_[kMaxInterfaces] = {};
};

}  // namespace nldo::hal::can
