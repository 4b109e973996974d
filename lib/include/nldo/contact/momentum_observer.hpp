// Generalized-momentum observer (De Luca & Mattone 2003; Haddadin, De Luca & Albu-Schaeffer,
// IEEE T-RO 33(6), 2017): with p = M(q) qd and pdot = tau + C^T qd - G + tau_ext,
//     r(t) = K_I ( p(t) - p(0) - integral_0^t (tau + C^T qd - G + r) ds ),
// so rdot = K_I (tau_ext - r): each component of r follows tau_ext through a first-order lag of
// rate K_I,i, independently of the arm's inertia, and needs no acceleration.
//
// Discrete at the period T (left rectangle, the torque applied at each sample held):
//     r_k = K p_k - K p_0 - J_k,     J_{k+1} = J_k + (T K) (tau_k + C^T qd_k - G_k + r_k),
// with the scaled integral J = K * integral; T K is formed once in double at configure() (the
// NLDO's reason: T alone is 66 LSB in Q16.16). If p_{k+1} - p_k = T (tau_k + beta_k + tau_ext)
// then r_{k+1} - tau_ext = (1 - T K) (r_k - tau_ext): stable iff 0 < T K_i < 2, monotone iff
// T K_i <= 1; configure() rejects T K_i >= 2.
//
// Interface: that of observer::DisturbanceObserver (configure from an ObserverConfig whose y is
// K_I, reset, update, estimate(qd), counters), so the two estimators can be swapped in code
// that calls  update(model, data, q, qd, tau)  then  estimate(qd).  The model here is a
// momentum evaluator (contact/momentum_terms.hpp). Sign: r estimates the tau_d of the NLDO's
// convention (M qdd + C qd + G = tau + tau_d), contact/external_torque.hpp.
// Unlike the NLDO, estimate() after update(k) is r_k (it uses p_k of the same sample).
//
// Errors: as the NLDO; every failed update leaves the state unchanged and is counted.
#pragma once

#include <cstdint>

#include "nldo/contact/momentum_terms.hpp"
#include "nldo/core/input_bounds.hpp"
#include "nldo/core/scalar.hpp"
#include "nldo/core/status.hpp"
#include "nldo/core/types.hpp"
#include "nldo/observer/disturbance_observer.hpp"

namespace nldo::contact {

enum class MomentumConfigError : std::uint8_t {
  kNone = 0,
  kBadPeriod,        // period not finite and > 0
  kNonFiniteGain,    // K_I has a non-finite entry
  kGainNotDiagonal,  // K_I must be diagonal with positive entries
  kSampledUnstable,  // T K_I,i >= 2: the discrete observer diverges
  kCount,
};

constexpr const char* to_string(MomentumConfigError e) {
  switch (e) {
    case MomentumConfigError::kNone: return "none";
    case MomentumConfigError::kBadPeriod: return "sample period must be finite and > 0";
    case MomentumConfigError::kNonFiniteGain: return "K_I has a non-finite entry";
    case MomentumConfigError::kGainNotDiagonal: return "K_I must be diagonal and positive";
    case MomentumConfigError::kSampledUnstable: return "T K_I,i >= 2: sampled observer unstable";
    case MomentumConfigError::kCount: break;
  }
  return "unknown";
}

template <class Scalar, int N>
class MomentumObserver {
 public:
  using Vector = Vec<Scalar, N>;
  using Terms = MomentumTerms<Scalar, N>;

  MomentumObserver() { reset(); }

