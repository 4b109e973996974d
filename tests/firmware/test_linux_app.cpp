// The Linux joint-controller application's pieces (firmware/linux/, nldo_fw/linux/):
//  - configuration parsing and its errors (each names the field), the command line;
//  - the wake-up lateness histogram (percentiles as upper bin edges, overflow, exact min/max);
//  - the real-time verdict (refuse by default, warn with --allow-non-rt);
//  - run_cycles over the real ControlLoop + SimBackend + SCARA plant with a scripted clock at
//    the OS seam: overruns and skipped periods counted, enable after the first valid sample, a
//    fault ends the run with zero torque, a real SIGINT through the installed handler ends it
//    with zero torque written and the backend disabled (seen by a recording backend wrapped
//    around the SimBackend), and the cycle allocates nothing;
//  - the telemetry writer: rows written + dropped = records produced.
// The binary itself is run by firmware.linux_app.run_300_cycles (run_app.cmake).
#include <gtest/gtest.h>

#include <cerrno>
#include <csignal>
#include <cstdio>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "nldo_fw/control_loop.hpp"
#include "nldo_fw/linux/app_config.hpp"
#include "nldo_fw/linux/cli_options.hpp"
#include "nldo_fw/linux/cycle_runner.hpp"
#include "nldo_fw/linux/joint_controller_app.hpp"
#include "nldo_fw/linux/latency_histogram.hpp"
#include "nldo_fw/linux/realtime.hpp"
#include "nldo_fw/linux/stop_signal.hpp"
#include "nldo_fw/linux/telemetry_writer.hpp"
#include "nldo_hal/sim_backend.hpp"
#include "nldo_hal/sim/pick_and_place.hpp"
#include "nldo_hal/sim/scara_plant.hpp"

#include "support/counting_operator_new.hpp"  // this executable's operator new counts

namespace nldo::test {
namespace {

namespace app = fw::linux_app;
using fw::LoopError;
using fw::LoopState;
using V4 = Vec<double, 4>;

// ------------------------------------------------------------------ configuration ----------

const char* kValid = R"({
  "period_us": 1000,
  "realtime": {"priority": 70},
  "controller": {"kp": [2, 2, 2, 2], "kv": [1.5, 1.5, 1.5, 1.5], "observer": {"y": 95.8}},
  "telemetry": {"path": "t.csv"},
  "backend": {"sim": {}}
})";

// kValid with one substring replaced (the test's error case).
std::string valid_with(const std::string& from, const std::string& to) {
  std::string s = kValid;
  const std::size_t at = s.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) s.replace(at, from.size(), to);
  return s;
}

app::ConfigStatus parse(const std::string& text, app::AppConfig& c) { return app::parse_app_config(text, "sim", c); }

// Found by fuzz_parsers: a number beyond double's range makes nlohmann's parser throw
// out_of_range (not parse_error), which escaped parse_app_config. It is an error value now.
TEST(LinuxAppConfig, NumberBeyondDoubleIsAnErrorNotAnException) {
  app::AppConfig c;
  const app::ConfigStatus s = parse(valid_with("\"period_us\": 1000", "\"period_us\": 1e400"), c);
  EXPECT_FALSE(s.ok);
  EXPECT_NE(s.error.find("not valid JSON"), std::string::npos) << s.error;
}

TEST(LinuxAppConfig, MinimalFileGetsTheDocumentedDefaults) {
  app::AppConfig c;
  const app::ConfigStatus s = parse(kValid, c);
  ASSERT_TRUE(s.ok) << s.error;
  EXPECT_EQ(c.period_us, 1000u);
  EXPECT_EQ(c.rt_priority, 70);
  EXPECT_TRUE(c.lock_memory);
  EXPECT_EQ(c.cpu, -1);
  EXPECT_TRUE(c.auto_enable);
  EXPECT_TRUE(c.exit_on_fault);
  EXPECT_EQ(c.cycles, 0u);
  EXPECT_EQ(c.kp, std::vector<double>(4, 2.0));
  EXPECT_EQ(c.observer_y, std::vector<double>{95.8});
  EXPECT_TRUE(c.compensation);
  EXPECT_TRUE(c.torque_limit_nm.empty());
  EXPECT_EQ(c.timeout_us, 2500u);
  EXPECT_EQ(c.max_stale_cycles, 3u);
  EXPECT_EQ(c.enable_mask, 0u);
  EXPECT_EQ(c.telemetry_path, "t.csv");
  EXPECT_EQ(c.backend, "sim");
  EXPECT_EQ(c.sim.substeps, 10);
  EXPECT_DOUBLE_EQ(c.sim.payload_n, 2.0);
  EXPECT_TRUE(app::check_joint_count(c, 4).ok);
}

