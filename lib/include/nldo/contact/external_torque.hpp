// External joint torque from a disturbance estimate: tau_ext^ = tau_d^ - d_m(q, qd).
//
// Sign convention (the one of the NLDO, observer/disturbance_observer.hpp, and of the momentum
// observer, contact/momentum_observer.hpp): the arm obeys
//     M(q) qdd + C(q, qd) qd + G(q) = tau + tau_d,     tau_d = tau_ext + d_m(q, qd),
// where tau_ext = J^T F is the generalised force of the contact and d_m the disturbance parts
// the user models (identified friction, a known payload's gravity, a cable's spring). An
// estimator's tau_d^ minus the modelled parts is the external torque estimate.
//
// A modelled part is any type with
//     void disturbance(const Vector& q, const Vector& qd, Vector& out) const
// filling out with d_m(q, qd) in the convention above (friction opposes motion: d_m = -tau_f).
// ViscousCoulombFriction below is the usual identified friction term; ModelledParts composes
// several. Header-only, allocation-free; Scalar double, float or Q<F>.
#pragma once

#include <cstdint>

#include "nldo/core/input_bounds.hpp"
#include "nldo/core/scalar.hpp"
#include "nldo/core/status.hpp"
#include "nldo/core/types.hpp"

namespace nldo::contact {

// d_m = 0: the whole disturbance estimate is attributed to contact.
template <class Scalar, int N>
struct NoModelledDisturbance {
  void disturbance(const Vec<Scalar, N>& /*q*/, const Vec<Scalar, N>& /*qd*/,
                   Vec<Scalar, N>& out) const {
    out.setZero();
  }
};

// Friction torque tau_f,i = fv_i qd_i + fc_i sat(qd_i / band_i) (Coulomb smoothed over
// |qd| < band so that the estimate does not chatter at rest); d_m = -tau_f.
template <class Scalar, int N>
class ViscousCoulombFriction {
 public:
  // viscous (N.m.s/rad or N.s/m) >= 0, coulomb (N.m or N) >= 0, band (rad/s or m/s) > 0;
  // the caller validates (the identification tool writes them).
  ViscousCoulombFriction(const Vec<double, N>& viscous, const Vec<double, N>& coulomb,
                         const Vec<double, N>& band) {
    for (int i = 0; i < N; ++i) {
      viscous_(i) = from_double<Scalar>(viscous(i));
      coulomb_(i) = from_double<Scalar>(coulomb(i));
      inv_band_(i) = from_double<Scalar>(1.0 / band(i));
    }
  }

  void disturbance(const Vec<Scalar, N>& /*q*/, const Vec<Scalar, N>& qd,
                   Vec<Scalar, N>& out) const {
    const Scalar one(1);
    for (int i = 0; i < N; ++i) {
      Scalar u = qd(i) * inv_band_(i);
      if (u > one) u = one;
      if (u < -one) u = -one;
      out(i) = -(viscous_(i) * qd(i) + coulomb_(i) * u);
    }
  }

 private:
  Vec<Scalar, N> viscous_, coulomb_, inv_band_;
};

// The sum of two modelled parts (nest for more).
template <class A, class B>
struct ModelledParts {
  const A& first;
  const B& second;
  template <class Vector>
  void disturbance(const Vector& q, const Vector& qd, Vector& out) const {
    Vector other;
    first.disturbance(q, qd, out);
    second.disturbance(q, qd, other);
    out += other;
  }
};

// tau_ext = tau_d_hat - d_m(q, qd). Rejects non-finite input (kNonFiniteInput) and a
// fixed-point saturation in the subtraction (kArithmeticSaturation); tau_ext is unchanged then.
template <class Scalar, int N, class Parts>
StepError external_torque(const Vec<Scalar, N>& tau_d_hat, const Vec<Scalar, N>& q,
                          const Vec<Scalar, N>& qd, const Parts& parts, Vec<Scalar, N>& tau_ext) {
  if (!all_finite(tau_d_hat) || !all_finite(q) || !all_finite(qd))
    return StepError::kNonFiniteInput;
  const std::uint32_t events_before = ArithmeticEvents<Scalar>::count();
  Vec<Scalar, N> modelled;
  parts.disturbance(q, qd, modelled);
  const Vec<Scalar, N> out = tau_d_hat - modelled;
  if (ArithmeticEvents<Scalar>::count() != events_before) return StepError::kArithmeticSaturation;
  if (!all_finite(out)) return StepError::kNonFiniteInput;
  tau_ext = out;
  return StepError::kNone;
}

}  // namespace nldo::contact
