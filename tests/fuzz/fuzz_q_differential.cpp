// Differential fuzz target for nldo::fixed::Q<F> (docs/robustness.md): every operator,
// comparison, conversion, sqrt, sin/cos/sincos, atan2, abs/floor/ceil/min/max, q_cast and the
// Eigen casts, for F in {1, 8, 12, 16, 20, 24, 29, 30}, against an independent reference:
//  - exact arithmetic in __int128 with the documented rounding (nearest, ties away from zero,
//    computed here as truncating division + remainder test, not the library's shift formula)
//    and saturation to the int32 range: the result must be equal bit for bit;
//  - sqrt: correct rounding checked as (2r - 1)^2 <= 4 x 2^F <= (2r + 1)^2 in __int128;
//  - sin, cos, atan2: the documented error bound in LSB (fixed/q_math.hpp) against long double
//    (x86-64: 64-bit mantissa; its own error is < 2^-63 relative, i.e. < 1.2e-10 LSB at F = 30,
//    covered by kRefSlackLsb);
//  - the three counters (saturations, divisions by zero, domain errors) exactly, also starting
//    just below and at UINT32_MAX, where they must stop instead of wrapping;
//  - Q inside Eigen's reductions: sum, dot, squaredNorm, norm, mean, prod, minCoeff/maxCoeff
//    and the small matrix-vector products of the control step (coefficient-based: each entry
//    is a dot product), fixed sizes 1-7 and 16 and dynamic sizes 1-16. Each element operation
//    is Q's own (a product rounded to nearest, ties away from zero; a sum exact), and each
//    partial result is a Q, saturated and counted. The reference forms the same partial
//    results in __int128 in the order Eigen combines them: halves of halves when Eigen unrolls
//    the reduction (a fixed size below its unrolling cost limit), left to right otherwise; the
//    target reads that choice from Eigen's redux_traits, so the reference never guesses it.
//    Without any saturation the result is the exact sum of the rounded products, whatever the
//    order; with one, order matters and the reference follows Eigen's. Equal bit for bit,
//    counters included.
// Input: 10-byte records [op][format | counter preset][a: 4 bytes][b: 4 bytes], as many as
// the input holds; a reduction record (op >= 240) is followed by the raws of its operands
// (4 bytes each, as many as a, b select; missing bytes read as 0), each shifted right by
// b & 31 so that small, non-saturating operands are as easy to reach as large ones. A
// mismatch prints the operation and operands and traps.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "nldo/fixed/q.hpp"

