// The excitation of Appendix B: on each of joints 1 and 3 a sum of 4 sinusoids with
// frequencies in [0.2, 1] Hz (joint 2 locked at 0):
//     q_j(t) = offset_j + sum_k A_jk sin(2 pi f_jk t + phase_jk).
// Guarantees checked by validate() against the robot file's limits, for every t (not only on a
// grid): |q_j - offset_j| <= sum_k |A_jk|, |qd_j| <= sum_k |A_jk| 2 pi f_jk,
// |qdd_j| <= sum_k |A_jk| (2 pi f_jk)^2.
//
// Default design (why): identifying a1..a5 needs q3 to sweep a wide arc (phi(q3) =
// [1, c2.3, s2.3, s3, c3] is nearly collinear over a short one), and a6 against the gravity
// pair (s3, c3) needs qdd3 that is not proportional to q3 (the higher sinusoids). The velocity
// budget (robot file: 1 rad/s; 90 % used, 10 % margin for tracking error) is split 75 % to the
// lowest sinusoid (0.2 Hz on joint 3), 25 % over the other three: joint 3 sweeps +-0.59 rad
// around 0.6 rad, joint 1 +-0.54 rad around 0. Distinct frequencies on the two joints (no common ones), so the products
// in the regressor do not make two columns proportional.
#pragma once

#include <cmath>
#include <string>

#include "nldo_sim/ident/filters.hpp"
#include "nldo_sim/result.hpp"

namespace nldo::sim::ident {

struct JointLimits {  // host_sim/design/robots/phantom.json, coordinates (q1, q3)
  double position_min[2] = {-1.0, -1.9};
  double position_max[2] = {1.0, kPi};
  double velocity_max[2] = {1.0, 1.0};
  double torque_max[2] = {0.35, 0.35};
};

struct Excitation {
  static constexpr int kSines = 4;
  double offset[2] = {0.0, 0.6};
  double frequency_hz[2][kSines] = {{0.23, 0.37, 0.61, 0.93}, {0.2, 0.43, 0.71, 1.0}};
  double amplitude[2][kSines] = {};
  double phase[2][kSines] = {{0.0, 1.3, 2.9, 4.4}, {0.7, 2.1, 3.7, 5.3}};

  struct State {
    double q[2], qd[2], qdd[2];
  };

  State at(double t) const {
    State s{};
    for (int j = 0; j < 2; ++j) {
      s.q[j] = offset[j];
      for (int k = 0; k < kSines; ++k) {
        const double w = 2.0 * kPi * frequency_hz[j][k];
        const double ph = w * t + phase[j][k];
        s.q[j] += amplitude[j][k] * std::sin(ph);
        s.qd[j] += amplitude[j][k] * w * std::cos(ph);
        s.qdd[j] -= amplitude[j][k] * w * w * std::sin(ph);
      }
    }
    return s;
  }

  double position_bound(int j) const {
    double b = 0;
    for (int k = 0; k < kSines; ++k) b += std::fabs(amplitude[j][k]);
    return b;
  }
  double velocity_bound(int j) const {
    double b = 0;
    for (int k = 0; k < kSines; ++k) b += std::fabs(amplitude[j][k]) * 2.0 * kPi * frequency_hz[j][k];
    return b;
  }

  // Success if every frequency is in [0.2, 1] Hz and the bounds above fit inside the limits.
  Status validate(const JointLimits& lim) const {
    for (int j = 0; j < 2; ++j) {
      const char* name = j == 0 ? "joint 1" : "joint 3";
      for (int k = 0; k < kSines; ++k)
        if (!(frequency_hz[j][k] >= 0.2 - 1e-12 && frequency_hz[j][k] <= 1.0 + 1e-12))
          return ToolError{std::string(name) + ": excitation frequencies must be in [0.2, 1] Hz (Appendix B)"};
      if (!(offset[j] - position_bound(j) >= lim.position_min[j]) || !(offset[j] + position_bound(j) <= lim.position_max[j]))
        return ToolError{std::string(name) + ": excitation leaves the position limits"};
      if (!(velocity_bound(j) <= lim.velocity_max[j])) return ToolError{std::string(name) + ": excitation exceeds the velocity limit"};
    }
    return {};
  }
};

// The default design: velocity budget `share` (0.9) of the limit, 75 % on the lowest sinusoid.
inline Excitation default_excitation(const JointLimits& lim = JointLimits{}, double share = 0.9) {
  Excitation e;
  const double split[Excitation::kSines] = {0.75, 0.25 / 3.0, 0.25 / 3.0, 0.25 / 3.0};
  for (int j = 0; j < 2; ++j)
    for (int k = 0; k < Excitation::kSines; ++k)
      e.amplitude[j][k] = share * lim.velocity_max[j] * split[k] / (2.0 * kPi * e.frequency_hz[j][k]);
  return e;
}

}  // namespace nldo::sim::ident
