// THE control loop, shared by the host simulator and the firmware: one cycle() per sample
// period runs  backend read -> validity checks -> JointController::step -> backend write ->
// telemetry. It is a template over the backend (nldo_hal/hal.hpp) and the controller, so the
// 1 kHz path has no virtual calls; it allocates nothing after construction (all state is in
// the object, telemetry goes to a fixed-size ring).
//
// State machine:
//
//   kBoot --configure()--> kConfigured --first valid sample--> kWaitingForEnable
//     ^                                                         |   ^
//     |                              enable latched + valid     |   | request_disable()
//     |                              sample: backend.enable(),  v   |
//     |                              controller.reset()        kRunning
//     |                                                             |
//     +-- reset_fault() (if never configured) -- kFault <-- any fault, from any state
//                      reset_fault() (configured) --> kWaitingForEnable
//
// - request_enable() only LATCHES the request (a supervisor may call it between cycles); the
//   cycle acts on it at a defined point, after the sample of that cycle has been validated, and
//   the controller steps in that same cycle. request_enable() in kBoot is a fault
//   (kNotConfigured); in kFault it is refused (kFaultLatched) and counted.
// - In kConfigured and kWaitingForEnable the loop reads and validates every cycle (the sensors
//   are watched with the drives off) and writes zero torque with an empty enable mask.
// - In kFault it keeps reading (telemetry) and writing zero; nothing leaves kFault except
//   reset_fault(), which clears a latched device fault in the backend first (CiA 402 fault
//   reset) and fails, staying in kFault, if the cause persists.
//
// Validity checks, in this order, on every cycle of a configured loop:
//   1. read() status: kDeviceFault, kBusError, kMalformedInput and any other error are
//      immediate faults; kTimeout is a missing sample and kStaleData a stale one (below).
//   2. status bits of each joint: kJointFault -> kDeviceFault, kJointLimit -> kJointLimit,
//      !kJointValid -> kInvalidSample, kJointStale -> stale, kJointNotHomed -> kNotHomed when
//      running or enabling with Config::require_homed.
//   3. the sample counter: unchanged -> stale. The timestamp going backwards -> kMalformedSample.
//   4. q, qd finite -> else kNonFiniteSample (before the controller sees them; the controller
//      checks again, as a second line).
//   5. age: now_us() - timestamp of the last fresh sample > Config::timeout_us -> kSensorTimeout.
//      This is what turns missing samples into a fault.
//   6. Config::max_stale_cycles consecutive stale cycles -> kStaleSample.
//   A missing or stale sample that has not yet reached 5 or 6 is a HELD cycle: the controller
//   is not stepped (stepping on an old measurement would integrate the observer twice on the
//   same data) and the torque of the last fresh cycle is written again (zero-order hold, as
//   the drives would do themselves over a short gap); the held cycle is counted.
//
// Fault reaction, the same for every fault: FIRST zero torque (write of a zero command with an
// empty mask) and backend.disable(), THEN the state (kFault), the error code (latched, see
// last_error()), the counters (faults, faults_by_code[code]) and the telemetry record.
//
// Contact reactions (contact_reaction.hpp, docs/contact.md): an optional Supervisor, called
// after each controller step with q, qd, tau_d^ and the torque, reports events; the reaction of
// Config::reaction (none, stop category 0, stop category 1, reflex hold, reflex back-off) acts
// on a collision onset in the same cycle. Without a supervisor the loop is unchanged.
//
// Telemetry: one record per cycle of a configured loop into a single-producer single-consumer
// ring of TelemetryCapacity records (a power of two). When the consumer (a lower-priority task,
// the host) falls behind, the NEW record is dropped and counted (dropped()); nothing is
// overwritten silently and the producer never waits.
#pragma once

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <type_traits>

#include "nldo/control/computed_torque.hpp"
#include "nldo/core/error.hpp"
#include "nldo/core/event_count.hpp"
#include "nldo/core/input_bounds.hpp"
#include "nldo/core/status.hpp"
#include "nldo/observer/disturbance_observer.hpp"
#include "nldo_fw/contact_reaction.hpp"
#include "nldo_hal/hal.hpp"
#include "nldo_hal/joint_io.hpp"

