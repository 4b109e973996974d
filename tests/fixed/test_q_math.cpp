// nldo/fixed/q_math.hpp: error bounds over the whole int32 input range (strided sweeps plus
// dense sweeps near 0, multiples of pi/2 and the int32 edges), the derived constants, and the
// small helpers (abs, floor, ceil, min, max, ...).
//
// References: glibc double sin/cos/atan2 (< 1 ulp, with exact large-argument reduction) on the
// exactly representable input raw * 2^-F; their error is < 2^-52 absolute, i.e. < 1e-6 LSB even
// at F = 30, which is the slack added to every bound below.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <random>
#include <utility>
#include <vector>

#include "nldo/fixed/q.hpp"
#include "nldo/fixed/q_math.hpp"

namespace {

using nldo::fixed::Q;
namespace detail = nldo::fixed::detail;

__extension__ typedef unsigned __int128 U128;  // host-only exact reference arithmetic

constexpr long double kReferenceSlackLsb = 1e-6L;  // glibc reference error, see above
const long double kPi = std::acos(-1.0L);

long double pow2l(int e) { return std::ldexp(1.0L, e); }

std::int64_t events() { return nldo::ArithmeticEvents<Q<16>>::count(); }

// ---------------------------------------------------------------- derived constants ---------

TEST(QMathConstants, MatchLongDoubleReferences) {
  // pi * 2^61 ~ 2^62.7: one long double ulp there is 0.5, so |difference| <= 1 allows for it.
  EXPECT_LE(std::fabs(static_cast<long double>(detail::kPiQ61) - kPi * pow2l(61)), 1.0L);
  EXPECT_LE(std::fabs(static_cast<long double>(detail::kInvTwoPiQ64) -
                      std::floor(pow2l(64) / (2.0L * kPi))),
            1.0L);
  for (int i = 0; i <= 35; ++i) {
    const long double reference = std::atan(pow2l(-i)) * pow2l(61);
    EXPECT_LE(std::fabs(static_cast<long double>(detail::atan_pow2_q61(i)) - reference), 1.0L)
        << "atan(2^-" << i << ")";
  }
  long double factorial = 1.0L;
  for (int k = 0; k < 15; ++k) {
    if (k > 1) factorial *= static_cast<long double>(k);
    EXPECT_LE(std::fabs(static_cast<long double>(detail::kTaylorQ62.c[k]) - pow2l(62) / factorial),
              1.0L)
        << "1/" << k << "!";
  }
}

TEST(QMathKernels, MulShift62IsExactFloor) {
  std::mt19937_64 engine(99U);
  for (int i = 0; i < 200000; ++i) {
    // Operands below 2^63 so the product is below 2^126 (the documented precondition).
    const std::uint64_t a = engine() >> (1 + engine() % 40U);
    const std::uint64_t b = engine() >> 1;
    const U128 exact = (static_cast<U128>(a) * b) >> 62;
    ASSERT_EQ(detail::mul_shift62(a, b), static_cast<std::uint64_t>(exact)) << a << " " << b;
  }
}

template <int F>
void check_turns(std::int32_t raw) {
  const std::int64_t wide = raw;
  const std::uint64_t magnitude = static_cast<std::uint64_t>(wide < 0 ? -wide : wide);
  const std::uint64_t turns = static_cast<std::uint64_t>(
      (static_cast<U128>(magnitude) * detail::kInvTwoPiQ64) >> F);  // mod 2^64 by truncation
  const std::uint64_t expected = raw < 0 ? 0 - turns : turns;
  ASSERT_EQ(detail::angle_to_turns<F>(raw), expected) << raw;
}

TEST(QMathKernels, RangeReductionMatches128BitProduct) {
  std::mt19937 engine(5U);
  for (int i = 0; i < 100000; ++i) {
    const std::int32_t raw =
        static_cast<std::int32_t>(static_cast<std::int64_t>(engine()) - (1LL << 31));
    check_turns<1>(raw);
    check_turns<16>(raw);
    check_turns<29>(raw);
    check_turns<30>(raw);
  }
  for (std::int32_t raw : {INT32_MIN, INT32_MIN + 1, -1, 0, 1, INT32_MAX}) {
    check_turns<1>(raw);
    check_turns<30>(raw);
  }
}

// ---------------------------------------------------------------- sweeps ---------------------

// Raw inputs: a stride over the whole int32 range, dense windows around k*pi/2 (k = -8..8,
// when representable), and the int32 edges.
std::vector<std::int32_t> angle_raws(int frac_bits, std::int64_t stride, std::int64_t window) {
  std::vector<std::int32_t> raws;
  for (std::int64_t r = INT32_MIN; r <= INT32_MAX; r += stride) {
    raws.push_back(static_cast<std::int32_t>(r));
  }
  for (int k = -8; k <= 8; ++k) {
    const long double center =
        std::round(static_cast<long double>(k) * kPi / 2.0L * pow2l(frac_bits));
    for (std::int64_t d = -window; d <= window; ++d) {
      const long double r = center + static_cast<long double>(d);
      if (r >= INT32_MIN && r <= INT32_MAX) raws.push_back(static_cast<std::int32_t>(r));
    }
  }
  for (std::int32_t r : {INT32_MIN, INT32_MIN + 1, -1, 0, 1, INT32_MAX - 1, INT32_MAX}) {
    raws.push_back(r);
  }
  return raws;
}

struct WorstCase {
  long double error_lsb = 0.0L;
  std::int32_t raw = 0;
  void update(long double error, std::int32_t at) {
    if (error > error_lsb) {
      error_lsb = error;
      raw = at;
    }
  }
};

// Bound: the Q62 kernels are accurate to < 2^-44 rad (Taylor truncation 2e-14 plus ~12 floors
// of 2^-62, range reduction < 2^-60), i.e. < 2^-14 LSB at F = 30; one final rounding adds
// 0.5 LSB. So |error| <= 0.5 + 1e-4 LSB, plus the reference slack.
constexpr long double kSinCosBoundLsb = 0.5L + 1e-4L + kReferenceSlackLsb;

template <int F>
void check_sin_cos(std::int64_t stride, std::int64_t window, bool print) {
  WorstCase worst_sin, worst_cos;
  std::int64_t sincos_mismatches = 0;
  const std::int64_t events_before = events();
  const std::vector<std::int32_t> raws = angle_raws(F, stride, window);
  for (std::int32_t raw : raws) {
    const Q<F> x = Q<F>::from_raw(raw);
    const double xd = std::ldexp(static_cast<double>(raw), -F);  // exact
    const Q<F> s = sin(x);
    const Q<F> c = cos(x);
    const nldo::fixed::SinCos<F> both = sincos(x);
    sincos_mismatches += (both.sin != s || both.cos != c) ? 1 : 0;
    worst_sin.update(std::fabs(static_cast<long double>(s.raw()) -
                               static_cast<long double>(std::sin(xd)) * pow2l(F)),
                     raw);
    worst_cos.update(std::fabs(static_cast<long double>(c.raw()) -
                               static_cast<long double>(std::cos(xd)) * pow2l(F)),
                     raw);
  }
  EXPECT_LE(worst_sin.error_lsb, kSinCosBoundLsb) << "Q" << F << " sin at raw " << worst_sin.raw;
  EXPECT_LE(worst_cos.error_lsb, kSinCosBoundLsb) << "Q" << F << " cos at raw " << worst_cos.raw;
  EXPECT_EQ(sincos_mismatches, 0);
  EXPECT_EQ(events() - events_before, 0);  // sin/cos never saturate
  if (print) {
    std::printf("Q%d sin/cos over %zu inputs: max error sin %.6Lf LSB (raw %d), "
                "cos %.6Lf LSB (raw %d)\n",
                F, raws.size(), worst_sin.error_lsb, worst_sin.raw, worst_cos.error_lsb,
                worst_cos.raw);
  }
}

TEST(QMathSinCos, Q16FullRange) { check_sin_cos<16>(4093, 4000, true); }
TEST(QMathSinCos, Q29FullRange) { check_sin_cos<29>(4093, 4000, true); }
TEST(QMathSinCos, Q30FullRange) { check_sin_cos<30>(4093, 4000, true); }

// sincos_fast: bit-identical to sincos wherever it answers, and its Q32 kernels within the
// derived kSinCosQ32ErrorBound (q_math.hpp) of the exact sin and cos of the reduced angle
// (long double reference: its error is < 1e-9 units of 2^-32). The dense sweep covers every
// Q<F> angle in [-8, 8] rad (F = 20: the chain's format), the strided one the whole int32 range.
template <int F>
void check_sincos_fast(std::int64_t lo, std::int64_t hi, std::int64_t stride) {
  std::int64_t mismatches = 0, near_tie = 0, count = 0;
  long double worst_q32 = 0.0L;
  for (std::int64_t r = lo; r <= hi; r += stride) {
    const auto raw = static_cast<std::int32_t>(r);
    const Q<F> x = Q<F>::from_raw(raw);
    const nldo::fixed::SinCos<F> fast = sincos_fast(x);
    const nldo::fixed::SinCos<F> full = sincos(x);
    mismatches += (fast.sin != full.sin || fast.cos != full.cos) ? 1 : 0;
    const detail::ReducedTurns t = detail::split_turns(detail::angle_to_turns<F>(raw));
    const detail::SinCosQ32 k = detail::sincos_q32(t.magnitude);
    const long double theta = static_cast<long double>(t.magnitude) * 2.0L * kPi / pow2l(64);
    worst_q32 = std::max(worst_q32, std::fabs(static_cast<long double>(k.sin) -
                                              std::sin(theta) * pow2l(32)));
    worst_q32 = std::max(worst_q32, std::fabs(static_cast<long double>(k.cos) -
                                              std::cos(theta) * pow2l(32)));
    near_tie += (detail::near_rounding_tie<F>(k.sin) || detail::near_rounding_tie<F>(k.cos)) ? 1 : 0;
    ++count;
  }
  EXPECT_EQ(mismatches, 0) << "Q" << F;
  EXPECT_LE(worst_q32, static_cast<long double>(detail::kSinCosQ32ErrorBound) + 1e-6L) << "Q" << F;
  if (F <= 16 || F > 24) return;  // F > 24: sincos itself
  EXPECT_GT(near_tie, 0) << "Q" << F << ": the fallback to sincos is exercised";
  std::printf("Q%d sincos_fast over %lld inputs: equal to sincos, Q32 kernel error %.3Lf of %u "
              "units, %.3f %% fall back\n",
              F, static_cast<long long>(count), worst_q32, detail::kSinCosQ32ErrorBound,
              100.0 * static_cast<double>(near_tie) / static_cast<double>(count));
}

TEST(QMathSinCosFast, Q20DenseAndFullRange) {
  check_sincos_fast<20>(-(std::int64_t{8} << 20), std::int64_t{8} << 20, 3);
  check_sincos_fast<20>(INT32_MIN, INT32_MAX, 65521);
}
TEST(QMathSinCosFast, OtherFormatsFullRange) {
  check_sincos_fast<16>(INT32_MIN, INT32_MAX, 65521);
  check_sincos_fast<24>(INT32_MIN, INT32_MAX, 65521);
  check_sincos_fast<1>(INT32_MIN, INT32_MAX, 65521);
  check_sincos_fast<30>(INT32_MIN, INT32_MAX, 65521);  // F > 24: sincos itself
}

template <int... Fs>
void check_sin_cos_formats(std::integer_sequence<int, Fs...>) {
  (check_sin_cos<Fs + 1>(65521, 300, false), ...);
}
TEST(QMathSinCos, EveryFormatCoarse) {
  check_sin_cos_formats(std::make_integer_sequence<int, 30>{});  // F = 1..30
}

TEST(QMathSinCos, KnownValues) {
  using Q16 = Q<16>;
  EXPECT_EQ(sin(Q16()).raw(), 0);
  EXPECT_EQ(cos(Q16()).raw(), 65536);
  // round(sin(1) * 2^16) = round(55146.642...) and round(cos(1) * 2^16) = round(35409.252...).
  EXPECT_EQ(sin(Q16(1)).raw(), 55147);
  EXPECT_EQ(cos(Q16(1)).raw(), 35409);
  EXPECT_EQ(sin(Q16(-1)).raw(), -55147);  // odd
  EXPECT_EQ(cos(Q16(-1)).raw(), 35409);   // even
}

TEST(QMathSinCos, ConstantEvaluationEqualsRuntime) {
  using Q29 = Q<29>;
  constexpr Q29 compile_time_sin = sin(Q29(0.7));
  constexpr Q29 compile_time_cos = cos(Q29(-2.5));
  volatile double a = 0.7, b = -2.5;  // forces run-time evaluation
  EXPECT_EQ(sin(Q29(static_cast<double>(a))).raw(), compile_time_sin.raw());
  EXPECT_EQ(cos(Q29(static_cast<double>(b))).raw(), compile_time_cos.raw());
}

// ---------------------------------------------------------------- atan2 ----------------------

// Bound: CORDIC residual < 1/16 LSB (F + 5 iterations), int64 rounding < 1e-6 LSB, final
// rounding 0.5 LSB.
constexpr long double kAtan2BoundLsb = 0.5L + 1.0L / 16.0L + 1e-6L + kReferenceSlackLsb;

template <int F>
struct Atan2Check {
  WorstCase worst;
  std::int64_t bad_counts = 0;
  std::int64_t saturated = 0;
  void run(std::int32_t y_raw, std::int32_t x_raw) {
    const double yd = std::ldexp(static_cast<double>(y_raw), -F);
    const double xd = std::ldexp(static_cast<double>(x_raw), -F);
    const long double reference = static_cast<long double>(std::atan2(yd, xd)) * pow2l(F);
    const std::int64_t before = events();
    const Q<F> a = atan2(Q<F>::from_raw(y_raw), Q<F>::from_raw(x_raw));
    const std::int64_t counted = events() - before;
    long double clamped_reference = reference;
    if (reference > INT32_MAX) clamped_reference = INT32_MAX;
    if (reference < INT32_MIN) clamped_reference = INT32_MIN;
    worst.update(std::fabs(static_cast<long double>(a.raw()) - clamped_reference), y_raw);
    // Out of range by more than the error bound: saturation must be counted; well inside: not.
    const bool clearly_out = reference > INT32_MAX + 1.0L || reference < INT32_MIN - 1.0L;
    const bool clearly_in = reference < INT32_MAX - 1.0L && reference > INT32_MIN + 1.0L;
    if (clearly_out) {
      ++saturated;
      bad_counts += counted == 1 ? 0 : 1;
    }
    if (clearly_in) bad_counts += counted == 0 ? 0 : 1;
  }
};

std::vector<std::int32_t> edge_raws(int frac_bits) {
  const std::int32_t one = static_cast<std::int32_t>(std::int64_t{1} << frac_bits);
  return {INT32_MIN, INT32_MIN + 1, -one, -3, -1, 0, 1, 3, one, INT32_MAX - 1, INT32_MAX};
}

std::int32_t log_uniform_raw(std::mt19937& engine) {
  const std::int64_t full = static_cast<std::int64_t>(engine()) - (std::int64_t{1} << 31);
  const int shift = static_cast<int>(engine() % 32U);
  return static_cast<std::int32_t>(full >= 0 ? full >> shift : -((-full) >> shift));
}

template <int F>
void check_atan2(int random_pairs, bool print) {
  Atan2Check<F> check;
  const std::vector<std::int32_t> edges = edge_raws(F);
  for (std::int32_t y : edges) {
    for (std::int32_t x : edges) check.run(y, x);
  }
  std::mt19937 engine(2024U + static_cast<unsigned>(F));
  for (int i = 0; i < random_pairs; ++i) {
    const std::int32_t y = log_uniform_raw(engine);
    check.run(y, log_uniform_raw(engine));
  }
  // Points on circles of radius 3 LSB .. 2^30 LSB: exercises the normalisation.
  for (long double radius : {3.0L, 1000.0L, 1048576.0L, 1073741824.0L}) {
    for (int j = 0; j < 20000; ++j) {
      const long double theta = -kPi + 2.0L * kPi * static_cast<long double>(j) / 20000.0L;
      check.run(static_cast<std::int32_t>(std::round(radius * std::sin(theta))),
                static_cast<std::int32_t>(std::round(radius * std::cos(theta))));
    }
  }
  EXPECT_LE(check.worst.error_lsb, kAtan2BoundLsb)
      << "Q" << F << " atan2, y raw " << check.worst.raw;
  EXPECT_EQ(check.bad_counts, 0);
  if (F == 30) {
    EXPECT_GT(check.saturated, 0);  // |angle| >= 2 does not fit Q1.30
  } else {
    EXPECT_EQ(check.saturated, 0);
  }
  if (print) {
    std::printf("Q%d atan2: max error %.6Lf LSB\n", F, check.worst.error_lsb);
  }
}

TEST(QMathAtan2, Q16) { check_atan2<16>(300000, true); }
TEST(QMathAtan2, Q29) { check_atan2<29>(300000, true); }
TEST(QMathAtan2, Q30SaturatesBeyondTwo) { check_atan2<30>(100000, true); }
TEST(QMathAtan2, Q1) { check_atan2<1>(100000, true); }

TEST(QMathAtan2, SpecialPoints) {
  using Q16 = Q<16>;
  const std::int64_t before = events();
  EXPECT_EQ(atan2(Q16(), Q16()).raw(), 0);
  EXPECT_EQ(atan2(Q16(), Q16(1)).raw(), 0);
  EXPECT_EQ(atan2(Q16(), Q16(-1)).raw(), 205887);   // round(pi * 2^16) = round(205887.416)
  EXPECT_EQ(atan2(Q16(1), Q16()).raw(), 102944);    // round(pi/2 * 2^16) = round(102943.708)
  EXPECT_EQ(atan2(Q16(-1), Q16()).raw(), -102944);
  EXPECT_EQ(atan2(Q16(-1), Q16(-1)).raw(), -154416);  // round(-3pi/4 * 2^16) = -154415.56
  EXPECT_EQ(events() - before, 0);
}

// ---------------------------------------------------------------- sqrt -----------------------

template <int F>
void check_sqrt(std::int64_t stride) {
  std::vector<std::int32_t> raws;
  for (std::int64_t r = 0; r <= INT32_MAX; r += stride) {
    raws.push_back(static_cast<std::int32_t>(r));
  }
  for (std::int32_t r = 0; r < 70000; ++r) raws.push_back(r);
  for (std::int32_t r : {INT32_MAX - 1, INT32_MAX}) raws.push_back(r);
  const std::int64_t before = events();
  std::int64_t not_correctly_rounded = 0;
  std::int32_t first_bad = -1;
  for (std::int32_t raw : raws) {
    // Exact test of round(sqrt(n)), n = raw * 2^F: (2s - 1)^2 < 4n < (2s + 1)^2.
    const U128 n = static_cast<U128>(static_cast<std::uint64_t>(raw)) << F;
    const U128 s = static_cast<U128>(static_cast<std::uint64_t>(sqrt(Q<F>::from_raw(raw)).raw()));
    const bool ok = (s == 0 ? n == 0 : (2 * s - 1) * (2 * s - 1) < 4 * n) &&
                    4 * n < (2 * s + 1) * (2 * s + 1);
    if (!ok && first_bad < 0) first_bad = raw;
    not_correctly_rounded += ok ? 0 : 1;
  }
  EXPECT_EQ(not_correctly_rounded, 0) << "Q" << F << " first at raw " << first_bad;
  EXPECT_EQ(events() - before, 0);
}

TEST(QMathSqrt, CorrectlyRoundedQ1) { check_sqrt<1>(2039); }
TEST(QMathSqrt, CorrectlyRoundedQ16) { check_sqrt<16>(1021); }
TEST(QMathSqrt, CorrectlyRoundedQ29) { check_sqrt<29>(1021); }
TEST(QMathSqrt, CorrectlyRoundedQ30) { check_sqrt<30>(1021); }

TEST(QMathSqrt, NegativeIsDomainError) {
  using Q16 = Q<16>;
  nldo::fixed::reset_counters();
  EXPECT_EQ(sqrt(Q16::from_raw(-1)).raw(), 0);
  EXPECT_EQ(sqrt(Q16::lowest()).raw(), 0);
  EXPECT_EQ(sqrt(Q16(-4)).raw(), 0);
  EXPECT_EQ(nldo::fixed::counters().domain_errors, 3U);
  EXPECT_EQ(nldo::fixed::counters().saturations, 0U);
  EXPECT_EQ(sqrt(Q16(4)).raw(), 2 * 65536);
  EXPECT_EQ(sqrt(Q16()).raw(), 0);
  EXPECT_EQ(nldo::fixed::counters().domain_errors, 3U);
}

// ---------------------------------------------------------------- helpers --------------------

TEST(QMathHelpers, AbsMinMaxAbs2) {
  using Q16 = Q<16>;
  nldo::fixed::reset_counters();
  EXPECT_EQ(abs(Q16(-2.5)).raw(), Q16(2.5).raw());
  EXPECT_EQ(abs(Q16(2.5)).raw(), Q16(2.5).raw());
  EXPECT_EQ(abs(Q16::from_raw(INT32_MIN + 1)).raw(), INT32_MAX);
  EXPECT_EQ(nldo::fixed::counters().saturations, 0U);
  EXPECT_EQ(abs(Q16::lowest()).raw(), INT32_MAX);  // |INT32_MIN| does not fit
  EXPECT_EQ(nldo::fixed::counters().saturations, 1U);
  EXPECT_EQ(min(Q16(-1), Q16(2)).raw(), Q16(-1).raw());
  EXPECT_EQ(max(Q16(-1), Q16(2)).raw(), Q16(2).raw());
  EXPECT_EQ(abs2(Q16(-3)).raw(), Q16(9).raw());
  EXPECT_TRUE(isfinite(Q16::highest()));
  EXPECT_FALSE(isnan(Q16::lowest()));
  EXPECT_FALSE(isinf(Q16::highest()));
}

template <int F>
void check_floor_ceil() {
  std::mt19937 engine(31U);
  std::vector<std::int32_t> raws = edge_raws(F);
  for (int i = 0; i < 50000; ++i) raws.push_back(log_uniform_raw(engine));
  for (std::int32_t raw : raws) {
    const Q<F> x = Q<F>::from_raw(raw);
    const double xd = static_cast<double>(x);
    const std::int64_t before = events();
    ASSERT_EQ(floor(x).raw(), Q<F>(std::floor(xd)).raw()) << raw;
    ASSERT_EQ(events() - before, 0) << raw;  // floor never saturates
    const double up = std::ceil(xd);
    const bool fits = up * std::ldexp(1.0, F) <= INT32_MAX;
    ASSERT_EQ(ceil(x).raw(), fits ? Q<F>(up).raw() : INT32_MAX) << raw;
    ASSERT_EQ(events() - before, fits ? 0 : 1) << raw;
  }
}

TEST(QMathHelpers, FloorCeil) {
  check_floor_ceil<1>();
  check_floor_ceil<16>();
  check_floor_ceil<29>();
  check_floor_ceil<30>();
}

}  // namespace
