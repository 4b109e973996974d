// Inside the vcan VM (nldo_add_vcan_test): the project's SocketCanTransport and CanBackend on
// real kernel sockets. Drives are the test's scripted fake drives (fake_cia402_drive.hpp), each
// on its own SocketCanTransport, served by a second thread; the master runs a 1 kHz loop on
// CLOCK_MONOTONIC. Checks counts and losses, not deadlines (emulation jitter is 3-20 ms).
//
//   nldo_can_vcan_check <vcan0> <vcan1> <vcan2-rate-limited>   transport + backend checks
//   nldo_can_vcan_check loop <vcan0> <summary-file>              one FD run, for candump
//   nldo_can_vcan_check decode <candump.log> <summary-file>      host: decode the log
// Exit 0 when every check passed.
#include <time.h>

#include <atomic>
#include <cinttypes>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>
#include <thread>

#include "fake_cia402_drive.hpp"
#include "nldo_hal/can/can_backend.hpp"
#include "nldo_hal/can/can_config_json.hpp"
#include "nldo_hal/monotonic_clock.hpp"
#include "nldo_hal/can/socketcan_transport.hpp"

namespace {

using namespace nldo::hal;
using namespace nldo::hal::can;

int g_failures = 0;
void check(bool ok, const char* what) {
  std::printf("%s: %s\n", ok ? "PASS" : "FAIL", what);
  if (!ok) ++g_failures;
}

bool open_or_report(SocketCanTransport& t, const char* name, bool fd, int rcvbuf = 0) {
  SocketCanOptions o;
  o.fd = fd;
  o.receive_buffer_bytes = rcvbuf;
  const SocketCanOpenResult r = t.open(name, o);
  if (!r.ok()) std::printf("open %s: %s (errno %d)\n", name, to_string(r.error), r.os_errno);
  return r.ok();
}

// Receives `want` frames (or gives up after ~1 s of silence).
int receive_n(SocketCanTransport& t, CanFrame* out, int want) {
  int got = 0, idle = 0;
  while (got < want && idle < 10) {
    const CanIoResult r = t.receive(out + got, want - got);
    got += r.frames;
    if (r.frames == 0 && !t.wait_readable(100000)) ++idle;
  }
  return got;
}

// Each fake drive's socket sees the whole bus, ~6 frames per 1 ms cycle. The kernel's default
// buffer holds ~550 FD frames (~90 ms of this bus): a host stall that held the drive thread
// longer overflowed it (a CI run: 4 SYNCs lost, the SYNC check failed). 4 MiB holds 10923 FD
// frames (measured, tests/can_emulator/vcan_closed_loop.cpp), ~1.8 s: over the longest
// stall measured on this host (~1 s, toolchain/vcan-vm/README.md).
constexpr int kDriveReceiveBuffer = 4 << 20;

void transport_checks(const char* if0, const char* if2_limited) {
  SocketCanTransport a, b, classic;
  if (!open_or_report(a, if0, true) || !open_or_report(b, if0, true) || !open_or_report(classic, if0, false)) {
    check(false, "open three sockets on the FD-capable vcan");
    return;
  }
  // 100 frames, mixed classic / FD with BRS / extended, in one send() (two sendmmsg batches).
  static CanFrame tx[100], rx[100];
  for (int i = 0; i < 100; ++i) {
    CanFrame& f = tx[i];
    f = CanFrame{};
    f.id = static_cast<std::uint32_t>(0x100 + i);
    if (i % 3 == 1) {
      f.flags = kFrameFd | kFrameBrs;
      f.len = 12;
    } else if (i % 3 == 2) {
      f.flags = kFrameExtended;
      f.id = 0x1ABC0000u + static_cast<std::uint32_t>(i);
      f.len = 8;
    } else {
      f.len = static_cast<std::uint8_t>(i % 9);
    }
    for (int k = 0; k < f.len; ++k) f.data[k] = static_cast<std::uint8_t>(i + k);
  }
  const CanIoResult s = a.send(tx, 100);
  check(s.frames == 100 && s.status == CanIoStatus::kOk, "send: 100 mixed frames in one call (sendmmsg batches)");
  const int got = receive_n(b, rx, 100);
  bool same = got == 100;
  for (int i = 0; i < got && same; ++i)
    same = rx[i].id == tx[i].id && rx[i].len == tx[i].len && rx[i].flags == tx[i].flags && std::memcmp(rx[i].data, tx[i].data, tx[i].len) == 0;
  check(same, "receive: the 100 frames in order, ids, lengths, FD/BRS/extended flags and data intact");
  const int got_classic = receive_n(classic, rx, 100);
  check(got_classic == 67, "a classic socket sees only the 67 classic frames");
  const CanIoResult bad = classic.send(&tx[1], 1);
  check(bad.frames == 0 && bad.status == CanIoStatus::kError, "an FD frame on a classic socket is refused (EINVAL)");
  // Kernel receive drops: a tiny receive buffer, 2000 frames unread, then SO_RXQ_OVFL.
  SocketCanTransport small;
  if (open_or_report(small, if0, false, 1)) {
    int sent = 0;
    for (int k = 0; k < 40; ++k) sent += a.send(tx, 50).frames;  // classic + FD mix
    CanFrame buf[64];
    while (small.receive(buf, 64).frames > 0) {
    }
    // The drop count rides on the next frame queued after the drops (the frames that were
    // already queued carry the count of their own arrival: 0).
    a.send(tx, 1);
    receive_n(small, buf, 1);
    check(small.rx_dropped() > 0, "SO_RXQ_OVFL counts frames the kernel dropped for a full socket");
    std::printf("  sent %d, dropped for the small socket: %u\n", sent, small.rx_dropped());
  }
  // ENOBUFS on a rate-limited bus holding 10 frames.
  SocketCanTransport limited;
  if (open_or_report(limited, if2_limited, false)) {
    CanIoStatus why = CanIoStatus::kOk;
    int sent = 0;
    CanFrame eight;
    eight.id = 0x123;
    eight.len = 8;
    CanFrame burst[64];
    for (auto& f : burst) f = eight;
    for (int k = 0; k < 20 && why == CanIoStatus::kOk; ++k) {
      const CanIoResult r = limited.send(burst, 64);
      sent += r.frames;
      why = r.status;
    }
    std::printf("  rate-limited bus: %d frames queued before %s\n", sent, to_string(why));
    check(why == CanIoStatus::kNoBuffers || why == CanIoStatus::kWouldBlock, "a full TX queue is reported as kNoBuffers / kWouldBlock, not an error");
  }
  SocketCanTransport big;
  if (open_or_report(big, if0, true, kDriveReceiveBuffer))
    std::printf("  receive buffer asked %d, granted %d bytes\n", kDriveReceiveBuffer, big.receive_buffer_bytes());
  check(big.receive_buffer_bytes() >= kDriveReceiveBuffer, "a 4 MiB receive buffer is granted (root: SO_RCVBUFFORCE past rmem_max)");
  SocketCanTransport none;
  check(none.open("vcan9").error == SocketCanOpenError::kNoSuchInterface, "a missing interface is kNoSuchInterface");
}

// ---- backend over real sockets -------------------------------------------------------------------
using Drive = test::FakeDriveT<SocketCanTransport>;

struct DriveThread {
  Drive drive[4];
  std::atomic<bool> stop{false};
  std::thread th;
  MonotonicClock clock;
  void run() {
    th = std::thread([this] {
      while (!stop.load()) {
        drive[0].ep.wait_readable(300);
        const std::uint64_t now = clock.now_us();
        for (Drive& d : drive) d.process(now);
      }
    });
  }
  void join() {
    stop = true;
    th.join();
  }
};

using Backend = CanBackend<4, double, SocketCanTransport, MonotonicClock>;


void sleep_until(std::uint64_t t_us) {
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(t_us / 1000000u);
  ts.tv_nsec = static_cast<long>(t_us % 1000000u) * 1000L;
  clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr);
}

