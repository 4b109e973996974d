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
//                against the contact) until reset_fault() or request_disable();
//   kReflexBackOff reflex: from the next cycle the controller tracks a move of the isolated
//                link's contact point back along the estimated force f^ (the force of the
//                environment on the arm, so the move is away from what pushes) by
//                back_off_distance_m: dq = J^T (J J^T + lambda^2 I)^-1 (d f^/|f^|), J the
//                linear rows of the Jacobian at that point (contact_geometry.hpp), f^ by the
//                damped least squares of contact/wrench_estimator.hpp; the move is the quintic
//                BackOffMotion (from rest at the detected position), whose peak Cartesian
//                speed is back_off_speed_mps, then it
//                holds the end point (the controller, stiff) until reset_fault() or
//                request_disable(). When f^ is not estimable (no isolated link, sigma_min of J
//                below BackOffConfig::min_sigma, a failed estimate, |f^| = 0) the loop does the
//                reflex hold instead and counts it (ReactionCounters::back_off_fallbacks).
#pragma once

#include <cstdint>

#include "nldo/contact/collision_detector.hpp"
#include "nldo/contact/wrench_estimator.hpp"
#include "nldo/control/computed_torque.hpp"
#include "nldo/core/error.hpp"
#include "nldo/core/event_count.hpp"
#include "nldo/core/input_bounds.hpp"
#include "nldo/core/scalar.hpp"
#include "nldo/core/status.hpp"
#include "nldo/core/types.hpp"
#include "nldo/core/ldlt.hpp"
#include "nldo_fw/contact_geometry.hpp"

namespace nldo::fw {

enum class ReactionKind : std::uint8_t {
  kNone = 0,
  kStop0,
  kStop1,
  kReflexHold,
  kReflexBackOff,
  kCount,
};

constexpr const char* to_string(ReactionKind k) {
  switch (k) {
    case ReactionKind::kNone: return "none";
    case ReactionKind::kStop0: return "stop category 0";
    case ReactionKind::kStop1: return "stop category 1";
    case ReactionKind::kReflexHold: return "reflex hold";
    case ReactionKind::kReflexBackOff: return "reflex back-off";
    case ReactionKind::kCount: break;
  }
  return "unknown";
}

struct ReactionConfig {
  ReactionKind kind = ReactionKind::kNone;
  double stop_time_s = 0.2;           // kStop1: time from the detection to torque off, > 0
  double back_off_distance_m = 0.01;  // kReflexBackOff: length of the move, finite, > 0
  double back_off_speed_mps = 0.05;   // kReflexBackOff: its peak Cartesian speed, finite, > 0
};

// Why a back-off was not planned (kPlanned: it was).
enum class BackOffOutcome : std::uint8_t {
  kPlanned = 0,
  kNoIsolatedLink,  // the detector isolated no link
  kNoGeometry,      // the supervisor has no contact geometry, or the link is out of range
  kNearSingular,    // sigma_min of the contact Jacobian below BackOffConfig::min_sigma
  kWrenchFailed,    // the wrench estimator rejected its input or saturated
  kNoForce,         // |f^| = 0: no direction to move along
  kMotionFailed,    // the damped pseudo-inverse of the move failed (saturation)
  kCount,
};

constexpr const char* to_string(BackOffOutcome o) {
  switch (o) {
    case BackOffOutcome::kPlanned: return "planned";
    case BackOffOutcome::kNoIsolatedLink: return "no isolated link";
    case BackOffOutcome::kNoGeometry: return "no contact geometry for the link";
    case BackOffOutcome::kNearSingular: return "contact Jacobian near-singular";
    case BackOffOutcome::kWrenchFailed: return "wrench estimate failed";
    case BackOffOutcome::kNoForce: return "zero force estimate";
    case BackOffOutcome::kMotionFailed: return "back-off motion failed";
    case BackOffOutcome::kCount: break;
  }
  return "unknown";
}

template <class Scalar, int N>
struct BackOffPlan {
  BackOffOutcome outcome = BackOffOutcome::kNoGeometry;
  std::int8_t link = -1;                                 // the contact point's link
  Vec<Scalar, N> dq = Vec<Scalar, N>::Zero();            // the joint move
  Vec<Scalar, 3> force = Vec<Scalar, 3>::Zero();         // f^ at the detection, N (base axes)
  Vec<Scalar, 3> direction = Vec<Scalar, 3>::Zero();     // f^ / |f^|
  Scalar sigma_min{};                                    // of the kRows x N contact Jacobian, m
  Scalar damping{};                                      // lambda used (force and move), m
};

// Back-off part of DetectorSupervisor's configuration.
struct BackOffConfig {
  // Damping of the force estimate and of the move: adaptive, lambda = 0 for sigma_min >= 0.05 m.
  contact::WrenchConfig wrench{0.05, 0.05, 6};
  double min_sigma = 0.02;         // m: below it the force is not estimable, > 0
};

enum class BackOffConfigError : std::uint8_t { kNone = 0, kBadWrench, kBadMinSigma, kCount };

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
  EventCount reflex_resets = 0;  // reflex holds and back-offs ended by reset_fault()
  EventCount back_off_cycles = 0;     // cycles run on the back-off reference (move and hold)
  EventCount back_off_fallbacks = 0;  // back-offs not estimable: reflex hold instead
  EventCount back_off_fallbacks_by_outcome[code_count<BackOffOutcome>()] = {};
  EventCount reactions(ReactionKind k) const { return reactions_by_kind[static_cast<int>(k)]; }
};

