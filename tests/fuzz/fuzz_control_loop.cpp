// The firmware control loop itself (docs/robustness.md): nldo::fw::ControlLoop around the
// SCARA's JointController (the proposed NLDO sharing the CTC's model), in double, float and
// Q<16>, over a backend whose every answer comes from the input: read statuses (any HalStatus
// value, also beyond kCount), per-joint status bits, q and qd (moderate, tiny, huge, NaN,
// +-Inf), sample counters (+1, repeated, jumps, across 2^32), timestamps and the clock (steady,
// frozen, backwards, jumps), references, write / enable / reset_fault failures; between the
// cycles request_enable(), request_disable(), reset_fault(), a late configure() with any loop
// configuration, and telemetry drains. Up to 256 operations per input.
// Properties, checked after every operation:
//  1. every torque the backend receives and every cycle's torque is finite and within the
//     controller's limit on every joint; a cycle with an error has zero torque;
//  2. a non-zero torque or enable mask reaches the backend only while it is enabled (enable()
//     succeeded, no disable() since), and kRunning implies an enabled backend;
//  3. entering kFault: the backend got zero torque with an empty mask, then disable(), before
//     the loop counted the fault (the zero write saw the old fault count); no write follows
//     in that cycle; faults and faults_by_code[last_error()] rise by exactly one, and no other
//     code's count moves; every cycle in kFault writes only zero torque with an empty mask;
//  4. no counter ever decreases (LoopCounters, the controller's), cycles rise by one a cycle;
//  5. float / double: a read kOk with a non-finite q or qd, in a configured loop outside
//     kFault, is a fault; the controller stepped on a non-finite reference is
//     kControllerFault; Q<16>: an arithmetic event during a cycle that stepped the controller
//     is an error, never a clipped torque;
//  6. a held cycle (stale or missing sample, running) writes the previous cycle's torque;
//  7. reset_fault() never enables; request_enable() in kFault is refused (kFaultLatched) and
//     counted; telemetry records have finite torques within the limit, zero with an error.
// NLDO_FUZZ_TRACE=1 prints the loop's state after every operation of a reproducer.
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "nldo/control/joint_controller.hpp"
#include "nldo/fixed/q.hpp"
#include "nldo/model/scara.hpp"
#include "nldo/observer/special_cases.hpp"
#include "nldo_fw/control_loop.hpp"

#include "fuzz_reader.hpp"

namespace {

using nldo::fw::LoopCounters;
using nldo::fw::LoopError;
using nldo::fw::LoopState;
using nldo::hal::HalStatus;

const char* g_scalar = "";
const bool g_trace = std::getenv("NLDO_FUZZ_TRACE") != nullptr;  // one line per operation
int g_op = -1;

[[noreturn]] void violated(const char* what, double v = 0.0, int joint = -1) {
  std::fprintf(stderr, "fuzz_control_loop: %s: op %d: property violated: %s (joint %d, %.17g)\n",
               g_scalar, g_op, what, joint, v);
  std::fflush(stderr);
  __builtin_trap();
}

using nldo::fuzz::Reader;

constexpr int kDof = 4;

// What the backend saw, in order, within one loop operation.
struct Event {
  enum Kind { kWrite, kDisable, kEnable, kResetFault } kind;
  bool zero = true;                  // write: every torque 0 and an empty mask
  std::uint32_t mask = 0;            // write
  nldo::EventCount faults_seen = 0;  // the loop's fault count at the call
};

template <class S>
class ScriptBackend {
 public:
  using Scalar = S;
  static constexpr int kDof = ::kDof;
  using State = nldo::hal::JointState<Scalar, kDof>;
  using Command = nldo::hal::TorqueCommand<Scalar, kDof>;
  using Vector = nldo::Vec<Scalar, kDof>;

  // What the next read / write / enable / reset_fault return, set by the script.
  HalStatus configure_status = HalStatus::kOk;
  HalStatus read_status = HalStatus::kOk;
  HalStatus write_status = HalStatus::kOk;
  HalStatus enable_status = HalStatus::kOk;
  HalStatus reset_status = HalStatus::kOk;
  State next{};
  std::uint64_t clock_us = 0;
  Vector limit = Vector::Zero();
  const LoopCounters* loop_counters = nullptr;

  bool enabled = false;
  Event log[8];
  int log_size = 0;
  int log_overflow = 0;

  void clear_log() {
    log_size = 0;
    log_overflow = 0;
  }