// The 1 ms cycle schedule of the runs below. After an emulation stall longer than a period the
// schedule restarts from now, as the application's cycle runner does: running the missed
// cycles back to back would give the drive thread (on the same vCPU) no time to answer, and
// the master would count a drive as silent that only the burst kept from running.
class CycleSchedule {
 public:
  explicit CycleSchedule(std::uint64_t start_us) : next_us_(start_us) {}
  void wait_next(std::uint64_t now_us) {
    next_us_ += kPeriodUs;
    if (now_us > next_us_ + kPeriodUs) {
      next_us_ = now_us;
      ++restarts_;
    }
    sleep_until(next_us_);
  }
  int restarts() const { return restarts_; }

 private:
  static constexpr std::uint64_t kPeriodUs = 1000;
  std::uint64_t next_us_;
  int restarts_ = 0;
};

// Frames the guest kernel dropped from its receive backlog (netif_rx), summed over CPUs: the
// second column of /proc/net/softnet_stat (hex). Such a drop reaches no socket counter.
std::uint64_t backlog_drops() {
  std::FILE* f = std::fopen("/proc/net/softnet_stat", "r");
  if (f == nullptr) return 0;
  std::uint64_t sum = 0;
  unsigned long processed = 0, dropped = 0;
  char rest[512];
  while (std::fscanf(f, "%lx %lx", &processed, &dropped) == 2) {
    sum += dropped;
    if (std::fgets(rest, sizeof rest, f) == nullptr) break;
  }
  std::fclose(f);
  return sum;
}