namespace {

using nldo::fixed::Q;
using i128 = __int128;

constexpr int kFormats[] = {1, 8, 12, 16, 20, 24, 29, 30};
constexpr int kFormatCount = sizeof kFormats / sizeof kFormats[0];
std::uint64_t g_ops[kFormatCount] = {};         // operations (reductions included)
std::uint64_t g_reductions[kFormatCount] = {};  // of which Eigen reductions

// long double's own error in the transcendental references, in LSB (see the file comment).
constexpr long double kRefSlackLsb = 1e-8L;

struct Case {
  const char* op;
  int f;
  std::int64_t a, b;
};

[[noreturn]] void fail(const Case& c, const char* what, long double got, long double want) {
  std::fprintf(stderr,
               "fuzz_q_differential: %s: %s at F=%d a=%lld b=%lld: got %.21Lg, want %.21Lg\n", c.op,
               what, c.f, static_cast<long long>(c.a), static_cast<long long>(c.b), got, want);
  std::fflush(stderr);
  __builtin_trap();
}

// The counters' expected state: `base` preset before the operation, plus the events it must
// record, each stopping at UINT32_MAX.
struct Events {
  std::uint32_t base = 0;
  std::uint32_t sat = 0, dbz = 0, dom = 0;
};
std::uint32_t plus_saturating(std::uint32_t base, std::uint32_t n) {
  const std::uint64_t s = std::uint64_t{base} + n;
  return s > UINT32_MAX ? UINT32_MAX : static_cast<std::uint32_t>(s);
}
void preset(std::uint32_t base) {
  nldo::fixed::detail::g_arithmetic_counters = nldo::fixed::ArithmeticCounters{base, base, base};
}
void check_events(const Case& c, const Events& e) {
  const nldo::fixed::ArithmeticCounters& k = nldo::fixed::counters();
  if (k.saturations != plus_saturating(e.base, e.sat))
    fail(c, "saturations counter", k.saturations, plus_saturating(e.base, e.sat));
  if (k.divisions_by_zero != plus_saturating(e.base, e.dbz))
    fail(c, "divisions_by_zero counter", k.divisions_by_zero, plus_saturating(e.base, e.dbz));
  if (k.domain_errors != plus_saturating(e.base, e.dom))
    fail(c, "domain_errors counter", k.domain_errors, plus_saturating(e.base, e.dom));
}

// Exact value -> int32 raw, saturating and counting.
std::int32_t saturate(i128 v, Events& e) {
  if (v > INT32_MAX) {
    ++e.sat;
    return INT32_MAX;
  }
  if (v < INT32_MIN) {
    ++e.sat;
    return INT32_MIN;
  }
  return static_cast<std::int32_t>(v);
}

i128 abs128(i128 v) { return v < 0 ? -v : v; }

// n / d rounded to nearest, ties away from zero (d != 0): C++'s truncating division, then one
// step away from zero when the remainder is at least half the divisor.
i128 div_nearest_away(i128 n, i128 d) {
  i128 q = n / d;
  const i128 r = n % d;
  if (2 * abs128(r) >= abs128(d)) q += ((n < 0) != (d < 0)) ? -1 : 1;
  return q;
}

// floor(n / 2^s) for any sign.
i128 floor_div_pow2(i128 n, int s) {
  const i128 d = i128{1} << s;
  i128 q = n / d;
  if (n % d != 0 && n < 0) --q;
  return q;
}

void expect_raw(const Case& c, std::int32_t got, std::int32_t want) {
  if (got != want) fail(c, "raw result", got, want);
}

template <int F>
Q<F> q(std::int32_t raw) {
  return Q<F>::from_raw(raw);
}

// Reference for double -> Q: scale exactly in long double (wider exponent and mantissa than
// double), roundl (halfway cases away from zero), then saturate; NaN -> 0 with a domain error.
template <int F>
std::int32_t from_real_ref(long double v, Events& e) {
  if (v != v) {
    ++e.dom;
    return 0;
  }
  const long double r = std::round(std::ldexp(v, F));
  if (r > static_cast<long double>(INT32_MAX)) {
    ++e.sat;
    return INT32_MAX;
  }
  if (r < static_cast<long double>(INT32_MIN)) {
    ++e.sat;
    return INT32_MIN;
  }
  return static_cast<std::int32_t>(r);
}

template <int To, int From>
void check_q_cast(const Case& c, std::int32_t a, std::uint32_t base) {
  Events e{base};
  i128 want;
  if constexpr (To >= From)
    want = i128{a} * (i128{1} << (To - From));
  else
    want = div_nearest_away(a, i128{1} << (From - To));
  const std::int32_t w = saturate(want, e);
  preset(base);
  const Q<To> got = nldo::fixed::q_cast<To>(q<From>(a));
  expect_raw(c, got.raw(), w);
  check_events(c, e);
  preset(base);
  const Q<To> via_eigen = Eigen::internal::cast<Q<From>, Q<To>>(q<From>(a));
  expect_raw(c, via_eigen.raw(), w);
  check_events(c, e);
}

// A bound check for a transcendental result: |got - exact| <= bound (all in LSB).
void expect_within(const Case& c, const char* what, std::int32_t got, long double exact_lsb,
                   long double bound) {
  const long double err = std::fabs(static_cast<long double>(got) - exact_lsb);
  if (!(err <= bound)) fail(c, what, got, exact_lsb);
}

template <int F>
void run(std::uint8_t op, std::int32_t a, std::int32_t b, const std::uint8_t* bytes8,
         std::uint32_t base) {
  constexpr i128 kOne = i128{1} << F;
  Events e{base};
  preset(base);
  switch (op % 24) {
    case 0: {  // +
      const Case c{"a + b", F, a, b};
      const std::int32_t w = saturate(i128{a} + b, e);
      expect_raw(c, (q<F>(a) + q<F>(b)).raw(), w);
      check_events(c, e);
      break;
    }
    case 1: {  // -
      const Case c{"a - b", F, a, b};
      const std::int32_t w = saturate(i128{a} - b, e);
      expect_raw(c, (q<F>(a) - q<F>(b)).raw(), w);
      check_events(c, e);
      break;
    }
    case 2:
    case 3: {  // *, and * by a signed power of two (exact ties: the rounding rule itself)
      const std::int32_t bb =
          op % 24 == 2
              ? b
              : static_cast<std::int32_t>((b & 1 ? -1 : 1) * (std::int64_t{1} << ((b >> 1) & 30)));
      const Case c{"a * b", F, a, bb};
      const std::int32_t w = saturate(div_nearest_away(i128{a} * bb, kOne), e);
      expect_raw(c, (q<F>(a) * q<F>(bb)).raw(), w);
      check_events(c, e);
      break;
    }
    case 4:
    case 5: {  // /, and / by a signed power of two
      const std::int32_t bb =
          op % 24 == 4
              ? b
              : static_cast<std::int32_t>((b & 1 ? -1 : 1) * (std::int64_t{1} << ((b >> 1) & 30)));
      const Case c{"a / b", F, a, bb};
      std::int32_t w;
      if (bb == 0) {
        ++e.dbz;
        w = a > 0 ? INT32_MAX : (a < 0 ? INT32_MIN : 0);
      } else {
        w = saturate(div_nearest_away(i128{a} * kOne, bb), e);
      }
      expect_raw(c, (q<F>(a) / q<F>(bb)).raw(), w);
      check_events(c, e);
      break;
    }
    case 6: {  // unary minus and plus
      const Case c{"-a, +a", F, a, 0};
      const std::int32_t w = saturate(-i128{a}, e);
      expect_raw(c, (-q<F>(a)).raw(), w);
      expect_raw(c, (+q<F>(a)).raw(), a);
      check_events(c, e);
      break;
    }
    case 7: {  // comparisons: the order of the raw integers, no event
      const Case c{"comparisons", F, a, b};
      const Q<F> x = q<F>(a), y = q<F>(b);
      if ((x == y) != (a == b) || (x != y) != (a != b) || (x < y) != (a < b) ||
          (x <= y) != (a <= b) || (x > y) != (a > b) || (x >= y) != (a >= b))
        fail(c, "comparison", 0, 0);
      expect_raw(c, min(x, y).raw(), a < b ? a : b);
      expect_raw(c, max(x, y).raw(), a < b ? b : a);
      check_events(c, e);
      break;
    }
    case 8: {  // compound assignment == the binary operator, counters included
      const Case c{"compound assignment", F, a, b};
      Q<F> x = q<F>(a);
      x += q<F>(b);
      x -= q<F>(a);
      x *= q<F>(b);
      x /= q<F>(a);
      const nldo::fixed::ArithmeticCounters after = nldo::fixed::counters();
      preset(base);
      const Q<F> y = (((q<F>(a) + q<F>(b)) - q<F>(a)) * q<F>(b)) / q<F>(a);
      expect_raw(c, x.raw(), y.raw());
      const nldo::fixed::ArithmeticCounters& k = nldo::fixed::counters();
      if (k.saturations != after.saturations || k.divisions_by_zero != after.divisions_by_zero ||
          k.domain_errors != after.domain_errors)
        fail(c, "compound counters", 0, 0);
      break;
    }
    case 9: {  // double -> Q from arbitrary bits (NaN, Inf, subnormal, huge, tiny)
      double v;
      std::memcpy(&v, bytes8, sizeof v);
      const Case c{"Q(double bits)", F, a, b};
      const std::int32_t w = from_real_ref<F>(static_cast<long double>(v), e);
      expect_raw(c, Q<F>(v).raw(), w);
      check_events(c, e);
      preset(base);
      expect_raw(c, Eigen::internal::cast<double, Q<F>>(v).raw(), w);
      check_events(c, e);
      break;
    }
    case 10: {  // double -> Q at and next to a tie: (a + 1/2) / 2^F, then one ulp either side
      const Case c{"Q(tie)", F, a, b};
      const double tie = std::ldexp(static_cast<double>(a) + 0.5, -F);
      const double v = (b & 3) == 0
                           ? tie
                           : ((b & 3) == 1 ? std::nextafter(tie, 1e300)
                                           : ((b & 3) == 2 ? std::nextafter(tie, -1e300) : -tie));
      const std::int32_t w = from_real_ref<F>(static_cast<long double>(v), e);
      expect_raw(c, Q<F>(v).raw(), w);
      check_events(c, e);
      break;
    }
    case 11: {  // float -> Q from arbitrary bits
      float v;
      std::memcpy(&v, bytes8, sizeof v);
      const Case c{"Q(float bits)", F, a, b};
      const std::int32_t w = from_real_ref<F>(static_cast<long double>(v), e);
      expect_raw(c, Q<F>(v).raw(), w);
      check_events(c, e);
      preset(base);
      expect_raw(c, Eigen::internal::cast<float, Q<F>>(v).raw(), w);
      check_events(c, e);
      break;
    }
    case 12: {  // integers -> Q: int64, int32, uint64, uint32, int8, uint16 (saturating)
      std::int64_t i64;
      std::memcpy(&i64, bytes8, sizeof i64);
      const Case c{"Q(integer)", F, i64, b};
      const unsigned kind = static_cast<unsigned>(b) % 6;
      std::int32_t got, w;
      switch (kind) {
        case 0:
          w = saturate(i128{i64} * kOne, e);
          got = Q<F>(i64).raw();
          break;
        case 1:
          w = saturate(i128{a} * kOne, e);
          got = Q<F>(a).raw();
          break;
        case 2:
          w = saturate(i128{static_cast<std::uint64_t>(i64)} * kOne, e);
          got = Q<F>(static_cast<std::uint64_t>(i64)).raw();
          break;
        case 3:
          w = saturate(i128{static_cast<std::uint32_t>(a)} * kOne, e);
          got = Q<F>(static_cast<std::uint32_t>(a)).raw();
          break;
        case 4:
          w = saturate(i128{static_cast<std::int8_t>(a)} * kOne, e);
          got = Q<F>(static_cast<std::int8_t>(a)).raw();
          break;
        default:
          w = saturate(i128{static_cast<std::uint16_t>(a)} * kOne, e);
          got = Q<F>(static_cast<std::uint16_t>(a)).raw();
          break;
      }
      expect_raw(c, got, w);
      check_events(c, e);
      if (kind == 1) {
        preset(base);
        expect_raw(c, Eigen::internal::cast<int, Q<F>>(a).raw(), w);
        check_events(c, e);
      }
      break;
    }
    case 13: {  // Q -> double (exact), Q -> float (one IEEE rounding), Q -> int (toward zero)
      const Case c{"Q -> double, float, int", F, a, 0};
      const double d = static_cast<double>(q<F>(a));
      if (static_cast<long double>(d) != std::ldexp(static_cast<long double>(a), -F))
        fail(c, "to double", static_cast<long double>(d),
             std::ldexp(static_cast<long double>(a), -F));
      // int -> float rounds once to nearest even; the power-of-two scale is then exact.
      const float want_f = static_cast<float>(a) * std::ldexp(1.0f, -F);
      const float got_f = static_cast<float>(q<F>(a));
      if (std::memcmp(&want_f, &got_f, sizeof got_f) != 0)
        fail(c, "to float", static_cast<long double>(got_f), static_cast<long double>(want_f));
      const int got_i = Eigen::internal::cast<Q<F>, int>(q<F>(a));
      if (got_i != static_cast<int>(i128{a} / kOne))
        fail(c, "to int", got_i, static_cast<long double>(i128{a} / kOne));
      if (Eigen::internal::cast<Q<F>, double>(q<F>(a)) != d) fail(c, "Eigen cast to double", 0, 0);
      check_events(c, e);
      break;
    }
    case 14: {  // sqrt: correctly rounded; negative -> 0 and a domain error
      const Case c{"sqrt", F, a, 0};
      const Q<F> r = sqrt(q<F>(a));
      if (a < 0) {
        ++e.dom;
        expect_raw(c, r.raw(), 0);
      } else {
        const i128 n4 = 4 * (i128{a} << F);
        const i128 r2 = 2 * i128{r.raw()};
        if (r.raw() < 0 || (r2 > 0 && (r2 - 1) * (r2 - 1) > n4) || n4 > (r2 + 1) * (r2 + 1))
          fail(c, "not correctly rounded", r.raw(),
               std::sqrt(std::ldexp(static_cast<long double>(a), F)));
      }
      check_events(c, e);
      break;
    }
    case 15:
    case 16:
    case 17: {  // sin, cos (<= 0.5 + 2.3e-5 LSB), sincos bit-identical to both; no event
      const Case c{"sin, cos, sincos", F, a, 0};
      const long double x = std::ldexp(static_cast<long double>(a), -F);
      constexpr long double kBound = 0.5L + 2.3e-5L + kRefSlackLsb;
      const Q<F> s = sin(q<F>(a)), co = cos(q<F>(a));
      expect_within(c, "sin", s.raw(), std::ldexp(std::sin(x), F), kBound);
      expect_within(c, "cos", co.raw(), std::ldexp(std::cos(x), F), kBound);
      const nldo::fixed::SinCos<F> sc = sincos(q<F>(a));
      expect_raw(c, sc.sin.raw(), s.raw());
      expect_raw(c, sc.cos.raw(), co.raw());
      check_events(c, e);
      break;
    }
    case 18:
    case 19: {  // atan2(y = a, x = b): <= 0.5 + 1/16 LSB (+ 1e-6); saturates only at F = 30
      const Case c{"atan2(a, b)", F, a, b};
      const Q<F> r = atan2(q<F>(a), q<F>(b));
      constexpr long double kBound = 0.5L + 1.0L / 16 + 1e-6L + kRefSlackLsb;
      if (a == 0 && b == 0) {
        expect_raw(c, r.raw(), 0);
        check_events(c, e);
        break;
      }
      const long double exact =
          std::ldexp(std::atan2(static_cast<long double>(a), static_cast<long double>(b)), F);
      const long double limit =
          exact > 0 ? static_cast<long double>(INT32_MAX) : static_cast<long double>(INT32_MIN);
      if (std::fabs(exact) > std::fabs(limit) + kBound) {  // certainly out of range
        ++e.sat;
        expect_raw(c, r.raw(), exact > 0 ? INT32_MAX : INT32_MIN);
        check_events(c, e);
      } else if (std::fabs(exact) >=
                 std::fabs(limit) - kBound) {  // at the edge: either, consistently
        const std::int32_t edge = exact > 0 ? INT32_MAX : INT32_MIN;
        const bool saturated =
            base != UINT32_MAX ? nldo::fixed::counters().saturations != base : r.raw() == edge;
        if (saturated) {
          expect_raw(c, r.raw(), edge);
          ++e.sat;
        } else {
          expect_within(c, "atan2 at the range edge", r.raw(), exact, kBound);
        }
        check_events(c, e);
      } else {
        expect_within(c, "atan2", r.raw(), exact, kBound);
        check_events(c, e);
      }
      break;
    }
    case 20: {  // abs (abs(lowest) saturates), floor (exact), ceil (saturates above the range)
      const Case c{"abs, floor, ceil", F, a, 0};
      Events ea{base};
      const std::int32_t wa = saturate(abs128(a), ea);
      expect_raw(c, abs(q<F>(a)).raw(), wa);
      check_events(c, ea);
      preset(base);
      Events ef{base};
      expect_raw(c, floor(q<F>(a)).raw(), saturate(floor_div_pow2(a, F) * kOne, ef));
      check_events(c, ef);
      preset(base);
      Events ec{base};
      expect_raw(c, ceil(q<F>(a)).raw(), saturate(-floor_div_pow2(-i128{a}, F) * kOne, ec));
      check_events(c, ec);
      preset(base);
      Events e2{base};
      expect_raw(c, abs2(q<F>(a)).raw(), saturate(div_nearest_away(i128{a} * a, kOne), e2));
      check_events(c, e2);
      break;
    }
    case 21: {
      const Case c{"q_cast to Q<1>, Q<16>", F, a, 0};
      check_q_cast<1, F>(c, a, base);
      check_q_cast<16, F>(c, a, base);
      break;
    }
    case 22: {
      const Case c{"q_cast to Q<20>, Q<30>", F, a, 0};
      check_q_cast<20, F>(c, a, base);
      check_q_cast<30, F>(c, a, base);
      break;
    }
    default: {  // ArithmeticEvents<Q>::count(): the three counters summed, stopping at UINT32_MAX
      const Case c{"ArithmeticEvents::count", F, a, b};
      const std::uint32_t s = static_cast<std::uint32_t>(a), d = static_cast<std::uint32_t>(b);
      nldo::fixed::detail::g_arithmetic_counters = nldo::fixed::ArithmeticCounters{s, d, base};
      const std::uint64_t sum = std::uint64_t{s} + d + base;
      const std::uint32_t want = sum > UINT32_MAX ? UINT32_MAX : static_cast<std::uint32_t>(sum);
      if (nldo::ArithmeticEvents<Q<F>>::count() != want)
        fail(c, "count", nldo::ArithmeticEvents<Q<F>>::count(), want);
      break;
    }
  }
}

// ---- Q inside Eigen's reductions ----

// The reference's element operations: Q's documented rules on raws, in __int128.
template <int F>
std::int32_t ref_add(std::int32_t x, std::int32_t y, Events& e) {
  return saturate(i128{x} + y, e);
}
template <int F>
std::int32_t ref_mul(std::int32_t x, std::int32_t y, Events& e) {
  return saturate(div_nearest_away(i128{x} * y, i128{1} << F), e);
}
template <int F>
std::int32_t ref_min(std::int32_t x, std::int32_t y, Events&) {
  return x < y ? x : y;
}
template <int F>
std::int32_t ref_max(std::int32_t x, std::int32_t y, Events&) {
  return x < y ? y : x;
}
using RefOp = std::int32_t (*)(std::int32_t, std::int32_t, Events&);

// Eigen's two orders for a reduction without packets: an unrolled one combines the reduction
// of the first floor(n/2) coefficients with that of the rest, recursively; a loop runs left
// to right.
std::int32_t ref_reduce(const std::int32_t* v, int n, bool tree, RefOp op, Events& e) {
  if (!tree) {
    std::int32_t r = v[0];
    for (int i = 1; i < n; ++i) r = op(r, v[i], e);
    return r;
  }
  if (n == 1) return v[0];
  const int half = n / 2;
  const std::int32_t lhs = ref_reduce(v, half, true, op, e);
  const std::int32_t rhs = ref_reduce(v + half, n - half, true, op, e);
  return op(lhs, rhs, e);
}

// Exact floor(sqrt(v)) for 0 <= v < 2^126.
i128 isqrt128(i128 v) {
  i128 r = static_cast<i128>(std::sqrt(static_cast<long double>(v)));
  while (r > 0 && r * r > v) --r;
  while ((r + 1) * (r + 1) <= v) ++r;
  return r;
}
// sqrt of a non-negative raw, correctly rounded: round(sqrt(x 2^F)) = floor((isqrt(4 x 2^F) + 1) / 2)
// (sqrt(4 x 2^F) is never an odd integer plus a half, so there is no tie).
template <int F>
std::int32_t ref_sqrt(std::int32_t x) {
  return static_cast<std::int32_t>((isqrt128(4 * (i128{x} << F)) + 1) / 2);
}

// Does Eigen unroll (CompleteUnrolling) the reduction `Func` of the expression `Xpr`?
template <typename Func, typename Xpr>
constexpr bool eigen_unrolls() {
  return Eigen::internal::redux_traits<Func, Eigen::internal::redux_evaluator<Xpr>>::Unrolling ==
         Eigen::CompleteUnrolling;
}

template <int F, typename Vec>
void expect_vector(const Case& c, const Vec& got, const std::int32_t* want, int n) {
  for (int i = 0; i < n; ++i) expect_raw(c, got(i).raw(), want[i]);
}

// The vector reductions on x (and y) of n coefficients (Vec: fixed or dynamic size).
template <int F, typename Vec>
void check_vector_reductions(unsigned kind, const Vec& x, const Vec& y, const std::int32_t* xs,
                             const std::int32_t* ys, int n, std::int32_t a, std::int32_t b,
                             std::uint32_t base) {
  using QF = Q<F>;
  using Sum = Eigen::internal::scalar_sum_op<QF, QF>;
  using Prod = Eigen::internal::scalar_product_op<QF, QF>;
  Events e{base};
  std::int32_t t[16];
  preset(base);
  switch (kind % 7) {
    case 0: {
      const Case c{"Eigen sum", F, a, b};
      const std::int32_t want = ref_reduce(xs, n, eigen_unrolls<Sum, Vec>(), ref_add<F>, e);
      expect_raw(c, x.sum().raw(), want);
      check_events(c, e);
      break;
    }
    case 1: {  // dot: each product rounded, then summed (conj is the identity for a real type)
      const Case c{"Eigen dot", F, a, b};
      for (int i = 0; i < n; ++i) t[i] = ref_mul<F>(xs[i], ys[i], e);
      const bool tree = eigen_unrolls<Sum, decltype(x.cwiseProduct(y))>();
      const std::int32_t want = ref_reduce(t, n, tree, ref_add<F>, e);
      expect_raw(c, x.dot(y).raw(), want);
      check_events(c, e);
      break;
    }
    case 2:
    case 3: {  // squaredNorm: x_i * x_i rounded, summed; norm: its correctly rounded sqrt
      const bool norm = kind % 7 == 3;
      const Case c{norm ? "Eigen norm" : "Eigen squaredNorm", F, a, b};
      for (int i = 0; i < n; ++i) t[i] = ref_mul<F>(xs[i], xs[i], e);
      const bool tree = eigen_unrolls<Sum, decltype(x.cwiseAbs2())>();
      const std::int32_t s = ref_reduce(t, n, tree, ref_add<F>, e);
      if (s < 0) fail(c, "negative reference squared norm", s, 0);  // a sum of squares
      expect_raw(c, norm ? x.norm().raw() : x.squaredNorm().raw(), norm ? ref_sqrt<F>(s) : s);
      check_events(c, e);
      break;
    }
    case 4: {  // mean: the sum divided by Q(n) (which itself saturates when n >= 2^(31-F))
      const Case c{"Eigen mean", F, a, b};
      const std::int32_t s = ref_reduce(xs, n, eigen_unrolls<Sum, Vec>(), ref_add<F>, e);
      const std::int32_t d = saturate(i128{n} << F, e);
      const std::int32_t want = saturate(div_nearest_away(i128{s} * (i128{1} << F), d), e);
      expect_raw(c, x.mean().raw(), want);
      check_events(c, e);
      break;
    }
    case 5: {
      const Case c{"Eigen prod", F, a, b};
      const std::int32_t want = ref_reduce(xs, n, eigen_unrolls<Prod, Vec>(), ref_mul<F>, e);
      expect_raw(c, x.prod().raw(), want);
      check_events(c, e);
      break;
    }
    default: {  // minCoeff / maxCoeff: the order of the raws, no event
      const Case c{"Eigen minCoeff, maxCoeff", F, a, b};
      expect_raw(c, x.minCoeff().raw(), ref_reduce(xs, n, false, ref_min<F>, e));
      expect_raw(c, x.maxCoeff().raw(), ref_reduce(xs, n, false, ref_max<F>, e));
      check_events(c, e);
      break;
    }
  }
}

template <int F, int N>
void run_fixed_reduction(unsigned kind, const std::int32_t* v, std::int32_t a, std::int32_t b,
                         std::uint32_t base) {
  using Vec = Eigen::Matrix<Q<F>, N, 1>;
  Vec x, y;
  for (int i = 0; i < N; ++i) {
    x(i) = q<F>(v[i]);
    y(i) = q<F>(v[N + i]);
  }
  check_vector_reductions<F>(kind, x, y, v, v + N, N, a, b, base);
}

template <int F>
void run_dynamic_reduction(unsigned kind, int n, const std::int32_t* v, std::int32_t a,
                           std::int32_t b, std::uint32_t base) {
  // A dynamic size with a fixed capacity: no heap (EIGEN_NO_MALLOC), and Eigen's loop.
  using Vec = Eigen::Matrix<Q<F>, Eigen::Dynamic, 1, Eigen::ColMajor, 16, 1>;
  Vec x(n), y(n);
  for (int i = 0; i < n; ++i) {
    x(i) = q<F>(v[i]);
    y(i) = q<F>(v[n + i]);
  }
  check_vector_reductions<F>(kind, x, y, v, v + n, n, a, b, base);
}

// M v and v^T M, N x N (the sizes of the control step: Eigen takes its coefficient-based
// product below 8, each entry the sum of the row's (column's) rounded products).
template <int F, int N>
void run_matrix_product(bool transposed, const std::int32_t* m, const std::int32_t* v,
                        std::int32_t a, std::int32_t b, std::uint32_t base) {
  using QF = Q<F>;
  using Mat = Eigen::Matrix<QF, N, N>;
  using Vec = Eigen::Matrix<QF, N, 1>;
  Mat mq;
  Vec vq;
  for (int i = 0; i < N; ++i) {
    vq(i) = q<F>(v[i]);
    for (int k = 0; k < N; ++k) mq(i, k) = q<F>(m[i * N + k]);
  }
  Events e{base};
  std::int32_t want[N], t[N];
  const bool tree =
      eigen_unrolls<Eigen::internal::scalar_sum_op<QF, QF>,
                    decltype(mq.row(0).transpose().cwiseProduct(vq.col(0)))>();
  for (int i = 0; i < N; ++i) {
    for (int k = 0; k < N; ++k)
      t[k] = ref_mul<F>(transposed ? v[k] : m[i * N + k], transposed ? m[k * N + i] : v[k], e);
    want[i] = ref_reduce(t, N, tree, ref_add<F>, e);
  }
  preset(base);
  if (transposed) {
    const Case c{"Eigen v^T M", F, a, b};
    const Eigen::Matrix<QF, 1, N> r = vq.transpose() * mq;
    for (int i = 0; i < N; ++i) expect_raw(c, r(i).raw(), want[i]);
    check_events(c, e);
  } else {
    const Case c{"Eigen M v", F, a, b};
    const Vec r = mq * vq;
    expect_vector<F>(c, r, want, N);
    check_events(c, e);
  }
}

// A reduction record: kind = op - 240 (0-6 fixed size, 7 M v, 8 v^T M, 9-15 dynamic size of
// kinds 0-6); the size from a; the operands from `payload`, shifted right by b & 31. Returns
// the payload bytes used.
template <int F>
std::size_t run_reduction(unsigned kind, std::int32_t a, std::int32_t b,
                          const std::uint8_t* payload, std::size_t available,
                          std::uint32_t base) {
  constexpr int kFixedSizes[] = {1, 2, 3, 4, 5, 6, 7, 16};
  constexpr int kMatrixSizes[] = {2, 3, 4, 6};
  const unsigned sel = static_cast<unsigned>(a);
  int n;        // the vector size
  int count;    // raws read
  if (kind == 7 || kind == 8) {
    n = kMatrixSizes[sel & 3];
    count = n * n + n;
  } else {
    n = kind < 7 ? kFixedSizes[sel & 7] : static_cast<int>(sel & 15) + 1;
    count = 2 * n;
  }
  std::int32_t v[6 * 6 + 6] = {};
  static_assert(sizeof v / sizeof v[0] >= 2 * 16, "room for two vectors of 16");
  const int shift = static_cast<int>(static_cast<unsigned>(b) & 31);
  const std::size_t bytes = std::min<std::size_t>(available, 4 * static_cast<std::size_t>(count));
  for (int i = 0; i < count; ++i) {
    std::uint8_t raw[4] = {};
    for (std::size_t k = 0; k < 4 && 4 * static_cast<std::size_t>(i) + k < bytes; ++k)
      raw[k] = payload[4 * static_cast<std::size_t>(i) + k];
    std::int32_t r;
    std::memcpy(&r, raw, 4);
    v[i] = r >> shift;  // arithmetic shift (C++20 semantics; GCC and clang define it)
  }
  if (kind == 7 || kind == 8) {
    const bool transposed = kind == 8;
    switch (n) {
      case 2: run_matrix_product<F, 2>(transposed, v, v + 4, a, b, base); break;
      case 3: run_matrix_product<F, 3>(transposed, v, v + 9, a, b, base); break;
      case 4: run_matrix_product<F, 4>(transposed, v, v + 16, a, b, base); break;
      default: run_matrix_product<F, 6>(transposed, v, v + 36, a, b, base); break;
    }
  } else if (kind < 7) {
    switch (n) {
      case 1: run_fixed_reduction<F, 1>(kind, v, a, b, base); break;
      case 2: run_fixed_reduction<F, 2>(kind, v, a, b, base); break;
      case 3: run_fixed_reduction<F, 3>(kind, v, a, b, base); break;
      case 4: run_fixed_reduction<F, 4>(kind, v, a, b, base); break;
      case 5: run_fixed_reduction<F, 5>(kind, v, a, b, base); break;
      case 6: run_fixed_reduction<F, 6>(kind, v, a, b, base); break;
      case 7: run_fixed_reduction<F, 7>(kind, v, a, b, base); break;
      default: run_fixed_reduction<F, 16>(kind, v, a, b, base); break;
    }
  } else {
    run_dynamic_reduction<F>(kind - 9, n, v, a, b, base);
  }
  return bytes;
}

void report() {
  std::fprintf(stderr, "fuzz_q_differential: operations per F:");
  for (int i = 0; i < kFormatCount; ++i)
    std::fprintf(stderr, " Q<%d> %llu", kFormats[i], static_cast<unsigned long long>(g_ops[i]));
  std::fprintf(stderr, "\nfuzz_q_differential: Eigen reductions per F:");
  for (int i = 0; i < kFormatCount; ++i)
    std::fprintf(stderr, " Q<%d> %llu", kFormats[i],
                 static_cast<unsigned long long>(g_reductions[i]));
  std::fprintf(stderr, "\n");
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  std::atexit(report);
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  constexpr std::size_t kRecord = 10;
  for (std::size_t off = 0; off + kRecord <= size; off += kRecord) {
    const std::uint8_t* r = data + off;
    const std::uint8_t op = r[0];
    const int fi = (r[1] & 0x0F) % kFormatCount;
    const unsigned p = r[1] >> 4;  // counter preset: mostly 0, sometimes at the top
    const std::uint32_t base =
        p == 15 ? UINT32_MAX : (p == 14 ? UINT32_MAX - 1 : (p == 13 ? UINT32_MAX - 2 : 0));
    std::int32_t a, b;
    std::memcpy(&a, r + 2, 4);
    std::memcpy(&b, r + 6, 4);
    if (op >= 240) {  // a reduction, its operands after the record
      const unsigned kind = op - 240u;
      const std::uint8_t* payload = r + kRecord;
      const std::size_t available = size - off - kRecord;
      std::size_t used;
      switch (kFormats[fi]) {
        case 1: used = run_reduction<1>(kind, a, b, payload, available, base); break;
        case 8: used = run_reduction<8>(kind, a, b, payload, available, base); break;
        case 12: used = run_reduction<12>(kind, a, b, payload, available, base); break;
        case 16: used = run_reduction<16>(kind, a, b, payload, available, base); break;
        case 20: used = run_reduction<20>(kind, a, b, payload, available, base); break;
        case 24: used = run_reduction<24>(kind, a, b, payload, available, base); break;
        case 29: used = run_reduction<29>(kind, a, b, payload, available, base); break;
        default: used = run_reduction<30>(kind, a, b, payload, available, base); break;
      }
      off += used;
      ++g_ops[fi];
      ++g_reductions[fi];
      continue;
    }
    switch (kFormats[fi]) {
      case 1: run<1>(op, a, b, r + 2, base); break;
      case 8: run<8>(op, a, b, r + 2, base); break;
      case 12: run<12>(op, a, b, r + 2, base); break;
      case 16: run<16>(op, a, b, r + 2, base); break;
      case 20: run<20>(op, a, b, r + 2, base); break;
      case 24: run<24>(op, a, b, r + 2, base); break;
      case 29: run<29>(op, a, b, r + 2, base); break;
      default: run<30>(op, a, b, r + 2, base); break;
    }
    ++g_ops[fi];
  }
  nldo::fixed::reset_counters();
  return 0;
}