namespace nldo::fw {

enum class LoopState : std::uint8_t { kBoot, kConfigured, kWaitingForEnable, kRunning, kFault };

constexpr const char* to_string(LoopState s) {
  switch (s) {
    case LoopState::kBoot: return "boot";
    case LoopState::kConfigured: return "configured";
    case LoopState::kWaitingForEnable: return "waiting for enable";
    case LoopState::kRunning: return "running";
    case LoopState::kFault: return "fault";
  }
  return "unknown";
}

enum class LoopError : std::uint8_t {
  kNone = 0,
  // Returned by the commands; not faults (nothing was energised).
  kWrongState,           // the command does not apply in the current state
  kConfigRejected,       // loop or controller configuration invalid
  kBackendConfigFailed,  // backend configure() failed
  kFaultLatched,         // request_enable() while in kFault: reset_fault() first
  kFaultResetFailed,     // the backend could not clear its fault (cause persists)
  // Faults (enter kFault with zero torque).
  kNotConfigured,        // request_enable() before configure()
  kEnableFailed,         // backend enable() failed
  kSensorTimeout,        // no fresh sample for longer than Config::timeout_us
  kStaleSample,          // Config::max_stale_cycles consecutive stale samples
  kNonFiniteSample,      // NaN or Inf in q or qd
  kInvalidSample,        // a joint without kJointValid
  kMalformedSample,      // backend kMalformedInput, or the timestamp went backwards
  kDeviceFault,          // backend kDeviceFault or a joint's kJointFault bit
  kBusError,             // backend kBusError
  kBackendError,         // any other read() error (kNotConfigured, kNotEnabled, ...)
  kJointLimit,           // a joint's kJointLimit bit
  kNotHomed,             // a joint not homed while running or enabling (require_homed)
  kControllerFault,      // JointController::step returned an error (see step_error)
  kWriteFailed,          // backend write() failed
  kCollisionStop0,       // collision, stop category 0: torque off at the detecting cycle
  kCollisionStop1,       // collision, stop category 1: torque off after the controlled stop
  kSupervisorFault,      // the supervisor rejected its input or had no hold torque
  kCount,                // sentinel: the number of codes (nldo::code_count<LoopError>())
};

constexpr const char* to_string(LoopError e) {
  switch (e) {
    case LoopError::kNone: return "none";
    case LoopError::kWrongState: return "command not valid in this state";
    case LoopError::kConfigRejected: return "configuration rejected";
    case LoopError::kBackendConfigFailed: return "backend configuration failed";
    case LoopError::kFaultLatched: return "fault latched (reset first)";
    case LoopError::kFaultResetFailed: return "fault reset failed (cause persists)";
    case LoopError::kNotConfigured: return "enable without configure";
    case LoopError::kEnableFailed: return "backend enable failed";
    case LoopError::kSensorTimeout: return "sensor timeout";
    case LoopError::kStaleSample: return "stale samples";
    case LoopError::kNonFiniteSample: return "non-finite sample";
    case LoopError::kInvalidSample: return "invalid sample";
    case LoopError::kMalformedSample: return "malformed sample";
    case LoopError::kDeviceFault: return "device fault";
    case LoopError::kBusError: return "bus error";
    case LoopError::kBackendError: return "backend error";
    case LoopError::kJointLimit: return "joint limit";
    case LoopError::kNotHomed: return "joint not homed";
    case LoopError::kControllerFault: return "controller fault";
    case LoopError::kWriteFailed: return "backend write failed";
    case LoopError::kCollisionStop0: return "collision: stop category 0";
    case LoopError::kCollisionStop1: return "collision: stop category 1";
    case LoopError::kSupervisorFault: return "contact supervisor fault";
    case LoopError::kCount: break;
  }
  return "unknown";
}

struct LoopCounters {
  EventCount cycles = 0;           // cycle() calls
  EventCount running_cycles = 0;   // cycles that stepped the controller
  EventCount held_cycles = 0;      // running cycles that re-wrote the last torque
  EventCount stale_samples = 0;    // samples judged stale (counter, bit or kStaleData)
  EventCount missing_samples = 0;  // read() returned kTimeout
  EventCount fault_cycles = 0;     // cycles spent in kFault
  EventCount faults = 0;           // entries into kFault
  EventCount faults_by_code[code_count<LoopError>()] = {};
  EventCount enable_requests = 0;
  EventCount enable_rejected = 0;  // refused with kFaultLatched
  EventCount fault_resets = 0;     // successful
  EventCount fault_reset_failures = 0;
  EventCount config_rejected = 0;
  EventCount fault_count(LoopError e) const { return faults_by_code[static_cast<int>(e)]; }
};

template <class Scalar, int N>
struct CycleResult {
  LoopState state = LoopState::kBoot;       // after the cycle
  LoopError error = LoopError::kNone;       // this cycle's fault, or the latched one in kFault
  hal::HalStatus read_status = hal::HalStatus::kOk;
  hal::HalStatus write_status = hal::HalStatus::kOk;
  StepError step_error = StepError::kNone;  // with kControllerFault
  bool held = false;                        // stale/missing sample tolerated, torque held
  Vec<Scalar, N> torque = Vec<Scalar, N>::Zero();   // what was written, N.m or N
  Vec<Scalar, N> tau_hat = Vec<Scalar, N>::Zero();  // the controller's tau_d^ (0 if not stepped)
  ReactionKind reaction = ReactionKind::kNone;      // the reaction in progress or started
  ReactionEvent<Scalar> event{};                    // the supervisor's event of this cycle
};

template <class Scalar, int N>
struct TelemetryRecord {
  EventCount cycle = 0;              // LoopCounters::cycles before this cycle
  std::uint64_t time_us = 0;         // backend now_us() after the read
  std::uint32_t sample_counter = 0;  // of the sample used
  LoopState state = LoopState::kBoot;
  LoopError error = LoopError::kNone;
  hal::HalStatus read_status = hal::HalStatus::kOk;
  StepError step_error = StepError::kNone;
  bool held = false;
  Vec<Scalar, N> q = Vec<Scalar, N>::Zero();
  Vec<Scalar, N> qd = Vec<Scalar, N>::Zero();
  Vec<Scalar, N> tau_hat = Vec<Scalar, N>::Zero();
  Vec<Scalar, N> torque = Vec<Scalar, N>::Zero();
  ReactionKind reaction = ReactionKind::kNone;
  ReactionEvent<Scalar> event{};
};

// Single-producer (the control cycle) single-consumer ring. Free-running 32-bit indices; the
// producer owns head_ and dropped_, the consumer owns tail_. 32-bit atomics are lock-free on
// x86-64, AArch64 and Cortex-M3 and up (64-bit ones are not on the M3). The indices, pushed()
// and dropped() are modular: they wrap at 2^32 (49.7 days of 1 kHz records), which the
// index arithmetic (head - tail, masked slots) is correct across since the capacity divides
// 2^32; a reader of pushed() or dropped() takes the unsigned difference of two readings.
template <class T, std::size_t Capacity>
class TelemetryRing {
  static_assert(Capacity >= 2 && (Capacity & (Capacity - 1)) == 0, "capacity must be a power of two");
  static_assert(Capacity <= (std::size_t{1} << 31), "capacity must fit the 32-bit indices");