// After the drives stop: read until every TPDO they sent is decoded, or until nothing new has
// arrived for 1 s. One read drains at most CanMasterLink::kMaxRxBatches batches per interface
// (the rest counts as rx_backlog), and on a starved emulated CPU a frame a drive has written
// can still be on its way, so a read that brings nothing new is not yet the end. A frame that
// never arrives still fails the loss check.
template <class Backend, class State>
void drain(Backend& b, State& s, std::uint64_t tpdos_sent) {
  std::uint64_t seen = b.can_counters().rx_frames;
  std::uint64_t last_news_us = b.now_us();
  while (b.can_counters().tpdos < tpdos_sent && b.now_us() - last_news_us < 1000000) {
    b.read(s);
    if (b.can_counters().rx_frames != seen) {
      seen = b.can_counters().rx_frames;
      last_news_us = b.now_us();
    } else {
      sleep_until(b.now_us() + 1000);
    }
  }
}

void backend_run(const char* title, CanMasterConfig c, const char* if0, const char* if1, int cycles, const char* summary_path = nullptr) {
  std::printf("--- %s, %d cycles\n", title, cycles);
  std::snprintf(c.interfaces[0].name, sizeof c.interfaces[0].name, "%s", if0);
  if (c.interface_count > 1) std::snprintf(c.interfaces[1].name, sizeof c.interfaces[1].name, "%s", if1);
  // Emulation stalls (usually 3-20 ms, on this shared host up to ~1 s: toolchain/vcan-vm/
  // README.md): the limits here tolerate them, and the losses are checked exactly below (every
  // TPDO the drives sent decoded); the unit tests check the tight limits with a manual clock.
  c.timing.max_missed_cycles = 1000;
  c.timing.heartbeat_timeout_us = 2000000;
  c.timing.sdo_timeout_us = 1000000;
  c.timing.enable_timeout_us = 2000000;
  auto dt = std::make_unique<DriveThread>();
  SocketCanTransport master[2];
  SocketCanTransport* tp[2] = {&master[0], &master[1]};
  bool opened = true;
  // The master's sockets get the drives' 4 MiB too: after the loop the check waits 1 s without
  // reading while the lagging drive thread answers its queued SYNCs, hundreds of TPDOs at once,
  // more than the default buffer's ~550 FD frames. SO_RXQ_OVFL cannot report such a loss: the
  // count rides on the next frame received, and none comes after it.
  for (int i = 0; i < c.interface_count; ++i)
    opened = opened && open_or_report(master[i], c.interfaces[i].name, c.interfaces[i].fd, kDriveReceiveBuffer);
  for (int d = 0; d < 4; ++d) {
    Drive& v = dt->drive[d];
    v.node = c.drives[d].node_id;
    v.rated_torque_mnm = c.drives[d].rated_torque_mnm;
    v.fd = c.interfaces[c.drives[d].interface].fd;
    opened = opened && open_or_report(v.ep, c.interfaces[c.drives[d].interface].name, v.fd, kDriveReceiveBuffer);
  }
  if (!opened) {
    check(false, "open the master and drive sockets");
    return;
  }
  const std::uint64_t backlog_drops_before = backlog_drops();
  dt->run();
  auto b = std::make_unique<Backend>(c, tp, c.interface_count);
  const HalStatus cs = b->configure();
  check(cs == HalStatus::kOk, "configure over SocketCAN (NMT, SDO mapping, NMT start)");
  if (cs != HalStatus::kOk) std::printf("  %s\n", b->last_error().detail.c_str());
  const HalStatus es = cs == HalStatus::kOk ? b->enable() : cs;
  check(es == HalStatus::kOk, "enable: shutdown -> switch on -> operation enabled");
  if (es != HalStatus::kOk) {
    std::printf("  %s\n", b->last_error().detail.c_str());
    dt->join();
    return;
  }
  Backend::State s;
  Backend::Command cmd;
  cmd.enable_mask = 0xF;
  int ok = 0, stale = 0, timeouts = 0, other = 0;
  const std::uint64_t t0 = b->now_us();
  CycleSchedule schedule(t0);
  for (int k = 0; k < cycles; ++k) {
    schedule.wait_next(b->now_us());
    const HalStatus r = b->read(s);
    if (r == HalStatus::kOk) {
      ++ok;
      for (int j = 0; j < 4; ++j) stale += (s.status[j] & kJointStale) ? 1 : 0;
    } else if (r == HalStatus::kTimeout) {
      ++timeouts;
    } else {
      ++other;
    }
    for (int j = 0; j < 4; ++j) cmd.torque(j) = 0.5 * (j + 1) * ((k / 100) % 2 ? 1.0 : -1.0);
    b->write(cmd);
  }
  const double seconds = static_cast<double>(b->now_us() - t0) * 1e-6;
  // Let the drives catch up before they are stopped: under emulation the drive thread can lag
  // the loop by tens of SYNCs (a CI run: 40 behind after a 50 ms wait); 1 s is the stall this
  // host was measured to inflict (toolchain/vcan-vm/README.md).
  // Then stop the drives and read what they sent while catching up: a drain before the join
  // missed the TPDOs of a drive thread still answering its last SYNCs (a loaded host: 88 cycles).
  sleep_until(b->now_us() + 1000000);
  dt->join();
  std::uint32_t tpdos_sent = 0;
  for (const Drive& d : dt->drive) tpdos_sent += d.tpdos_sent;
  drain(*b, s, tpdos_sent);
  const CanCounters& cc = b->can_counters();
  std::printf("  %.3f s for %d cycles (%.1f us average period, schedule restarted after %d stalls); reads ok %d, "
              "all-stale timeouts %d, other %d, stale joint-samples %d\n",
              seconds, cycles, 1e6 * seconds / cycles, schedule.restarts(), ok, timeouts, other, stale);
  std::printf("  master: tx %" PRIu64 ", rx %" PRIu64 " frames (%.0f frames/s); TPDOs sent by the drives %u, decoded %" PRIu64
              "; unknown %" PRIu64 ", wrong length %" PRIu64 ", kernel rx drops %" PRIu64 ", fault %s\n",
              cc.tx_frames, cc.rx_frames, static_cast<double>(cc.tx_frames + cc.rx_frames) / seconds, tpdos_sent, cc.tpdos,
              cc.unknown_ids, cc.wrong_length, cc.kernel_rx_dropped, to_string(b->fault()));
  check(other == 0 && b->fault() == CanFault::kNone, "no fault over the run");
  const std::uint64_t dropped_in_backlog = backlog_drops() - backlog_drops_before;
  std::printf("  guest kernel receive backlog: %" PRIu64 " frames dropped\n", dropped_in_backlog);
  check(dropped_in_backlog == 0, "the guest kernel's receive backlog dropped no frame");
  check(cc.tpdos == tpdos_sent, "no TPDO lost: every TPDO the drives sent was decoded");
  if (summary_path != nullptr) {
    // What the drives saw, for the host-side decoder of the candump log.
    if (std::FILE* out = std::fopen(summary_path, "w")) {
      // SYNC and RPDO: the master's sends (its tx_frames count only cycle frames: they are reset
      // at NMT start); drive 0's receive counts and its socket's kernel drops for the report
      // (a drive thread lagging under emulation can overflow its socket: one RPDO seen lost so).
      std::fprintf(out, "syncs %u\ntpdos %u\nrpdos %u\ncycles %d\nmaster_cycle_frames %" PRIu64 "\ndrive0_rx_dropped %u\n",
                   dt->drive[0].syncs, tpdos_sent, dt->drive[0].rpdos, cycles, cc.tx_frames, dt->drive[0].ep.rx_dropped());
      std::fclose(out);
    } else {
      check(false, "write the summary file");
    }
  }
  check(cc.unknown_ids == 0 && cc.wrong_length == 0, "no unknown or malformed frame");
  std::uint32_t drive_drops = 0, fewest_syncs = dt->drive[0].syncs;
  for (const Drive& d : dt->drive) {
    drive_drops += d.ep.rx_dropped();
    fewest_syncs = d.syncs < fewest_syncs ? d.syncs : fewest_syncs;
  }
  std::printf("  drives: fewest SYNCs seen %u of %d, frames their sockets dropped %u\n", fewest_syncs, cycles, drive_drops);
  check(drive_drops == 0, "the drives' sockets dropped no frame");
  check(dt->drive[0].torque_permille != 0 && fewest_syncs >= static_cast<std::uint32_t>(cycles), "drives applied torque on every SYNC");
  // No assertion on the period: one emulated CPU runs the master, the drives and ASan.
  check(cc.tx_frames >= static_cast<std::uint32_t>(cycles) * (c.pdos.shared_rpdo ? 2u : 3u), "every cycle's RPDOs and SYNC went out");
}

