// The bare-metal joint-controller application: the host's control step, unchanged,
//   ControlLoop<ReplayBackend, JointController<Model>>::cycle():
//     read -> validity checks -> observer estimate -> computed torque -> limits -> write
//     -> observer update -> telemetry ring,
// on a recorded input sequence (recorded_input.hpp), with every output's bit pattern folded
// into an FNV-1a digest printed through semihosting. The host twin (tests/cross) compiles this
// same file, so equal digests mean bit-identical outputs on x86-64 and the Cortex-M.
//
// Build variants (one image each; exactly one NLDO_FW_APP_* must be defined):
//   NLDO_FW_APP_SCARA_Q16    the SCARA of the paper in Q16.16 (the Cortex-M3's reason to exist)
//   NLDO_FW_APP_SCARA_FLOAT  the SCARA in float (software float on the M3, FPv4 on the M4F)
//   NLDO_FW_APP_PUMA_FLOAT   a 6-DOF general chain, SerialChain<6, float> of the PUMA 560
//   NLDO_FW_APP_PUMA_Q20     the PUMA 560 with drives, SerialChain<6, Q<20>> (certified F), the
//                            designed Y = 23.2 I, on a recording inside the certified box
//   NLDO_FW_PACED_1KHZ       the real-board pacing: SysTick at 1 kHz from NLDO_FW_CORE_CLOCK_HZ,
//                            one cycle per tick (WFI in between), overruns counted. Without it
//                            the replay runs free and is measured (QEMU -icount shift=0).
//   NLDO_FW_CMSDK_WATCHDOG   (mps2) the hardware watchdog: 2 periods, kicked after every
//                            completed cycle; if the loop stops, the NMI stops the outputs
//                            (ReplayBackend::emergency_stop: torque zero, output stage off)
//                            before it reports. NLDO_FW_WATCHDOG_STALL_AT_CYCLE=k injects a hang
//                            (a loop that never returns) at cycle k: the test of that path.
//
// The run prints (all "name value" lines; the report script parses them):
//   digest        FNV-1a of torque and tau_hat of every cycle (must match the host)
//   step_digest   the same outputs from JointController::step called directly (must equal it)
//   detector_digest  FNV-1a of the collision detector's output of every cycle (its events:
//                 sample, kind, level, joint, isolated link, value and threshold bits; the
//                 step's contact/collision flags), from the loop's supervisor; the detector
//                 stepped alone on the direct step's outputs must give the same (checked)
//   detector_events  events of the run (onsets + releases; the thresholds below make some)
//   detect_ticks_mean_x100 / detect_ticks_max    CollisionDetector::step alone, SysTick ticks
//   ticks_per_2e6_instructions  calibration: SysTick ticks for 2,000,000 known instructions
//   tick_overhead_mean_x100     SysTick ticks of an empty measurement (two reads)
//   cycle_ticks_mean_x100 / cycle_ticks_max      ControlLoop::cycle, SysTick ticks
//   step_ticks_mean_x100 / step_ticks_max        JointController::step alone
//   stack_used_bytes / stack_size_bytes          painted high-water mark of the whole run
//   controller_bytes / loop_bytes / model_bytes  sizeof of the objects (static RAM)
// main() returns the number of failed checks (QEMU's exit status).

#include <cstdint>
#include <cstring>

#include "app_config.hpp"
#include "board.hpp"
#include "nldo/core/constants.hpp"

#ifndef NLDO_FW_CORE_CLOCK_HZ
#define NLDO_FW_CORE_CLOCK_HZ 25000000u  // QEMU mps2: SysTick's processor clock is 25 MHz
#endif