 public:
  static constexpr std::size_t kCapacity = Capacity;

  // Empty, with both indices at first_index and pushed() = dropped() = first_count (0 from
  // power-on; wrap-around tests start them just before 2^32).
  explicit TelemetryRing(std::uint32_t first_index = 0, std::uint32_t first_count = 0) noexcept
      : head_(first_index), tail_(first_index), dropped_(first_count), pushed_(first_count) {}

  // Producer. False (and counted) when full: the record is dropped, the ring is unchanged.
  bool push(const T& record) noexcept {
    const std::uint32_t head = head_.load(std::memory_order_relaxed);
    const std::uint32_t tail = tail_.load(std::memory_order_acquire);
    if (head - tail >= Capacity) {
      dropped_.store(dropped_.load(std::memory_order_relaxed) + 1u, std::memory_order_relaxed);
      return false;
    }
    slots_[head & kMask] = record;
    head_.store(head + 1u, std::memory_order_release);
    pushed_.store(pushed_.load(std::memory_order_relaxed) + 1u, std::memory_order_relaxed);
    return true;
  }

  // Consumer. False when empty.
  bool pop(T& out) noexcept {
    const std::uint32_t tail = tail_.load(std::memory_order_relaxed);
    const std::uint32_t head = head_.load(std::memory_order_acquire);
    if (head == tail) return false;
    out = slots_[tail & kMask];
    tail_.store(tail + 1u, std::memory_order_release);
    return true;
  }