void fault_run(CanMasterConfig c, const char* if0) {
  std::printf("--- fault: drive 2 goes silent\n");
  std::snprintf(c.interfaces[0].name, sizeof c.interfaces[0].name, "%s", if0);
  c.timing.sdo_timeout_us = 1000000;
  c.timing.enable_timeout_us = 2000000;
  c.timing.heartbeat_timeout_us = 2000000;
  c.timing.max_missed_cycles = 20;
  auto dt = std::make_unique<DriveThread>();
  SocketCanTransport master;
  SocketCanTransport* tp[1] = {&master};
  bool opened = open_or_report(master, if0, true);
  for (int d = 0; d < 4; ++d) {
    dt->drive[d].node = c.drives[d].node_id;
    dt->drive[d].rated_torque_mnm = c.drives[d].rated_torque_mnm;
    dt->drive[d].fd = true;
    opened = opened && open_or_report(dt->drive[d].ep, if0, true, kDriveReceiveBuffer);
  }
  if (!opened) {
    check(false, "open sockets");
    return;
  }
  dt->run();
  auto b = std::make_unique<Backend>(c, tp, 1);
  if (b->configure() != HalStatus::kOk || b->enable() != HalStatus::kOk) {
    check(false, b->last_error().detail.c_str());
    dt->join();
    return;
  }
  Backend::State s;
  Backend::Command cmd;
  cmd.enable_mask = 0xF;
  CycleSchedule schedule(b->now_us());
  int fault_cycle = -1;
  for (int k = 0; k < 1000 && fault_cycle < 0; ++k) {
    schedule.wait_next(b->now_us());
    if (k == 100) dt->drive[2].silent = true;
    if (b->read(s) == HalStatus::kDeviceFault) fault_cycle = k;
    b->write(cmd);
  }
  for (int k = 0; k < 5; ++k) {  // the reaction goes out with these writes
    sleep_until(b->now_us() + 1000);
    b->read(s);
    b->write(cmd);
  }
  sleep_until(b->now_us() + 50000);
  dt->join();
  std::printf("  fault %s on drives[%d] at cycle %d (silence from cycle 100, limit 20 missed cycles; schedule restarted "
              "after %d stalls)\n",
              to_string(b->fault()), b->fault_drive(), fault_cycle, schedule.restarts());
  check(b->fault() == CanFault::kTpdoTimeout && b->fault_drive() == 2, "a silent drive is detected as kTpdoTimeout on that drive");
  check(fault_cycle >= 115 && fault_cycle <= 130, "detected after about max_missed_cycles (+ the SYNCs in flight)");
  check(dt->drive[0].quick_stops_seen > 0 && dt->drive[0].torque_permille == 0, "the other drives got quick stop and zero torque");
}

}  // namespace

