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
//    just below and at UINT32_MAX, where they must stop instead of wrapping.
// Input: 10-byte records [op][format | counter preset][a: 4 bytes][b: 4 bytes], as many as
// the input holds. A mismatch prints the operation and operands and traps.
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
std::uint64_t g_ops[kFormatCount] = {};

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

void report() {
  std::fprintf(stderr, "fuzz_q_differential: operations per F:");
  for (int i = 0; i < kFormatCount; ++i)
    std::fprintf(stderr, " Q<%d> %llu", kFormats[i], static_cast<unsigned long long>(g_ops[i]));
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