  std::size_t size() const noexcept {
    return head_.load(std::memory_order_acquire) - tail_.load(std::memory_order_acquire);
  }
  std::uint32_t dropped() const noexcept { return dropped_.load(std::memory_order_relaxed); }
  std::uint32_t pushed() const noexcept { return pushed_.load(std::memory_order_relaxed); }

 private:
  static constexpr std::uint32_t kMask = static_cast<std::uint32_t>(Capacity - 1);
  T slots_[Capacity] = {};
  std::atomic<std::uint32_t> head_{0};
  std::atomic<std::uint32_t> tail_{0};
  std::atomic<std::uint32_t> dropped_{0};
  std::atomic<std::uint32_t> pushed_{0};
};

// Controller requirements (JointController satisfies them): Scalar, kDof, Config,
// configure(const Config&) -> observer::ConfigError, reset(), step(q, qd, ref) -> an output with
// torque_command, tau_hat and error (StepError). Supervisor: contact_reaction.hpp.
template <class Backend, class Controller, std::size_t TelemetryCapacity = 256,
          class Supervisor = NoSupervisor<typename Controller::Scalar, Controller::kDof>>
class ControlLoop {
  static_assert(hal::check_backend<Backend>(), "Backend does not implement the HAL (nldo_hal/hal.hpp)");

 public:
  using Scalar = typename Controller::Scalar;
  static constexpr int kDof = Controller::kDof;
  static_assert(std::is_same_v<Scalar, typename Backend::Scalar>, "backend and controller must use the same Scalar");
  static_assert(Backend::kDof == kDof, "backend and controller must have the same number of joints");
  using Vector = Vec<Scalar, kDof>;
  using State = hal::JointState<Scalar, kDof>;
  using Command = hal::TorqueCommand<Scalar, kDof>;
  using Reference = control::Reference<Scalar, kDof>;
  using Result = CycleResult<Scalar, kDof>;
  using Record = TelemetryRecord<Scalar, kDof>;
  using Ring = TelemetryRing<Record, TelemetryCapacity>;
  static constexpr double kMaxStopTimeS = 1e3;  // ReactionConfig::stop_time_s range: [1 us, this]

  struct Config {
    // Longest time without a fresh sample, us (backend clock). At 1 kHz, 2500 us tolerates two
    // missing samples and faults on the third.
    std::uint64_t timeout_us = 2500;
    // Consecutive stale samples (repeated counter, kJointStale, kStaleData) that make a fault
    // (the K-th one faults; K - 1 are held).
    std::uint32_t max_stale_cycles = 3;
    std::uint32_t enable_mask = hal::all_joints_mask<kDof>();  // joints that get torque
    bool require_homed = true;  // refuse to enable / fault while a joint reports kJointNotHomed
    ReactionConfig reaction{};  // a kind other than kNone needs a supervisor
  };

  // supervisor (optional, the caller's): the contact detection step (contact_reaction.hpp).
  ControlLoop(Backend& backend, Controller& controller, Supervisor* supervisor = nullptr)
      : backend_(backend), controller_(controller), supervisor_(supervisor) {}

  // kBoot only. Validates the loop configuration, configures the controller, then the backend
  // (the last call that may allocate). Not a fault on failure: nothing is energised.
  LoopError configure(const Config& config, const typename Controller::Config& controller_config) {
    if (state_ != LoopState::kBoot) return LoopError::kWrongState;
    if (config.timeout_us == 0 || config.max_stale_cycles == 0 || config.enable_mask == 0 ||
        (config.enable_mask & ~hal::all_joints_mask<kDof>()) != 0 ||
        !reaction_config_ok(config.reaction)) {
      ++counters_.config_rejected;
      return LoopError::kConfigRejected;
    }
    controller_config_error_ = controller_.configure(controller_config);
    if (controller_config_error_ != observer::ConfigError::kNone) {
      ++counters_.config_rejected;
      return LoopError::kConfigRejected;
    }
    backend_config_status_ = backend_.configure();
    if (backend_config_status_ != hal::HalStatus::kOk) {
      ++counters_.config_rejected;
      return LoopError::kBackendConfigFailed;
    }
    config_ = config;
    stop_time_us_ = static_cast<std::uint64_t>(config.reaction.stop_time_s * 1e6 + 0.5);
    configured_ = true;
    restart_sample_tracking();
    state_ = LoopState::kConfigured;
    return LoopError::kNone;
  }