  HalStatus configure() {
    counters_ = {};
    return configure_status;
  }
  HalStatus enable() {
    note(Event{Event::kEnable});
    if (enable_status == HalStatus::kOk) enabled = true;
    return enable_status;
  }
  HalStatus disable() noexcept {
    note(Event{Event::kDisable});
    enabled = false;
    return HalStatus::kOk;
  }
  HalStatus reset_fault() {
    note(Event{Event::kResetFault});
    return reset_status;
  }
  HalStatus read(State& s) noexcept {
    ++counters_.reads;
    if (read_status != HalStatus::kOk) {
      ++counters_.read_errors;
      return read_status;
    }
    s = next;
    return HalStatus::kOk;
  }
  HalStatus write(const Command& c) noexcept {
    ++counters_.writes;
    Event e{Event::kWrite};
    e.mask = c.enable_mask;
    e.zero = c.enable_mask == 0;
    for (int j = 0; j < kDof; ++j) {
      const double t = static_cast<double>(c.torque(j));
      if (!std::isfinite(t)) violated("non-finite torque written", t, j);
      if (std::fabs(t) > static_cast<double>(limit(j))) violated("torque above the limit written", t, j);
      if (t != 0.0) e.zero = false;
    }
    if (!e.zero && !enabled) violated("torque or enable mask written to a disabled backend");
    note(e);
    if (write_status != HalStatus::kOk) ++counters_.write_errors;
    return write_status;
  }
  std::uint64_t now_us() const noexcept { return clock_us; }
  const nldo::hal::HalCounters& counters() const { return counters_; }