// Host side: decodes `candump -L` lines "(t) vcan0 080#" / "(t) vcan0 200##1<hex>" on its own
// (no project code) and compares them with what the master and the drives sent and counted.
int decode(const char* log_path, const char* summary_path) {
  unsigned syncs = 0, tpdos = 0, rpdos = 0, master_cycle_frames = 0, drive0_dropped = 0;
  int cycles = 0;
  std::FILE* sf = std::fopen(summary_path, "r");
  if (sf == nullptr || std::fscanf(sf, "syncs %u tpdos %u rpdos %u cycles %d master_cycle_frames %u drive0_rx_dropped %u", &syncs,
                                   &tpdos, &rpdos, &cycles, &master_cycle_frames, &drive0_dropped) != 6) {
    std::printf("FAIL: cannot read %s\n", summary_path);
    return 1;
  }
  std::fclose(sf);
  std::FILE* lf = std::fopen(log_path, "r");
  if (lf == nullptr) {
    std::printf("FAIL: cannot open %s\n", log_path);
    return 1;
  }
  unsigned n_sync = 0, n_tpdo = 0, n_rpdo = 0, n_nmt = 0, n_sdo_req = 0, n_sdo_resp = 0, n_hb = 0, bad_tpdo = 0, bad_rpdo = 0, other = 0;
  unsigned torque_changes = 0;
  int last_torque0 = 0;
  char line[512];
  while (std::fgets(line, sizeof line, lf)) {
    char iface[32], frame[300];
    double t = 0;
    if (std::sscanf(line, "(%lf) %31s %299s", &t, iface, frame) != 3) continue;
    char* hash = std::strchr(frame, '#');
    if (hash == nullptr) continue;
    *hash = '\0';
    const unsigned id = static_cast<unsigned>(std::strtoul(frame, nullptr, 16));
    const bool fd = hash[1] == '#';
    const char* hex = fd ? hash + 3 : hash + 1;  // FD: "##<flags nibble><data>"
    const int fd_flags = fd ? static_cast<int>(std::strtol(std::string(1, hash[2]).c_str(), nullptr, 16)) : 0;
    const bool brs = (fd_flags & 0x1) != 0;  // CANFD_BRS (0x4 = CANFD_FDF on newer kernels)
    const int len = static_cast<int>(std::strlen(hex)) / 2;
    auto byte = [&](int i) { return static_cast<int>(std::strtoul(std::string(hex + 2 * i, 2).c_str(), nullptr, 16)); };
    if (id == 0x080 && len == 0 && !fd) {
      ++n_sync;
    } else if (id >= 0x181 && id <= 0x184) {
      ++n_tpdo;
      if (!fd || !brs || len != 12) ++bad_tpdo;
    } else if (id == 0x200) {
      ++n_rpdo;
      if (!fd || !brs || len != 16) {
        ++bad_rpdo;
      } else {
        const int torque0 = static_cast<std::int16_t>(byte(2) | (byte(3) << 8));  // slot 0: controlword, torque
        if (torque0 != last_torque0) ++torque_changes;
        last_torque0 = torque0;
      }
    } else if (id == 0x000) {
      ++n_nmt;
    } else if (id >= 0x601 && id <= 0x604) {
      ++n_sdo_req;
    } else if (id >= 0x581 && id <= 0x584) {
      ++n_sdo_resp;
    } else if (id >= 0x701 && id <= 0x704) {
      ++n_hb;
    } else {
      ++other;
    }
  }
  std::fclose(lf);
  std::printf("candump: %u SYNC, %u shared RPDO, %u TPDO, %u NMT, %u/%u SDO request/response, %u heartbeats, %u other\n", n_sync, n_rpdo,
              n_tpdo, n_nmt, n_sdo_req, n_sdo_resp, n_hb, other);
  std::printf("master:  %u SYNC + RPDO frames sent; drive 0 received %u SYNC, %u RPDO (its socket dropped %u); drives sent %u TPDO over %d "
              "cycles; torque of joint 0 changed %u times\n",
              master_cycle_frames, syncs, rpdos, drive0_dropped, tpdos, cycles, torque_changes);
  // candump itself drops frames on the single emulated CPU (seen: 30-100 % of the cycle frames
  // logged, run to run), so the log is checked for what it holds, not for completeness; the
  // master's own counts (every TPDO the drives sent decoded) are the loss check.
  std::printf("captured by candump: %.0f %% of the SYNC + RPDO frames sent\n",
              master_cycle_frames ? 100.0 * (n_sync + n_rpdo) / master_cycle_frames : 0.0);
  check(n_sync > 0 && n_rpdo > 0 && n_sync + n_rpdo <= master_cycle_frames && n_tpdo <= tpdos,
        "the log holds SYNC, RPDO and TPDO frames, never more than were sent");
  check(bad_tpdo == 0, "every logged TPDO is a 12-byte FD frame with BRS");
  check(bad_rpdo == 0, "every logged shared RPDO is a 16-byte FD frame with BRS");
  check(n_nmt == 8, "NMT: reset communication + start for each of the 4 drives");
  check(n_sdo_req == n_sdo_resp && n_sdo_req > 4 * 20, "every SDO request answered");
  check(other == 0, "no unexpected identifiers");
  check(torque_changes >= 1, "the commanded torque (sign flips every 100 cycles) is seen changing on the wire");
  return g_failures == 0 ? 0 : 1;
}