  // Latches an enable request (acted on in the next cycle with a valid sample).
  LoopError request_enable() {
    ++counters_.enable_requests;
    switch (state_) {
      case LoopState::kBoot:
        enter_fault(LoopError::kNotConfigured);
        return LoopError::kNotConfigured;
      case LoopState::kFault:
        ++counters_.enable_rejected;
        return LoopError::kFaultLatched;
      case LoopState::kRunning:
        return LoopError::kNone;
      case LoopState::kConfigured:
      case LoopState::kWaitingForEnable:
        enable_requested_ = true;
        return LoopError::kNone;
    }
    return LoopError::kWrongState;
  }

  // Running -> waiting for enable, with zero torque and the backend disabled. Elsewhere it
  // cancels a pending enable request.
  LoopError request_disable() {
    enable_requested_ = false;
    if (state_ != LoopState::kRunning) return LoopError::kNone;
    zero_and_disable();
    state_ = LoopState::kWaitingForEnable;
    return LoopError::kNone;
  }

  // kFault only. Clears the backend's latched fault, then returns to kWaitingForEnable (or to
  // kBoot if the loop was never configured). The next enable needs a new request_enable().
  // In a reflex (hold or back-off, kRunning) it ends the reflex: zero torque, disable,
  // kWaitingForEnable.
  LoopError reset_fault() {
    if (state_ == LoopState::kRunning && (reaction_ == ReactionKind::kReflexHold ||
                                          reaction_ == ReactionKind::kReflexBackOff)) {
      zero_and_disable();
      reaction_ = ReactionKind::kNone;
      state_ = LoopState::kWaitingForEnable;
      ++reaction_counters_.reflex_resets;
      return LoopError::kNone;
    }
    if (state_ != LoopState::kFault) return LoopError::kWrongState;
    if (configured_) {
      const hal::HalStatus h = backend_.reset_fault();
      if (h != hal::HalStatus::kOk) {
        ++counters_.fault_reset_failures;
        return LoopError::kFaultResetFailed;
      }
      restart_sample_tracking();
      state_ = LoopState::kWaitingForEnable;
    } else {
      state_ = LoopState::kBoot;
    }
    latched_ = LoopError::kNone;
    ++counters_.fault_resets;
    return LoopError::kNone;
  }

  // One sample period. Never allocates, never throws.
  Result cycle(const Reference& ref) noexcept {
    Result r;
    ++counters_.cycles;
    if (!configured_) {  // kBoot, or kFault before any configure: the backend is not touched
      r.state = state_;
      r.error = state_ == LoopState::kFault ? latched_ : LoopError::kNotConfigured;
      if (state_ == LoopState::kFault) ++counters_.fault_cycles;
      return r;
    }
    r.read_status = backend_.read(sample_);
    if (state_ == LoopState::kFault) {
      ++counters_.fault_cycles;
      r.write_status = write_zero();
      r.state = state_;
      r.error = latched_;
      record(r);
      return r;
    }

    bool held = false;
    LoopError e = validate(r.read_status, held);
    r.held = held;
    if (e == LoopError::kNone && !held) {
      if (state_ == LoopState::kConfigured) state_ = LoopState::kWaitingForEnable;
      if (state_ == LoopState::kWaitingForEnable && enable_requested_) e = enable_now();
    }
    if (e != LoopError::kNone) return fault_result(r, e);

    Command cmd;
    if (state_ == LoopState::kRunning) {
      if constexpr (Supervisor::kActive) {
        if (reaction_ == ReactionKind::kStop1 && stop_elapsed_us() >= stop_time_us_) {
          r.reaction = ReactionKind::kStop1;
          return fault_result(r, LoopError::kCollisionStop1);
        }
      }
      if (held) {
        ++counters_.held_cycles;
        cmd.torque = last_torque_;
      } else if (Supervisor::kActive && reaction_ == ReactionKind::kReflexHold) {
        if (!supervisor_->hold_torque(sample_.q, cmd.torque))
          return fault_result(r, LoopError::kSupervisorFault);
        ++reaction_counters_.reflex_cycles;
      } else {
        const bool stopping = Supervisor::kActive && reaction_ == ReactionKind::kStop1;
        const bool backing_off = Supervisor::kActive && reaction_ == ReactionKind::kReflexBackOff;
        const Reference& used = stopping ? stop_reference() : (backing_off ? back_off_reference() : ref);
        const auto out = controller_.step(sample_.q, sample_.qd, used);
        r.step_error = out.error;
        if (out.error != StepError::kNone) return fault_result(r, LoopError::kControllerFault);
        ++counters_.running_cycles;
        cmd.torque = out.torque_command;
        r.tau_hat = out.tau_hat;
        if constexpr (Supervisor::kActive) {
          if (supervisor_ != nullptr) {
            const LoopError e2 = supervise(r, cmd.torque);
            if (e2 != LoopError::kNone) return fault_result(r, e2);
          }
        }
      }
      r.reaction = reaction_;
      cmd.enable_mask = config_.enable_mask;
    }
    r.write_status = backend_.write(cmd);
    if (r.write_status != hal::HalStatus::kOk) return fault_result(r, LoopError::kWriteFailed);
    last_torque_ = cmd.torque;
    r.torque = cmd.torque;
    r.state = state_;
    record(r);
    return r;
  }

