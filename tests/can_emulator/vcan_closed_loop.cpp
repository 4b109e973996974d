// The SCARA closed loop over a real SocketCAN interface (vcan0 inside the test VM,
// toolchain/vcan-vm/run.sh): the controller (ControlLoop + CanBackend over SocketCanTransport,
// host clock, an absolute clock_nanosleep schedule of period_us) in the main thread and the
// drive emulator (DriveEmulator over its own SocketCanTransport on the same vcan0, SCARA plant
// stepped per SYNC) in a second thread, for the full pick-and-place (T = 10 s). Under TCG a
// cycle costs 0.7-1.3 ms of the VM's one CPU, so the ctest runs at a 2 ms real period
// (CMakeLists.txt and toolchain/vcan-vm/README.md have the figures; `profile` measures the
// ingredients).
//
//   vcan_closed_loop vm <iface> <outdir> [period_us [until_s]]
//                                          in the VM: runs it, writes <outdir>/result.txt
//                                          (with the CPU cost per cycle of each thread)
//   vcan_closed_loop check <outdir>        on the host: decodes <outdir>/candump.log with its
//                                          own parser, checks it against result.txt, runs the
//                                          in-process reference and compares the RMS
//   vcan_closed_loop profile <iface>       in the VM: the cost of a clock read, a system call,
//                                          a plant period, an in-process cycle, a vcan send +
//                                          receive, and candump's receive-buffer capacity
//
// The plant is stepped by the SYNC (PlantClock::kSync), so a run in which every TPDO set
// arrives before the next read() is, up to the CAN quantisation, the in-process run with the
// CST delay (see test_can_closed_loop.cpp); emulation jitter then shows only as late cycles,
// which the controller holds (counted) instead of stepping on an old sample.
#include <linux/can.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <pthread.h>
#include <sched.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/syscall.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <cinttypes>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "nldo_hal/can/can_backend.hpp"
#include "nldo_hal/monotonic_clock.hpp"
#include "nldo_hal/can/socketcan_transport.hpp"
#include "nldo_sim/can/drive_emulator.hpp"
#include "scara_can_rig.hpp"

namespace {

using namespace nldo;
using namespace nldo::test::can_rig;
using hal::MonotonicClock;
using hal::can::SocketCanTransport;
using Emu = sim::can::DriveEmulator<4, SocketCanTransport>;
using Backend = hal::can::CanBackend<4, double, SocketCanTransport, MonotonicClock>;
using Loop = fw::ControlLoop<Backend, Ctl, 16>;

// The master's cycle and the observer gain it allows (test_can_closed_loop.cpp):
//   sync_after_write  Y = 40 I (the CST period of delay: dt lambda_max < 1), compared with the
//                     in-process run over the plant that applies each torque one period late;
//   sync_before_read  Y = 95.8 I, the paper's (no delay: dt lambda_max < 2), compared with the
//                     plain SimBackend run.
struct CycleChoice {
  hal::can::CanCycle cycle = hal::can::CanCycle::kSyncAfterWrite;
  double y = 40.0;
};
bool parse_cycle(const std::string& name, CycleChoice& out) {
  if (name == "sync_after_write") out = CycleChoice{hal::can::CanCycle::kSyncAfterWrite, 40.0};
  else if (name == "sync_before_read") out = CycleChoice{hal::can::CanCycle::kSyncBeforeRead, 95.8};
  else return false;
  return true;
}

// After a late wake-up the loop keeps its absolute schedule and catches up (the next
// clock_nanosleep returns at once) instead of restarting it, so the average period measures
// whether the VM sustains the period, not how long the host stalled it: under TCG on a shared
// 2-core host qemu is descheduled for up to a few hundred ms (measured max lateness 18-252
// ms, once 1002 ms), and with a restart after every stall over two periods the average grew
// by 9-24 % at 2 ms although the VM was ~60 % busy. Catching up is safe here: the plant steps
// one period per SYNC, whatever the real time, and the controller yields to the drives after
// each cycle, so each burst cycle still reads a complete answer. Only a lag over 1 s (the
// heartbeat timeout) restarts the schedule (counted: rebased), and the time such a stall took
// (rebased_lag_us; one CI run: 4.28 s) is not the VM's period: the average leaves it out.
constexpr double kMaxLagUs = 1000000.0;

int fail(const char* what) {
  std::printf("FAIL: %s\n", what);
  return 1;
}

// Emulation under TCG stalls for 3-20 ms at times (docs/can.md, vcan in QEMU): the master
// tolerates that many missed cycles and the loop that much sample age before it faults.
// sync_before_read: read() waits at most 900 us for the TPDOs (the machine's period is the
// simulated 1 ms, and the wait must stay below it; the drive thread's poll and plant step take
// ~0.3-0.9 ms of the VM's CPU after the SYNC; a later answer is a held cycle, counted).
hal::can::CanMasterConfig vm_machine(const char* iface, hal::can::CanCycle cycle) {
  hal::can::CanMasterConfig m = scara_fd_machine();
  m.timing.cycle = cycle;
  m.timing.tpdo_wait_us = 900;
  std::snprintf(m.interfaces[0].name, sizeof m.interfaces[0].name, "%s", iface);
  m.timing.max_missed_cycles = 200;
  m.timing.heartbeat_timeout_us = 1000000;
  m.timing.enable_timeout_us = 2000000;
  return m;
}

// Both threads SCHED_FIFO at the same priority (best effort: without the privilege the run is
// merely more jittery). Measured in the VM at 1 ms, full manoeuvre: with the drives above the
// controller, each of the 5 frames of the controller's one sendmmsg woke and preempted the
// drive thread (5.04 polls per cycle, 886 us of drive-thread CPU per cycle); at equal priority
// nobody preempts, the drive thread runs once the controller sleeps and handles the SYNC
// period in one poll (1.00 per cycle, 540 us).
void set_realtime(const char* who) {
  sched_param sp{};
  sp.sched_priority = 50;
  if (pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp) != 0)
    std::printf("%s: SCHED_FIFO refused, running SCHED_OTHER\n", who);
}

