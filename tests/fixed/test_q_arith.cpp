// nldo::fixed::Q arithmetic against exact references: conversions, + - * /, saturation and
// its counters, q_cast, and a bit-exact digest against an independent int64 reimplementation.
//
// Every reference here is exact: int64 division with an explicit remainder test, or long
// double (64-bit mantissa) where every intermediate is an integer below 2^63 or a dyadic
// value with fewer than 64 significant bits. Tolerances are therefore 0 LSB.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <type_traits>
#include <vector>

#include "nldo/fixed/q.hpp"

namespace {

using nldo::fixed::ArithmeticCounters;
using nldo::fixed::Q;
using nldo::fixed::q_cast;

// Counter changes over a scope of operations.
struct Delta {
  std::int64_t saturations;
  std::int64_t divisions_by_zero;
  std::int64_t domain_errors;
};
class CounterProbe {
 public:
  CounterProbe() : before_(nldo::fixed::counters()) {}
  Delta delta() const {
    const ArithmeticCounters& now = nldo::fixed::counters();
    return Delta{std::int64_t{now.saturations} - before_.saturations,
                 std::int64_t{now.divisions_by_zero} - before_.divisions_by_zero,
                 std::int64_t{now.domain_errors} - before_.domain_errors};
  }

 private:
  ArithmeticCounters before_;
};

// round(n / d), ties away from zero, by truncating division and an explicit remainder test
// (a different formulation from the library's biased shift / (2n + d) / 2d).
std::int64_t ref_round_div(std::int64_t n, std::int64_t d) {
  const std::int64_t quotient = n / d;  // truncates toward zero
  const std::int64_t remainder = n % d;
  const std::int64_t abs_r = remainder < 0 ? -remainder : remainder;
  const std::int64_t abs_d = d < 0 ? -d : d;
  if (2 * abs_r >= abs_d) return quotient + (((n < 0) != (d < 0)) ? -1 : 1);
  return quotient;
}

// Clamp to int32 and report whether clamping happened.
struct Clamped {
  std::int32_t raw;
  bool saturated;
};
Clamped ref_clamp(std::int64_t wide) {
  if (wide > INT32_MAX) return {INT32_MAX, true};
  if (wide < INT32_MIN) return {INT32_MIN, true};
  return {static_cast<std::int32_t>(wide), false};
}

long double pow2l(int e) { return std::ldexp(1.0L, e); }

// Raw values: the int32 edges, values around 0 and 1.0, and random values of every
// magnitude (fixed seed; the mapping from the engine's output is done here, so it is portable).
std::vector<std::int32_t> test_raws(int frac_bits, std::size_t random_count) {
  const std::int64_t one = std::int64_t{1} << frac_bits;
  std::vector<std::int32_t> raws = {INT32_MIN, INT32_MIN + 1, INT32_MIN + 2, -2, -1, 0, 1, 2,
                                    INT32_MAX - 2, INT32_MAX - 1, INT32_MAX};
  for (std::int64_t v : {one, -one, one / 2, -one / 2, one + 1, -one - 1, 3 * one, -3 * one}) {
    if (v >= INT32_MIN && v <= INT32_MAX) raws.push_back(static_cast<std::int32_t>(v));
  }
  std::mt19937 engine(12345U + static_cast<unsigned>(frac_bits));
  for (std::size_t i = 0; i < random_count; ++i) {
    const std::int64_t full = static_cast<std::int64_t>(engine()) - (std::int64_t{1} << 31);
    const int shift = static_cast<int>(engine() % 32U);  // log-uniform magnitudes
    const std::int64_t scaled = full >= 0 ? full >> shift : -((-full) >> shift);
    raws.push_back(static_cast<std::int32_t>(scaled));
  }
  return raws;
}

template <class T>
class QArith : public ::testing::Test {};
using Formats = ::testing::Types<std::integral_constant<int, 1>, std::integral_constant<int, 8>,
                                 std::integral_constant<int, 16>, std::integral_constant<int, 24>,
                                 std::integral_constant<int, 29>, std::integral_constant<int, 30>>;
TYPED_TEST_SUITE(QArith, Formats);

TYPED_TEST(QArith, DoubleConversionRoundsHalfAwayAndSaturates) {
  constexpr int F = TypeParam::value;
  using QF = Q<F>;
  std::vector<double> values = {0.0, -0.0, 1.0, -1.0, 0.1, -0.1, 1e-300, -1e-300,
                                std::numeric_limits<double>::max(),
                                std::numeric_limits<double>::lowest(),
                                std::numeric_limits<double>::denorm_min()};
  // The exact int32 edges and the values half an LSB around them.
  for (long double edge : {static_cast<long double>(INT32_MAX),
                           static_cast<long double>(INT32_MIN)}) {
    for (long double offset : {-1.0L, -0.5L, -0.25L, 0.0L, 0.25L, 0.5L, 1.0L}) {
      values.push_back(static_cast<double>((edge + offset) / pow2l(F)));
    }
  }
  // Exact ties (k + 1/2) LSB and random doubles over (and beyond) the range.
  std::mt19937 engine(777U);
  for (int i = 0; i < 20000; ++i) {
    const std::int64_t k = static_cast<std::int64_t>(engine()) - (std::int64_t{1} << 31);
    values.push_back(static_cast<double>((static_cast<long double>(k) + 0.5L) / pow2l(F)));
    const double unit = static_cast<double>(engine()) / 4294967296.0;  // [0, 1)
    const double range = std::ldexp(1.0, 31 - F);
    values.push_back((2.0 * unit - 1.0) * range * 1.25);
  }
  for (double v : values) {
    const long double exact = std::round(static_cast<long double>(v) * pow2l(F));  // ties away
    const Clamped expected = exact > INT32_MAX   ? Clamped{INT32_MAX, true}
                             : exact < INT32_MIN ? Clamped{INT32_MIN, true}
                                                 : Clamped{static_cast<std::int32_t>(exact), false};
    CounterProbe probe;
    const QF q(v);
    ASSERT_EQ(q.raw(), expected.raw) << "v = " << v;
    ASSERT_EQ(probe.delta().saturations, expected.saturated ? 1 : 0) << "v = " << v;
    ASSERT_EQ(probe.delta().domain_errors, 0);
  }
}

TYPED_TEST(QArith, TiesRoundAwayFromZero) {
  constexpr int F = TypeParam::value;
  using QF = Q<F>;
  const double lsb = std::ldexp(1.0, -F);
  EXPECT_EQ(QF(0.5 * lsb).raw(), 1);
  EXPECT_EQ(QF(-0.5 * lsb).raw(), -1);
  EXPECT_EQ(QF(1.5 * lsb).raw(), 2);
  EXPECT_EQ(QF(-1.5 * lsb).raw(), -2);
  EXPECT_EQ(QF(2.5 * lsb).raw(), 3);  // not to even
  EXPECT_EQ(QF(0.49 * lsb).raw(), 0);
  EXPECT_EQ(QF(-0.49 * lsb).raw(), 0);
}

TYPED_TEST(QArith, NanAndInfinityAreCounted) {
  constexpr int F = TypeParam::value;
  using QF = Q<F>;
  {
    CounterProbe probe;
    EXPECT_EQ(QF(std::numeric_limits<double>::quiet_NaN()).raw(), 0);
    EXPECT_EQ(QF(std::numeric_limits<float>::quiet_NaN()).raw(), 0);
    EXPECT_EQ(probe.delta().domain_errors, 2);
    EXPECT_EQ(probe.delta().saturations, 0);
  }
  {
    CounterProbe probe;
    EXPECT_EQ(QF(std::numeric_limits<double>::infinity()).raw(), INT32_MAX);
    EXPECT_EQ(QF(-std::numeric_limits<double>::infinity()).raw(), INT32_MIN);
    EXPECT_EQ(QF(std::numeric_limits<float>::infinity()).raw(), INT32_MAX);
    EXPECT_EQ(QF(-std::numeric_limits<float>::infinity()).raw(), INT32_MIN);
    EXPECT_EQ(probe.delta().saturations, 4);
    EXPECT_EQ(probe.delta().domain_errors, 0);
  }
  EXPECT_EQ(nldo::ArithmeticEvents<QF>::count(),
            nldo::fixed::counters().saturations + nldo::fixed::counters().divisions_by_zero +
                nldo::fixed::counters().domain_errors);
}

TYPED_TEST(QArith, FloatConversionMatchesReference) {
  constexpr int F = TypeParam::value;
  using QF = Q<F>;
  std::mt19937 engine(4242U);
  for (int i = 0; i < 20000; ++i) {
    const float unit = static_cast<float>(engine() >> 8) / 16777216.0F;  // exact, [0, 1)
    const float v = std::ldexp(2.0F * unit - 1.0F, static_cast<int>(engine() % 40U) - 20);
    const long double exact = std::round(static_cast<long double>(v) * pow2l(F));
    const Clamped expected = exact > INT32_MAX   ? Clamped{INT32_MAX, true}
                             : exact < INT32_MIN ? Clamped{INT32_MIN, true}
                                                 : Clamped{static_cast<std::int32_t>(exact), false};
    CounterProbe probe;
    ASSERT_EQ(QF(v).raw(), expected.raw) << "v = " << static_cast<double>(v);
    ASSERT_EQ(probe.delta().saturations, expected.saturated ? 1 : 0);
  }
}

TYPED_TEST(QArith, ToDoubleIsExactAndToFloatRoundsOnce) {
  constexpr int F = TypeParam::value;
  using QF = Q<F>;
  for (std::int32_t raw : test_raws(F, 5000)) {
    const QF q = QF::from_raw(raw);
    const long double exact = static_cast<long double>(raw) / pow2l(F);
    ASSERT_EQ(static_cast<long double>(static_cast<double>(q)), exact) << raw;
    ASSERT_EQ(static_cast<float>(q), static_cast<float>(exact)) << raw;
    // Round trip through double is the identity and counts nothing.
    CounterProbe probe;
    ASSERT_EQ(QF(static_cast<double>(q)).raw(), raw);
    ASSERT_EQ(probe.delta().saturations, 0);
  }
}

TYPED_TEST(QArith, IntegerConstructorSaturates) {
  constexpr int F = TypeParam::value;
  using QF = Q<F>;
  const std::int64_t max_int = INT32_MAX >> F;                  // largest integer that fits
  const std::int64_t min_int = -(std::int64_t{1} << (31 - F));  // smallest
  CounterProbe probe;
  EXPECT_EQ(QF(0).raw(), 0);
  EXPECT_EQ(QF(1).raw(), std::int64_t{1} << F);
  EXPECT_EQ(QF(-1).raw(), -(std::int64_t{1} << F));
  EXPECT_EQ(QF(max_int).raw(), max_int << F);
  EXPECT_EQ(QF(min_int).raw(), INT32_MIN);
  EXPECT_EQ(QF(true).raw(), std::int64_t{1} << F);
  EXPECT_EQ(probe.delta().saturations, 0);
  EXPECT_EQ(QF(max_int + 1).raw(), INT32_MAX);
  EXPECT_EQ(QF(min_int - 1).raw(), INT32_MIN);
  EXPECT_EQ(QF(std::numeric_limits<long long>::max()).raw(), INT32_MAX);
  EXPECT_EQ(QF(std::numeric_limits<long long>::min()).raw(), INT32_MIN);
  EXPECT_EQ(QF(std::numeric_limits<unsigned long long>::max()).raw(), INT32_MAX);
  EXPECT_EQ(QF(static_cast<unsigned>(max_int + 1)).raw(), INT32_MAX);
  EXPECT_EQ(probe.delta().saturations, 6);
  EXPECT_EQ(QF(static_cast<unsigned>(max_int)).raw(), max_int << F);
  EXPECT_EQ(probe.delta().saturations, 6);
}

TYPED_TEST(QArith, AddSubtractNegateExactOrCountedSaturation) {
  constexpr int F = TypeParam::value;
  using QF = Q<F>;
  const std::vector<std::int32_t> raws = test_raws(F, 300);
  for (std::int32_t a : raws) {
    for (std::int32_t b : raws) {
      const QF qa = QF::from_raw(a), qb = QF::from_raw(b);
      for (int op = 0; op < 2; ++op) {
        const Clamped expected = ref_clamp(op == 0 ? std::int64_t{a} + b : std::int64_t{a} - b);
        CounterProbe probe;
        const QF r = op == 0 ? qa + qb : qa - qb;
        ASSERT_EQ(r.raw(), expected.raw) << a << (op == 0 ? " + " : " - ") << b;
        ASSERT_EQ(probe.delta().saturations, expected.saturated ? 1 : 0) << a << " op " << b;
      }
    }
    const Clamped negated = ref_clamp(-std::int64_t{a});
    CounterProbe probe;
    ASSERT_EQ((-QF::from_raw(a)).raw(), negated.raw);
    ASSERT_EQ(probe.delta().saturations, negated.saturated ? 1 : 0);
  }
  CounterProbe probe;
  EXPECT_EQ((-QF::lowest()).raw(), INT32_MAX);  // -INT32_MIN saturates
  EXPECT_EQ(probe.delta().saturations, 1);
}

TYPED_TEST(QArith, MultiplyRoundsHalfAwayExactly) {
  constexpr int F = TypeParam::value;
  using QF = Q<F>;
  const std::vector<std::int32_t> raws = test_raws(F, 400);
  std::int64_t saturating_cases = 0;
  for (std::int32_t a : raws) {
    for (std::int32_t b : raws) {
      const std::int64_t product = std::int64_t{a} * b;
      const std::int64_t reference = ref_round_div(product, std::int64_t{1} << F);
      // Second, independent reference: |a*b| <= 2^62 and the quotient by 2^F are exact in a
      // 64-bit-mantissa long double, and roundl rounds half away from zero.
      const long double via_long_double = std::round(static_cast<long double>(product) / pow2l(F));
      ASSERT_EQ(static_cast<long double>(reference), via_long_double) << a << " * " << b;
      const Clamped expected = ref_clamp(reference);
      saturating_cases += expected.saturated ? 1 : 0;
      CounterProbe probe;
      const QF r = QF::from_raw(a) * QF::from_raw(b);
      ASSERT_EQ(r.raw(), expected.raw) << a << " * " << b;
      ASSERT_EQ(probe.delta().saturations, expected.saturated ? 1 : 0) << a << " * " << b;
      // Symmetric rounding: (-a)*b == -(a*b) unless saturated (the int32 range is asymmetric).
      if (a != INT32_MIN && !expected.saturated) {
        ASSERT_EQ(((-QF::from_raw(a)) * QF::from_raw(b)).raw(), (-r).raw()) << a << " * " << b;
      }
    }
  }
  EXPECT_GT(saturating_cases, 0);  // the set does exercise saturation
}

TYPED_TEST(QArith, DivideRoundsHalfAwayExactly) {
  constexpr int F = TypeParam::value;
  using QF = Q<F>;
  const std::vector<std::int32_t> raws = test_raws(F, 400);
  std::int64_t saturating_cases = 0;
  for (std::int32_t a : raws) {
    for (std::int32_t b : raws) {
      if (b == 0) continue;
      const std::int64_t reference = ref_round_div(std::int64_t{a} * (std::int64_t{1} << F), b);
      const Clamped expected = ref_clamp(reference);
      saturating_cases += expected.saturated ? 1 : 0;
      CounterProbe probe;
      const QF r = QF::from_raw(a) / QF::from_raw(b);
      ASSERT_EQ(r.raw(), expected.raw) << a << " / " << b;
      ASSERT_EQ(probe.delta().saturations, expected.saturated ? 1 : 0) << a << " / " << b;
      ASSERT_EQ(probe.delta().divisions_by_zero, 0);
      if (a != INT32_MIN && !expected.saturated) {
        ASSERT_EQ(((-QF::from_raw(a)) / QF::from_raw(b)).raw(), (-r).raw()) << a << " / " << b;
      }
    }
  }
  EXPECT_GT(saturating_cases, 0);
}

TYPED_TEST(QArith, DivisionByZeroIsCountedSeparately) {
  constexpr int F = TypeParam::value;
  using QF = Q<F>;
  CounterProbe probe;
  EXPECT_EQ((QF::from_raw(5) / QF()).raw(), INT32_MAX);
  EXPECT_EQ((QF::from_raw(-5) / QF()).raw(), INT32_MIN);
  EXPECT_EQ((QF::lowest() / QF()).raw(), INT32_MIN);
  EXPECT_EQ((QF() / QF()).raw(), 0);
  QF x = QF::from_raw(1);
  x /= QF();
  EXPECT_EQ(x.raw(), INT32_MAX);
  EXPECT_EQ(probe.delta().divisions_by_zero, 5);
  EXPECT_EQ(probe.delta().saturations, 0);
  EXPECT_EQ(probe.delta().domain_errors, 0);
}

TYPED_TEST(QArith, CompoundAssignmentEqualsBinaryOperators) {
  constexpr int F = TypeParam::value;
  using QF = Q<F>;
  const std::vector<std::int32_t> raws = test_raws(F, 60);
  for (std::int32_t a : raws) {
    for (std::int32_t b : raws) {
      const QF qa = QF::from_raw(a), qb = QF::from_raw(b);
      QF x = qa;
      x += qb;
      ASSERT_EQ(x.raw(), (qa + qb).raw());
      x = qa;
      x -= qb;
      ASSERT_EQ(x.raw(), (qa - qb).raw());
      x = qa;
      x *= qb;
      ASSERT_EQ(x.raw(), (qa * qb).raw());
      x = qa;
      x /= qb;
      ASSERT_EQ(x.raw(), (qa / qb).raw());
      ASSERT_EQ(qa == qb, a == b);
      ASSERT_EQ(qa != qb, a != b);
      ASSERT_EQ(qa < qb, a < b);
      ASSERT_EQ(qa <= qb, a <= b);
      ASSERT_EQ(qa > qb, a > b);
      ASSERT_EQ(qa >= qb, a >= b);
    }
  }
}

template <int To, int From>
void check_q_cast(const std::vector<std::int32_t>& raws) {
  for (std::int32_t raw : raws) {
    const std::int64_t reference =
        To >= From ? std::int64_t{raw} * (std::int64_t{1} << (To - From))
                   : ref_round_div(raw, std::int64_t{1} << (From - To));
    const Clamped expected = ref_clamp(reference);
    CounterProbe probe;
    const Q<To> converted = q_cast<To>(Q<From>::from_raw(raw));
    ASSERT_EQ(converted.raw(), expected.raw) << raw << " Q" << From << " -> Q" << To;
    ASSERT_EQ(probe.delta().saturations, expected.saturated ? 1 : 0);
  }
}

TEST(QCast, RoundsAndSaturatesBetweenFormats) {
  check_q_cast<16, 8>(test_raws(8, 3000));
  check_q_cast<29, 16>(test_raws(16, 3000));
  check_q_cast<30, 1>(test_raws(1, 3000));
  check_q_cast<16, 16>(test_raws(16, 3000));
  check_q_cast<16, 29>(test_raws(29, 3000));
  check_q_cast<1, 30>(test_raws(30, 3000));
  check_q_cast<8, 16>(test_raws(16, 3000));
  // Ties away from zero when dropping bits: 0.5 LSB of Q8 = 128 raw of Q16.
  EXPECT_EQ(q_cast<8>(Q<16>::from_raw(128)).raw(), 1);
  EXPECT_EQ(q_cast<8>(Q<16>::from_raw(-128)).raw(), -1);
  EXPECT_EQ(q_cast<8>(Q<16>::from_raw(127)).raw(), 0);
}

TEST(QCounters, SaturateAtUint32MaxAndReset) {
  using Q16 = Q<16>;
  nldo::fixed::reset_counters();
  EXPECT_EQ(nldo::fixed::counters().saturations, 0U);
  EXPECT_EQ(nldo::ArithmeticEvents<Q16>::count(), 0U);
  // Start each counter two below the limit; three events must stop at UINT32_MAX.
  nldo::fixed::detail::g_arithmetic_counters =
      ArithmeticCounters{UINT32_MAX - 2U, UINT32_MAX - 2U, UINT32_MAX - 2U};
  for (int i = 0; i < 3; ++i) {
    (void)(Q16::highest() + Q16::highest());
    (void)(Q16(1) / Q16());
    (void)Q16(std::numeric_limits<double>::quiet_NaN());
  }
  EXPECT_EQ(nldo::fixed::counters().saturations, UINT32_MAX);
  EXPECT_EQ(nldo::fixed::counters().divisions_by_zero, UINT32_MAX);
  EXPECT_EQ(nldo::fixed::counters().domain_errors, UINT32_MAX);
  EXPECT_EQ(nldo::ArithmeticEvents<Q16>::count(), UINT32_MAX);  // the sum saturates too
  nldo::fixed::detail::g_arithmetic_counters = ArithmeticCounters{1U, 2U, 3U};
  EXPECT_EQ(nldo::ArithmeticEvents<Q16>::count(), 6U);
  EXPECT_EQ(nldo::ArithmeticEvents<Q<29>>::count(), 6U);  // one set of counters for all formats
  nldo::fixed::reset_counters();
  EXPECT_EQ(nldo::ArithmeticEvents<Q16>::count(), 0U);
  EXPECT_EQ(nldo::fixed::counters().domain_errors, 0U);
  // Floating point records nothing.
  EXPECT_EQ(nldo::ArithmeticEvents<double>::count(), 0U);
}

TEST(QConstexpr, UsableInConstantExpressions) {
  using Q16 = Q<16>;
  static_assert(Q16(1.5).raw() == 98304);
  static_assert(Q16(-1.5).raw() == -98304);
  static_assert((Q16(1.5) * Q16(-2)).raw() == -196608);
  static_assert((Q16(3) / Q16(2)).raw() == 98304);
  static_assert(Q16(2) > Q16(1.5));
  static_assert(q_cast<8>(Q16(1.5)).raw() == 384);
  static_assert(nldo::from_double<Q16>(0.25).raw() == 16384);
  static_assert(std::is_trivially_copyable_v<Q16> && sizeof(Q16) == 4);
  static_assert(!std::is_convertible_v<double, Q16> && !std::is_convertible_v<Q16, double>);
  static_assert(!std::is_convertible_v<int, Q16>);
  EXPECT_EQ(nldo::to_double(Q16(0.75)), 0.75);
  EXPECT_TRUE(nldo::is_finite(Q16::highest()));
}

// --- bit-exactness: the library against an independent int64 model of the same sequence ---

// Deterministic operand stream (64-bit LCG, Knuth MMIX constants).
struct Lcg {
  std::uint64_t state;
  std::uint32_t next() {
    state = state * 6364136223846793005ULL + 1442695040888963407ULL;
    return static_cast<std::uint32_t>(state >> 32);
  }
};

// FNV-1a over the raw bytes of each result, low byte first.
struct Digest {
  std::uint64_t value = 14695981039346656037ULL;
  void add(std::int32_t raw) {
    const std::uint32_t bits = static_cast<std::uint32_t>(raw);
    for (int i = 0; i < 4; ++i) {
      value ^= (bits >> (8 * i)) & 0xFFU;
      value *= 1099511628211ULL;
    }
  }
};

struct RunResult {
  std::uint64_t digest;
  std::int64_t saturations;
  std::int64_t divisions_by_zero;
};

// Operand: a random raw value with a log-uniform magnitude.
std::int32_t operand(Lcg& lcg) {
  const std::int64_t full = static_cast<std::int64_t>(lcg.next()) - (std::int64_t{1} << 31);
  const int shift = static_cast<int>(lcg.next() % 24U);
  return static_cast<std::int32_t>(full >= 0 ? full >> shift : -((-full) >> shift));
}

RunResult run_library(std::uint64_t seed, int steps) {
  Lcg lcg{seed};
  Digest digest;
  CounterProbe probe;
  Q<16> x = Q<16>::from_raw(operand(lcg));
  Q<29> y = Q<29>::from_raw(operand(lcg));
  for (int i = 0; i < steps; ++i) {
    const std::uint32_t op = lcg.next() % 7U;
    const Q<16> b = Q<16>::from_raw(operand(lcg));
    switch (op) {
      case 0: x = x + b; break;
      case 1: x = x - b; break;
      case 2: x = x * b; break;
      case 3: x = x / b; break;
      case 4: x = -x; break;
      case 5: y = y * q_cast<29>(b) + y; break;
      default: x = x + q_cast<16>(y); break;
    }
    digest.add(x.raw());
    digest.add(y.raw());
  }
  return RunResult{digest.value, probe.delta().saturations, probe.delta().divisions_by_zero};
}

// The same sequence with plain int64 arithmetic and the reference rounding rules.
RunResult run_reference(std::uint64_t seed, int steps) {
  Lcg lcg{seed};
  Digest digest;
  std::int64_t saturations = 0, divisions_by_zero = 0;
  auto clamp = [&](std::int64_t wide) {
    const Clamped c = ref_clamp(wide);
    saturations += c.saturated ? 1 : 0;
    return std::int64_t{c.raw};
  };
  std::int64_t x = operand(lcg);
  std::int64_t y = operand(lcg);
  for (int i = 0; i < steps; ++i) {
    const std::uint32_t op = lcg.next() % 7U;
    const std::int64_t b = operand(lcg);
    switch (op) {
      case 0: x = clamp(x + b); break;
      case 1: x = clamp(x - b); break;
      case 2: x = clamp(ref_round_div(x * b, std::int64_t{1} << 16)); break;
      case 3:
        if (b == 0) {
          ++divisions_by_zero;
          x = x > 0 ? INT32_MAX : (x < 0 ? INT32_MIN : 0);
        } else {
          x = clamp(ref_round_div(x * 65536, b));
        }
        break;
      case 4: x = clamp(-x); break;
      case 5: {
        const std::int64_t b29 = clamp(b * 8192);  // Q16 -> Q29: times 2^13
        y = clamp(clamp(ref_round_div(y * b29, std::int64_t{1} << 29)) + y);
        break;
      }
      default: x = clamp(x + ref_round_div(y, 8192)); break;  // Q29 -> Q16 cannot saturate
    }
    digest.add(static_cast<std::int32_t>(x));
    digest.add(static_cast<std::int32_t>(y));
  }
  return RunResult{digest.value, saturations, divisions_by_zero};
}

TEST(QBitExact, DigestMatchesIndependentInt64Reference) {
  constexpr int kSteps = 200000;
  for (std::uint64_t seed : {1ULL, 2ULL, 0xC0FFEEULL}) {
    const RunResult first = run_library(seed, kSteps);
    const RunResult second = run_library(seed, kSteps);
    const RunResult reference = run_reference(seed, kSteps);
    EXPECT_EQ(first.digest, second.digest);
    EXPECT_EQ(first.digest, reference.digest) << "seed " << seed;
    EXPECT_EQ(first.saturations, reference.saturations);
    EXPECT_EQ(first.divisions_by_zero, reference.divisions_by_zero);
    EXPECT_GT(reference.saturations, 0);  // the sequence does saturate sometimes
  }
}

}  // namespace