  LoopState state() const { return state_; }
  LoopError last_error() const { return latched_; }  // the latched fault (kNone outside kFault)
  const LoopCounters& counters() const { return counters_; }
  const Config& config() const { return config_; }
  observer::ConfigError controller_config_error() const { return controller_config_error_; }
  hal::HalStatus backend_config_status() const { return backend_config_status_; }
  const State& last_sample() const { return sample_; }
  Ring& telemetry() { return telemetry_; }
  const Ring& telemetry() const { return telemetry_; }
  ReactionKind reaction() const { return reaction_; }  // the reaction in progress (kRunning)
  const ReactionCounters& reaction_counters() const { return reaction_counters_; }
  // The last back-off planned or refused (outcome kNoGeometry before any), and its duration.
  const BackOffPlan<Scalar, kDof>& back_off_plan() const { return back_off_plan_; }
  double back_off_duration_s() const { return back_off_motion_.duration_s(); }

 private:
  bool reaction_config_ok(const ReactionConfig& c) const {
    if (static_cast<std::size_t>(c.kind) >= code_count<ReactionKind>()) return false;
    if (c.kind == ReactionKind::kNone) return true;
    if (!Supervisor::kActive || supervisor_ == nullptr) return false;
    if (c.kind == ReactionKind::kReflexBackOff) {
      if (!Supervisor::kCanBackOff) return false;
      if (!is_finite(c.back_off_distance_m) || !(c.back_off_distance_m > 0.0) ||
          !is_finite(c.back_off_speed_mps) || !(c.back_off_speed_mps > 0.0))
        return false;
      const double t =
          BackOffMotion<Scalar, kDof>::duration_for(c.back_off_distance_m, c.back_off_speed_mps);
      return is_finite(t) && t >= 1e-6 && t <= kMaxStopTimeS;
    }
    return c.kind != ReactionKind::kStop1 ||
           (is_finite(c.stop_time_s) && c.stop_time_s >= 1e-6 && c.stop_time_s <= kMaxStopTimeS);
  }