 private:
  void note(Event e) noexcept {
    e.faults_seen = loop_counters != nullptr ? loop_counters->faults : 0;
    if (log_size < 8)
      log[log_size++] = e;
    else
      ++log_overflow;
  }
  nldo::hal::HalCounters counters_{};
};

void check_monotonic(const LoopCounters& b, const LoopCounters& a) {
  const nldo::EventCount* pb[] = {&b.cycles, &b.running_cycles, &b.held_cycles, &b.stale_samples,
                                  &b.missing_samples, &b.fault_cycles, &b.faults,
                                  &b.enable_requests, &b.enable_rejected, &b.fault_resets,
                                  &b.fault_reset_failures, &b.config_rejected};
  const nldo::EventCount* pa[] = {&a.cycles, &a.running_cycles, &a.held_cycles, &a.stale_samples,
                                  &a.missing_samples, &a.fault_cycles, &a.faults,
                                  &a.enable_requests, &a.enable_rejected, &a.fault_resets,
                                  &a.fault_reset_failures, &a.config_rejected};
  for (std::size_t i = 0; i < sizeof pb / sizeof pb[0]; ++i)
    if (*pa[i] < *pb[i]) violated("a loop counter decreased", static_cast<double>(i));
  for (std::size_t i = 0; i < nldo::code_count<LoopError>(); ++i)
    if (a.faults_by_code[i] < b.faults_by_code[i]) violated("faults_by_code decreased", static_cast<double>(i));
}

template <class Scalar>
bool is_finite_scalar(Scalar v) {
  return std::isfinite(static_cast<double>(v));
}

template <class Scalar>
void run(Reader& in) {
  using Model = nldo::model::Scara<Scalar>;
  using Ctl = nldo::control::JointController<Model>;
  using Backend = ScriptBackend<Scalar>;
  using Loop = nldo::fw::ControlLoop<Backend, Ctl, 16>;
  using Vector = typename Ctl::Vector;
  static const Model scara;

  Ctl ctl(scara);
  Backend be;
  Loop loop(be, ctl);
  be.loop_counters = &loop.counters();

  // The controller: the gains of fuzz_control_step, a torque limit from the input.
  static constexpr double kLimits[] = {20.0, 1.0, 0.25, 500.0};
  typename Ctl::Config cc;
  cc.gains.kp = Vector::Constant(Scalar(2.0));
  cc.gains.kv = Vector::Constant(Scalar(1.5));
  const std::uint8_t lim = in.u8();
  for (int j = 0; j < kDof; ++j) cc.torque_limit(j) = Scalar(kLimits[(lim >> (2 * j)) & 3]);
  be.limit = cc.torque_limit;
  cc.observer.y = nldo::observer::scalar_gain<4>(95.8);
  cc.observer.period_s = 1e-3;

  bool configured = false;
  auto loop_config = [&](std::uint8_t sel) {
    typename Loop::Config c;
    if (sel & 1) c.timeout_us = in.u8() * 100u;                    // 0 is rejected
    if (sel & 2) c.max_stale_cycles = in.u8() % 6;                 // 0 is rejected
    if (sel & 4) c.enable_mask = in.u8() & 0x3Fu;                  // 0 or beyond 4 joints rejected
    c.require_homed = (sel & 8) == 0;
    be.configure_status = (sel & 0x30) == 0x30 ? HalStatus::kBusError : HalStatus::kOk;
    return c;
  };
  auto do_configure = [&](std::uint8_t sel) {
    const typename Loop::Config c = loop_config(sel);
    const LoopState before = loop.state();
    be.clear_log();
    const LoopError e = loop.configure(c, cc);
    if (before != LoopState::kBoot && e != LoopError::kWrongState)
      violated("configure() outside kBoot accepted");
    if (e == LoopError::kNone) {
      configured = true;
      if (loop.state() != LoopState::kConfigured) violated("configure() did not reach kConfigured");
    }
    if (before == LoopState::kBoot && be.enabled) violated("configure() enabled the backend");
    if (before != LoopState::kBoot && be.log_size != 0) violated("refused configure() touched the backend");
  };

  const std::uint8_t first = in.u8();
  if ((first & 0xC0) != 0xC0) do_configure(first);  // else configure() comes later, if at all

  std::uint32_t counter = 1;
  std::uint64_t ts = 1000;
  be.clock_us = ts;
  be.next.sample_counter = counter;
  be.next.timestamp_us = ts;
  for (int j = 0; j < kDof; ++j) be.next.status[j] = nldo::hal::kJointValid;
  Vector prev_torque = Vector::Zero();

  for (int k = 0; k < 256 && !in.empty(); ++k) {
    g_op = k;
    const LoopCounters before = loop.counters();
    const nldo::control::ControllerCounters ctl_before = ctl.counters();
    const LoopState state_before = loop.state();
    const std::uint8_t op = in.u8();
    be.clear_log();
    switch (op % 16) {
      case 10: {  // request_enable(), the backend's enable() answer from the input
        const std::uint8_t s = in.u8();
        be.enable_status = s < 224 ? HalStatus::kOk : static_cast<HalStatus>(s % 10);
        const LoopError e = loop.request_enable();
        if (loop.counters().enable_requests != before.enable_requests + 1)
          violated("enable request not counted");
        if (state_before == LoopState::kFault) {
          if (e != LoopError::kFaultLatched || loop.counters().enable_rejected != before.enable_rejected + 1)
            violated("enable in kFault not refused and counted");
          if (loop.state() != LoopState::kFault) violated("enable left kFault");
        }
        if (state_before == LoopState::kBoot &&
            (e != LoopError::kNotConfigured || loop.state() != LoopState::kFault ||
             loop.counters().fault_count(LoopError::kNotConfigured) !=
                 before.fault_count(LoopError::kNotConfigured) + 1))
          violated("enable in kBoot is not the fault kNotConfigured");
        if (be.log_size != 0 && state_before != LoopState::kBoot)
          violated("request_enable() touched the backend (it only latches)");
        break;
      }
      case 11: {  // request_disable()
        loop.request_disable();
        if (state_before == LoopState::kRunning) {
          if (loop.state() != LoopState::kWaitingForEnable) violated("disable did not stop");
          if (be.log_size < 2 || be.log[0].kind != Event::kWrite || !be.log[0].zero ||
              be.log[1].kind != Event::kDisable)
            violated("disable: not zero torque then disable()");
        }
        if (loop.state() == LoopState::kRunning) violated("running after request_disable()");
        prev_torque.setZero();
        break;
      }
      case 12: {  // reset_fault(), the backend's answer from the input
        const std::uint8_t s = in.u8();
        be.reset_status = s < 160 ? HalStatus::kOk : HalStatus::kDeviceFault;
        const LoopError e = loop.reset_fault();
        for (int i = 0; i < be.log_size; ++i)
          if (be.log[i].kind == Event::kEnable) violated("reset_fault() enabled the backend");
        if (state_before != LoopState::kRunning && loop.state() == LoopState::kRunning)
          violated("reset_fault() started the loop");
        if (state_before == LoopState::kRunning && (e != LoopError::kWrongState || be.log_size != 0))
          violated("reset_fault() while running (no reflex hold) did something");
        if (state_before == LoopState::kFault) {
          if (e == LoopError::kNone) {
            if (loop.counters().fault_resets != before.fault_resets + 1) violated("reset not counted");
            if (loop.state() != (configured ? LoopState::kWaitingForEnable : LoopState::kBoot))
              violated("reset_fault() reached the wrong state");
          } else if (e != LoopError::kFaultResetFailed || loop.state() != LoopState::kFault ||
                     loop.counters().fault_reset_failures != before.fault_reset_failures + 1) {
            violated("failed reset not kFaultResetFailed, in kFault, counted");
          }
        } else if (e != LoopError::kWrongState) {
          violated("reset_fault() outside kFault accepted");
        }
        break;
      }
      case 13: do_configure(in.u8()); break;
      case 14: {  // the clock jumps (no sample), and the telemetry is drained
        be.clock_us += static_cast<std::uint64_t>(in.u8()) * 500u;
        typename Loop::Record rec;
        while (loop.telemetry().pop(rec)) {
          for (int j = 0; j < kDof; ++j) {
            const double t = static_cast<double>(rec.torque(j));
            if (!std::isfinite(t) || std::fabs(t) > static_cast<double>(cc.torque_limit(j)))
              violated("telemetry torque not finite or above the limit", t, j);
            if (rec.error != LoopError::kNone && t != 0.0) violated("telemetry torque with an error", t, j);
          }
        }
        break;
      }
      default: {  // one cycle; flags select what differs from a steady, valid, fresh sample
        const std::uint8_t f = op % 16 == 15 ? 0xFF : in.u8();
        be.read_status = HalStatus::kOk;
        be.write_status = HalStatus::kOk;
        bool sample_finite = true;
        switch (f & 7) {
          case 5: be.read_status = HalStatus::kTimeout; break;
          case 6: be.read_status = HalStatus::kStaleData; break;
          case 7: be.read_status = static_cast<HalStatus>(in.u8() % 12); break;  // beyond kCount too
          default: break;
        }
        if (f & 8) {
          for (int j = 0; j < kDof; ++j) be.next.status[j] = in.u8() & 0x1F;
        } else {
          for (int j = 0; j < kDof; ++j) be.next.status[j] = nldo::hal::kJointValid;
        }
        if (f & 16) {
          for (int j = 0; j < kDof; ++j) {
            be.next.q(j) = static_cast<Scalar>(in.value());
            be.next.qd(j) = static_cast<Scalar>(in.value());
            sample_finite = sample_finite && is_finite_scalar(be.next.q(j)) && is_finite_scalar(be.next.qd(j));
          }
        }
        if (f & 32) {  // counter and time
          const std::uint8_t t = in.u8();
          switch (t & 3) {
            case 0: ++counter; break;
            case 1: break;  // repeated
            case 2: counter += in.u32(); break;
            default: counter = 0xFFFFFFFFu - (t >> 4); break;  // just before the wrap
          }
          switch ((t >> 2) & 3) {
            case 0: ts += 1000; break;
            case 1: break;  // same timestamp
            case 2: ts -= ts < 3000 ? ts : 3000; break;  // backwards
            default: ts += static_cast<std::uint64_t>(in.u8()) * 1000u; break;
          }
          be.clock_us = (t & 0x40) ? ts + in.u8() * 100u : ts;
        } else {
          ++counter;
          ts += 1000;
          be.clock_us = ts;
        }
        be.next.sample_counter = counter;
        be.next.timestamp_us = ts;
        if (f & 64) be.write_status = (in.u8() & 1) ? HalStatus::kBusError : HalStatus::kMalformedInput;
        nldo::control::Reference<Scalar, kDof> ref;
        bool ref_finite = true;
        if (f & 128) {
          for (int j = 0; j < kDof; ++j) {
            ref.q(j) = static_cast<Scalar>(in.value());
            ref.qd(j) = static_cast<Scalar>(in.value());
            ref.qdd(j) = static_cast<Scalar>(in.value());
            ref_finite = ref_finite && is_finite_scalar(ref.q(j)) && is_finite_scalar(ref.qd(j)) &&
                         is_finite_scalar(ref.qdd(j));
          }
        }
        const std::uint32_t events = nldo::ArithmeticEvents<Scalar>::count();
        const auto r = loop.cycle(ref);
        const bool evented = nldo::ArithmeticEvents<Scalar>::count() != events;
        const LoopCounters& after = loop.counters();

        if (after.cycles != before.cycles + 1) violated("cycle not counted");
        if (r.state != loop.state()) violated("result state is not the loop's");
        for (int j = 0; j < kDof; ++j) {
          const double t = static_cast<double>(r.torque(j));
          if (!std::isfinite(t)) violated("non-finite cycle torque", t, j);
          if (std::fabs(t) > static_cast<double>(cc.torque_limit(j))) violated("cycle torque above the limit", t, j);
          if (r.error != LoopError::kNone && t != 0.0) violated("torque with an error", t, j);
        }
        if (loop.state() == LoopState::kRunning && !be.enabled) violated("running, backend not enabled");
        if (loop.state() == LoopState::kFault &&
            (r.error == LoopError::kNone || r.error != loop.last_error()))
          violated("in kFault without the latched error");
        const bool entered = state_before != LoopState::kFault && loop.state() == LoopState::kFault;
        if (entered) {
          if (after.faults != before.faults + 1 ||
              after.fault_count(loop.last_error()) != before.fault_count(loop.last_error()) + 1)
            violated("fault entry not counted under its code");
          for (std::size_t i = 0; i < nldo::code_count<LoopError>(); ++i)
            if (static_cast<int>(i) != static_cast<int>(loop.last_error()) &&
                after.faults_by_code[i] != before.faults_by_code[i])
              violated("another code counted", static_cast<double>(i));
          if (configured) {  // zero torque, then disable(), before the count; nothing after
            int zero_at = -1;
            for (int i = be.log_size - 1; i >= 0; --i)
              if (be.log[i].kind == Event::kWrite) {
                zero_at = i;
                break;
              }
            if (zero_at < 0 || !be.log[zero_at].zero || be.log[zero_at].faults_seen != before.faults)
              violated("fault: the last write is not zero torque before the count");
            if (zero_at + 1 >= be.log_size || be.log[zero_at + 1].kind != Event::kDisable ||
                be.log[zero_at + 1].faults_seen != before.faults)
              violated("fault: no disable() after the zero write, before the count");
          }
          if (be.enabled) violated("fault: the backend is still enabled");
        } else {
          if (after.faults != before.faults) violated("faults moved without a fault entry");
        }
        if (state_before == LoopState::kFault)
          for (int i = 0; i < be.log_size; ++i)
            if (be.log[i].kind == Event::kWrite && !be.log[i].zero) violated("non-zero write in kFault");
        if (loop.state() == LoopState::kRunning && r.error == LoopError::kNone) {
          int last_write = -1;
          for (int i = 0; i < be.log_size; ++i)
            if (be.log[i].kind == Event::kWrite) last_write = i;
          if (last_write < 0 || be.log[last_write].mask != loop.config().enable_mask)
            violated("running cycle without the configured enable mask");
        }
        if (configured && state_before != LoopState::kFault && state_before != LoopState::kBoot &&
            be.read_status == HalStatus::kOk && !sample_finite && r.error == LoopError::kNone)
          violated("non-finite sample accepted");
        const bool stepped = ctl.counters().steps != ctl_before.steps;
        if (stepped && !ref_finite && r.error != LoopError::kControllerFault)
          violated("non-finite reference not a controller fault");
        if (stepped && evented && r.error == LoopError::kNone)
          violated("arithmetic event in a cycle without an error");
        if (r.held && r.error == LoopError::kNone && loop.state() == LoopState::kRunning)
          for (int j = 0; j < kDof; ++j)
            if (r.torque(j) != prev_torque(j))
              violated("held cycle did not repeat the last torque", static_cast<double>(r.torque(j)), j);
        prev_torque = r.torque;
        break;
      }
    }
    check_monotonic(before, loop.counters());
    const nldo::control::ControllerCounters& ca = ctl.counters();
    if (ca.steps < ctl_before.steps || ca.faulted_steps < ctl_before.faulted_steps ||
        ca.saturated_steps < ctl_before.saturated_steps)
      violated("a controller counter decreased");
    if (be.log_overflow != 0) violated("more backend calls in one operation than expected");
    if (g_trace)
      std::fprintf(stderr, "op %d (%u): %s, latched %s, faults %llu, running cycles %llu\n", k,
                   op % 16u, nldo::fw::to_string(loop.state()), nldo::fw::to_string(loop.last_error()),
                   static_cast<unsigned long long>(loop.counters().faults),
                   static_cast<unsigned long long>(loop.counters().running_cycles));
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  Reader in{data + 1, size - 1};
  nldo::fixed::reset_counters();
  switch (data[0] % 3) {
    case 0: g_scalar = "double"; run<double>(in); break;
    case 1: g_scalar = "float"; run<float>(in); break;
    default: g_scalar = "Q<16>"; run<nldo::fixed::Q<16>>(in); break;
  }
  return 0;
}