TEST(LinuxAppConfig, TheShippedExampleIsValid) {
  app::AppConfig c;
  const app::ConfigStatus s = app::load_app_config(NLDO_EXAMPLE_CONFIG, "sim", c);
  ASSERT_TRUE(s.ok) << s.error;
  EXPECT_TRUE(app::check_joint_count(c, 4).ok) << app::check_joint_count(c, 4).error;
  EXPECT_EQ(c.q_min.size(), 4u);
  EXPECT_DOUBLE_EQ(c.sim.trajectory_s, 10.0);
  EXPECT_DOUBLE_EQ(c.duration_s, 12.0);
}

struct BadCase {
  std::string from, to, expected;  // substitution into kValid, substring of the error
};

TEST(LinuxAppConfig, EveryErrorNamesTheField) {
  const std::vector<BadCase> cases = {
      {"\"period_us\": 1000,", "", "period_us: missing (required)"},
      {"\"period_us\": 1000", "\"period_us\": 1000.5", "period_us: expected an integer"},
      {"\"period_us\": 1000", "\"period_us\": 10", "period_us: out of range [50, 1000000]"},
      {"\"priority\": 70", "\"priority\": 0", "realtime.priority: out of range [1, 99]"},
      {"\"priority\": 70", "\"priority\": 70, \"lock_memory\": 1", "realtime.lock_memory: expected true or false"},
      {"\"priority\": 70", "\"prio\": 70", "realtime.prio: unknown field"},
      {"\"kp\": [2, 2, 2, 2]", "\"kp\": [2, \"x\", 2, 2]", "controller.kp[1]: expected a number"},
      {"\"kp\": [2, 2, 2, 2]", "\"kp\": [2, -1, 2, 2]", "controller.kp[1]: out of range"},
      {"\"kp\": [2, 2, 2, 2]", "\"kp\": 2", "controller.kp: expected a non-empty array"},
      {"\"kp\": [2, 2, 2, 2], ", "", "controller.kp: missing (required)"},
      {"\"observer\": {\"y\": 95.8}", "\"observer\": {}", "controller.observer.y: missing (required)"},
      {"\"observer\": {\"y\": 95.8}", "\"observer\": {\"y\": 95.8}, \"compensation\": \"dob\"",
       "controller.compensation: expected \"shared_model\" or \"none\""},
      {"\"observer\": {\"y\": 95.8}", "\"observer\": {\"y\": 95.8}, \"torque_limit_nm\": [1, 1, 0, 1]",
       "controller.torque_limit_nm[2]: out of range"},
      {"\"path\": \"t.csv\"", "\"path\": \"\"", "telemetry.path: expected a non-empty string"},
      {"\"backend\": {\"sim\": {}}", "\"backend\": {\"can\": {}}", "backend.can: this binary is built for the \"sim\" backend"},
      {"\"backend\": {\"sim\": {}}", "\"backend\": {}", "backend: expected an object with exactly one key"},
      {"\"backend\": {\"sim\": {}}", "\"backend\": {\"sim\": {\"substeps\": 5}}", "backend.sim.substeps: out of range [10, 100000]"},
      {"\"backend\": {\"sim\": {}}", "\"backend\": {\"sim\": {\"payload\": 2}}", "backend.sim.payload: unknown field"},
      {"\"telemetry\"", "\"telemtry\"", "telemtry: unknown field"},
      {"\"period_us\": 1000,", "\"period_us\": 1000,, ", "not valid JSON"},
  };
  for (const BadCase& bc : cases) {
    app::AppConfig c;
    c.period_us = 4242;  // a failed parse leaves the output untouched
    const app::ConfigStatus s = parse(valid_with(bc.from, bc.to), c);
    EXPECT_FALSE(s.ok) << bc.to;
    EXPECT_NE(s.error.find(bc.expected), std::string::npos) << "got: " << s.error << "\nwanted: " << bc.expected;
    EXPECT_EQ(c.period_us, 4242u);
  }
}

TEST(LinuxAppConfig, OtherBackendSectionsAreKeptForTheirOwnParser) {
  const std::string text =
      valid_with("\"backend\": {\"sim\": {}}", "\"reference\": {\"kind\": \"hold\"}, "  // a can file needs one
                                               "\"backend\": {\"can\": {\"interface\": \"can0\", \"drives\": [1, 2]}}");
  app::AppConfig c;
  const app::ConfigStatus s = app::parse_app_config(text, "can", c);
  ASSERT_TRUE(s.ok) << s.error;
  EXPECT_EQ(c.backend, "can");
  EXPECT_EQ(c.backend_section_json, "{\"drives\":[1,2],\"interface\":\"can0\"}");  // for parse_can_config
  app::AppConfig d;
  EXPECT_NE(app::parse_app_config(text, "sim", d).error.find("backend.can: this binary is built for the \"sim\" backend"),
            std::string::npos);
  EXPECT_NE(app::parse_app_config(valid_with("\"sim\": {}", "\"ethercat\": {}"), "ethercat", d)
                .error.find("backend.ethercat: unknown backend"),
            std::string::npos);
}