// The kernel's softirq thread of each CPU at the loop's FIFO priority (best effort). Once
// ksoftirqd is woken, the kernel leaves network receive processing to it, so frames sent by one
// thread wait in the backlog until ksoftirqd runs; as SCHED_OTHER it runs only when both FIFO
// threads sleep, which a loop catching up after a stall does not: its reads then find no
// answer (held cycles: 15 and 69 of 10001 in two runs at 2 ms on a busy host). At the same
// FIFO priority the controller's yield after each cycle lets it run before the next read.
void softirq_threads_realtime() {
  for (int cpu = 0; cpu < 64; ++cpu) {
    char want[32];
    std::snprintf(want, sizeof want, "ksoftirqd/%d", cpu);
    bool found = false;
    for (int pid = 2; pid < 4096 && !found; ++pid) {  // kernel threads start early: small pids
      char path[64], comm[64] = {};
      std::snprintf(path, sizeof path, "/proc/%d/comm", pid);
      std::FILE* f = std::fopen(path, "r");
      if (!f) continue;
      found = std::fscanf(f, "%63s", comm) == 1 && std::strcmp(comm, want) == 0;
      std::fclose(f);
      if (found) {
        sched_param sp{};
        sp.sched_priority = 50;
        if (sched_setscheduler(pid, SCHED_FIFO, &sp) != 0) std::printf("%s: SCHED_FIFO refused\n", want);
      }
    }
    if (!found) break;
  }
}

