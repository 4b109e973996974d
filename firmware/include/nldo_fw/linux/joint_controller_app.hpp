// The Linux joint-controller application, for any backend chosen at BUILD time:
//   run_joint_controller<Model>(config, cli, backend, model, reference, name)
// is the whole program after the backend-specific main has built its backend (and, for the
// simulation, the plant). Order, all before the first cycle:
//   1. the joint count of every per-joint array; the controller configuration from the file
//      (gains, observer Y, limits, bounds); ControlLoop::configure (controller, then backend);
//   2. the telemetry file opened and its writer thread started (SCHED_OTHER, see
//      telemetry_writer.hpp); SIGINT/SIGTERM handlers installed;
//   3. mlockall + SCHED_FIFO (realtime.hpp): refused -> exit 3 unless --allow-non-rt;
//   4. run_cycles (cycle_runner.hpp) on CLOCK_MONOTONIC: it ends with zero torque + disable;
//   5. the telemetry drained and closed; the summary on stdout, faults on stderr.
// With a "contact" section the collision detector (DetectorSupervisor) supervises the loop with
// the configured reaction, and every contact event is listed in the summary.
// A can or omni main is the same call with its backend and model (main_can.cpp, main_omni.cpp).
//
// reference: either a callable reference(k) -> control::Reference (the simulation's
// pick-and-place, which starts at the plant's known zero), or an ArmReference<N>
// (arm_reference.hpp) for a real arm: the runner then starts it at the first measured position.
// report: the backend's own words (BackendReport below): why configure() failed, which fault
// ended the run, extra summary lines. A backend configure() failure is exit 2 when the backend
// calls it kInvalidConfig (the file does not match the device) and exit 6 (kExitDevice) for
// everything else: the hardware is missing or does not answer.
#pragma once

#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <string>
#include <type_traits>
#include <vector>

#include "nldo/nldo.hpp"
#include "nldo_fw/control_loop.hpp"
#include "nldo_fw/linux/app_config.hpp"
#include "nldo_fw/linux/arm_reference.hpp"
#include "nldo_fw/linux/cli_options.hpp"
#include "nldo_fw/linux/cycle_runner.hpp"
#include "nldo_hal/monotonic_clock.hpp"
#include "nldo_fw/linux/realtime.hpp"
#include "nldo_fw/linux/stop_signal.hpp"
#include "nldo_fw/linux/telemetry_writer.hpp"

