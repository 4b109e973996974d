// External wrench at a contact frame from the external joint torque, by damped least squares:
//     F^ = argmin |J^T F - tau_ext|^2 + lambda^2 |F|^2 = (J J^T + lambda^2 I)^-1 J tau_ext,
// J the Rows x N contact Jacobian (Rows = 6 for a wrench [f; n], 3 for a force alone, or any
// selection of the rows of model/chain_jacobian.hpp's J; Rows <= N for an undamped solve).
//
// The damping guards against the singularity of J J^T: its smallest singular value sigma_min
// (sigma_min^2 = lambda_min(J J^T), by Jacobi, contact/symmetric_eigenvalues.hpp) and the
// manipulability w = sqrt(det J J^T) = prod sigma_i are computed and reported each step.
// Damping: constant lambda = damping_max when singular_threshold = 0, else the adaptive law of
// Nakamura & Hanafusa / Maciejewski & Klein:
//     lambda^2 = damping_max^2 (1 - (sigma_min / eps)^2)  for sigma_min < eps, 0 otherwise,
// so away from singularities the estimate is the exact least-squares one. For tau = J^T F the
// error is lambda^2 (J J^T + lambda^2 I)^-1 F: |F^ - F| <= lambda^2 / (sigma_min^2 + lambda^2) |F|.
//
// Units: J mixes m (linear rows) and 1 (angular rows); F^ is N and N.m. Errors are values:
// non-finite input, a matrix that is not positive definite (lambda = 0 at a singularity), or a
// fixed-point saturation leave the output unchanged and are counted.
#pragma once

#include <cstdint>

#include "nldo/contact/symmetric_eigenvalues.hpp"
#include "nldo/core/error.hpp"
#include "nldo/core/input_bounds.hpp"
#include "nldo/core/ldlt.hpp"
#include "nldo/core/scalar.hpp"
#include "nldo/core/types.hpp"

namespace nldo::contact {

struct WrenchConfig {
  double damping_max = 0.05;        // lambda (m, the scale of J's linear rows), >= 0
  double singular_threshold = 0.0;  // eps (same unit as sigma): 0 = constant damping
  int jacobi_sweeps = 6;            // >= 1
};

enum class WrenchConfigError : std::uint8_t {
  kNone = 0,
  kBadDamping,    // damping_max negative or non-finite
  kBadThreshold,  // singular_threshold negative or non-finite
  kBadSweeps,     // jacobi_sweeps < 1
  kCount,
};

enum class WrenchError : std::uint8_t {
  kNone = 0,
  kNonFiniteInput,        // NaN or Inf in J or tau_ext
  kNotPositiveDefinite,   // J J^T + lambda^2 I not positive definite (undamped singularity)
  kArithmeticSaturation,  // a fixed-point operation saturated
  kCount,
};

constexpr const char* to_string(WrenchError e) {
  switch (e) {
    case WrenchError::kNone: return "none";
    case WrenchError::kNonFiniteInput: return "non-finite Jacobian or torque";
    case WrenchError::kNotPositiveDefinite: return "J J^T + lambda^2 I not positive definite";
    case WrenchError::kArithmeticSaturation: return "fixed-point saturation";
    case WrenchError::kCount: break;
  }
  return "unknown";
}

template <class Scalar, int Rows>
struct WrenchEstimate {
  Vec<Scalar, Rows> wrench = Vec<Scalar, Rows>::Zero();  // F^ (force rows first if Rows = 6)
  Scalar sigma_min{};       // smallest singular value of J (sqrt of lambda_min(J J^T))
  Scalar manipulability{};  // sqrt(det J J^T)
  Scalar damping{};         // lambda used this step
};

struct WrenchCounters {
  std::uint32_t estimates = 0;
  std::uint32_t damped = 0;  // steps with lambda > 0
  std::uint32_t rejected_inputs = 0;
  std::uint32_t not_positive_definite = 0;
  std::uint32_t saturated_steps = 0;
};

template <class Scalar, int Rows, int N>
class WrenchEstimator {
  static_assert(Rows >= 1 && Rows <= 6, "a wrench has 1 to 6 components");

 public:
  using Jacobian = Mat<Scalar, Rows, N>;

