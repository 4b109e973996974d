// The telemetry consumer: a normal-priority (SCHED_OTHER) thread that drains the ControlLoop's
// telemetry ring into a CSV file, one row per record, and reports state changes and faults to
// stderr AFTER the fact (the control thread never prints). It is started before the control
// thread raises itself to SCHED_FIFO, so it inherits SCHED_OTHER and can never preempt it.
// When it falls behind, the control thread drops the NEW record and counts it (ring.dropped());
// rows written + dropped = records produced.
//
// CSV columns: cycle, time_us, sample_counter, state, error, read_status, step_error, held,
// q0..q{N-1}, qd0.., tau_hat0.., torque0.. (rad or m, rad/s or m/s, N.m or N; %.17g, so a double
// round-trips exactly).
//
// Contact events (the supervisor's event of a record, ControlLoop's TelemetryRecord::event) are
// also kept in memory, the first kMaxLoggedEvents of them (the rest counted), for the summary.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <cinttypes>
#include <cstdio>
#include <string>
#include <thread>
#include <vector>

#include "nldo/core/scalar.hpp"
#include "nldo_fw/control_loop.hpp"

namespace nldo::fw::linux_app {

template <class Ring, class Record, int N>
class TelemetryWriter {
 public:
  static constexpr std::size_t kMaxLoggedEvents = 1000;
  struct LoggedEvent {
    std::uint64_t cycle = 0;
    std::uint64_t time_us = 0;
    decltype(Record::event) event{};
  };
  explicit TelemetryWriter(Ring& ring) : ring_(ring) {}
  TelemetryWriter(const TelemetryWriter&) = delete;
  TelemetryWriter& operator=(const TelemetryWriter&) = delete;
  ~TelemetryWriter() { stop(); }

  // Opens the file and writes the header; false (with the reason in error()) if it cannot.
  bool open(const std::string& path) {
    file_ = std::fopen(path.c_str(), "w");
    if (file_ == nullptr) {
      error_ = path + ": cannot open for writing";
      return false;
    }
    std::setvbuf(file_, nullptr, _IOFBF, 1 << 16);
    std::fputs("cycle,time_us,sample_counter,state,error,read_status,step_error,held", file_);
    for (const char* name : {"q", "qd", "tau_hat", "torque"})
      for (int i = 0; i < N; ++i) std::fprintf(file_, ",%s%d", name, i);
    std::fputc('\n', file_);
    return true;
  }

  void start() { thread_ = std::thread([this] { run(); }); }

  // Drains what is left, joins the thread and closes the file. Idempotent.
  void stop() {
    done_.store(true, std::memory_order_release);
    if (thread_.joinable()) thread_.join();
    if (file_ != nullptr) {
      if (std::fclose(file_) != 0) ++write_errors_;
      file_ = nullptr;
    }
  }

  std::uint64_t rows() const { return rows_.load(std::memory_order_relaxed); }
  // Read after stop().
  const std::vector<LoggedEvent>& events() const { return events_; }
  std::uint64_t events_not_logged() const { return events_not_logged_; }
  std::uint64_t write_errors() const { return write_errors_; }
  const std::string& error() const { return error_; }

 private:
  void run() {
    for (;;) {
      const bool finishing = done_.load(std::memory_order_acquire);  // read BEFORE draining
      drain();
      if (finishing) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    if (std::fflush(file_) != 0) ++write_errors_;
  }

  void drain() {
    Record r;
    while (ring_.pop(r)) {
      write_row(r);
      report_transition(r);
      if (r.event.present) {
        if (events_.size() < kMaxLoggedEvents) events_.push_back(LoggedEvent{r.cycle, r.time_us, r.event});
        else ++events_not_logged_;
      }
      rows_.store(rows_.load(std::memory_order_relaxed) + 1u, std::memory_order_relaxed);
    }
  }

  void write_row(const Record& r) {
    int rc = std::fprintf(file_, "%" PRIu64 ",%" PRIu64 ",%u,%s,%s,%s,%s,%d", r.cycle,
                          r.time_us, static_cast<unsigned>(r.sample_counter),
                          to_string(r.state), short_error(r.error), hal::to_string(r.read_status),
                          nldo::to_string(r.step_error), r.held ? 1 : 0);
    for (const auto* v : {&r.q, &r.qd, &r.tau_hat, &r.torque})
      for (int i = 0; i < N; ++i)
        if (rc >= 0) rc = std::fprintf(file_, ",%.17g", to_double((*v)(i)));
    if (rc >= 0) rc = std::fputc('\n', file_);
    if (rc < 0) ++write_errors_;
  }

  // CSV-safe (no commas) names.
  static const char* short_error(LoopError e) { return e == LoopError::kNone ? "none" : to_string(e); }

  void report_transition(const Record& r) {
    if (have_last_ && r.state == last_state_) return;
    if (r.state == LoopState::kFault)
      std::fprintf(stderr, "telemetry: cycle %" PRIu64 ": %s -> fault: %s%s%s\n", r.cycle,
                   have_last_ ? to_string(last_state_) : "start", to_string(r.error),
                   r.step_error != StepError::kNone ? ", step error: " : "",
                   r.step_error != StepError::kNone ? nldo::to_string(r.step_error) : "");
    else
      std::fprintf(stderr, "telemetry: cycle %" PRIu64 ": %s -> %s\n", r.cycle,
                   have_last_ ? to_string(last_state_) : "start", to_string(r.state));
    last_state_ = r.state;
    have_last_ = true;
  }

  Ring& ring_;
  std::FILE* file_ = nullptr;
  std::thread thread_;
  std::atomic<bool> done_{false};
  std::atomic<std::uint64_t> rows_{0};
  std::uint64_t write_errors_ = 0;  // read after stop()
  std::string error_;
  LoopState last_state_ = LoopState::kBoot;
  bool have_last_ = false;
  std::vector<LoggedEvent> events_;  // the writer thread's; read after stop()
  std::uint64_t events_not_logged_ = 0;
};

}  // namespace nldo::fw::linux_app