TEST(LinuxAppConfig, JointCountIsCheckedAgainstTheRobot) {
  app::AppConfig c;
  ASSERT_TRUE(parse(kValid, c).ok);
  EXPECT_FALSE(app::check_joint_count(c, 3).ok);
  EXPECT_NE(app::check_joint_count(c, 3).error.find("controller.kp: expected 3 values (one per joint), got 4"),
            std::string::npos)
      << app::check_joint_count(c, 3).error;
  app::AppConfig y = c;
  y.observer_y = {1, 2, 3};
  EXPECT_NE(app::check_joint_count(y, 4).error.find("controller.observer.y: expected 1 (y I), 4 (diagonal) or 16"),
            std::string::npos);
  y.observer_y.assign(16, 0.0);
  EXPECT_TRUE(app::check_joint_count(y, 4).ok);
  app::AppConfig b = c;
  b.q_min = {0, 0, 0, 0};
  b.q_max = {1, 1, 0, 1};
  EXPECT_NE(app::check_joint_count(b, 4).error.find("controller.q_min[2]: must be below"), std::string::npos);
  app::AppConfig m = c;
  m.enable_mask = 0x10;
  EXPECT_NE(app::check_joint_count(m, 4).error.find("loop.enable_mask"), std::string::npos);
  m.enable_mask = 0x0F;
  EXPECT_TRUE(app::check_joint_count(m, 4).ok);
}

TEST(LinuxAppConfig, ObserverYForms) {
  app::AppConfig c;
  ASSERT_TRUE(parse(valid_with("\"y\": 95.8", "\"y\": [10, 20, 30, 40]"), c).ok);
  using Ctl = control::JointController<model::Scara<double>>;
  const Ctl::Config diag = app::controller_config<Ctl>(c);
  EXPECT_EQ(diag.observer.y(2, 2), 30.0);
  EXPECT_EQ(diag.observer.y(2, 1), 0.0);
  c.observer_y.clear();
  for (int i = 0; i < 16; ++i) c.observer_y.push_back(i);
  const Ctl::Config full = app::controller_config<Ctl>(c);
  EXPECT_EQ(full.observer.y(1, 2), 6.0);  // row-major
  EXPECT_EQ(full.observer.y(2, 1), 9.0);
  EXPECT_DOUBLE_EQ(full.observer.period_s, 1e-3);
}

// ------------------------------------------------------------------ command line -----------

app::CliStatus cli(std::vector<const char*> args, app::CliOptions& o) {
  args.insert(args.begin(), "nldo_joint_controller");
  return app::parse_cli(static_cast<int>(args.size()), args.data(), o);
}

TEST(LinuxAppCli, OptionsAndErrors) {
  app::CliOptions o;
  ASSERT_TRUE(cli({"--config", "a.json", "--cycles=300", "--allow-non-rt", "--telemetry", "x.csv"}, o).ok);
  EXPECT_EQ(o.config_path, "a.json");
  EXPECT_TRUE(o.has_cycles);
  EXPECT_EQ(o.cycles, 300u);
  EXPECT_TRUE(o.allow_non_rt);
  EXPECT_EQ(o.telemetry_path, "x.csv");
  app::CliOptions d;
  ASSERT_TRUE(cli({"--config=a.json", "--duration", "0.25"}, d).ok);
  EXPECT_TRUE(d.has_duration);
  EXPECT_DOUBLE_EQ(d.duration_s, 0.25);
  EXPECT_FALSE(d.allow_non_rt);  // refusing is the default

  app::CliOptions e;
  EXPECT_NE(cli({"--cycles", "3"}, e).error.find("--config FILE is required"), std::string::npos);
  EXPECT_NE(cli({"--config", "a", "--cycles", "-3"}, e).error.find("--cycles: expected a non-negative integer"),
            std::string::npos);
  EXPECT_NE(cli({"--config", "a", "--duration", "abc"}, e).error.find("--duration: expected seconds"), std::string::npos);
  EXPECT_NE(cli({"--config", "a", "--duration", "1", "--cycles", "2"}, e).error.find("not both"), std::string::npos);
  EXPECT_NE(cli({"--config", "a", "--bogus"}, e).error.find("unknown option '--bogus'"), std::string::npos);
  EXPECT_TRUE(cli({"--help"}, e).ok);
}