namespace {

namespace rec = nldo::fw::recorded;
using namespace nldo::fw::app;

// The recorded sequence and the study's constant set point.
#if defined(NLDO_FW_APP_PUMA_FLOAT)
const auto& kQRaw = rec::kPumaQRaw;
const auto& kQdRaw = rec::kPumaQdRaw;
constexpr double kSetPoint[kDof] = {0.0, -0.5, 1.0, 0.0, 0.2, 0.0};
#elif defined(NLDO_FW_APP_PUMA_Q20)
const auto& kQRaw = rec::kPumaInBoxQRaw;
const auto& kQdRaw = rec::kPumaInBoxQdRaw;
constexpr double kSetPoint[kDof] = {0.0, -0.5, 1.0, 0.0, 0.2, 0.0};
#else
const auto& kQRaw = rec::kScaraQRaw;
const auto& kQdRaw = rec::kScaraQdRaw;
constexpr double kSetPoint[kDof] = {nldo::kPi / 5, nldo::kPi / 8, 0.01, nldo::kPi / 6};
#endif
static_assert(nldo::fw::recording_fits<Scalar>(kQRaw) && nldo::fw::recording_fits<Scalar>(kQdRaw),
              "the recording overflows the working Q format");

Model make_model() {
#if defined(NLDO_FW_APP_PUMA_FLOAT)
  return Model(nldo::model::puma560_description());
#elif defined(NLDO_FW_APP_PUMA_Q20)
  return Model(nldo::model::puma560_with_drives_description());
#else
  return Model();
#endif
}

typename Controller::Config controller_config() {
  typename Controller::Config cfg;
#if defined(NLDO_FW_APP_PUMA_FLOAT)
  // Y below the sampled-data limit dt * lambda_max(Y M^-1) < 2 (link 6: 3.9e-5 kg m^2).
  cfg.gains.kp = Vector::Constant(Scalar(2));
  cfg.gains.kv = Vector::Constant(Scalar(1.5));
  cfg.observer.y = nldo::observer::scalar_gain<kDof>(0.05);
  cfg.torque_limit = Vector::Constant(Scalar(200));
#elif defined(NLDO_FW_APP_PUMA_Q20)
  // The designed gains of the arm with drives (docs/fixed-point.md, closed loop in Q<20>).
  cfg.gains.kp = Vector::Constant(Scalar(100));
  cfg.gains.kv = Vector::Constant(Scalar(20));
  cfg.observer.y = nldo::observer::scalar_gain<kDof>(23.2);
  cfg.torque_limit = Vector::Constant(Scalar(200));
#else
  // The study's SCARA: Kp = 2 I, Kv = 1.5 I, Y = 95.8 I (errata), 1 kHz.
  cfg.gains.kp = Vector::Constant(Scalar(2));
  cfg.gains.kv = Vector::Constant(Scalar(1.5));
  cfg.observer.y = nldo::observer::scalar_gain<kDof>(95.8);
  cfg.torque_limit = Vector::Constant(Scalar(100));
#endif
  cfg.observer.period_s = 1e-3;
  return cfg;
}

// Detector thresholds for the image: low enough that the recorded motion's tau_d^ crosses
// them (events on the record, to compare), with every threshold part in use.
nldo::contact::DetectorConfig<kDof> detector_config() {
  nldo::contact::DetectorConfig<kDof> c;
  c.level[0].static_part = nldo::Vec<double, kDof>::Constant(0.05);
  c.level[0].velocity_gain = nldo::Vec<double, kDof>::Constant(0.02);
  c.level[0].model_gain = nldo::Vec<double, kDof>::Constant(0.01);
  c.level[1].static_part = nldo::Vec<double, kDof>::Constant(0.1);
  c.level[1].velocity_gain = nldo::Vec<double, kDof>::Constant(0.04);
  c.level[1].model_gain = nldo::Vec<double, kDof>::Constant(0.02);
  c.debounce_samples = 2;
  c.release_samples = 3;
  return c;
}

// FNV-1a over the bit patterns of the outputs.
struct Digest {
  std::uint32_t state = 2166136261u;
  void add_byte(unsigned char byte) { state = (state ^ byte) * 16777619u; }
  void add_scalar(const Scalar& value) {
    unsigned char bytes[sizeof(Scalar)];
    std::memcpy(bytes, &value, sizeof(Scalar));
    for (unsigned char byte : bytes) add_byte(byte);
  }
  void add_event(std::uint32_t sample, nldo::contact::EventKind kind, nldo::contact::ContactLevel level,
                 std::int8_t joint, std::int8_t link, const Scalar& value, const Scalar& threshold) {
    for (int b = 0; b < 4; ++b) add_byte(static_cast<unsigned char>(sample >> (8 * b)));
    add_byte(static_cast<unsigned char>(kind));
    add_byte(static_cast<unsigned char>(level));
    add_byte(static_cast<unsigned char>(joint));
    add_byte(static_cast<unsigned char>(link));
    add_scalar(value);
    add_scalar(threshold);
  }
  void add(const Vector& v) {
    for (int i = 0; i < kDof; ++i) {
      const Scalar value = v(i);
      unsigned char bytes[sizeof(Scalar)];
      std::memcpy(bytes, &value, sizeof(Scalar));
      for (unsigned char byte : bytes) add_byte(byte);
    }
  }
};

struct TickStats {
  std::uint32_t sum = 0;
  std::uint32_t max = 0;
  void add(std::uint32_t ticks) {
    sum += ticks;
    if (ticks > max) max = ticks;
  }
};

void print(const char* name, std::uint32_t value, int base = 10) {
  nldo_fw_write0(name);
  nldo_fw_write0(base == 16 ? " 0x" : " ");
  nldo_fw_write_u32(value, base);
  nldo_fw_write0("\n");
}

const Model g_model = make_model();
Backend g_backend(kQRaw, kQdRaw, rec::kRecordedSamples, rec::kRecordedPeriodUs);

#if defined(NLDO_FW_CMSDK_WATCHDOG)
#if defined(NLDO_FW_WATCHDOG_TIMEOUT_TICKS)
constexpr std::uint32_t kWatchdogTimeoutTicks = NLDO_FW_WATCHDOG_TIMEOUT_TICKS;
#else
constexpr std::uint32_t kWatchdogTimeoutTicks = 2u * (NLDO_FW_CORE_CLOCK_HZ / 1000u);  // 2 periods
#endif
volatile std::uint32_t g_cycle = 0;               // the cycle in progress
volatile std::uint32_t g_last_kick_ticks = 0;     // SysTick time of the last kick
#endif

}  // namespace

