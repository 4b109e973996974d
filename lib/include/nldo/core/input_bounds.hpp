// Range checks for sensor and command values entering the core. Non-finite values are
// rejected first (a float NaN compares false with everything, so it must be caught before any
// range comparison), then positions against the workspace D_q, then |qd| and |tau| limits.
#pragma once

#include <limits>

#include "nldo/core/scalar.hpp"
#include "nldo/core/status.hpp"
#include "nldo/core/types.hpp"

namespace nldo {

template <class Scalar, int N>
struct InputBounds {
  Vec<Scalar, N> q_min = Vec<Scalar, N>::Constant(std::numeric_limits<Scalar>::lowest());
  Vec<Scalar, N> q_max = Vec<Scalar, N>::Constant(std::numeric_limits<Scalar>::max());
  Vec<Scalar, N> qd_abs_max = Vec<Scalar, N>::Constant(std::numeric_limits<Scalar>::max());
  Vec<Scalar, N> tau_abs_max = Vec<Scalar, N>::Constant(std::numeric_limits<Scalar>::max());
};

template <class Scalar, int N>
constexpr bool all_finite(const Vec<Scalar, N>& v) {
  for (int i = 0; i < N; ++i)
    if (!is_finite(v(i))) return false;
  return true;
}

template <class Scalar, int N>
constexpr bool all_finite(const SquareMat<Scalar, N>& m) {
  for (int j = 0; j < N; ++j)
    for (int i = 0; i < N; ++i)
      if (!is_finite(m(i, j))) return false;
  return true;
}

namespace detail {
template <class Scalar, int N>
bool within_abs(const Vec<Scalar, N>& v, const Vec<Scalar, N>& limit) {
  for (int i = 0; i < N; ++i)
    if (v(i) > limit(i) || v(i) < -limit(i)) return false;
  return true;
}
}  // namespace detail

template <class Scalar, int N>
StepError check_velocity_torque(const InputBounds<Scalar, N>& b, const Vec<Scalar, N>& qd,
                                const Vec<Scalar, N>& tau) {
  if (!all_finite(qd) || !all_finite(tau)) return StepError::kNonFiniteInput;
  if (!detail::within_abs(qd, b.qd_abs_max)) return StepError::kVelocityOutOfRange;
  if (!detail::within_abs(tau, b.tau_abs_max)) return StepError::kTorqueOutOfRange;
  return StepError::kNone;
}

template <class Scalar, int N>
StepError check_state(const InputBounds<Scalar, N>& b, const Vec<Scalar, N>& q,
                      const Vec<Scalar, N>& qd) {
  if (!all_finite(q) || !all_finite(qd)) return StepError::kNonFiniteInput;
  for (int i = 0; i < N; ++i)
    if (q(i) < b.q_min(i) || q(i) > b.q_max(i)) return StepError::kPositionOutOfRange;
  if (!detail::within_abs(qd, b.qd_abs_max)) return StepError::kVelocityOutOfRange;
  return StepError::kNone;
}

}  // namespace nldo