TEST(LinuxAppCli, CycleBudgetPrecedence) {
  app::AppConfig c;
  c.period_us = 500;
  c.duration_s = 2.0;
  app::CliOptions o;
  EXPECT_EQ(app::cycle_budget(c, o), 4000u);  // the file's duration
  c.cycles = 7;
  EXPECT_EQ(app::cycle_budget(c, o), 7u);  // the file's cycles win over its duration
  o.has_duration = true;
  o.duration_s = 0.3;
  EXPECT_EQ(app::cycle_budget(c, o), 600u);  // the command line wins
  o.has_duration = false;
  o.has_cycles = true;
  o.cycles = 0;
  EXPECT_EQ(app::cycle_budget(c, o), 0u);  // 0: until a signal
}

// ------------------------------------------------------------------ jitter histogram -------

TEST(LatencyHistogram, PercentilesAreUpperBinEdges) {
  app::LatencyHistogram<100> h;
  EXPECT_EQ(h.percentile_ns(0.5), 0);
  // 100 samples: 1.5 us x 90, 7.2 us x 9, 50.0 us x 1.
  for (int i = 0; i < 90; ++i) h.add(1500);
  for (int i = 0; i < 9; ++i) h.add(7200);
  h.add(50000);
  EXPECT_EQ(h.count(), 100u);
  EXPECT_EQ(h.min_ns(), 1500);
  EXPECT_EQ(h.max_ns(), 50000);
  EXPECT_EQ(h.percentile_ns(0.5), 2000);   // rank 50 lies in [1, 2) us
  EXPECT_EQ(h.percentile_ns(0.9), 2000);   // rank 90: still the first bin
  EXPECT_EQ(h.percentile_ns(0.91), 8000);  // rank 91: [7, 8) us
  EXPECT_EQ(h.percentile_ns(0.99), 8000);  // rank 99
  EXPECT_EQ(h.percentile_ns(1.0), 50000);  // the maximum itself (bin edge 51 us clamped to max)
  EXPECT_EQ(h.overflow(), 0u);
}

TEST(LatencyHistogram, OverflowAndEarlySamples) {
  app::LatencyHistogram<10> h;  // 0..10 us in bins
  h.add(-300);                  // early: counted as 0
  h.add(2500);
  h.add(123456);                // beyond the bins: overflow, exact max kept
  EXPECT_EQ(h.early(), 1u);
  EXPECT_EQ(h.min_ns(), 0);
  EXPECT_EQ(h.overflow(), 1u);
  EXPECT_EQ(h.percentile_ns(0.5), 3000);     // rank 2: [2, 3) us
  EXPECT_EQ(h.percentile_ns(0.99), 123456);  // rank 3 in the overflow bin: the exact maximum
  h.reset();
  EXPECT_EQ(h.count(), 0u);
  EXPECT_EQ(h.max_ns(), 0);
}

// ------------------------------------------------------------------ real-time verdict ------

TEST(Realtime, RefusesByDefaultAndWarnsWithAllowNonRt) {
  app::RealtimeRequest rq;
  rq.priority = 80;
  app::RealtimeStatus ok;
  ok.memory_locked = true;
  ok.fifo = true;
  EXPECT_TRUE(app::realtime_verdict(rq, ok, false).proceed);
  EXPECT_FALSE(app::realtime_verdict(rq, ok, false).degraded);
  EXPECT_TRUE(app::realtime_verdict(rq, ok, false).message.empty());

  app::RealtimeStatus no_fifo = ok;
  no_fifo.fifo = false;
  no_fifo.sched_errno = EPERM;
  const app::RealtimeVerdict refused = app::realtime_verdict(rq, no_fifo, false);
  EXPECT_FALSE(refused.proceed);
  EXPECT_NE(refused.message.find("SCHED_FIFO priority 80 refused"), std::string::npos) << refused.message;
  EXPECT_NE(refused.message.find("CAP_SYS_NICE"), std::string::npos);
  EXPECT_NE(refused.message.find("--allow-non-rt"), std::string::npos);
  const app::RealtimeVerdict warned = app::realtime_verdict(rq, no_fifo, true);
  EXPECT_TRUE(warned.proceed);
  EXPECT_TRUE(warned.degraded);
  EXPECT_NE(warned.message.find("warning"), std::string::npos);

  app::RealtimeStatus no_lock = ok;
  no_lock.memory_locked = false;
  no_lock.mlock_errno = ENOMEM;
  EXPECT_FALSE(app::realtime_verdict(rq, no_lock, false).proceed);
  EXPECT_NE(app::realtime_verdict(rq, no_lock, false).message.find("CAP_IPC_LOCK"), std::string::npos);
  rq.lock_memory = false;  // not requested: not a failure
  EXPECT_TRUE(app::realtime_verdict(rq, no_lock, false).proceed);
}