  // The supervisor's verdict on this cycle's step; starts the configured reaction on a
  // collision onset (at most one reaction per enable). cmd_torque may be replaced.
  LoopError supervise(Result& r, Vector& cmd_torque) noexcept {
    const SupervisorVerdict<Scalar> v =
        supervisor_->observe(sample_.q, sample_.qd, r.tau_hat, cmd_torque);
    if (v.error != StepError::kNone) return LoopError::kSupervisorFault;
    r.event = v.event;
    if (v.event.present) ++reaction_counters_.events;
    if (!v.collision_onset) return LoopError::kNone;
    ++reaction_counters_.collision_onsets;
    if (reaction_ != ReactionKind::kNone || config_.reaction.kind == ReactionKind::kNone)
      return LoopError::kNone;
    reaction_ = config_.reaction.kind;
    ++reaction_counters_.reactions_by_kind[static_cast<int>(reaction_)];
    switch (reaction_) {
      case ReactionKind::kStop0:
        r.reaction = reaction_;
        return LoopError::kCollisionStop0;
      case ReactionKind::kStop1:
        stop_start_us_ = backend_.now_us();
        stop_ramp_.start(sample_.q, sample_.qd, config_.reaction.stop_time_s);
        return LoopError::kNone;
      case ReactionKind::kReflexBackOff:
        // configure() accepts it only with a contact geometry; without one it is not compiled.
        if constexpr (Supervisor::kCanBackOff)
          back_off_plan_ = supervisor_->plan_back_off(sample_.q, r.tau_hat, v.event.isolated_link,
                                                      config_.reaction.back_off_distance_m);
        if (back_off_plan_.outcome == BackOffOutcome::kPlanned) {
          stop_start_us_ = backend_.now_us();
          back_off_motion_.start(sample_.q, back_off_plan_.dq,
                                 BackOffMotion<Scalar, kDof>::duration_for(
                                     config_.reaction.back_off_distance_m,
                                     config_.reaction.back_off_speed_mps));
          return LoopError::kNone;
        }
        // Not estimable: the reflex hold instead, counted with its reason.
        ++reaction_counters_.back_off_fallbacks;
        ++reaction_counters_
              .back_off_fallbacks_by_outcome[static_cast<int>(back_off_plan_.outcome)];
        reaction_ = ReactionKind::kReflexHold;
        [[fallthrough]];
      case ReactionKind::kReflexHold:
        if (!supervisor_->hold_torque(sample_.q, cmd_torque)) return LoopError::kSupervisorFault;
        ++reaction_counters_.reflex_cycles;
        return LoopError::kNone;
      case ReactionKind::kNone:
      case ReactionKind::kCount: break;
    }
    return LoopError::kNone;
  }

  // Backend clock, whole microseconds: the torque goes off at the first cycle at or after
  // stop_time_us_ (stop_time_s rounded to the nearest microsecond) from the detection.
  std::uint64_t stop_elapsed_us() const noexcept {
    const std::uint64_t now = backend_.now_us();
    return now > stop_start_us_ ? now - stop_start_us_ : 0u;
  }

  const Reference& stop_reference() noexcept {
    ++reaction_counters_.stop1_cycles;
    stop_reference_ = stop_ramp_.at(static_cast<double>(stop_elapsed_us()) * 1e-6);
    return stop_reference_;
  }

  const Reference& back_off_reference() noexcept {
    ++reaction_counters_.back_off_cycles;
    stop_reference_ = back_off_motion_.at(static_cast<double>(stop_elapsed_us()) * 1e-6);
    return stop_reference_;
  }

  LoopError validate(hal::HalStatus read_status, bool& held) {
    bool fresh = true;
    switch (read_status) {
      case hal::HalStatus::kOk: break;
      case hal::HalStatus::kTimeout:
        ++counters_.missing_samples;
        fresh = false;
        break;
      case hal::HalStatus::kStaleData:
        fresh = false;
        break;
      case hal::HalStatus::kDeviceFault: return LoopError::kDeviceFault;
      case hal::HalStatus::kBusError: return LoopError::kBusError;
      case hal::HalStatus::kMalformedInput: return LoopError::kMalformedSample;
      default: return LoopError::kBackendError;
    }
    bool stale = read_status == hal::HalStatus::kStaleData;
    if (read_status == hal::HalStatus::kOk) {
      const bool homing_matters = config_.require_homed && (state_ == LoopState::kRunning || enable_requested_);
      for (int i = 0; i < kDof; ++i) {
        const std::uint8_t s = sample_.status[i];
        if ((s & hal::kJointFault) != 0) return LoopError::kDeviceFault;
        if ((s & hal::kJointLimit) != 0) return LoopError::kJointLimit;
        if ((s & hal::kJointValid) == 0) return LoopError::kInvalidSample;
        if ((s & hal::kJointStale) != 0) stale = true;
        if (homing_matters && (s & hal::kJointNotHomed) != 0) return LoopError::kNotHomed;
      }
      if (have_sample_ && sample_.sample_counter == last_counter_) stale = true;
      if (!all_finite(sample_.q) || !all_finite(sample_.qd)) return LoopError::kNonFiniteSample;
      if (!stale) {
        if (have_sample_ && sample_.timestamp_us < last_fresh_us_) return LoopError::kMalformedSample;
        have_sample_ = true;
        last_counter_ = sample_.sample_counter;
        last_fresh_us_ = sample_.timestamp_us;
        stale_run_ = 0;
      }
    }
    if (stale) {
      ++counters_.stale_samples;
      fresh = false;
      if (++stale_run_ >= config_.max_stale_cycles) return LoopError::kStaleSample;
    }
    // Age of the newest fresh sample (also catches a fresh sample that is itself old).
    const std::uint64_t now = backend_.now_us();
    if (now > last_fresh_us_ && now - last_fresh_us_ > config_.timeout_us) return LoopError::kSensorTimeout;
    held = !fresh;
    return LoopError::kNone;
  }