template <class Scalar, int N>
struct NoSupervisor {
  static constexpr bool kActive = false;
  static constexpr bool kCanBackOff = false;
  using Vector = Vec<Scalar, N>;
  SupervisorVerdict<Scalar> observe(const Vector&, const Vector&, const Vector&,
                                    const Vector&) noexcept {
    return {};
  }
  bool hold_torque(const Vector&, Vector& tau) noexcept {
    tau.setZero();
    return false;
  }
  BackOffPlan<Scalar, N> plan_back_off(const Vector&, const Vector&, std::int8_t,
                                       double) noexcept {
    return {};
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

// The back-off move from the detected q0 to q0 + dq over T, from rest to rest:
//     q_ref = q0 + dq s(u),  u = t / T,  s(u) = 10u^3 - 15u^4 + 6u^5,
// at rest at q0 + dq for t >= T. The reference starts at rest at the detected position, so
// the controller brakes what motion is left (against a contact the environment has mostly
// stopped already) instead of carrying it further into the contact. s' peaks at 15/8 at
// u = 1/2: with T = (15/8) d / v the reference's Cartesian speed |J dq| s'/T stays at or below
// v, since |J dq| <= d for the damped pseudo-inverse. The time factors are formed in double.
template <class Scalar, int N>
class BackOffMotion {
 public:
  using Vector = Vec<Scalar, N>;
  static constexpr double kPeakRate = 15.0 / 8.0;  // max s'(u)

  static double duration_for(double distance_m, double speed_mps) {
    return kPeakRate * distance_m / speed_mps;
  }
  void start(const Vector& q0, const Vector& dq, double duration_s) noexcept {
    q0_ = q0;
    dq_ = dq;
    duration_s_ = duration_s;
  }
  control::Reference<Scalar, N> at(double t_s) const noexcept {
    const double T = duration_s_;
    const bool moving = t_s < T;
    const double u = moving ? t_s / T : 1.0;
    const double u2 = u * u, u3 = u2 * u, u4 = u3 * u, u5 = u4 * u;
    const Scalar s = from_double<Scalar>(10 * u3 - 15 * u4 + 6 * u5);
    const Scalar ds = from_double<Scalar>(moving ? (30 * u2 - 60 * u3 + 30 * u4) / T : 0.0);
    const Scalar dds =
        from_double<Scalar>(moving ? (60 * u - 180 * u2 + 120 * u3) / (T * T) : 0.0);
    control::Reference<Scalar, N> r;
    for (int i = 0; i < N; ++i) {
      r.q(i) = q0_(i) + dq_(i) * s;
      r.qd(i) = dq_(i) * ds;
      r.qdd(i) = dq_(i) * dds;
    }
    return r;
  }
  double duration_s() const noexcept { return duration_s_; }

 private:
  Vector q0_ = Vector::Zero();
  Vector dq_ = Vector::Zero();
  double duration_s_ = 1.0;
};

// The collision detector behind the supervisor interface. Model: the model concept of
// nldo/model/dynamics_terms.hpp (its gravity is N^(q, 0)). Geometry (contact_geometry.hpp,
// optional, the caller's, held by pointer): the contact points the back-off moves.
template <class Model,
          class Geometry = NoContactGeometry<typename Model::Scalar, Model::kDof>>
class DetectorSupervisor {
 public:
  using Scalar = typename Model::Scalar;
  static constexpr int kDof = Model::kDof;
  static constexpr bool kActive = true;
  static constexpr bool kCanBackOff = Geometry::kAvailable;
  static constexpr int kRows = Geometry::kRows;
  using Vector = Vec<Scalar, kDof>;
  using Detector = contact::CollisionDetector<Scalar, kDof>;
  using Plan = BackOffPlan<Scalar, kDof>;

  explicit DetectorSupervisor(const Model& model, Geometry* geometry = nullptr)
      : model_(model), geometry_(geometry) {}

  Error<contact::DetectorConfigError> configure(const contact::DetectorConfig<kDof>& c) {
    return detector_.configure(c);
  }

  // The back-off's force estimate and singularity guard (the defaults otherwise).
  Error<BackOffConfigError> configure_back_off(const BackOffConfig& c) {
    using E = Error<BackOffConfigError>;
    const auto w = wrench_.configure(c.wrench);
    if (!w.ok()) {
      E e = E::make(BackOffConfigError::kBadWrench, "wrench: ");
      e.detail.append(w.detail.c_str());
      return e;
    }
    if (!is_finite(c.min_sigma) || !(c.min_sigma > 0.0))
      return E::make(BackOffConfigError::kBadMinSigma, "min_sigma: must be finite and > 0");
    min_sigma_ = from_double<Scalar>(c.min_sigma);
    return E::success();
  }

  // The back-off from q along the force estimated from tau_ext = tau_hat at the contact point of
  // `link`, by distance_m (> 0, checked by the loop's configure()).
  Plan plan_back_off(const Vector& q, const Vector& tau_hat, std::int8_t link,
                     double distance_m) noexcept {
    using std::sqrt;
    Plan p;
    p.link = link;
    if (link < 0) return fail(p, BackOffOutcome::kNoIsolatedLink);
    Mat<Scalar, kRows, kDof> J;
    if (geometry_ == nullptr || !geometry_->contact_jacobian(q, link, J))
      return fail(p, BackOffOutcome::kNoGeometry);
    contact::WrenchEstimate<Scalar, kRows> w;
    if (wrench_.estimate(J, tau_hat, w) != contact::WrenchError::kNone)
      return fail(p, BackOffOutcome::kWrenchFailed);
    for (int k = 0; k < kRows; ++k) p.force(geometry_->axis(k)) = w.wrench(k);
    p.sigma_min = w.sigma_min;
    p.damping = w.damping;
    if (w.sigma_min < min_sigma_) return fail(p, BackOffOutcome::kNearSingular);
    const std::uint32_t events_before = ArithmeticEvents<Scalar>::count();
    const Scalar zero(0);
    // |f| scaled by its largest component, so no square overflows in fixed point.
    Scalar largest = zero;
    for (int k = 0; k < kRows; ++k) {
      const Scalar a = w.wrench(k) < zero ? Scalar(-w.wrench(k)) : w.wrench(k);
      if (a > largest) largest = a;
    }
    if (!(largest > zero)) return fail(p, BackOffOutcome::kNoForce);
    Vec<Scalar, kRows> u;
    Scalar sum = zero;
    for (int k = 0; k < kRows; ++k) {
      u(k) = w.wrench(k) / largest;
      sum = sum + u(k) * u(k);
    }
    const Scalar inv_norm = Scalar(1) / sqrt(sum);
    for (int k = 0; k < kRows; ++k) u(k) = u(k) * inv_norm;
    for (int k = 0; k < kRows; ++k) p.direction(geometry_->axis(k)) = u(k);
    // dq = J^T (J J^T + lambda^2 I)^-1 dx, dx = d f^/|f^|.
    SquareMat<Scalar, kRows> a;
    for (int r = 0; r < kRows; ++r)
      for (int c = 0; c <= r; ++c) {
        Scalar acc = zero;
        for (int k = 0; k < kDof; ++k) acc = acc + J(r, k) * J(c, k);
        a(r, c) = acc;
        a(c, r) = acc;
      }
    const Scalar lambda2 = w.damping * w.damping;
    for (int i = 0; i < kRows; ++i) a(i, i) = a(i, i) + lambda2;
    const Scalar d = from_double<Scalar>(distance_m);
    Vec<Scalar, kRows> dx, y;
    for (int k = 0; k < kRows; ++k) dx(k) = u(k) * d;
    if (!ldlt_.factor(a)) return fail(p, BackOffOutcome::kMotionFailed);
    ldlt_.solve(dx, y);
    for (int j = 0; j < kDof; ++j) {
      Scalar acc = zero;
      for (int r = 0; r < kRows; ++r) acc = acc + J(r, j) * y(r);
      p.dq(j) = acc;
    }
    if (ArithmeticEvents<Scalar>::count() != events_before || !all_finite(p.dq)) {
      p.dq.setZero();
      return fail(p, BackOffOutcome::kMotionFailed);
    }
    p.outcome = BackOffOutcome::kPlanned;
    return p;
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
        if (chosen < 0) chosen = k;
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
  const contact::WrenchCounters& wrench_counters() const { return wrench_.counters(); }

 private:
  static Plan& fail(Plan& p, BackOffOutcome o) noexcept {
    p.outcome = o;
    p.dq.setZero();
    return p;
  }

  const Model& model_;
  Geometry* geometry_ = nullptr;
  contact::WrenchEstimator<Scalar, kRows, kDof> wrench_ = default_wrench();
  Ldlt<Scalar, kRows> ldlt_{};
  Scalar min_sigma_ = from_double<Scalar>(BackOffConfig{}.min_sigma);

  typename Model::Data data_{};
  Detector detector_{};
  std::uint32_t sample_ = 0;

  static contact::WrenchEstimator<Scalar, kRows, kDof> default_wrench() {
    contact::WrenchEstimator<Scalar, kRows, kDof> w;
    static_cast<void>(w.configure(BackOffConfig{}.wrench));  // the defaults are valid
    return w;
  }
};

}  // namespace nldo::fw