int main(int argc, char** argv) {
  if (argc == 4 && std::strcmp(argv[1], "decode") == 0) return decode(argv[2], argv[3]);
  if (argc == 4 && std::strcmp(argv[1], "loop") == 0) {
    CanMasterConfig fd;
    if (!load_can_config(NLDO_CAN_CONFIG_DIR "/scara_fd_shared_rpdo.json", fd).ok()) return 1;
    backend_run("CAN FD, one bus, shared RPDO (recorded)", fd, argv[2], argv[2], 1000, argv[3]);
    return g_failures == 0 ? 0 : 1;
  }
  if (argc != 4) {
    std::fprintf(stderr, "usage: nldo_can_vcan_check <vcan0> <vcan1> <vcan2-rate-limited>\n");
    return 2;
  }
  transport_checks(argv[1], argv[3]);
  CanMasterConfig fd, classic;
  const ConfigError e1 = load_can_config(NLDO_CAN_CONFIG_DIR "/scara_fd_shared_rpdo.json", fd);
  const ConfigError e2 = load_can_config(NLDO_CAN_CONFIG_DIR "/scara_classic_two_buses.json", classic);
  check(e1.ok() && e2.ok(), "example configurations load");
  if (e1.ok() && e2.ok()) {
    backend_run("CAN FD, one bus, shared RPDO", fd, argv[1], argv[2], 2000);
    backend_run("classic CAN, two buses", classic, argv[1], argv[2], 2000);
    fault_run(fd, argv[1]);
  }
  std::printf("%s: %d failure(s)\n", g_failures == 0 ? "ALL PASSED" : "FAILED", g_failures);
  return g_failures == 0 ? 0 : 1;
}
