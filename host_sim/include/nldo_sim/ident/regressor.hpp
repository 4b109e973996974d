// The linear parameterisation (B.1)-(B.2) of the PHANToM with joint 2 locked, coordinates
// (q1, q3), in the form model/phantom.hpp uses (M11 = a1 + a2 c2.3 + a3 s2.3 + a4 s3 + a5 c3):
//     Y(qdd, qd, q) alpha = M(q) qdd + V(q, qd) = tau,   alpha = [a1 .. a8].
//
// Split used by the filtered identification (no acceleration): Y = d/dt H(q, qd) + G(q, qd)
// with
//     H row 1 = [qd1 phi(q3), 0, 0, 0]        (M11 qd1 = phi . alpha1..5 qd1)
//     H row 2 = [0, 0, 0, 0, 0, qd3, 0, 0]    (M22 qd3 = alpha6 qd3)
//     G row 1 = 0
//     G row 2 = [-1/2 qd1^2 phi'(q3), 0, s3, c3]
// phi = [1, c2.3, s2.3, s3, c3], phi' = d phi / dq3 = [0, -2 s2.3, 2 c2.3, c3, -s3]. Row 1 is
// exactly d/dt(M11 qd1) because V1 = dM11/dq3 qd1 qd3; row 2 adds the centrifugal term
// -1/2 dM11/dq3 qd1^2 and gravity.
//
// Optional friction columns (kFrictionColumns = 4, appended after alpha8, part of G):
//     [fv1 qd1, fc1 sgn qd1, fv3 qd3, fc3 sgn qd3] as the torques the joints lose, i.e.
//     tau = Y alpha + viscous qd + Coulomb sgn(qd).
#pragma once

#include <Eigen/Core>

#include <cmath>

namespace nldo::sim::ident {

inline constexpr int kAlphaCount = 8;
inline constexpr int kFrictionColumns = 4;

template <int NP>
using Regressor = Eigen::Matrix<double, 2, NP>;

struct JointSample {
  double q1 = 0, q3 = 0;    // rad
  double qd1 = 0, qd3 = 0;  // rad/s
};

namespace detail {
struct Trig {
  double s3, c3, s23, c23;
  explicit Trig(double q3) : s3(std::sin(q3)), c3(std::cos(q3)), s23(std::sin(2.0 * q3)), c23(std::cos(2.0 * q3)) {}
};
inline double sgn(double v) { return v > 0.0 ? 1.0 : (v < 0.0 ? -1.0 : 0.0); }
}  // namespace detail

// H(q, qd): the part of Y that multiplies a time derivative.
template <int NP>
Regressor<NP> momentum_regressor(const JointSample& s) {
  static_assert(NP == kAlphaCount || NP == kAlphaCount + kFrictionColumns, "8 or 12 parameters");
  const detail::Trig t(s.q3);
  Regressor<NP> h = Regressor<NP>::Zero();
  h(0, 0) = s.qd1;
  h(0, 1) = s.qd1 * t.c23;
  h(0, 2) = s.qd1 * t.s23;
  h(0, 3) = s.qd1 * t.s3;
  h(0, 4) = s.qd1 * t.c3;
  h(1, 5) = s.qd3;
  return h;
}

// G(q, qd): the part of Y without derivatives (centrifugal, gravity, friction columns).
template <int NP>
Regressor<NP> static_regressor(const JointSample& s) {
  static_assert(NP == kAlphaCount || NP == kAlphaCount + kFrictionColumns, "8 or 12 parameters");
  const detail::Trig t(s.q3);
  Regressor<NP> g = Regressor<NP>::Zero();
  const double w = -0.5 * s.qd1 * s.qd1;
  // phi'(q3) = [0, -2 s2.3, 2 c2.3, c3, -s3]
  g(1, 1) = w * (-2.0 * t.s23);
  g(1, 2) = w * (2.0 * t.c23);
  g(1, 3) = w * t.c3;
  g(1, 4) = w * (-t.s3);
  g(1, 6) = t.s3;
  g(1, 7) = t.c3;
  if constexpr (NP == kAlphaCount + kFrictionColumns) {
    g(0, 8) = s.qd1;
    g(0, 9) = detail::sgn(s.qd1);
    g(1, 10) = s.qd3;
    g(1, 11) = detail::sgn(s.qd3);
  }
  return g;
}

// (B.2) itself, with the acceleration: Y = dH/dt + G, dH/dt by the chain rule.
inline Regressor<kAlphaCount> full_regressor(const JointSample& s, double qdd1, double qdd3) {
  const detail::Trig t(s.q3);
  Regressor<kAlphaCount> y = static_regressor<kAlphaCount>(s);
  const double phi[5] = {1.0, t.c23, t.s23, t.s3, t.c3};
  const double dphi[5] = {0.0, -2.0 * t.s23, 2.0 * t.c23, t.c3, -t.s3};
  for (int i = 0; i < 5; ++i) y(0, i) = qdd1 * phi[i] + s.qd1 * s.qd3 * dphi[i];
  y(1, 5) = qdd3;
  return y;
}

}  // namespace nldo::sim::ident
