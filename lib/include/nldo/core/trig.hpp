// sin and cos of one angle, evaluated the same way on every target.
//
// Why not std::sin: the float and double builds must give bit-identical results on x86-64
// (glibc) and Cortex-M (newlib), and the two libms round differently in the last bit. Here the
// result depends only on IEEE-754 +, -, * (with -ffp-contract=off, no fused multiply-add), so
// it is the same everywhere. It is also several times faster than a libm call, which matters
// at 1 kHz on a Cortex-M and in the 6-DOF chain (one pair per revolute joint per step).
//
// Method (fdlibm / Cephes kernels, coefficients as published there): reduce x by the nearest
// multiple n of pi/2 with a two-part (double) or three-part (float) pi/2 (Cody-Waite), then a
// minimax polynomial on [-pi/4, pi/4] and the quadrant swap. Accuracy: about 1 ulp of the
// result for |x| up to 1e5 rad (double) or 8192 rad (float): there n * (leading part of pi/2)
// is exact. Beyond that the reduction would lose bits, so larger arguments
// fall back to std::sin/std::cos (correct, but no longer guaranteed bit-identical across libms;
// joint angles never get there). The Q type has its own integer kernel (fixed/q_math.hpp).
#pragma once

#include <cmath>
#include <type_traits>

namespace nldo {

template <class Scalar>
struct SinCosPair {
  Scalar sin, cos;
};

namespace detail {

// |x| below which n * (leading part of pi/2) is exact: n < 2^16 with the 33-bit pio2_1 (double),
// n < 2^13 with the 8-bit dp1 and 11-bit dp2 (float).
template <class Real>
inline constexpr Real kExactRangeRad = std::is_same_v<Real, double> ? Real(1.0e5) : Real(8192);

inline SinCosPair<double> sin_cos_kernel(double x) {
  // fdlibm __kernel_sin / __kernel_cos coefficients.
  constexpr double S1 = -1.66666666666666324348e-01, S2 = 8.33333333332248946124e-03,
                   S3 = -1.98412698298579493134e-04, S4 = 2.75573137070700676789e-06,
                   S5 = -2.50507602534068634195e-08, S6 = 1.58969099521155010221e-10;
  constexpr double C1 = 4.16666666666666019037e-02, C2 = -1.38888888888741095749e-03,
                   C3 = 2.48015872894767294178e-05, C4 = -2.75573143513906633035e-07,
                   C5 = 2.08757232129817482790e-09, C6 = -1.13596475577881948265e-11;
  const double z = x * x;
  const double s = x + (z * x) * (S1 + z * (S2 + z * (S3 + z * (S4 + z * (S5 + z * S6)))));
  const double r = z * (C1 + z * (C2 + z * (C3 + z * (C4 + z * (C5 + z * C6)))));
  const double hz = 0.5 * z;
  const double w = 1.0 - hz;
  const double c = w + (((1.0 - w) - hz) + z * r);
  return {s, c};
}

inline SinCosPair<float> sin_cos_kernel(float x) {
  // Cephes sinf / cosf polynomials on [-pi/4, pi/4].
  const float z = x * x;
  const float s = x + (z * x) * (-1.6666654611e-1f + z * (8.3321608736e-3f + z * -1.9515295891e-4f));
  const float c = 1.0f - 0.5f * z + (z * z) * (4.166664568298827e-2f + z * (-1.388731625493765e-3f + z * 2.443315711809948e-5f));
  return {s, c};
}

template <class Real>
SinCosPair<Real> sin_cos_real(Real x) {
  static_assert(std::is_floating_point_v<Real>);
  if (!(x >= -kExactRangeRad<Real> && x <= kExactRangeRad<Real>)) {
    return {std::sin(x), std::cos(x)};  // huge or NaN: libm (NaN propagates)
  }
  // n = nearest integer to x * 2/pi, computed without rounding-mode dependence.
  const Real two_over_pi = Real(0.636619772367581343075535053490057448);
  const Real t = x * two_over_pi;
  const long n = static_cast<long>(t >= Real(0) ? t + Real(0.5) : t - Real(0.5));
  const Real fn = static_cast<Real>(n);
  Real r;
  if constexpr (std::is_same_v<Real, double>) {
    // pi/2 = pio2_1 + pio2_1t, pio2_1 with 33 significant bits so fn * pio2_1 is exact.
    constexpr double pio2_1 = 1.57079632673412561417e+00, pio2_1t = 6.07710050650619224932e-11;
    r = (x - fn * pio2_1) - fn * pio2_1t;
  } else {
    // Cephes DP1..DP3 for pi/2 (twice the pi/4 split), each exact when multiplied by fn.
    constexpr float dp1 = 1.5703125f, dp2 = 4.837512969970703125e-4f, dp3 = 7.54978995489188216e-8f;
    r = ((x - fn * dp1) - fn * dp2) - fn * dp3;
  }
  const SinCosPair<Real> k = sin_cos_kernel(r);
  switch (static_cast<unsigned long>(n) & 3u) {
    case 0: return {k.sin, k.cos};
    case 1: return {k.cos, -k.sin};
    case 2: return {-k.sin, -k.cos};
    default: return {-k.cos, k.sin};
  }
}

}  // namespace detail

// sin and cos of x (radians). Floating point: the deterministic kernel above. Other scalars
// (the Q type): their own `sincos` found by ADL.
template <class Scalar>
SinCosPair<Scalar> sin_cos(Scalar x) {
  if constexpr (std::is_floating_point_v<Scalar>) {
    return detail::sin_cos_real(x);
  } else {
    const auto sc = sincos(x);
    return {sc.sin, sc.cos};
  }
}

}  // namespace nldo
