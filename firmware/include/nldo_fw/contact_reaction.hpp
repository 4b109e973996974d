// Contact reactions of the control loop (control_loop.hpp, docs/contact.md "Reactions").
//
// A SUPERVISOR is the loop's pluggable detection step, a template parameter of ControlLoop
// held by pointer (no virtual call, nothing allocated). Each running cycle that stepped the
// controller calls
//     SupervisorVerdict<Scalar> observe(q, qd, tau_hat, torque) noexcept
// with this cycle's sample, the controller's tau_d^ and the torque it commanded; the verdict
// carries at most one event (the one the loop records) and whether a collision began. The
// reflex calls
//     bool hold_torque(q, Vector& tau) noexcept     (false: no finite hold torque)
// and every (re-)enable calls reset() noexcept. NoSupervisor (kActive = false) is the default:
// a loop without a supervisor runs exactly the code it ran before reactions existed.
//
// DetectorSupervisor puts the core's CollisionDetector (nldo/contact/collision_detector.hpp)
// behind that interface: tau_ext = tau_d^ (no modelled disturbance parts are subtracted here,
// so the detector's thresholds must cover friction), the hold torque is the model's gravity
// N^(q, 0).
//
// Reactions (ReactionConfig::kind, acted on at the cycle whose verdict reports a collision
// onset):
//   kNone        events are recorded and counted, nothing else changes;
//   kStop0       stop category 0: that cycle writes zero torque and disables the backend
//                (fault kCollisionStop0);
//   kStop1       stop category 1: from the next cycle the controller tracks a stop reference
//                (StopRamp: position held from the sample of the detection, its velocity
//                ramped linearly to zero over stop_time_s), then the first cycle at or after
//                stop_time_s writes zero torque, disables and latches kCollisionStop1;
//   kReflexHold  reflex: from that cycle the torque is the model's gravity term alone (zero
//                stiffness, zero damping, no observer compensation, which would push back
//                against the contact) until reset_fault() or request_disable().
#pragma once

#include <cstdint>

#include "nldo/contact/collision_detector.hpp"
#include "nldo/control/computed_torque.hpp"
#include "nldo/core/error.hpp"
#include "nldo/core/event_count.hpp"
#include "nldo/core/input_bounds.hpp"
#include "nldo/core/scalar.hpp"
#include "nldo/core/status.hpp"
#include "nldo/core/types.hpp"

namespace nldo::fw {

enum class ReactionKind : std::uint8_t { kNone = 0, kStop0, kStop1, kReflexHold, kCount };

constexpr const char* to_string(ReactionKind k) {
  switch (k) {
    case ReactionKind::kNone: return "none";
    case ReactionKind::kStop0: return "stop category 0";
    case ReactionKind::kStop1: return "stop category 1";
    case ReactionKind::kReflexHold: return "reflex hold";
    case ReactionKind::kCount: break;
  }
  return "unknown";
}

struct ReactionConfig {
  ReactionKind kind = ReactionKind::kNone;
  double stop_time_s = 0.2;  // kStop1: time from the detection to torque off, > 0
};

// The event of one cycle, as the telemetry keeps it (the wrench stays in the detector's event).
template <class Scalar>
struct ReactionEvent {
  bool present = false;
  std::uint32_t sample = 0;  // the supervisor's sample index
  contact::EventKind kind = contact::EventKind::kOnset;
  contact::ContactLevel level = contact::ContactLevel::kContact;
  contact::EventSource source = contact::EventSource::kJoint;
  contact::EstimatorId estimator = contact::EstimatorId::kNldo;
  std::int8_t joint = -1;  // -1: Cartesian
  std::int8_t isolated_link = -1;
  Scalar value{};
  Scalar threshold{};
};

template <class Scalar>
struct SupervisorVerdict {
  ReactionEvent<Scalar> event{};  // at most one event per cycle
  bool collision_onset = false;   // a collision-level channel went active this cycle
  StepError error = StepError::kNone;
};

// Per-reaction counters of the loop (kept apart from LoopCounters).
struct ReactionCounters {
  EventCount events = 0;            // cycles whose verdict carried an event
  EventCount collision_onsets = 0;  // verdicts with a collision onset
  EventCount reactions_by_kind[code_count<ReactionKind>()] = {};  // reactions started
  EventCount stop1_cycles = 0;   // cycles run on the stop reference
  EventCount reflex_cycles = 0;  // cycles that wrote the hold torque
  EventCount reflex_resets = 0;  // reflex holds ended by reset_fault()
  EventCount reactions(ReactionKind k) const { return reactions_by_kind[static_cast<int>(k)]; }
};

template <class Scalar, int N>
struct NoSupervisor {
  static constexpr bool kActive = false;
  using Vector = Vec<Scalar, N>;
  SupervisorVerdict<Scalar> observe(const Vector&, const Vector&, const Vector&,
                                    const Vector&) noexcept {
    return {};
  }
  bool hold_torque(const Vector&, Vector& tau) noexcept {
    tau.setZero();
    return false;
  }
  void reset() noexcept {}
};

// Stop category 1 reference from (q0, qd0) at the detection: qd_ref = qd0 (1 - t/Ts),
// q_ref = q0 + qd0 (t - t^2 / (2 Ts)), qdd_ref = -qd0 / Ts, and at rest at q0 + qd0 Ts / 2 for
// t >= Ts. The time factors are formed in double and converted once per cycle.
template <class Scalar, int N>
class StopRamp {
 public:
  using Vector = Vec<Scalar, N>;
  void start(const Vector& q0, const Vector& qd0, double stop_time_s) noexcept {
    q0_ = q0;
    qd0_ = qd0;
    stop_time_s_ = stop_time_s;
  }
  control::Reference<Scalar, N> at(double t_s) const noexcept {
    const double t = t_s < stop_time_s_ ? t_s : stop_time_s_;
    const double ts = stop_time_s_;
    control::Reference<Scalar, N> r;
    const Scalar velocity_factor = from_double<Scalar>(1.0 - t / ts);
    const Scalar position_factor = from_double<Scalar>(t - t * t / (2.0 * ts));
    const Scalar acceleration_factor = from_double<Scalar>(t_s < ts ? -1.0 / ts : 0.0);
    for (int i = 0; i < N; ++i) {
      r.q(i) = q0_(i) + qd0_(i) * position_factor;
      r.qd(i) = qd0_(i) * velocity_factor;
      r.qdd(i) = qd0_(i) * acceleration_factor;
    }
    return r;
  }