int run_vm(const char* iface, const std::string& outdir, long period_us, double until_s, const CycleChoice& choice) {
  const hal::can::CanMasterConfig machine = vm_machine(iface, choice.cycle);
  const double kY = choice.y;
  hal::can::SocketCanOptions so;
  so.fd = true;
  so.receive_buffer_bytes = 1 << 20;
  auto drive_side = std::make_unique<SocketCanTransport>();
  auto master_side = std::make_unique<SocketCanTransport>();
  if (!drive_side->open(iface, so).ok() || !master_side->open(iface, so).ok()) return fail("open the interface twice");

  // The emulator thread.
  const model::Scara<double> plant_model;
  auto plant = std::make_unique<Plant>(plant_model, sim::scara_friction_table2(), 2.0, 10);
  Coupling coupling(*plant, kPeriodS, sim::can::PlantClock::kSync);
  auto emu = std::make_unique<Emu>();
  Emu::Config ec;
  if (!sim::can::emulator_config_from(machine, ec)) return fail("emulator configuration from the machine");
  SocketCanTransport* dbus[] = {drive_side.get()};
  if (!emu->configure(ec, dbus, 1).ok()) return fail("emulator configure");
  coupling.publish(*emu);
  const MonotonicClock clock;
  std::atomic<bool> stop{false};
  emu->power_on();
  emu->poll(clock.now_us());
  // Where the time goes (written to result.txt): wall time inside poll() and inside the plant
  // step (the drive thread runs SCHED_FIFO above the controller, so on one vCPU nothing
  // preempts it: wall = its CPU time), and each thread's CPU time and context switches.
  std::uint64_t poll_us = 0, plant_us = 0, polls = 0;
  rusage drive_ru{};
  auto timed_coupling = [&](Emu& e) {
    const std::uint64_t t0 = clock.now_us();
    coupling(e);
    plant_us += clock.now_us() - t0;
  };
  std::thread drives([&] {
    set_realtime("drive");
    while (!stop.load(std::memory_order_relaxed)) {
      const std::uint64_t t0 = clock.now_us();
      emu->poll(t0, timed_coupling);
      poll_us += clock.now_us() - t0;
      ++polls;
      drive_side->wait_readable(2000);
    }
    getrusage(RUSAGE_THREAD, &drive_ru);
  });

  // The controller.
  SocketCanTransport* mbus[] = {master_side.get()};
  auto backend = std::make_unique<Backend>(machine, mbus, 1, clock);
  const model::Scara<double> ctl_model;
  Ctl ctl(ctl_model);
  auto loop = std::make_unique<Loop>(*backend, ctl);
  Loop::Config lc;
  // Sample age: the host stalls the whole VM for up to 1.0 s on this shared machine (measured
  // max lateness 18-1002 ms); at 100 ms a 276 ms stall between a SYNC and its answer faulted
  // the loop. 1 s = the heartbeat timeout. Lost frames are counted exactly by the check.
  lc.timeout_us = 1000000;
  lc.max_stale_cycles = 100;
  const std::uint64_t t_configure = clock.now_us();
  const fw::LoopError ce = loop->configure(lc, nldo_config(kY));
  const std::uint64_t t_configured = clock.now_us();
  if (ce != fw::LoopError::kNone) {
    stop = true;
    drives.join();
    std::printf("configure: %s\n", backend->last_error().detail.c_str());
    return fail("loop configure");
  }
  set_realtime("controller");
  softirq_threads_realtime();
  loop->request_enable();

  const long n = std::lround(until_s / kPeriodS);
  V4 sum = V4::Zero();
  long running = 0, held = 0, late_wakeups = 0, rebased = 0;
  double max_late_us = 0.0, rebased_lag_us = 0.0;
  timespec next{};
  clock_gettime(CLOCK_MONOTONIC, &next);
  std::uint64_t first_us = 0, last_us = 0;
  long k = 0;
  bool faulted = false;
  std::string why;
  for (long cycle = 0; k <= n; ++cycle) {
    next.tv_nsec += period_us * 1000;
    if (next.tv_nsec >= 1000000000) {
      next.tv_nsec -= 1000000000;
      ++next.tv_sec;
    }
    clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, nullptr);
    const std::uint64_t now = clock.now_us();
    const double late = static_cast<double>(now) - (static_cast<double>(next.tv_sec) * 1e6 + static_cast<double>(next.tv_nsec) * 1e-3);
    if (late > static_cast<double>(period_us)) ++late_wakeups;
    if (late > max_late_us) max_late_us = late;
    const double t = static_cast<double>(k) * kPeriodS;
    const auto c = loop->cycle(reference_at(t));
    // The drives answer before the next read, as drives with their own CPUs would: when this
    // cycle ran late, clock_nanosleep returns at once without yielding, and at equal FIFO
    // priority the drive thread would not run before the next read (a held cycle). Measured
    // without this at a 2 ms period: 79 held cycles of 10001.
    sched_yield();
    Loop::Record rec;
    while (loop->telemetry().pop(rec)) {
    }
    if (c.state == fw::LoopState::kFault) {
      faulted = true;
      char buf[256];
      backend->format_fault(buf, sizeof buf);
      char more[200];
      const fw::LoopCounters& lcn = loop->counters();
      std::snprintf(more, sizeof more, " (cycle %ld, read %s, missing %" PRIu64 ", stale %" PRIu64 ", held %" PRIu64 ", t = %.1f ms after configure)", cycle,
                    hal::to_string(c.read_status), lcn.missing_samples, lcn.stale_samples, lcn.held_cycles,
                    static_cast<double>(now - t_configured) * 1e-3);
      why = std::string(fw::to_string(c.error)) + ": " + buf + more;
      break;
    }
    if (c.state != fw::LoopState::kRunning) continue;  // not yet enabled
    if (k == 0) {  // enable() ran its handshake inside this cycle: the schedule starts here
      clock_gettime(CLOCK_MONOTONIC, &next);
      first_us = clock.now_us();
      late_wakeups = 0;
      max_late_us = 0.0;
    } else if (late > kMaxLagUs) {
      clock_gettime(CLOCK_MONOTONIC, &next);  // a pathological stall: restart the schedule
      ++rebased;
      rebased_lag_us += late;
    }
    last_us = now;
    if (c.held) {
      ++held;  // the reference time still advances: the manoeuvre is real time
    } else {
      sum += (reference_at(t).q - loop->last_sample().q).cwiseAbs2();
      ++running;
    }
    ++k;
    (void)cycle;
  }
  // Let the last SYNC be answered, then stop the drives.
  const std::uint64_t end_wait = clock.now_us() + 20000;
  while (clock.now_us() < end_wait) master_side->wait_readable(1000);
  stop = true;
  drives.join();
  rusage main_ru{};
  getrusage(RUSAGE_THREAD, &main_ru);
  const auto cpu_us = [](const rusage& u) {
    return static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) * 1e6 + static_cast<double>(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
  };
  const auto sys_us = [](const rusage& u) { return static_cast<double>(u.ru_stime.tv_sec) * 1e6 + static_cast<double>(u.ru_stime.tv_usec); };

  const hal::can::CanCounters& cc = backend->can_counters();
  const V4 rms = running > 0 ? V4((sum / static_cast<double>(running)).cwiseSqrt()) : V4::Zero();
  const double run_s = static_cast<double>(last_us - first_us) * 1e-6;
  const double avg_period_us = k > 1 ? (run_s * 1e6 - rebased_lag_us) / static_cast<double>(k - 1) : 0.0;
  std::ofstream out(outdir + "/result.txt");
  out.precision(9);
  out << "cycle " << hal::can::to_string(choice.cycle) << "\n";
  out << "faulted " << (faulted ? 1 : 0) << "\nperiod_us " << period_us << "\nuntil_s " << until_s << "\n"
      << "configure_ms " << static_cast<double>(t_configured - t_configure) * 1e-3 << "\n"
      << "cycles " << k << "\nrunning " << running << "\nheld " << held << "\n"
      << "avg_period_us " << avg_period_us << "\n"
      << "late_wakeups " << late_wakeups << "\nmax_late_us " << max_late_us << "\nrebased " << rebased << "\n"
      << "rebased_lag_us " << rebased_lag_us << "\n"
      << "rms " << rms(0) << " " << rms(1) << " " << rms(2) << " " << rms(3) << "\n"
      << "master_rx " << cc.rx_frames << "\nmaster_tx " << cc.tx_frames << "\nmaster_tpdos " << cc.tpdos << "\n"
      << "master_missed " << cc.missed_tpdo_cycles << "\nmaster_wrong_length " << cc.wrong_length << "\n"
      << "master_unknown " << cc.unknown_ids << "\nmaster_tx_failures " << cc.tx_failures << "\n"
      << "master_kernel_drops " << master_side->rx_dropped() << "\ndrive_kernel_drops " << drive_side->rx_dropped() << "\n"
      << "emu_periods " << emu->periods() << "\nemu_rx_malformed " << emu->bus_counters(0).rx_malformed << "\n"
      << "emu_tx_dropped " << emu->bus_counters(0).tx_dropped << "\n";
  std::uint32_t tpdos = 0, beats_sent = 0, beats_missed = 0;
  for (int i = 0; i < 4; ++i) {
    tpdos += emu->counters(i).tpdos_sent;
    beats_sent += emu->counters(i).heartbeats_sent;
    beats_missed += emu->counters(i).heartbeats_missed;
  }
  const double kd = k > 0 ? static_cast<double>(k) : 1.0;
  out << "cost_main_cpu_us_per_cycle " << cpu_us(main_ru) / kd << "\ncost_main_sys_us_per_cycle " << sys_us(main_ru) / kd << "\n"
      << "cost_drive_cpu_us_per_cycle " << cpu_us(drive_ru) / kd << "\ncost_drive_sys_us_per_cycle " << sys_us(drive_ru) / kd << "\n"
      << "cost_poll_us_per_cycle " << static_cast<double>(poll_us) / kd << "\ncost_plant_us_per_cycle " << static_cast<double>(plant_us) / kd << "\n"
      << "polls_per_cycle " << static_cast<double>(polls) / kd << "\n"
      << "main_ctx_switches " << main_ru.ru_nvcsw << " " << main_ru.ru_nivcsw << "\ndrive_ctx_switches " << drive_ru.ru_nvcsw << " "
      << drive_ru.ru_nivcsw << "\n";
  out << "emu_tpdos " << tpdos << "\nemu_heartbeats " << beats_sent << "\nemu_heartbeats_missed " << beats_missed << "\n";
  out.close();
  std::printf("vcan closed loop: %ld cycles (%ld held), %.3f s, average period %.1f us, %ld late wake-ups (max %.0f us), "
              "%ld stall(s) over 1 s left out (%.0f us)\n",
              k, held, run_s, avg_period_us, late_wakeups, max_late_us,
              rebased, rebased_lag_us);
  std::printf("  master rx %" PRIu64 " tx %" PRIu64 ", TPDOs %" PRIu64 ", missed %" PRIu64 "; emulator TPDOs %u; RMS %.4e %.4e %.4e %.4e\n", cc.rx_frames, cc.tx_frames,
              cc.tpdos, cc.missed_tpdo_cycles, tpdos, rms(0), rms(1), rms(2), rms(3));
  std::printf("  CPU per cycle: controller thread %.0f us (%.0f sys), drive thread %.0f us (%.0f sys; poll %.0f, plant %.0f), %.2f polls per cycle\n",
              cpu_us(main_ru) / kd, sys_us(main_ru) / kd, cpu_us(drive_ru) / kd, sys_us(drive_ru) / kd, static_cast<double>(poll_us) / kd,
              static_cast<double>(plant_us) / kd, static_cast<double>(polls) / kd);
  if (faulted) {
    std::printf("fault: %s\n", why.c_str());
    return fail("the loop faulted");
  }
  return 0;
}