#if defined(NLDO_FW_CMSDK_WATCHDOG)
// The NMI of a missed kick: the outputs first (no loop state is touched: the loop may be
// anywhere in its cycle), then the report. Exit 0 only for the injected stall at its cycle.
extern "C" void nldo_fw_on_watchdog() {
  g_backend.emergency_stop();
  const std::uint32_t latency = nldo_fw_ticks() - g_last_kick_ticks;
  bool zero = g_backend.stopped();
  for (int i = 0; i < kDof; ++i) zero = zero && g_backend.applied_torque()(i) == Scalar(0);
  print("watchdog_fired_in_cycle", g_cycle);
  print("watchdog_ticks_since_last_kick", latency);
  print("watchdog_timeout_ticks", kWatchdogTimeoutTicks);
  print("watchdog_kicks", nldo_fw_watchdog_kicks());
  print("watchdog_outputs_zero", zero ? 1u : 0u);
#if defined(NLDO_FW_WATCHDOG_STALL_AT_CYCLE)
  const bool expected = g_cycle == NLDO_FW_WATCHDOG_STALL_AT_CYCLE && zero && latency >= kWatchdogTimeoutTicks;
  nldo_fw_write0(expected ? "watchdog: the injected stall was caught, outputs zero\n" : "watchdog: FAILED\n");
  nldo_fw_exit(expected ? 0 : 1);
#else
  nldo_fw_exit(2);  // an unexpected stall of the control loop
#endif
}
#endif

namespace nldo::fw::app {
Controller g_controller(g_model);
Supervisor g_supervisor(g_model);
Detector g_detector;
Loop g_loop(g_backend, g_controller, &g_supervisor);
}  // namespace nldo::fw::app

// The configuration (double-precision descriptions, converted once) in its own frame, which
// the 1 kHz loop below does not stack on.
static __attribute__((noinline)) int configure() {
  int failures = 0;
  if (!g_supervisor.configure(detector_config()).ok()) ++failures;
  if (!g_detector.configure(detector_config()).ok()) ++failures;
  typename Loop::Config loop_config;
  if (g_loop.configure(loop_config, controller_config()) != nldo::fw::LoopError::kNone) ++failures;
  if (g_loop.request_enable() != nldo::fw::LoopError::kNone) ++failures;
  return failures;
}

#if defined(NLDO_FW_PACED_1KHZ)
constexpr std::uint32_t kReload = NLDO_FW_CORE_CLOCK_HZ / 1000u - 1u;
#endif

// What the two phases of the run measure; each phase is a function of its own, so the frames
// of its locals (records, step outputs, detector events) do not stack on the other's.
struct Run {
  int failures = 0;
  Digest digest;
  Digest detector_digest;  // the supervisor's event of each cycle (at most one is kept per cycle)
  TickStats cycle_ticks;
  std::uint32_t overruns = 0;
  std::uint32_t period_ticks_max = 0;  // paced: ticks from the period start to cycle end
  Digest step_digest;
  Digest direct_detector_digest;  // the same selection from the detector stepped alone
  TickStats step_ticks;
  TickStats detect_ticks;
  std::uint32_t detector_events = 0;
};