namespace nldo::fw::linux_app {

// 4096 records = 4 s at 1 kHz of slack for the writer thread (a few hundred KiB, locked).
inline constexpr std::size_t kTelemetryCapacity = 4096;

template <class Scalar, int N>
Vec<Scalar, N> to_vec(const std::vector<double>& v, double fallback) {
  Vec<Scalar, N> r;
  for (int i = 0; i < N; ++i) {
    const double x = v.empty() ? fallback : v[static_cast<std::size_t>(i)];
    r(i) = std::isfinite(x) ? from_double<Scalar>(x) : (x > 0 ? std::numeric_limits<Scalar>::max() : std::numeric_limits<Scalar>::lowest());
  }
  return r;
}

// The controller's Config from the file (check_joint_count() first).
template <class Controller>
typename Controller::Config controller_config(const AppConfig& c) {
  using S = typename Controller::Scalar;
  constexpr int N = Controller::kDof;
  constexpr double kInf = std::numeric_limits<double>::infinity();
  typename Controller::Config cfg;
  cfg.gains.kp = to_vec<S, N>(c.kp, 0.0);
  cfg.gains.kv = to_vec<S, N>(c.kv, 0.0);
  cfg.torque_limit = to_vec<S, N>(c.torque_limit_nm, kInf);
  cfg.bounds.q_min = to_vec<S, N>(c.q_min, -kInf);
  cfg.bounds.q_max = to_vec<S, N>(c.q_max, kInf);
  cfg.bounds.qd_abs_max = to_vec<S, N>(c.qd_abs_max, kInf);
  cfg.compensation = c.compensation ? control::Compensation::kSharedModel : control::Compensation::kNone;
  SquareMat<double, N> y = SquareMat<double, N>::Zero();
  const std::size_t ny = c.observer_y.size();
  for (int i = 0; i < N; ++i)
    for (int j = 0; j < N; ++j) {
      const std::size_t ui = static_cast<std::size_t>(i), uj = static_cast<std::size_t>(j);
      if (ny == 1) y(i, j) = i == j ? c.observer_y[0] : 0.0;
      else if (ny == static_cast<std::size_t>(N)) y(i, j) = i == j ? c.observer_y[ui] : 0.0;
      else y(i, j) = c.observer_y[ui * static_cast<std::size_t>(N) + uj];
    }
  cfg.observer.y = y;
  cfg.observer.period_s = static_cast<double>(c.period_us) * 1e-6;
  return cfg;
}

// Cycle budget: the command line wins over the file; a duration becomes whole cycles.
inline std::uint64_t cycle_budget(const AppConfig& c, const CliOptions& cli) {
  const auto from_duration = [&](double s) {
    return static_cast<std::uint64_t>(std::llround(s * 1e6 / static_cast<double>(c.period_us)));
  };
  if (cli.has_cycles) return cli.cycles;
  if (cli.has_duration) return from_duration(cli.duration_s);
  if (c.cycles != 0) return c.cycles;
  return from_duration(c.duration_s);
}

inline void print_summary(std::FILE* out, const char* backend_name, const RealtimeRequest& rq, const RealtimeStatus& rt,
                          const RunStats& s, const LoopCounters& lc, std::uint64_t rows, std::uint32_t dropped,
                          std::uint64_t write_errors) {
  const auto us = [](std::int64_t ns) { return static_cast<double>(ns) * 1e-3; };
  std::fprintf(out, "nldo_joint_controller summary\n");
  std::fprintf(out, "backend %s\n", backend_name);
#if defined(__SANITIZE_ADDRESS__)
  const char* lock_note = " (ignored by AddressSanitizer)";
#else
  const char* lock_note = "";
#endif
  std::fprintf(out, "realtime sched_fifo=%d priority=%d memory_locked=%d%s\n", rt.fifo ? 1 : 0, rq.priority,
               rt.memory_locked ? 1 : 0, lock_note);
  std::fprintf(out, "stop_reason %s\n", to_string(s.reason));
  std::fprintf(out, "cycles %" PRIu64 "\n", s.cycles);
  std::fprintf(out, "running_cycles %" PRIu64 "\n", lc.running_cycles);
  std::fprintf(out, "held_cycles %" PRIu64 "\n", lc.held_cycles);
  std::fprintf(out, "overruns %" PRIu64 "\n", s.overruns);
  std::fprintf(out, "skipped_periods %" PRIu64 "\n", s.skipped_periods);
  const auto& h = s.wake_latency;
  std::fprintf(out, "wake_latency_us min=%.1f median<=%.0f p99<=%.0f max=%.1f samples=%" PRIu64 " over_1ms=%" PRIu64 "\n",
               us(h.min_ns()), us(h.percentile_ns(0.5)), us(h.percentile_ns(0.99)), us(h.max_ns()), h.count(),
               h.overflow());
  std::fprintf(out, "cycle_time_us mean=%.1f max=%.1f\n",
               s.timed_cycles ? us(s.total_cycle_ns) / static_cast<double>(s.timed_cycles) : 0.0, us(s.max_cycle_ns));
  std::fprintf(out, "enable_cycle_us %.1f restarted_schedule=%d\n", us(s.enable_cycle_ns),
               s.enable_restarted_schedule ? 1 : 0);
  std::fprintf(out, "telemetry_rows %" PRIu64 "\n", rows);
  std::fprintf(out, "telemetry_dropped %u\n", static_cast<unsigned>(dropped));
  std::fprintf(out, "telemetry_write_errors %" PRIu64 "\n", write_errors);
  std::fprintf(out, "faults %" PRIu64 "\n", lc.faults);
  std::fprintf(out, "final_state %s\n", to_string(s.final_state));
  std::fprintf(out, "shutdown zero_torque_write=%s disable=%s\n", hal::to_string(s.shutdown_write),
               hal::to_string(s.shutdown_disable));
}

// The contact part of the summary: the counters, then one line per event (time from the
// backend clock, cycle, onset/release, level, joint or Cartesian, estimator, isolated link,
// value and threshold in N.m or N).
template <class Events>
void print_contact_summary(std::FILE* out, const Events& events, std::uint64_t not_logged, const ReactionCounters& rc,
                           const char* reaction) {
  std::fprintf(out, "contact_reaction %s\n", reaction);
  std::fprintf(out, "contact_events %" PRIu64 " collision_onsets=%" PRIu64 " reactions=%" PRIu64 " listed=%zu not_listed=%" PRIu64 "\n",
               static_cast<std::uint64_t>(rc.events), static_cast<std::uint64_t>(rc.collision_onsets),
               static_cast<std::uint64_t>(rc.reactions(ReactionKind::kStop0) + rc.reactions(ReactionKind::kStop1) +
                                          rc.reactions(ReactionKind::kReflexHold) + rc.reactions(ReactionKind::kReflexBackOff)),
               events.size(), not_logged);
  for (const auto& le : events) {
    const auto& e = le.event;
    char where[16];
    if (e.source == contact::EventSource::kJoint) std::snprintf(where, sizeof where, "joint=%d", static_cast<int>(e.joint));
    else std::snprintf(where, sizeof where, "cartesian");
    std::fprintf(out, "contact_event time_us=%" PRIu64 " cycle=%" PRIu64 " %s level=%s %s estimator=%s isolated_link=%d value=%.6g threshold=%.6g\n",
                 le.time_us, le.cycle, e.kind == contact::EventKind::kOnset ? "onset" : "release", contact::to_string(e.level), where,
                 contact::to_string(e.estimator), static_cast<int>(e.isolated_link), to_double(e.value), to_double(e.threshold));
  }
}

inline ReactionKind reaction_kind(ContactReaction r) {
  switch (r) {
    case ContactReaction::kNone: return ReactionKind::kNone;
    case ContactReaction::kStop0: return ReactionKind::kStop0;
    case ContactReaction::kStop1: return ReactionKind::kStop1;
    case ContactReaction::kReflexHold: return ReactionKind::kReflexHold;
  }
  return ReactionKind::kNone;
}

template <int N>
contact::DetectorConfig<N> detector_config(const ContactSection& c) {
  contact::DetectorConfig<N> d;
  for (int i = 0; i < N; ++i) {
    const auto ui = static_cast<std::size_t>(i);
    d.level[0].static_part(i) = c.contact_nm[ui];
    d.level[1].static_part(i) = c.collision_nm[ui];
    for (int l = 0; l < 2; ++l) {
      d.level[l].velocity_gain(i) = c.velocity_gain.empty() ? 0.0 : c.velocity_gain[ui];
      d.level[l].model_gain(i) = c.model_gain.empty() ? 0.0 : c.model_gain[ui];
    }
  }
  d.debounce_samples = c.debounce_samples;
  d.release_samples = c.release_samples;
  d.release_ratio = c.release_ratio;
  return d;
}

// The backend-specific text of a run (all default to nothing). Each prints whole lines.
struct NoBackendReport {
  void config_failure(std::FILE*) const {}  // after configure() failed
  void fault(std::FILE*) const {}           // after a fault ended the run
  void summary(std::FILE*) const {}         // extra summary lines (counters)
};

template <class T, int N>
struct is_arm_reference : std::false_type {};
template <int N>
struct is_arm_reference<ArmReference<N>, N> : std::true_type {};

inline void print_vector_line(std::FILE* out, const char* key, const double* v, int n) {
  std::fprintf(out, "%s", key);
  for (int i = 0; i < n; ++i) std::fprintf(out, " %.6f", v[i]);
  std::fputc('\n', out);
}

// reference(k) -> control::Reference<Scalar, N> of cycle k, or an ArmReference<N>. Returns the
// process exit status.
template <class Model, class Backend, class ReferenceFn, class Report = NoBackendReport>
int run_joint_controller(const AppConfig& config, const CliOptions& cli, Backend& backend, const Model& model,
                         ReferenceFn&& reference, const char* backend_name, const Report& report = Report{}) {
  using Controller = control::JointController<Model>;
  using Supervisor = DetectorSupervisor<Model>;  // given to the loop only with a "contact" section
  using Loop = ControlLoop<Backend, Controller, kTelemetryCapacity, Supervisor>;
  constexpr int N = Controller::kDof;

  if (const ConfigStatus s = check_joint_count(config, N); !s.ok) {
    std::fprintf(stderr, "%s: %s\n", cli.config_path.c_str(), s.error.c_str());
    return kExitConfig;
  }
  Controller controller(model);
  auto supervisor = std::make_unique<Supervisor>(model);
  if (config.contact.enabled) {
    if (const auto e = supervisor->configure(detector_config<N>(config.contact)); !e.ok()) {
      std::fprintf(stderr, "%s: contact: %s\n", cli.config_path.c_str(), e.detail.c_str());
      return kExitConfig;
    }
  }
  // large (the ring): on the heap, before the loop
  auto loop = std::make_unique<Loop>(backend, controller, config.contact.enabled ? supervisor.get() : nullptr);
  typename Loop::Config loop_config;
  loop_config.reaction.kind = reaction_kind(config.contact.reaction);
  loop_config.reaction.stop_time_s = config.contact.stop_time_s;
  loop_config.timeout_us = config.timeout_us;
  loop_config.max_stale_cycles = config.max_stale_cycles;
  if (config.enable_mask != 0) loop_config.enable_mask = config.enable_mask;
  loop_config.require_homed = config.require_homed;
  if (const LoopError e = loop->configure(loop_config, controller_config<Controller>(config)); e != LoopError::kNone) {
    std::fprintf(stderr, "%s: %s", cli.config_path.c_str(), to_string(e));
    if (loop->controller_config_error() != observer::ConfigError::kNone)
      std::fprintf(stderr, " (controller: %s)", observer::to_string(loop->controller_config_error()));
    if (e == LoopError::kBackendConfigFailed)
      std::fprintf(stderr, " (backend.%s: %s)", backend_name, hal::to_string(loop->backend_config_status()));
    std::fputc('\n', stderr);
    if (e != LoopError::kBackendConfigFailed) return kExitConfig;
    report.config_failure(stderr);
    return loop->backend_config_status() == hal::HalStatus::kInvalidConfig ? kExitConfig : kExitDevice;
  }

  TelemetryWriter<typename Loop::Ring, typename Loop::Record, N> writer(loop->telemetry());
  const std::string path = cli.telemetry_path.empty() ? config.telemetry_path : cli.telemetry_path;
  if (!writer.open(path)) {
    std::fprintf(stderr, "telemetry: %s\n", writer.error().c_str());
    return kExitIo;
  }
  writer.start();  // before SCHED_FIFO: it keeps SCHED_OTHER
  if (!install_stop_handlers()) {
    std::fprintf(stderr, "cannot install the SIGINT/SIGTERM handlers\n");
    writer.stop();
    return kExitIo;
  }

  RealtimeRequest rq;
  rq.priority = config.rt_priority;
  rq.lock_memory = config.lock_memory;
  rq.cpu = config.cpu;
  const RealtimeStatus rt = apply_realtime(rq);
  const RealtimeVerdict verdict = realtime_verdict(rq, rt, cli.allow_non_rt);
  if (!verdict.message.empty()) std::fputs(verdict.message.c_str(), stderr);
  if (!verdict.proceed) {
    writer.stop();
    std::remove(path.c_str());  // nothing ran: leave no header-only telemetry file behind
    return kExitRealtime;
  }

  RunOptions ro;
  ro.period_ns = static_cast<std::int64_t>(config.period_us) * 1000;
  ro.max_cycles = cycle_budget(config, cli);
  ro.auto_enable = config.auto_enable;
  ro.exit_on_fault = config.exit_on_fault;
  RunStats stats;
  ::nldo::hal::MonotonicClock clock;
  if constexpr (is_arm_reference<std::decay_t<ReferenceFn>, N>::value) {
    static_assert(std::is_same_v<typename Controller::Scalar, double>, "ArmReference is in double");
    FirstSampleReference<Loop, N> from_first(*loop, reference, static_cast<double>(config.period_us) * 1e-6);
    run_cycles(*loop, backend, from_first, clock, ro, stop_flag(), stats);
    if (from_first.started()) {
      double q0[N];
      for (int i = 0; i < N; ++i) q0[i] = from_first.q0()(i);
      std::fprintf(stdout, "reference_start_cycle %" PRIu64 "\n", from_first.start_cycle());
      print_vector_line(stdout, "reference_q0", q0, N);
    }
  } else {
    run_cycles(*loop, backend, reference, clock, ro, stop_flag(), stats);
  }

  writer.stop();
  print_summary(stdout, backend_name, rq, rt, stats, loop->counters(), writer.rows(), loop->telemetry().dropped(),
                writer.write_errors());
  {
    double q[N];
    for (int i = 0; i < N; ++i) q[i] = to_double(loop->last_sample().q(i));
    print_vector_line(stdout, "last_q", q, N);  // the last sample read (the arm's final position)
  }
  if (config.contact.enabled)
    print_contact_summary(stdout, writer.events(), writer.events_not_logged(), loop->reaction_counters(),
                          to_string(reaction_kind(config.contact.reaction)));
  report.summary(stdout);
  std::fflush(stdout);
  if (stats.faulted) {
    std::fprintf(stderr, "fault at cycle %" PRIu64 ": %s", stats.fault_cycle, to_string(stats.fault));
    if (stats.fault_step_error != StepError::kNone) std::fprintf(stderr, " (step: %s)", nldo::to_string(stats.fault_step_error));
    std::fprintf(stderr, "; torque zeroed and backend disabled\n");
    report.fault(stderr);
    return kExitFault;
  }
  if (writer.write_errors() != 0) return kExitIo;
  return kExitOk;
}

}  // namespace nldo::fw::linux_app