  LoopError enable_now() {
    if (backend_.enable() != hal::HalStatus::kOk) return LoopError::kEnableFailed;
    controller_.reset();  // tau_d^(0) = 0 at every enable
    if (supervisor_ != nullptr) supervisor_->reset();
    reaction_ = ReactionKind::kNone;
    enable_requested_ = false;
    state_ = LoopState::kRunning;
    return LoopError::kNone;
  }

  hal::HalStatus write_zero() noexcept {
    const Command zero;  // zero torque, empty mask
    return backend_.write(zero);
  }

  void zero_and_disable() noexcept {
    if (configured_) write_zero();
    backend_.disable();
    last_torque_.setZero();
    reaction_ = ReactionKind::kNone;
  }

  // Zero torque and disable FIRST, then state, code, counters.
  void enter_fault(LoopError e) noexcept {
    zero_and_disable();
    state_ = LoopState::kFault;
    latched_ = e;
    enable_requested_ = false;
    ++counters_.faults;
    ++counters_.faults_by_code[static_cast<int>(e)];
  }

  Result& fault_result(Result& r, LoopError e) noexcept {
    enter_fault(e);
    r.state = state_;
    r.error = e;
    r.torque.setZero();
    r.tau_hat.setZero();
    record(r);
    return r;
  }

  void restart_sample_tracking() {
    have_sample_ = false;
    stale_run_ = 0;
    last_fresh_us_ = backend_.now_us();  // the timeout counts from (re)start
  }

  void record(const Result& r) noexcept {
    Record rec;
    rec.cycle = counters_.cycles - 1u;
    rec.time_us = backend_.now_us();
    rec.sample_counter = sample_.sample_counter;
    rec.state = r.state;
    rec.error = r.error;
    rec.read_status = r.read_status;
    rec.step_error = r.step_error;
    rec.held = r.held;
    rec.q = sample_.q;
    rec.qd = sample_.qd;
    rec.tau_hat = r.tau_hat;
    rec.torque = r.torque;
    rec.reaction = r.reaction;
    rec.event = r.event;
    telemetry_.push(rec);
  }

  Backend& backend_;
  Controller& controller_;
  Supervisor* supervisor_ = nullptr;
  Config config_{};
  LoopState state_ = LoopState::kBoot;
  LoopError latched_ = LoopError::kNone;
  bool configured_ = false;
  bool enable_requested_ = false;
  observer::ConfigError controller_config_error_ = observer::ConfigError::kNone;
  hal::HalStatus backend_config_status_ = hal::HalStatus::kOk;
  State sample_{};
  bool have_sample_ = false;
  std::uint32_t last_counter_ = 0;
  std::uint64_t last_fresh_us_ = 0;
  std::uint32_t stale_run_ = 0;
  Vector last_torque_ = Vector::Zero();
  LoopCounters counters_{};
  ReactionKind reaction_ = ReactionKind::kNone;
  StopRamp<Scalar, kDof> stop_ramp_{};
  BackOffMotion<Scalar, kDof> back_off_motion_{};
  BackOffPlan<Scalar, kDof> back_off_plan_{};
  Reference stop_reference_{};
  std::uint64_t stop_start_us_ = 0;
  std::uint64_t stop_time_us_ = 0;
  ReactionCounters reaction_counters_{};
  Ring telemetry_{};
};

}  // namespace nldo::fw