 private:
  Vector q0_ = Vector::Zero();
  Vector qd0_ = Vector::Zero();
  double stop_time_s_ = 1.0;
};

// The collision detector behind the supervisor interface. Model: the model concept of
// nldo/model/dynamics_terms.hpp (its gravity is N^(q, 0)).
template <class Model>
class DetectorSupervisor {
 public:
  using Scalar = typename Model::Scalar;
  static constexpr int kDof = Model::kDof;
  static constexpr bool kActive = true;
  using Vector = Vec<Scalar, kDof>;
  using Detector = contact::CollisionDetector<Scalar, kDof>;

  explicit DetectorSupervisor(const Model& model) : model_(model) {}

  Error<contact::DetectorConfigError> configure(const contact::DetectorConfig<kDof>& c) {
    return detector_.configure(c);
  }

  SupervisorVerdict<Scalar> observe(const Vector& /*q*/, const Vector& qd, const Vector& tau_hat,
                                    const Vector& torque) noexcept {
    SupervisorVerdict<Scalar> v;
    const auto step = detector_.step(sample_++, tau_hat, qd, torque);
    v.error = step.error;
    if (step.error != StepError::kNone) return v;
    // The event kept: the first collision onset, else the first event of the step.
    int chosen = -1;
    for (int k = 0; k < step.event_count; ++k) {
      const auto& e = step.events[k];
      if (e.kind == contact::EventKind::kOnset && e.level == contact::ContactLevel::kCollision) {
        if (chosen < 0 || step.events[chosen].level != contact::ContactLevel::kCollision ||
            step.events[chosen].kind != contact::EventKind::kOnset)
          chosen = k;
        v.collision_onset = true;
      }
    }
    if (chosen < 0 && step.event_count > 0) chosen = 0;
    if (chosen >= 0) {
      const auto& e = step.events[chosen];
      v.event.present = true;
      v.event.sample = e.sample;
      v.event.kind = e.kind;
      v.event.level = e.level;
      v.event.source = e.source;
      v.event.estimator = e.estimator;
      v.event.joint = e.joint;
      v.event.isolated_link = e.isolated_link;
      v.event.value = e.value;
      v.event.threshold = e.threshold;
    }
    return v;
  }

  bool hold_torque(const Vector& q, Vector& tau) noexcept {
    const std::uint32_t events_before = ArithmeticEvents<Scalar>::count();
    model_.update_configuration(data_, q);
    model_.nonlinear_effects(data_, Vector::Zero(), tau);
    if (ArithmeticEvents<Scalar>::count() != events_before || !all_finite(tau)) {
      tau.setZero();
      return false;
    }
    return true;
  }

  void reset() noexcept { detector_.reset(); }

  const Detector& detector() const { return detector_; }

 private:
  const Model& model_;
  typename Model::Data data_{};
  Detector detector_{};
  std::uint32_t sample_ = 0;
};

}  // namespace nldo::fw