  // config.y is K_I (1/s), config.period_s is T.
  MomentumConfigError configure(const observer::ObserverConfig<N>& config,
                                const InputBounds<Scalar, N>& bounds = {}) {
    if (!(config.period_s > 0.0) || !is_finite(config.period_s))
      return MomentumConfigError::kBadPeriod;
    for (int i = 0; i < N * N; ++i)
      if (!is_finite(config.y.data()[i])) return MomentumConfigError::kNonFiniteGain;
    for (int c = 0; c < N; ++c)
      for (int r = 0; r < N; ++r)
        if ((r != c && config.y(r, c) != 0.0) || (r == c && !(config.y(r, c) > 0.0)))
          return MomentumConfigError::kGainNotDiagonal;
    for (int i = 0; i < N; ++i)
      if (!(config.period_s * config.y(i, i) < 2.0)) return MomentumConfigError::kSampledUnstable;
    for (int i = 0; i < N; ++i) {
      gain_(i) = from_double<Scalar>(config.y(i, i));
      dt_gain_(i) = from_double<Scalar>(config.period_s * config.y(i, i));
    }
    bounds_ = bounds;
    reset();
    return MomentumConfigError::kNone;
  }

  // r = 0 at the next update, which also takes p_0.
  void reset() {
    r_.setZero();
    integral_.setZero();
    gain_p0_.setZero();
    initialized_ = false;
  }

  // r_k of the last update (zero before the first one). qd is unused (NLDO signature).
  Vector estimate(const Vector& /*qd*/) const { return initialized_ ? r_ : Vector(Vector::Zero()); }

  StepError update(const Terms& terms, const Vector& qd, const Vector& tau_applied) {
    return update_from(terms, qd, tau_applied, ArithmeticEvents<Scalar>::count());
  }

  // Convenience (the NLDO's shape): checks q, evaluates the momentum model, then updates. A
  // fixed-point saturation while evaluating the model fails the step too.
  template <class Model>
  StepError update(const Model& model, typename Model::Data& data, const Vector& q,
                   const Vector& qd, const Vector& tau_applied) {
    const StepError err = check_state(bounds_, q, qd);
    if (err != StepError::kNone) {
      ++counters_.rejected_inputs;
      return err;
    }
    const std::uint32_t events_before = ArithmeticEvents<Scalar>::count();
    model.terms(data, q, qd, terms_);
    return update_from(terms_, qd, tau_applied, events_before);
  }

  const Vector& gain() const { return gain_; }
  const Vector& dt_gain() const { return dt_gain_; }
  const InputBounds<Scalar, N>& bounds() const { return bounds_; }
  const observer::ObserverCounters& counters() const { return counters_; }

 private:
  StepError update_from(const Terms& terms, const Vector& qd, const Vector& tau_applied,
                        std::uint32_t events_before) {
    StepError err = check_velocity_torque(bounds_, qd, tau_applied);
    if (err == StepError::kNone && (!all_finite(terms.mass) || !all_finite(terms.gravity) ||
                                    !all_finite(terms.coriolis_transpose_qd)))
      err = StepError::kNonFiniteInput;
    if (err != StepError::kNone) {
      ++counters_.rejected_inputs;
      return err;
    }
    const Vector kp = gain_.cwiseProduct(terms.mass * qd);  // K p_k
    const Vector kp0 = initialized_ ? gain_p0_ : kp;
    const Vector integral = initialized_ ? integral_ : Vector(Vector::Zero());
    const Vector r = kp - kp0 - integral;
    const Vector next = integral + dt_gain_.cwiseProduct(tau_applied + terms.coriolis_transpose_qd -
                                                         terms.gravity + r);
    if (ArithmeticEvents<Scalar>::count() != events_before || !all_finite(next) || !all_finite(r)) {
      ++counters_.saturated_steps;
      return StepError::kArithmeticSaturation;
    }
    gain_p0_ = kp0;
    integral_ = next;
    r_ = r;
    initialized_ = true;
    ++counters_.updates;
    return StepError::kNone;
  }

  Vector gain_ = Vector::Zero(), dt_gain_ = Vector::Zero();
  Vector r_, integral_, gain_p0_;
  bool initialized_ = false;
  InputBounds<Scalar, N> bounds_{};
  Terms terms_{};
  observer::ObserverCounters counters_{};
};

}  // namespace nldo::contact
