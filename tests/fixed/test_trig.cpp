// nldo::sin_cos for float and double: accuracy against libm in ulps over the joint range and
// beyond, the quadrant logic, and the fallback outside the exact-reduction range.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>

#include "nldo/core/trig.hpp"

namespace {

template <class Real>
Real ulp_of(Real v) {
  // Spacing at |v| (at least the spacing at 0.5: results near 0 are compared absolutely,
  // since sin(x) near a multiple of pi has a tiny value whose relative error the reduction's
  // absolute error dominates).
  const Real a = std::fmax(std::fabs(v), Real(0.5));
  return std::nextafter(a, std::numeric_limits<Real>::infinity()) - a;
}

template <class Real>
void check_range(Real lo, Real hi, int samples, double max_ulps) {
  double worst = 0.0;
  for (int i = 0; i <= samples; ++i) {
    const Real x = lo + (hi - lo) * static_cast<Real>(i) / static_cast<Real>(samples);
    const nldo::SinCosPair<Real> r = nldo::sin_cos(x);
    // Reference in long double (libm's float/double results are themselves ~0.5-1 ulp off).
    const long double xs = static_cast<long double>(x);
    const double es = static_cast<double>(std::fabs(static_cast<long double>(r.sin) - std::sin(xs)));
    const double ec = static_cast<double>(std::fabs(static_cast<long double>(r.cos) - std::cos(xs)));
    worst = std::fmax(worst, es / static_cast<double>(ulp_of(r.sin)));
    worst = std::fmax(worst, ec / static_cast<double>(ulp_of(r.cos)));
  }
  std::printf("sin_cos %s on [%g, %g]: worst %.3f ulp\n", sizeof(Real) == 8 ? "double" : "float", static_cast<double>(lo), static_cast<double>(hi), worst);
  EXPECT_LE(worst, max_ulps) << "range [" << lo << ", " << hi << "]";
}

// Bounds: kernel error of fdlibm/Cephes (< 1 ulp) plus the reduction's absolute error
// (n * ulp(pio2 tail)), which for |x| <= 1e5 (double) / 8192 (float) stays below 1 ulp of 0.5.
TEST(SinCos, DoubleWithinTwoUlpOverJointRangeAndBeyond) {
  check_range<double>(-10.0, 10.0, 200000, 2.0);
  check_range<double>(-1.0e5, 1.0e5, 200000, 2.0);
}

TEST(SinCos, FloatWithinTwoUlpOverJointRangeAndBeyond) {
  check_range<float>(-10.0f, 10.0f, 200000, 2.0);
  check_range<float>(-8192.0f, 8192.0f, 200000, 2.0);
}

TEST(SinCos, QuadrantsAndExactPoints) {
  const double half_pi = 1.57079632679489661923;
  for (int k = -8; k <= 8; ++k) {
    const auto r = nldo::sin_cos(k * half_pi);
    const int m = ((k % 4) + 4) % 4;
    const double es = (m == 1) ? 1.0 : (m == 3) ? -1.0 : 0.0;
    const double ec = (m == 0) ? 1.0 : (m == 2) ? -1.0 : 0.0;
    EXPECT_NEAR(r.sin, es, 1e-15 * (1 + std::abs(k)));
    EXPECT_NEAR(r.cos, ec, 1e-15 * (1 + std::abs(k)));
  }
  EXPECT_EQ(nldo::sin_cos(0.0).sin, 0.0);
  EXPECT_EQ(nldo::sin_cos(0.0).cos, 1.0);
  EXPECT_EQ(nldo::sin_cos(0.0f).cos, 1.0f);
}

TEST(SinCos, OutsideExactRangeFallsBackAndNaNPropagates) {
  const double big = 3.0e7;
  EXPECT_EQ(nldo::sin_cos(big).sin, std::sin(big));
  EXPECT_EQ(nldo::sin_cos(big).cos, std::cos(big));
  EXPECT_TRUE(std::isnan(nldo::sin_cos(std::numeric_limits<double>::quiet_NaN()).sin));
  EXPECT_TRUE(std::isnan(nldo::sin_cos(std::numeric_limits<float>::infinity()).cos));
}

}  // namespace
