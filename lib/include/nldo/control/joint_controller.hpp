// One full control step for an N-joint arm: check inputs -> model terms -> observer estimate
// -> computed torque with compensation -> torque limits -> observer update with the torque
// actually applied. The same code runs in the firmware loop, the host simulation and the
// Cortex-M image. Allocation-free; all state is preallocated in the object.
//
// The observer may use its own model (e.g. a constant diagonal inertia for the conventional
// and Liu & Peng DOBs) or share the controller's terms (the proposed NLDO with M^ = M of the
// CTC), in which case the model is evaluated once per step.
//
// Fail-safe: any error (non-finite or out-of-range input, singular inertia, fixed-point
// saturation) gives a zero torque command, the error code, and a counter; the observer state
// is left unchanged.
#pragma once

#include <cstdint>

#include "nldo/control/computed_torque.hpp"
#include "nldo/control/torque_limiter.hpp"
#include "nldo/core/inertia_solver.hpp"
#include "nldo/core/input_bounds.hpp"
#include "nldo/core/status.hpp"
#include "nldo/model/dynamics_terms.hpp"
#include "nldo/observer/disturbance_observer.hpp"

namespace nldo::control {

enum class Compensation : std::uint8_t {
  kNone,               // CTC alone
  kSharedModel,        // observer uses the controller's M^, N^ (one model evaluation)
  kSeparateModel,      // observer has its own model
};

template <class Scalar, int N>
struct StepOutput {
  Vec<Scalar, N> torque_command = Vec<Scalar, N>::Zero();  // u after limits, N.m or N
  Vec<Scalar, N> tau_hat = Vec<Scalar, N>::Zero();         // tau_d^ used in u
  StepError error = StepError::kNone;
  std::uint32_t limited_mask = 0;                          // joints clamped this step
};

struct ControllerCounters {
  std::uint32_t steps = 0;
  std::uint32_t faulted_steps = 0;
  std::uint32_t saturated_steps = 0;
};

template <class ControlModel, class ObserverModel = ControlModel>
class JointController {
 public:
  using Scalar = typename ControlModel::Scalar;
  static constexpr int kDof = ControlModel::kDof;
  static_assert(ObserverModel::kDof == kDof, "observer and controller models must agree on N");
  using Vector = Vec<Scalar, kDof>;
  // The observer solves with the observer model's own inertia solver if it has one (the
  // SCARA's closed form: core/inertia_solver.hpp), else the generic LDL^T.
  using Observer = observer::DisturbanceObserver<Scalar, kDof, inertia_solver_t<ObserverModel>>;

  struct Config {
    ComputedTorqueGains<Scalar, kDof> gains{};
    Vector torque_limit = Vector::Constant(std::numeric_limits<Scalar>::max());
    InputBounds<Scalar, kDof> bounds{};
    Compensation compensation = Compensation::kSharedModel;
    observer::ObserverConfig<kDof> observer{};
    observer::ObserverKind observer_kind = observer::ObserverKind::kModified;
  };

  // observer_model is used only with Compensation::kSeparateModel (it may be null otherwise).
  JointController(const ControlModel& control_model, const ObserverModel* observer_model = nullptr)
      : control_model_(control_model), observer_model_(observer_model) {}

  observer::ConfigError configure(const Config& config) {
    if (config.compensation == Compensation::kSeparateModel && observer_model_ == nullptr)
      return observer::ConfigError::kMissingModel;
    const observer::ConfigError e = observer_.configure(config.observer, config.observer_kind, config.bounds);
    if (e != observer::ConfigError::kNone) return e;
    config_ = config;
    limiter_ = TorqueLimiter<Scalar, kDof>(config.torque_limit);
    return e;
  }

  void reset() { observer_.reset(); }

  StepOutput<Scalar, kDof> step(const Vector& q, const Vector& qd, const Reference<Scalar, kDof>& ref,
                                const Vector* qdd_measured = nullptr) {
    StepOutput<Scalar, kDof> out;
    ++counters_.steps;
    out.error = check_state(config_.bounds, q, qd);
    if (out.error != StepError::kNone) return fault(out);

    const std::uint32_t events_before = ArithmeticEvents<Scalar>::count();
    model::compute_terms(control_model_, control_data_, q, qd, control_terms_);
    const bool compensate = config_.compensation != Compensation::kNone;
    const model::DynamicsTerms<Scalar, kDof>* observer_terms = &control_terms_;
    if (config_.compensation == Compensation::kSeparateModel) {
      model::compute_terms(*observer_model_, observer_data_, q, qd, observer_model_terms_);
      observer_terms = &observer_model_terms_;
    }

    if (compensate) out.tau_hat = observer_.estimate(qd);
    out.torque_command = computed_torque(control_terms_, config_.gains, ref, q, qd) - out.tau_hat;
    out.limited_mask = limiter_.apply(out.torque_command);
    if (ArithmeticEvents<Scalar>::count() != events_before) {
      ++counters_.saturated_steps;
      out.error = StepError::kArithmeticSaturation;
      return fault(out);
    }
    if (!all_finite(out.torque_command)) {
      out.error = StepError::kNonFiniteInput;
      return fault(out);
    }
    if (compensate) {
      out.error = observer_.update(*observer_terms, qd, out.torque_command, qdd_measured);
      if (out.error != StepError::kNone) return fault(out);
    }
    return out;
  }

  const Observer& observer() const { return observer_; }
  const TorqueLimiter<Scalar, kDof>& limiter() const { return limiter_; }
  const ControllerCounters& counters() const { return counters_; }
  const Config& config() const { return config_; }

 private:
  StepOutput<Scalar, kDof>& fault(StepOutput<Scalar, kDof>& out) {
    ++counters_.faulted_steps;
    out.torque_command.setZero();
    return out;
  }

  const ControlModel& control_model_;
  const ObserverModel* observer_model_;
  typename ControlModel::Data control_data_{};
  typename ObserverModel::Data observer_data_{};
  model::DynamicsTerms<Scalar, kDof> control_terms_{};
  model::DynamicsTerms<Scalar, kDof> observer_model_terms_{};
  Config config_{};
  Observer observer_{};
  TorqueLimiter<Scalar, kDof> limiter_{};
  ControllerCounters counters_{};
};

}  // namespace nldo::control