// ---- profile: the cost of each ingredient of a cycle, alone (run it in the VM) ----------------
double wall_us() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<double>(ts.tv_sec) * 1e6 + static_cast<double>(ts.tv_nsec) * 1e-3;
}

int run_profile(const char* iface) {
  char cs[64] = "?";
  if (std::FILE* f = std::fopen("/sys/devices/system/clocksource/clocksource0/current_clocksource", "r")) {
    if (std::fscanf(f, "%63s", cs) != 1) cs[0] = '?';
    std::fclose(f);
  }
  std::printf("profile: clocksource %s\n", cs);
  const MonotonicClock clock;
  {
    constexpr int n = 200000;
    std::uint64_t acc = 0;
    const double t0 = wall_us();
    for (int i = 0; i < n; ++i) acc += clock.now_us();
    std::printf("profile: clock_gettime(MONOTONIC) %.3f us per call (%llu)\n", (wall_us() - t0) / n, static_cast<unsigned long long>(acc & 1));
  }
  {
    constexpr int n = 20000;
    const double t0 = wall_us();
    for (int i = 0; i < n; ++i) syscall(SYS_getppid);
    std::printf("profile: syscall getppid %.3f us per call\n", (wall_us() - t0) / n);
  }
  {
    constexpr int n = 20000;
    timespec ts{};
    const double t0 = wall_us();
    for (int i = 0; i < n; ++i) clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    std::printf("profile: clock_gettime(THREAD_CPUTIME) %.3f us per call\n", (wall_us() - t0) / n);
  }
  {
    const model::Scara<double> m;
    Plant plant(m, sim::scara_friction_table2(), 2.0, 10);
    constexpr int n = 1000;
    const V4 tau = (V4() << 5.0, 2.0, 1.0, 0.2).finished();
    const double t0 = wall_us();
    for (int i = 0; i < n; ++i) plant.advance(i % 200 < 100 ? tau : V4(-tau), kPeriodS);
    std::printf("profile: plant advance (10 RK4 substeps, stick-slip) %.1f us per 1 ms period (q0 %.3f)\n", (wall_us() - t0) / n,
                plant.state().q(0));
  }
  {
    const model::Scara<double> m;
    Plant plant(m, sim::scara_friction_table2(), 2.0, 10);
    DelayedPlant delayed(plant);
    const double t0 = wall_us();
    const RunResult r = run_sim_backend(delayed, CycleChoice{}.y, 1.0);
    std::printf("profile: in-process SimBackend loop (plant + controller) %.1f us per cycle over %ld cycles (%s)\n",
                (wall_us() - t0) / static_cast<double>(r.cycles > 0 ? r.cycles : 1), r.cycles, r.ok ? "ok" : r.message.c_str());
  }
  {
    hal::can::SocketCanOptions so;
    so.fd = true;
    SocketCanTransport a, b;
    if (!a.open(iface, so).ok() || !b.open(iface, so).ok()) return fail("open the interface twice");
    hal::can::CanFrame f[5] = {};
    for (int i = 0; i < 5; ++i) {
      f[i].id = 0x201u + static_cast<std::uint32_t>(i);
      f[i].len = 8;
    }
    hal::can::CanFrame rx[64];
    constexpr int n = 2000;
    long got = 0;
    const double t0 = wall_us();
    for (int i = 0; i < n; ++i) {
      a.send(f, 5);
      got += b.receive(rx, 64).frames;
    }
    std::printf("profile: sendmmsg of 5 frames + recvmmsg on another socket %.1f us per pair (%ld of %d frames)\n", (wall_us() - t0) / n,
                got, 5 * n);
    // How many 12-byte CAN FD frames (the TPDOs) a socket with candump's receive buffer
    // (-r 4194304: SO_RCVBUFFORCE) holds before the kernel drops: send more, read them all.
    const int s = ::socket(PF_CAN, SOCK_RAW, CAN_RAW);
    const int on = 1, bytes = 4194304;
    sockaddr_can addr{};
    addr.can_family = AF_CAN;
    addr.can_ifindex = static_cast<int>(if_nametoindex(iface));
    if (s < 0 || ::setsockopt(s, SOL_CAN_RAW, CAN_RAW_FD_FRAMES, &on, sizeof on) != 0 ||
        ::setsockopt(s, SOL_SOCKET, SO_RCVBUFFORCE, &bytes, sizeof bytes) != 0 ||
        ::bind(s, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0)
      return fail("candump-like socket");
    hal::can::CanFrame t[64] = {};
    for (auto& fr : t) {
      fr.id = 0x181;
      fr.len = 12;
      fr.flags = hal::can::kFrameFd;
    }
    constexpr int sent = 64 * 400;
    for (int i = 0; i < sent / 64; ++i) a.send(t, 64);
    long held = 0;
    canfd_frame one{};
    while (::recv(s, &one, sizeof one, MSG_DONTWAIT) > 0) ++held;
    ::close(s);
    std::printf("profile: a socket with SO_RCVBUFFORCE %d holds %ld of %d queued 12-byte FD frames\n", bytes, held, sent);
  }
  return 0;
}

// ---- host side ------------------------------------------------------------------------------
std::map<std::string, std::string> read_result(const std::string& path) {
  std::map<std::string, std::string> r;
  std::ifstream in(path);
  std::string line;
  while (std::getline(in, line)) {
    const std::size_t sp = line.find(' ');
    if (sp != std::string::npos) r[line.substr(0, sp)] = line.substr(sp + 1);
  }
  return r;
}

// One `candump -L` line: "(sec.usec) iface ID#HEX" (classic) or "ID##F HEX" (FD: one flags
// nibble, then the data). Written here from the log format, without can-utils' code.
struct LogFrame {
  double t = 0.0;
  std::uint32_t id = 0;
  bool fd = false;
  int len = 0;
  std::uint8_t data[64] = {};
};

bool parse_line(const std::string& line, LogFrame& f) {
  std::istringstream in(line);
  std::string ts, iface, body;
  if (!(in >> ts >> iface >> body) || ts.size() < 3 || ts.front() != '(') return false;
  f.t = std::strtod(ts.c_str() + 1, nullptr);
  const std::size_t hash = body.find('#');
  if (hash == std::string::npos || hash == 0 || hash > 8) return false;
  f.id = static_cast<std::uint32_t>(std::strtoul(body.substr(0, hash).c_str(), nullptr, 16));
  std::size_t at = hash + 1;
  f.fd = at < body.size() && body[at] == '#';
  if (f.fd) at += 2;  // '#' and the flags nibble
  const std::string hex = body.substr(at);
  if (hex.size() % 2 != 0 || hex.size() > 128) return false;
  f.len = static_cast<int>(hex.size() / 2);
  for (int i = 0; i < f.len; ++i) f.data[i] = static_cast<std::uint8_t>(std::strtoul(hex.substr(2 * static_cast<std::size_t>(i), 2).c_str(), nullptr, 16));
  return true;
}

int check(const std::string& outdir) {
  int failures = 0;
  auto expect = [&](bool ok, const std::string& what) {
    std::printf("%s: %s\n", ok ? "ok  " : "FAIL", what.c_str());
    if (!ok) ++failures;
  };
  std::map<std::string, std::string> r = read_result(outdir + "/result.txt");
  if (r.empty()) return fail("result.txt missing (did the VM run?)");
  auto num = [&](const char* key) { return std::strtod(r[key].c_str(), nullptr); };
  CycleChoice choice;
  if (!parse_cycle(r["cycle"], choice)) return fail("result.txt: no cycle");
  const bool sync_before_read = choice.cycle == hal::can::CanCycle::kSyncBeforeRead;
  const double kY = choice.y;
  std::printf("cycle %s, Y = %.1f I\n", r["cycle"].c_str(), kY);

  std::ifstream log(outdir + "/candump.log");
  if (!log) return fail("candump.log missing");
  std::string line;
  long lines = 0, bad = 0, syncs = 0, tpdos = 0, rpdos = 0, beats = 0, bootups = 0, sdo = 0, nmt = 0, emcy = 0, other = 0, bad_tpdo = 0;
  long tpdos_since_sync = 0, sync_groups_short = 0;
  std::map<std::uint32_t, long> per_node_tpdo;
  std::map<std::uint32_t, std::vector<double>> beat_times;  // per node, candump timestamps (s)
  double t_first_sync = 0.0, t_last_sync = 0.0;
  while (std::getline(log, line)) {
    if (line.empty()) continue;
    ++lines;
    LogFrame f;
    if (!parse_line(line, f)) {
      ++bad;
      continue;
    }
    if (f.id == 0x080) {
      if (syncs > 1 && tpdos_since_sync != 4) ++sync_groups_short;  // the previous SYNC's answers
      tpdos_since_sync = 0;
      if (syncs == 0) t_first_sync = f.t;
      t_last_sync = f.t;
      ++syncs;
    } else if (f.id >= 0x181 && f.id <= 0x184) {
      ++tpdos;
      ++tpdos_since_sync;
      ++per_node_tpdo[f.id - 0x180];
      // fd_pdo_set: statusword + position + velocity = 10 bytes in a 12-byte FD frame
      if (!f.fd || f.len != 12) ++bad_tpdo;
    } else if (f.id >= 0x201 && f.id <= 0x204) {
      ++rpdos;
    } else if (f.id >= 0x701 && f.id <= 0x704 && f.len == 1 && f.data[0] == 0x00) {
      ++bootups;  // NMT state 0 = boot-up: power-on and the master's reset communication
    } else if (f.id >= 0x701 && f.id <= 0x704) {
      ++beats;
      beat_times[f.id - 0x700].push_back(f.t);
    } else if ((f.id >= 0x581 && f.id <= 0x584) || (f.id >= 0x601 && f.id <= 0x604)) {
      ++sdo;
    } else if (f.id == 0x000) {
      ++nmt;
    } else if (f.id >= 0x081 && f.id <= 0x084) {
      ++emcy;
    } else {
      ++other;
    }
  }
  const double bus_s = t_last_sync - t_first_sync;
  std::printf("candump: %ld lines: %ld SYNC, %ld TPDO, %ld RPDO, %ld heartbeat, %ld SDO, %ld NMT, %ld EMCY, %ld other; %.0f frames/s over %.3f s\n",
              lines, syncs, tpdos, rpdos, beats, sdo, nmt, emcy, other, bus_s > 0 ? static_cast<double>(lines) / bus_s : 0.0, bus_s);
  std::printf("result: cycles %s held %s avg_period_us %s late_wakeups %s max_late_us %s rebased %s (%s us left out) configure_ms %s\n",
              r["cycles"].c_str(), r["held"].c_str(), r["avg_period_us"].c_str(), r["late_wakeups"].c_str(), r["max_late_us"].c_str(),
              r["rebased"].c_str(), r["rebased_lag_us"].c_str(), r["configure_ms"].c_str());
  expect(num("faulted") == 0, "the loop ran the whole manoeuvre without a fault");
  expect(bad == 0, "every candump line parses");
  expect(other == 0 && emcy == 0, "no frame on an unexpected id, no EMCY");
  expect(bad_tpdo == 0, "every TPDO is a 12-byte CAN FD frame");
  // Lost frames, from the two ends of the bus: every SYNC the master sent (5 frames per
  // period: 4 RPDOs + SYNC) reached the drives, every drive answered each one, and the master
  // decoded every answer but the last SYNC's (sent as the run ended).
  const double periods = num("emu_periods");
  expect(num("emu_tpdos") == 4.0 * periods, "lost frames = 0: the drives answered every SYNC (" + r["emu_tpdos"] + " TPDOs, " +
                                                r["emu_periods"] + " SYNCs)");
  // sync_after_write: every TPDO but the last SYNC's (sent as the run ended); sync_before_read:
  // every one (each read() waits for its own SYNC's).
  const double unanswered = sync_before_read ? 0.0 : 4.0;
  expect(num("master_tpdos") == num("emu_tpdos") - unanswered, "lost frames = 0: the master decoded every TPDO of its SYNCs");
  // The candump log, decoded independently, must hold every cyclic frame the endpoints'
  // counters prove the bus carried. candump drops only when its socket queue overflows: the
  // 4 MiB receive buffer (run.sh: -r 4194304) holds 10923 of these FD frames (measured by
  // `profile` in the VM), 2.4 s of this bus at 2 ms, and candump needs ~20-30 us of CPU per
  // frame. Measured: 78 % dropped when it logged over 9p, 17 % at 1 ms on a busy host before
  // nice -10, 3.9 % once (average period kept, after a 647 ms stall) while it ran SCHED_OTHER
  // below the catching-up real-time threads. With the log on tmpfs and candump at SCHED_FIFO 50
  // (run.sh), 0 in every run. So the bound is 0 (it was 25 %).
  const long logged_pdo = tpdos + rpdos + syncs;
  // sync_before_read: configure() and enable() each end with a zero-torque RPDO set and no
  // SYNC (the next read() sends it), so 2 sets of 4 RPDOs more than SYNC periods.
  const double extra_rpdos = sync_before_read ? 8.0 : 0.0;
  const double sent_pdo = 4.0 * periods + (4.0 * periods + extra_rpdos) + periods;
  const double candump_drops = sent_pdo - static_cast<double>(logged_pdo);
  std::printf("candump dropped %.0f of %.0f cyclic frames (%.3f %%)\n", candump_drops, sent_pdo, 100.0 * candump_drops / sent_pdo);
  expect(candump_drops == 0.0, "the log holds every cyclic frame (SYNC, RPDO, TPDO) that the endpoints counted");
  bool balanced = true;
  for (std::uint32_t node = 1; node <= 4; ++node) balanced = balanced && per_node_tpdo[node] == static_cast<long>(periods);
  expect(balanced, "each node's TPDOs in the log: exactly one per SYNC");
  expect(num("master_wrong_length") == 0 && num("master_unknown") == 0 && num("master_tx_failures") == 0,
         "the master saw no malformed or unknown frame and no send failure");
  expect(num("master_kernel_drops") == 0 && num("drive_kernel_drops") == 0, "no kernel receive drops");
  const double until_s = num("until_s"), period_us = num("period_us");
  expect(num("cycles") == std::round(until_s / kPeriodS) + 1, "one cycle per simulated ms over 0 <= t <= " + r["until_s"] + " s");
  // Average period, not deadlines (emulation jitter). The loop catches up after a stall (see
  // kMaxLagUs), so the average measures whether the VM sustains the period: at 2 ms measured
  // 2000.0-2015 us in all 7 runs with this code (host load 2-2.7, stalls up to 687 ms); at 1 ms
  // 1000.0 us in 3 runs on a quieter host, 1324 and 1493 us in two with the host busier (the VM
  // behind the whole run). Bound 5 %: a cycle costs the VM 0.7-1.3 ms, so a run that fails it
  // is short of CPU (the period too short for the host), not jittery. A stall over 1 s (the
  // host, not the VM: once 4.28 s in CI) restarts the schedule and is left out of the average,
  // counted and printed above.
  expect(std::fabs(num("avg_period_us") - period_us) < 0.05 * period_us, "average period within 5 % of " + r["period_us"] + " us");
  // Heartbeats: the log holds exactly what the drives sent (no candump drops, above); and the
  // producer keeps its 100 ms schedule. The median interval per node is robust to the few
  // intervals a stall stretches; the rest are 100 ms plus the difference of two poll
  // delays, each under the drive thread's 2 ms wait, so the bound is 100 +- 2 ms.
  const double beats_sent = num("emu_heartbeats");
  std::printf("heartbeats: %ld logged, %.0f sent, %.0f missed by the producer (gaps in its thread)\n", beats, beats_sent,
              num("emu_heartbeats_missed"));
  expect(static_cast<double>(beats) == beats_sent,
         "the log holds every heartbeat the drives sent (" + std::to_string(beats) + " of " + r["emu_heartbeats"] + ")");
  // Boot-ups (0x700 + id, state 0) are not heartbeats: each drive sends one at power-on and
  // one after the master's NMT reset communication, both after candump is bound (run.sh).
  expect(bootups == 8, "two boot-up messages per drive, power-on and reset communication (" + std::to_string(bootups) + ")");
  bool beat_period_ok = beat_times.size() == 4;
  for (auto& node_times : beat_times) {
    std::vector<double> gaps;
    for (std::size_t i = 1; i < node_times.second.size(); ++i) gaps.push_back(node_times.second[i] - node_times.second[i - 1]);
    if (gaps.size() < 10) {
      beat_period_ok = false;
      continue;
    }
    std::nth_element(gaps.begin(), gaps.begin() + static_cast<long>(gaps.size() / 2), gaps.end());
    const double median_s = gaps[gaps.size() / 2];
    std::printf("  node %u: %zu heartbeats, median interval %.2f ms\n", node_times.first, node_times.second.size(), median_s * 1e3);
    beat_period_ok = beat_period_ok && std::fabs(median_s - 0.1) <= 0.002;
  }
  expect(beat_period_ok, "every node's heartbeat at the 100 ms producer period (median interval within 2 ms)");
  std::printf("sync groups not of 4 TPDOs (answer after the next SYNC: late, not lost): %ld\n", sync_groups_short);

  // RMS against the in-process run with the CST delay (test_can_closed_loop.cpp). Held cycles
  // (a late TPDO set) are outside the quantisation argument; they are reported, and the run is
  // compared only if they are under 1 % of the cycles.
  const model::Scara<double> plant_model;
  Plant ref_plant(plant_model, sim::scara_friction_table2(), 2.0, 10);
  DelayedPlant delayed(ref_plant);
  const RunResult ref = sync_before_read ? run_sim_backend(ref_plant, kY, until_s) : run_sim_backend(delayed, kY, until_s);
  expect(ref.ok, "the in-process reference ran");
  std::istringstream rs(r["rms"]);
  V4 rms_vm;
  rs >> rms_vm(0) >> rms_vm(1) >> rms_vm(2) >> rms_vm(3);
  const V4 tol = rms_tolerance(vm_machine("vcan0", choice.cycle), kY);
  expect(num("held") <= 0.01 * num("cycles"), "held cycles <= 1 % (" + r["held"] + ")");
  for (int i = 0; i < 4; ++i) {
    char buf[200];
    std::snprintf(buf, sizeof buf, "joint %d RMS (Y = %.1f I): vcan %.4e, in-process (%s) %.4e, |diff| %.2e <= %.2e", i + 1, kY,
                  rms_vm(i), sync_before_read ? "no delay" : "CST delay", ref.rms(i), std::fabs(rms_vm(i) - ref.rms(i)), tol(i));
    expect(std::fabs(rms_vm(i) - ref.rms(i)) <= tol(i), buf);
  }
  return failures == 0 ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  const std::string mode = argc >= 2 ? argv[1] : "";
  if (mode == "vm" && argc >= 4 && argc <= 7) {
    CycleChoice choice;
    if (argc >= 7 && !parse_cycle(argv[6], choice)) return fail("cycle: sync_after_write or sync_before_read");
    return run_vm(argv[2], argv[3], argc >= 5 ? std::atol(argv[4]) : 1000, argc >= 6 ? std::atof(argv[5]) : kDurationS, choice);
  }
  if (mode == "check" && argc == 3) return check(argv[2]);
  if (mode == "profile" && argc == 3) return run_profile(argv[2]);
  std::fprintf(stderr, "usage: %s vm <iface> <outdir> [period_us [until_s [sync_after_write|sync_before_read]]] | check <outdir> | profile <iface>\n",
               argv[0]);
  return 2;
}