// ------------------------------------------------------------------ the runner -------------

// The OS clock seam: time moves only when the runner sleeps or a cycle "works" (work_ns).
struct ScriptedClock {
  std::int64_t now = 5'000'000'000;  // arbitrary epoch
  std::int64_t now_ns() const noexcept { return now; }
  bool sleep_until(std::int64_t t) noexcept {
    if (t > now) now = t;
    return true;
  }
};

// Wraps the SimBackend and logs the calls the shutdown test cares about (fixed array: the
// log itself must not allocate inside the loop).
template <class Inner>
struct RecordingBackend {
  using Scalar = typename Inner::Scalar;
  static constexpr int kDof = Inner::kDof;
  enum Kind : std::uint8_t { kWrite, kDisable, kEnable };
  struct Call {
    Kind kind;
    bool zero_torque;
    std::uint32_t mask;
    bool stop_was_set;
  };
  static constexpr int kMaxCalls = 4096;

  explicit RecordingBackend(Inner& b) : inner(b) {}
  hal::HalStatus configure() { return inner.configure(); }
  hal::HalStatus enable() {
    log({kEnable, true, 0, false});
    return inner.enable();
  }
  hal::HalStatus disable() noexcept {
    log({kDisable, true, 0, false});
    return inner.disable();
  }
  hal::HalStatus reset_fault() { return inner.reset_fault(); }
  hal::HalStatus read(hal::JointState<Scalar, kDof>& s) noexcept { return inner.read(s); }
  hal::HalStatus write(const hal::TorqueCommand<Scalar, kDof>& c) noexcept {
    log({kWrite, c.torque.isZero(0.0), c.enable_mask, false});
    return inner.write(c);
  }
  std::uint64_t now_us() const noexcept { return inner.now_us(); }
  const hal::HalCounters& counters() const { return inner.counters(); }

  void log(Call c) noexcept {
    c.stop_was_set = app::stop_flag().load();
    if (n < kMaxCalls) calls[n++] = c;
  }

  Inner& inner;
  Call calls[kMaxCalls] = {};
  int n = 0;
};

using Sim = hal::SimBackend<sim::ScaraPlant, double>;
using Ctl = control::JointController<model::Scara<double>>;
const V4 kFinal = sim::scara_pick_and_place_target();

// The application's loop over the SCARA simulation, configured like the example file.
template <class Backend>
struct Rig {
  model::Scara<double> model;
  sim::ScaraPlant plant{model, sim::scara_friction_table2(), 2.0, 10};
  Sim sim{plant};
  Backend backend;
  Ctl ctl{model};
  std::unique_ptr<fw::ControlLoop<Backend, Ctl, 256>> loop;

  template <class... A>
  explicit Rig(A&... a) : backend(sim, a...) {
    loop = std::make_unique<fw::ControlLoop<Backend, Ctl, 256>>(backend, ctl);
    app::AppConfig c;
    EXPECT_TRUE(app::parse_app_config(kValid, "sim", c).ok);
    EXPECT_EQ(loop->configure({}, app::controller_config<Ctl>(c)), LoopError::kNone);
  }
};

struct PlainBackend : Sim {  // the SimBackend itself (a copy of the rig's, same plant)
  explicit PlainBackend(Sim& s) : Sim(s) {}
};

// Reference of cycle k; optionally "works" on the scripted clock and drains telemetry.
template <class Loop>
struct ScriptedReference {
  ScriptedClock* clock;
  Loop* loop;
  std::int64_t work_ns = 200'000;
  std::uint64_t slow_cycle_a = ~0ull, slow_cycle_b = ~0ull;
  std::int64_t slow_a_ns = 0, slow_b_ns = 0;
  std::uint64_t raise_at = ~0ull;
  control::Reference<double, 4> operator()(std::uint64_t k) noexcept {
    clock->now += k == slow_cycle_a ? slow_a_ns : (k == slow_cycle_b ? slow_b_ns : work_ns);
    if (k == raise_at) std::raise(SIGINT);
    typename Loop::Record r;
    while (loop->telemetry().pop(r)) {
    }
    return sim::pick_and_place<4>(kFinal, 10.0, static_cast<double>(k) * 1e-3);
  }
};