static __attribute__((noinline)) void run_loop(const Reference& ref, Run& run) {
  // --- the firmware loop on the recorded sequence ---
  int& failures = run.failures;
  Digest& digest = run.digest;
  Digest& detector_digest = run.detector_digest;
  TickStats& cycle_ticks = run.cycle_ticks;
  [[maybe_unused]] std::uint32_t& overruns = run.overruns;
  [[maybe_unused]] std::uint32_t& period_ticks_max = run.period_ticks_max;
  [[maybe_unused]] std::uint32_t seen = nldo_fw_systick_interrupts();
  typename Loop::Record record;
  for (int k = 0; k < rec::kRecordedSamples; ++k) {
#if defined(NLDO_FW_PACED_1KHZ)
    const std::uint32_t woke = nldo_fw_wait_for_systick(seen);
    if (woke - seen > 1u) overruns += woke - seen - 1u;
    seen = woke;
    const std::uint32_t period_start = woke * (kReload + 1u);
#endif
    const std::uint32_t t0 = nldo_fw_ticks();
#if defined(NLDO_FW_CMSDK_WATCHDOG)
    g_cycle = static_cast<std::uint32_t>(k);
#if defined(NLDO_FW_WATCHDOG_STALL_AT_CYCLE)
    if (k == NLDO_FW_WATCHDOG_STALL_AT_CYCLE) {
      for (;;) __asm__ volatile("" ::: "memory");  // the injected hang: no return, no kick
    }
#endif
#endif
    const auto r = nldo::fw::app::cycle(ref);
    const std::uint32_t t1 = nldo_fw_ticks();
#if defined(NLDO_FW_CMSDK_WATCHDOG)
    nldo_fw_watchdog_kick();  // after a whole cycle: a loop stuck anywhere in it is caught
    g_last_kick_ticks = nldo_fw_ticks();
#endif
    cycle_ticks.add(t1 - t0);
#if defined(NLDO_FW_PACED_1KHZ)
    if (t1 - period_start > period_ticks_max) period_ticks_max = t1 - period_start;
#endif
    if (r.state != nldo::fw::LoopState::kRunning || r.error != nldo::fw::LoopError::kNone) ++failures;
    digest.add(r.torque);
    digest.add(r.tau_hat);
    if (r.event.present)
      detector_digest.add_event(r.event.sample, r.event.kind, r.event.level, r.event.joint, r.event.isolated_link,
                                r.event.value, r.event.threshold);
    while (g_loop.telemetry().pop(record)) {
    }  // the telemetry consumer (a lower-priority task on a real board)
  }
  if (g_loop.telemetry().dropped() != 0u) ++failures;
  if (g_loop.counters().running_cycles != static_cast<std::uint32_t>(rec::kRecordedSamples)) ++failures;
}

static __attribute__((noinline)) void run_direct(const Reference& ref, Run& run) {
  // --- the same control step called directly (the cost of JointController::step alone) ---
  int& failures = run.failures;
  Digest& step_digest = run.step_digest;
  Digest& direct_detector_digest = run.direct_detector_digest;
  TickStats& step_ticks = run.step_ticks;
  TickStats& detect_ticks = run.detect_ticks;
  std::uint32_t& detector_events = run.detector_events;
  g_controller.reset();
  for (int k = 0; k < rec::kRecordedSamples; ++k) {
    Vector q, qd;
    for (int i = 0; i < kDof; ++i) {
      q(i) = nldo::fw::from_q16_raw<Scalar>(kQRaw[k][i]);
      qd(i) = nldo::fw::from_q16_raw<Scalar>(kQdRaw[k][i]);
    }
    const std::uint32_t t0 = nldo_fw_ticks();
    const auto out = nldo::fw::app::step(q, qd, ref);
    const std::uint32_t t1 = nldo_fw_ticks();
    step_ticks.add(t1 - t0);
    if (out.error != nldo::StepError::kNone) ++failures;
    step_digest.add(out.torque_command);
    step_digest.add(out.tau_hat);
    const std::uint32_t t2 = nldo_fw_ticks();
    const auto d = nldo::fw::app::detect(static_cast<std::uint32_t>(k), out.tau_hat, qd, out.torque_command);
    const std::uint32_t t3 = nldo_fw_ticks();
    detect_ticks.add(t3 - t2);
    if (d.error != nldo::StepError::kNone) ++failures;
    detector_events += static_cast<std::uint32_t>(d.event_count);
    // DetectorSupervisor's choice: the first collision onset, else the first event.
    int chosen = d.event_count > 0 ? 0 : -1;
    for (int e = d.event_count - 1; e >= 0; --e)
      if (d.events[e].kind == nldo::contact::EventKind::kOnset &&
          d.events[e].level == nldo::contact::ContactLevel::kCollision)
        chosen = e;
    if (chosen >= 0) {
      const auto& e = d.events[chosen];
      direct_detector_digest.add_event(e.sample, e.kind, e.level, e.joint, e.isolated_link, e.value, e.threshold);
    }
  }
}