  Error<WrenchConfigError> configure(const WrenchConfig& c) {
    if (!(c.damping_max >= 0.0) || !is_finite(c.damping_max))
      return Error<WrenchConfigError>::make(WrenchConfigError::kBadDamping,
                                            "damping_max must be finite and >= 0");
    if (!(c.singular_threshold >= 0.0) || !is_finite(c.singular_threshold))
      return Error<WrenchConfigError>::make(WrenchConfigError::kBadThreshold,
                                            "singular_threshold must be finite and >= 0");
    if (c.jacobi_sweeps < 1)
      return Error<WrenchConfigError>::make(WrenchConfigError::kBadSweeps,
                                            "jacobi_sweeps must be >= 1");
    lambda_ = from_double<Scalar>(c.damping_max);
    lambda2_ = from_double<Scalar>(c.damping_max * c.damping_max);
    adaptive_ = c.singular_threshold > 0.0;
    inv_eps_ = from_double<Scalar>(adaptive_ ? 1.0 / c.singular_threshold : 0.0);
    eps_ = from_double<Scalar>(c.singular_threshold);
    sweeps_ = c.jacobi_sweeps;
    return Error<WrenchConfigError>::success();
  }

  WrenchError estimate(const Jacobian& J, const Vec<Scalar, N>& tau_ext,
                       WrenchEstimate<Scalar, Rows>& out) {
    using std::sqrt;
    for (int c = 0; c < N; ++c)
      for (int r = 0; r < Rows; ++r)
        if (!is_finite(J(r, c))) return reject();
    if (!all_finite(tau_ext)) return reject();
    const std::uint32_t events_before = ArithmeticEvents<Scalar>::count();
    const Scalar zero(0), one(1);

    SquareMat<Scalar, Rows> a;  // J J^T
    for (int r = 0; r < Rows; ++r)
      for (int c = 0; c <= r; ++c) {
        Scalar acc = zero;
        for (int k = 0; k < N; ++k) acc = acc + J(r, k) * J(c, k);
        a(r, c) = acc;
        a(c, r) = acc;
      }
    const Vec<Scalar, Rows> eig = symmetric_eigenvalues<Scalar, Rows>(a, sweeps_);
    Scalar lambda_min = eig(0);
    Scalar manip = one;
    for (int i = 0; i < Rows; ++i) {
      const Scalar e = eig(i) > zero ? eig(i) : zero;
      if (e < lambda_min) lambda_min = e;
      manip = manip * sqrt(e);
    }
    if (lambda_min < zero) lambda_min = zero;
    const Scalar sigma_min = sqrt(lambda_min);

    Scalar lambda2 = lambda2_, lambda = lambda_;
    if (adaptive_) {
      if (sigma_min < eps_) {
        const Scalar ratio = sigma_min * inv_eps_;
        lambda2 = lambda2_ * (one - ratio * ratio);
        lambda = sqrt(lambda2);
      } else {
        lambda2 = zero;
        lambda = zero;
      }
    }
    for (int i = 0; i < Rows; ++i) a(i, i) = a(i, i) + lambda2;
    Vec<Scalar, Rows> rhs;
    for (int r = 0; r < Rows; ++r) {
      Scalar acc = zero;
      for (int k = 0; k < N; ++k) acc = acc + J(r, k) * tau_ext(k);
      rhs(r) = acc;
    }
    if (!ldlt_.factor(a)) {
      ++counters_.not_positive_definite;
      return WrenchError::kNotPositiveDefinite;
    }
    Vec<Scalar, Rows> f;
    ldlt_.solve(rhs, f);
    if (ArithmeticEvents<Scalar>::count() != events_before || !all_finite(f)) {
      ++counters_.saturated_steps;
      return WrenchError::kArithmeticSaturation;
    }
    out.wrench = f;
    out.sigma_min = sigma_min;
    out.manipulability = manip;
    out.damping = lambda;
    ++counters_.estimates;
    if (lambda > zero) ++counters_.damped;
    return WrenchError::kNone;
  }

  const WrenchCounters& counters() const { return counters_; }

 private:
  WrenchError reject() {
    ++counters_.rejected_inputs;
    return WrenchError::kNonFiniteInput;
  }

  Scalar lambda_{}, lambda2_{}, eps_{}, inv_eps_{};
  bool adaptive_ = false;
  int sweeps_ = 6;
  Ldlt<Scalar, Rows> ldlt_{};
  WrenchCounters counters_{};
};

}  // namespace nldo::contact
