// The fused sums of products of Q (nldo/fixed/q_fused.hpp) against an exact reference: the sum
// formed in __int128 and rounded once to nearest, ties away from zero, then saturated. Random
// raws over the whole int32 range (so saturation and the wrapped int64 sum are exercised),
// small raws (ties, signs), and the extremes INT32_MIN / INT32_MAX. Tolerance 0 LSB: the
// reference is exact. Also: the generic forms (nldo/core/fused.hpp) are the plain expression
// for double, bit for bit.
#include <gtest/gtest.h>

#include <cstdint>
#include <random>

#include "nldo/core/fused.hpp"
#include "nldo/fixed/q.hpp"

namespace {

using nldo::fixed::Q;
__extension__ typedef __int128 Wide;  // exact for every sum here (|.| <= 3 * 2^62)

template <int F>
std::int32_t reference(Wide exact, bool* saturated) {
  const Wide half = Wide{1} << (F - 1);
  const Wide magnitude = exact < 0 ? -exact : exact;
  const Wide rounded_magnitude = (magnitude + half) >> F;  // non-negative: a plain shift
  const Wide rounded = exact < 0 ? -rounded_magnitude : rounded_magnitude;
  *saturated = rounded > INT32_MAX || rounded < INT32_MIN;
  if (rounded > INT32_MAX) return INT32_MAX;
  if (rounded < INT32_MIN) return INT32_MIN;
  return static_cast<std::int32_t>(rounded);
}

Wide product(std::int32_t a, std::int32_t b) { return Wide{a} * Wide{b}; }

template <int F>
void check_all(const std::int32_t (&r)[6], std::uint64_t* saturations_seen) {
  using QF = Q<F>;
  QF v[6];
  for (int k = 0; k < 6; ++k) v[k] = QF::from_raw(r[k]);
  const Wide s_wide = Wide{r[0]} * (Wide{1} << F);
  const Wide p01 = product(r[0], r[1]), p23 = product(r[2], r[3]), p45 = product(r[4], r[5]);
  const Wide p12 = product(r[1], r[2]), p34 = product(r[3], r[4]);
  struct Case {
    const char* name;
    Wide exact;
    QF got;
  };
  const std::uint32_t before = nldo::fixed::counters().saturations;
  const Case cases[] = {
      {"mul_add", p01 + p23, mul_add(v[0], v[1], v[2], v[3])},
      {"mul_sub", p01 - p23, mul_sub(v[0], v[1], v[2], v[3])},
      {"mul_add3", p01 + p23 + p45, mul_add3(v[0], v[1], v[2], v[3], v[4], v[5])},
      {"add_mul_add", s_wide + p12 + p34, add_mul_add(v[0], v[1], v[2], v[3], v[4])},
      {"add_mul_sub", s_wide + p12 - p34, add_mul_sub(v[0], v[1], v[2], v[3], v[4])},
      {"sub_mul_add", s_wide - p12 + p34, sub_mul_add(v[0], v[1], v[2], v[3], v[4])},
      {"plus_mul_sub", s_wide + (p12 - p34), plus_mul_sub(v[0], v[1], v[2], v[3], v[4])},
  };
  std::uint32_t expected_saturations = 0;
  for (const Case& c : cases) {
    bool saturated = false;
    const std::int32_t want = reference<F>(c.exact, &saturated);
    expected_saturations += saturated ? 1U : 0U;
    ASSERT_EQ(c.got.raw(), want) << c.name << " F=" << F << " raws " << r[0] << " " << r[1] << " "
                                 << r[2] << " " << r[3] << " " << r[4] << " " << r[5];
  }
  // Every saturated result is counted once, none other.
  EXPECT_EQ(nldo::fixed::counters().saturations - before, expected_saturations);
  *saturations_seen += expected_saturations;
}

template <int F>
void run_format(std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<std::int32_t> full(INT32_MIN, INT32_MAX);
  std::uniform_int_distribution<std::int32_t> small(-(1 << F), 1 << F);
  const std::int32_t extremes[] = {INT32_MIN, INT32_MAX, INT32_MIN + 1, 0, 1, -1};
  std::uniform_int_distribution<int> pick(0, 5);
  std::uint64_t saturations = 0;
  for (int trial = 0; trial < 20000; ++trial) {
    std::int32_t r[6];
    for (int k = 0; k < 6; ++k) {
      switch (trial % 3) {
        case 0: r[k] = full(rng); break;
        case 1: r[k] = small(rng); break;
        default: r[k] = extremes[pick(rng)]; break;
      }
    }
    check_all<F>(r, &saturations);
    if (::testing::Test::HasFatalFailure()) return;
  }
  // The full-range and extreme draws must have reached the saturation path.
  EXPECT_GT(saturations, 0U);
}

TEST(QFused, MatchesTheExactSumRoundedOnceQ16) { run_format<16>(1U); }
TEST(QFused, MatchesTheExactSumRoundedOnceQ20) { run_format<20>(2U); }
TEST(QFused, MatchesTheExactSumRoundedOnceQ1) { run_format<1>(3U); }
TEST(QFused, MatchesTheExactSumRoundedOnceQ30) { run_format<30>(4U); }

// The extremes where the int64 sum wraps: 3 (INT32_MIN)^2 = 3 * 2^62 > INT64_MAX.
TEST(QFused, WrappedSumsSaturateWithTheRightSign) {
  const Q<20> m = Q<20>::from_raw(INT32_MIN), p = Q<20>::from_raw(INT32_MAX);
  EXPECT_EQ(mul_add3(m, m, m, m, m, m).raw(), INT32_MAX);
  EXPECT_EQ(mul_add(m, m, m, m).raw(), INT32_MAX);
  EXPECT_EQ(mul_sub(m, p, m, m).raw(), INT32_MIN);
  EXPECT_EQ(mul_add3(m, p, m, p, m, p).raw(), INT32_MIN);
}

// Ties round away from zero for either sign, as Q's product does.
TEST(QFused, TiesRoundAwayFromZero) {
  using Q4 = Q<4>;
  const Q4 half_lsb_a = Q4::from_raw(1), half_lsb_b = Q4::from_raw(8);  // 1 * 8 / 16 = 0.5 LSB
  EXPECT_EQ(mul_add(half_lsb_a, half_lsb_b, Q4{}, Q4{}).raw(), 1);
  EXPECT_EQ(mul_sub(Q4{}, Q4{}, half_lsb_a, half_lsb_b).raw(), -1);
  EXPECT_EQ((half_lsb_a * half_lsb_b).raw(), 1);  // the operator agrees
}

// For double the generic forms are the expressions they stand for, evaluated left to right.
TEST(QFused, GenericFormsAreThePlainExpressions) {
  std::mt19937 rng(5U);
  std::uniform_real_distribution<double> u(-10.0, 10.0);
  for (int trial = 0; trial < 1000; ++trial) {
    const double a = u(rng), b = u(rng), c = u(rng), d = u(rng), e = u(rng), f = u(rng);
    EXPECT_EQ(nldo::mul_add(a, b, c, d), a * b + c * d);
    EXPECT_EQ(nldo::mul_sub(a, b, c, d), a * b - c * d);
    EXPECT_EQ(nldo::mul_add3(a, b, c, d, e, f), a * b + c * d + e * f);
    EXPECT_EQ(nldo::add_mul_add(a, b, c, d, e), a + b * c + d * e);
    EXPECT_EQ(nldo::add_mul_sub(a, b, c, d, e), a + b * c - d * e);
    EXPECT_EQ(nldo::sub_mul_add(a, b, c, d, e), a - b * c + d * e);
    EXPECT_EQ(nldo::plus_mul_sub(a, b, c, d, e), a + (b * c - d * e));
  }
}

}  // namespace