int main() {
  Run run;
  int& failures = run.failures;
  failures = configure();
  Reference ref;
  for (int i = 0; i < kDof; ++i) ref.q(i) = nldo::from_double<Scalar>(kSetPoint[i]);

#if defined(NLDO_FW_PACED_1KHZ)
  const bool timed = nldo_fw_start_systick(kReload);
#else
  const bool timed = nldo_fw_start_systick(0x00FFFFFFu);
#endif
  const std::uint32_t calibration = timed ? nldo_fw_calibration_ticks(1000000u) : 0u;
#if defined(NLDO_FW_CMSDK_WATCHDOG)
  if (!nldo_fw_watchdog_start(kWatchdogTimeoutTicks)) ++failures;
  g_last_kick_ticks = nldo_fw_ticks();
#endif
  // Cost of one nldo_fw_ticks() pair, averaged (subtracted from the means by the report).
  std::uint32_t overhead_sum = 0;
  for (int k = 0; k < rec::kRecordedSamples; ++k) {
    const std::uint32_t a = nldo_fw_ticks();
    const std::uint32_t b = nldo_fw_ticks();
    overhead_sum += b - a;
  }

  run_loop(ref, run);
  run_direct(ref, run);
  const Digest& digest = run.digest;
  const Digest& detector_digest = run.detector_digest;
  const Digest& step_digest = run.step_digest;
  const Digest& direct_detector_digest = run.direct_detector_digest;
  const TickStats& cycle_ticks = run.cycle_ticks;
  const TickStats& step_ticks = run.step_ticks;
  const TickStats& detect_ticks = run.detect_ticks;
  const std::uint32_t detector_events = run.detector_events;
  [[maybe_unused]] const std::uint32_t overruns = run.overruns;
  [[maybe_unused]] const std::uint32_t period_ticks_max = run.period_ticks_max;
  if (direct_detector_digest.state != detector_digest.state) ++failures;
  if (detector_events == 0u) ++failures;  // the thresholds must make the comparison non-empty
  if (step_digest.state != digest.state) ++failures;
  if (g_controller.counters().saturated_steps != 0u) ++failures;

  nldo_fw_write0("nldo firmware ");
  nldo_fw_write0(kName);
  nldo_fw_write0(failures == 0 ? ": ok\n" : ": FAILED\n");
  nldo_fw_write0(kName);
  print(" digest", digest.state, 16);
  print("step_digest", step_digest.state, 16);
  print("detector_digest", detector_digest.state, 16);
  print("detector_events", detector_events);
  print("samples", static_cast<std::uint32_t>(rec::kRecordedSamples));
  print("ticks_per_2e6_instructions", calibration);
  constexpr std::uint32_t n = static_cast<std::uint32_t>(rec::kRecordedSamples);
  print("tick_overhead_mean_x100", (overhead_sum * 100u + n / 2u) / n);
  print("cycle_ticks_mean_x100", (cycle_ticks.sum * 100u + n / 2u) / n);
  print("cycle_ticks_max", cycle_ticks.max);
  print("step_ticks_mean_x100", (step_ticks.sum * 100u + n / 2u) / n);
  print("step_ticks_max", step_ticks.max);
  print("detect_ticks_mean_x100", (detect_ticks.sum * 100u + n / 2u) / n);
  print("detect_ticks_max", detect_ticks.max);
#if defined(NLDO_FW_PACED_1KHZ)
  print("paced_period_ticks", kReload + 1u);
  print("paced_busy_ticks_max", period_ticks_max);
  print("paced_overruns", overruns);
  if (overruns != 0u) ++failures;
#endif
#if defined(NLDO_FW_CMSDK_WATCHDOG)
  print("watchdog_kicks", nldo_fw_watchdog_kicks());
  if (nldo_fw_watchdog_kicks() != static_cast<std::uint32_t>(rec::kRecordedSamples)) ++failures;
#endif
  print("stack_used_bytes", nldo_fw_stack_used_bytes());
  print("stack_size_bytes", nldo_fw_stack_size_bytes());
  print("controller_bytes", static_cast<std::uint32_t>(sizeof(Controller)));
  print("model_bytes", static_cast<std::uint32_t>(sizeof(Model)));
  print("loop_bytes", static_cast<std::uint32_t>(sizeof(Loop)));
  print("backend_bytes", static_cast<std::uint32_t>(sizeof(Backend)));
  print("failures", static_cast<std::uint32_t>(failures));
  return failures;
}