TEST(CycleRunner, CountsOverrunsSkipsWholePeriodsAndEnablesAfterTheFirstSample) {
  Rig<PlainBackend> rig;
  using Loop = fw::ControlLoop<PlainBackend, Ctl, 256>;
  ScriptedClock clock;
  ScriptedReference<Loop> ref{&clock, rig.loop.get()};
  // Cycle 10 works 1.5 periods (one overrun, no deadline wholly lost); cycle 20 works 3.5
  // periods (one overrun, the two deadlines already past are skipped).
  ref.slow_cycle_a = 10;
  ref.slow_a_ns = 1'500'000;
  ref.slow_cycle_b = 20;
  ref.slow_b_ns = 3'500'000;
  app::RunOptions ro;
  ro.period_ns = 1'000'000;
  ro.max_cycles = 40;
  std::atomic<bool> stop{false};
  app::RunStats st;
  app::run_cycles(*rig.loop, rig.backend, ref, clock, ro, stop, st);

  EXPECT_EQ(st.reason, app::StopReason::kCycleBudget);
  EXPECT_EQ(st.cycles, 40u);
  EXPECT_EQ(st.overruns, 2u);
  EXPECT_EQ(st.skipped_periods, 2u);
  // Lateness: 0 on time; 0.5 ms after each overrun (the next cycle starts at once).
  EXPECT_EQ(st.wake_latency.count(), 40u);
  EXPECT_EQ(st.wake_latency.max_ns(), 500'000);
  EXPECT_EQ(st.wake_latency.min_ns(), 0);
  EXPECT_EQ(st.wake_latency.percentile_ns(0.9), 1000);  // 38 of 40 on time: in the [0, 1) us bin
  EXPECT_EQ(st.max_cycle_ns, 3'500'000);
  // Enable requested after cycle 0 (first valid sample), acted on in cycle 1.
  EXPECT_TRUE(st.enable_requested);
  EXPECT_EQ(rig.loop->counters().running_cycles, 39u);
  EXPECT_EQ(rig.loop->counters().enable_requests, 1u);
  EXPECT_FALSE(st.faulted);
  EXPECT_EQ(st.final_state, LoopState::kWaitingForEnable);
  EXPECT_FALSE(rig.backend.enabled());
}

// A backend whose enable() is a handshake of 3.5 periods on the scripted clock (CiA 402 over
// CAN takes 3-4 bus periods).
struct SlowEnableBackend : Sim {
  SlowEnableBackend(Sim& s, ScriptedClock& c) : Sim(s), clock(&c) {}
  hal::HalStatus enable() {
    clock->now += 3'500'000;
    return Sim::enable();
  }
  ScriptedClock* clock;
};

TEST(CycleRunner, TheEnablingCycleRestartsTheScheduleInsteadOfOverrunning) {
  ScriptedClock clock;
  Rig<SlowEnableBackend> rig(clock);
  using Loop = fw::ControlLoop<SlowEnableBackend, Ctl, 256>;
  ScriptedReference<Loop> ref{&clock, rig.loop.get()};
  app::RunOptions ro;
  ro.period_ns = 1'000'000;
  ro.max_cycles = 20;
  std::atomic<bool> stop{false};
  app::RunStats st;
  const std::int64_t t0 = clock.now;
  app::run_cycles(*rig.loop, rig.backend, ref, clock, ro, stop, st);

  EXPECT_EQ(rig.loop->counters().running_cycles, 19u);  // enabled in cycle 1
  EXPECT_TRUE(st.enable_restarted_schedule);
  EXPECT_EQ(st.enable_cycle_ns, 3'700'000);  // 0.2 ms of work + the 3.5 ms handshake
  EXPECT_EQ(st.overruns, 0u);
  EXPECT_EQ(st.skipped_periods, 0u);
  EXPECT_EQ(st.timed_cycles, 19u);
  EXPECT_EQ(st.max_cycle_ns, 200'000);  // the handshake is not a cycle time
  // Every cycle woke on its deadline: cycle 2 one period after the enabling cycle's end
  // (not at once, behind the SYNC it sent), then every period.
  EXPECT_EQ(st.wake_latency.count(), 20u);
  EXPECT_EQ(st.wake_latency.max_ns(), 0);
  // Cycle 0 at t0 + 1 ms, cycle 1 at t0 + 2 ms ends at + 5.7 ms, cycle 2 at + 6.7 ms, cycle 19
  // at + 23.7 ms ending 0.2 ms later.
  EXPECT_EQ(clock.now - t0, 23'900'000);
}

TEST(CycleRunner, AutoEnableOffStaysDisabled) {
  Rig<PlainBackend> rig;
  using Loop = fw::ControlLoop<PlainBackend, Ctl, 256>;
  ScriptedClock clock;
  ScriptedReference<Loop> ref{&clock, rig.loop.get()};
  app::RunOptions ro;
  ro.max_cycles = 20;
  ro.auto_enable = false;
  std::atomic<bool> stop{false};
  app::RunStats st;
  app::run_cycles(*rig.loop, rig.backend, ref, clock, ro, stop, st);
  EXPECT_EQ(st.cycles, 20u);
  EXPECT_EQ(rig.loop->counters().running_cycles, 0u);
  EXPECT_TRUE(rig.backend.applied_torque().isZero(0.0));
}

TEST(CycleRunner, AFaultEndsTheRunWithZeroTorqueAndTheCodeReported) {
  Rig<PlainBackend> rig;
  hal::SimInjection inj;
  inj.kind = hal::SimFault::kDeviceFault;
  inj.first_sample = 30;
  inj.joint = 2;
  ASSERT_TRUE(rig.backend.inject(inj));
  using Loop = fw::ControlLoop<PlainBackend, Ctl, 256>;
  ScriptedClock clock;
  ScriptedReference<Loop> ref{&clock, rig.loop.get()};
  app::RunOptions ro;
  ro.max_cycles = 100;
  std::atomic<bool> stop{false};
  app::RunStats st;
  app::run_cycles(*rig.loop, rig.backend, ref, clock, ro, stop, st);
  EXPECT_EQ(st.reason, app::StopReason::kFault);
  EXPECT_TRUE(st.faulted);
  EXPECT_EQ(st.fault_cycle, 30u);
  EXPECT_EQ(st.cycles, 31u);
  EXPECT_EQ(st.fault, LoopError::kDeviceFault);
  EXPECT_EQ(st.final_state, LoopState::kFault);
  EXPECT_FALSE(rig.backend.enabled());
  EXPECT_TRUE(rig.backend.applied_torque().isZero(0.0));
}

TEST(CycleRunner, SigintWritesZeroTorqueAndDisablesBeforeReturning) {
  Rig<RecordingBackend<Sim>> rig;
  using Loop = fw::ControlLoop<RecordingBackend<Sim>, Ctl, 256>;
  ASSERT_TRUE(app::install_stop_handlers());
  app::stop_flag().store(false);
  ScriptedClock clock;
  ScriptedReference<Loop> ref{&clock, rig.loop.get()};
  ref.raise_at = 50;  // a real SIGINT through the installed handler, in the middle of the run
  app::RunOptions ro;
  ro.max_cycles = 1000;
  app::RunStats st;
  app::run_cycles(*rig.loop, rig.backend, ref, clock, ro, app::stop_flag(), st);
  const bool stopped = app::stop_flag().load();
  const int signo = app::stop_signal_number().load();
  app::stop_flag().store(false);

  EXPECT_TRUE(stopped);
  EXPECT_EQ(signo, SIGINT);
  EXPECT_EQ(st.reason, app::StopReason::kSignal);
  EXPECT_EQ(st.cycles, 51u);  // cycle 50 completes, then the flag is seen
  const auto& rec = rig.backend;
  // Before the signal the arm was driven (the check below can fail).
  int driven_writes = 0;
  int first_after_stop = -1;
  for (int i = 0; i < rec.n; ++i) {
    if (rec.calls[i].kind == RecordingBackend<Sim>::kWrite && !rec.calls[i].zero_torque && !rec.calls[i].stop_was_set) ++driven_writes;
    if (first_after_stop < 0 && rec.calls[i].stop_was_set) first_after_stop = i;
  }
  EXPECT_GT(driven_writes, 40);
  ASSERT_GE(first_after_stop, 0);
  // Everything after the stop request: cycle 50's own write (before the flag is polled) may
  // still carry torque; from the shutdown on only zero commands with an empty mask, and the
  // last two calls are a zero write and disable().
  int disables = 0;
  for (int i = first_after_stop; i < rec.n; ++i) {
    const auto& c = rec.calls[i];
    if (c.kind == RecordingBackend<Sim>::kDisable) ++disables;
    if (disables > 0 && c.kind == RecordingBackend<Sim>::kWrite) {
      EXPECT_TRUE(c.zero_torque) << "call " << i;
      EXPECT_EQ(c.mask, 0u) << "call " << i;
    }
    EXPECT_NE(c.kind, RecordingBackend<Sim>::kEnable);
  }
  EXPECT_GE(disables, 1);
  ASSERT_GE(rec.n, 2);
  EXPECT_EQ(rec.calls[rec.n - 2].kind, RecordingBackend<Sim>::kWrite);
  EXPECT_TRUE(rec.calls[rec.n - 2].zero_torque);
  EXPECT_EQ(rec.calls[rec.n - 2].mask, 0u);
  EXPECT_EQ(rec.calls[rec.n - 1].kind, RecordingBackend<Sim>::kDisable);
  // And the plant really sees zero torque from a disabled backend.
  EXPECT_FALSE(rig.sim.enabled());
  EXPECT_TRUE(rig.sim.applied_torque().isZero(0.0));
  EXPECT_EQ(st.shutdown_write, hal::HalStatus::kOk);
  EXPECT_EQ(st.shutdown_disable, hal::HalStatus::kOk);
}

TEST(StopSignal, SigtermSetsTheSameFlag) {
  ASSERT_TRUE(app::install_stop_handlers());
  app::stop_flag().store(false);
  EXPECT_FALSE(app::stop_flag().load());
  std::raise(SIGTERM);  // handled: the test process keeps running
  EXPECT_TRUE(app::stop_flag().load());
  EXPECT_EQ(app::stop_signal_number().load(), SIGTERM);
  app::stop_flag().store(false);
}

TEST(CycleRunner, TheCycleAllocatesNothing) {
  Rig<PlainBackend> rig;
  using Loop = fw::ControlLoop<PlainBackend, Ctl, 256>;
  ScriptedClock clock;
  ScriptedReference<Loop> ref{&clock, rig.loop.get()};
  ref.slow_cycle_a = 7;
  ref.slow_a_ns = 2'500'000;
  app::RunOptions ro;
  ro.max_cycles = 500;
  std::atomic<bool> stop{false};
  auto st = std::make_unique<app::RunStats>();
  g_allocations = 0;
  g_counting = true;
  app::run_cycles(*rig.loop, rig.backend, ref, clock, ro, stop, *st);
  g_counting = false;
  EXPECT_EQ(g_allocations.load(), 0);
  EXPECT_EQ(st->cycles, 500u);
  EXPECT_EQ(rig.loop->counters().running_cycles, 499u);
}

// ------------------------------------------------------------------ telemetry writer -------

std::vector<std::string> read_lines(const std::string& path) {
  std::ifstream in(path);
  std::vector<std::string> lines;
  for (std::string l; std::getline(in, l);) lines.push_back(l);
  return lines;
}

TEST(TelemetryWriter, RowsPlusDroppedEqualRecordsProduced) {
  using Rec = fw::TelemetryRecord<double, 4>;
  using Ring = fw::TelemetryRing<Rec, 8>;
  auto ring = std::make_unique<Ring>();
  // 20 records into a ring of 8 with no consumer yet: 12 dropped, counted.
  std::uint32_t attempts = 0;
  for (std::uint32_t i = 0; i < 20; ++i) {
    Rec r;
    r.cycle = i;
    r.state = i < 5 ? LoopState::kWaitingForEnable : LoopState::kRunning;
    r.q(1) = 0.1 * i;
    ring->push(r);
    ++attempts;
  }
  EXPECT_EQ(ring->dropped(), 12u);
  const std::string path = ::testing::TempDir() + "nldo_fw_telemetry_test.csv";
  app::TelemetryWriter<Ring, Rec, 4> w(*ring);
  ASSERT_TRUE(w.open(path)) << w.error();
  w.start();
  for (std::uint32_t i = 100; i < 104; ++i) {  // four more while the writer drains (retried)
    Rec r;
    r.cycle = i;
    r.state = LoopState::kFault;
    r.error = LoopError::kSensorTimeout;
    for (bool pushed = false; !pushed; ++attempts) pushed = ring->push(r);
  }
  w.stop();
  EXPECT_EQ(w.rows(), 12u);
  EXPECT_EQ(w.rows(), ring->pushed());
  EXPECT_EQ(w.rows() + ring->dropped(), attempts);  // nothing lost silently
  const std::vector<std::string> lines = read_lines(path);
  ASSERT_EQ(lines.size(), w.rows() + 1u);  // + header
  EXPECT_EQ(lines[0].rfind("cycle,time_us,sample_counter,state,error,read_status,step_error,held,q0,q1,q2,q3,qd0", 0), 0u);
  EXPECT_EQ(lines[1].rfind("0,0,0,waiting for enable,none,ok,none,0,0,0,0,0", 0), 0u) << lines[1];
  // Records 0..7 were kept (the ring drops the NEW record when full), then 100..103.
  EXPECT_EQ(lines[8].rfind("7,0,0,running,none,ok,none,0,0,0.70000000000000007,", 0), 0u) << lines[8];
  EXPECT_EQ(lines.back().rfind("103,0,0,fault,sensor timeout,", 0), 0u) << lines.back();
  EXPECT_EQ(w.write_errors(), 0u);
  std::remove(path.c_str());
}

TEST(TelemetryWriter, UnwritablePathIsAnErrorValue) {
  using Rec = fw::TelemetryRecord<double, 4>;
  using Ring = fw::TelemetryRing<Rec, 8>;
  auto ring = std::make_unique<Ring>();
  app::TelemetryWriter<Ring, Rec, 4> w(*ring);
  EXPECT_FALSE(w.open("/nonexistent-dir/x.csv"));
  EXPECT_NE(w.error().find("/nonexistent-dir/x.csv: cannot open"), std::string::npos);
}

}  // namespace
}  // namespace nldo::test
