// Per-joint torque limits. Limiting is never silent: each limited joint is flagged in the
// returned mask and counted, and the caller reports it.
#pragma once

#include <cstdint>
#include <limits>

#include "nldo/core/types.hpp"

namespace nldo::control {

template <class Scalar, int N>
class TorqueLimiter {
  static_assert(N <= 32, "the limited-joint mask is 32 bits wide");

 public:
  using Vector = Vec<Scalar, N>;

  TorqueLimiter() : limit_(Vector::Constant(std::numeric_limits<Scalar>::max())) {}
  explicit TorqueLimiter(const Vector& abs_limit) : limit_(abs_limit) {}

  // Clamps tau into [-limit, +limit] in place; returns the mask of joints that were limited.
  std::uint32_t apply(Vector& tau) {
    std::uint32_t mask = 0;
    for (int i = 0; i < N; ++i) {
      if (tau(i) > limit_(i)) {
        tau(i) = limit_(i);
        mask |= 1u << i;
      } else if (tau(i) < -limit_(i)) {
        tau(i) = -limit_(i);
        mask |= 1u << i;
      }
    }
    if (mask != 0) ++limited_steps_;
    for (int i = 0; i < N; ++i)
      if ((mask >> i) & 1u) ++limited_per_joint_[i];
    return mask;
  }

  const Vector& limit() const { return limit_; }
  std::uint32_t limited_steps() const { return limited_steps_; }
  std::uint32_t limited_count(int joint) const { return limited_per_joint_[joint]; }

 private:
  Vector limit_;
  std::uint32_t limited_steps_ = 0;
  std::uint32_t limited_per_joint_[N] = {};
};

}  // namespace nldo::control
