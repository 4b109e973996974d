// Part of nldo/fixed/q.hpp (include that one). Math functions for nldo::fixed::Q, found by ADL (`using std::sin; sin(x)` in generic code,
// EIGEN_USING_STD(abs) + unqualified calls inside Eigen).
//
// Pure integer arithmetic: the raw results are bit-identical on every architecture. No
// division in sin/cos/sqrt/atan2 (Cortex-M3 has no 64-bit divide); only 32x32->64 multiplies.
//
// Error bounds (|result - exact| in LSB = 2^-F, for every F in 1..30 and every int32 input;
// tests/fixed/test_q_math.cpp checks them over strided full-range and dense sweeps):
//  - sqrt      : correctly rounded, <= 0.5 LSB. Negative input -> 0, domain error counted.
//  - sin, cos  : <= 0.5 + 2.3e-5 LSB. Q62 kernel error < 2.1e-14 rad (Taylor truncation after
//                x^13 / x^14; the floors add < 2^-58 rad), i.e. < 2.3e-5 LSB even at F = 30,
//                then one rounding (0.5 LSB). Measured max: 0.500000 (Q16), 0.500003 (Q29),
//                0.500000 (Q30) LSB. The argument is reduced exactly for the whole int32 range:
//                |x| times a 64-bit fractional 1/(2*pi); its error is < 2*pi * 2^-33 LSB, even at
//                |x| = 2^30 rad (F = 1). Cost: two 32x64 multiplies for the reduction, then 9
//                64x64->high multiplies (4 UMULL each on a Cortex-M3; sincos: 17), no table.
//  - atan2     : <= 0.5 + 1/16 LSB (+ < 1e-6); measured max 0.562 LSB (Q16, Q29, Q30).
//                Result in [-pi, pi]; atan2(0, 0) = 0 (no event),
//                atan2(+0, x < 0) = +pi as in C. For F = 30, |angle| >= 2 does not fit and
//                saturates (counted). CORDIC, F + 5 iterations of int64 add/shift.
//  - abs       : exact; abs(lowest()) saturates (counted). floor/ceil exact; ceil saturates when
//                the next integer does not fit (counted).
#pragma once

#include <cstdint>

#include "nldo/fixed/q_type.hpp"

namespace nldo::fixed {

namespace detail {

constexpr std::uint64_t kLow32 = 0xFFFFFFFFULL;
constexpr std::uint64_t kOneQ62 = std::uint64_t{1} << 62;  // 1.0 in the Q62 kernels

// pi * 2^61 = (pi/2) * 2^62, rounded to nearest (derived with 300-bit Machin arithmetic;
// tests compare it with M_PIl).
constexpr std::uint64_t kPiQ61 = 7244019458077122842ULL;
// floor(2^64 / (2*pi)): one turn per radian as a 64-bit binary fraction.
constexpr std::uint64_t kInvTwoPiQ64 = 2935890503282001226ULL;

// floor(a * b / 2^62) from four 32x32->64 products; requires a * b < 2^126.
constexpr std::uint64_t mul_shift62(std::uint64_t a, std::uint64_t b) noexcept {
  const std::uint64_t a0 = a & kLow32, a1 = a >> 32;
  const std::uint64_t b0 = b & kLow32, b1 = b >> 32;
  const std::uint64_t p00 = a0 * b0, p01 = a0 * b1, p10 = a1 * b0, p11 = a1 * b1;
  const std::uint64_t mid = (p00 >> 32) + (p01 & kLow32) + (p10 & kLow32);  // < 3 * 2^32
  const std::uint64_t low = (mid << 32) | (p00 & kLow32);
  const std::uint64_t high = p11 + (p01 >> 32) + (p10 >> 32) + (mid >> 32);
  return (high << 2) | (low >> 62);
}

// round(2^62 / k!) at compile time only (used in constexpr tables).
constexpr std::uint64_t inverse_factorial_q62(int k) noexcept {
  std::uint64_t factorial = 1;
  for (int i = 2; i <= k; ++i) factorial *= static_cast<std::uint64_t>(i);
  return (kOneQ62 + factorial / 2) / factorial;
}

struct TaylorQ62 {
  std::uint64_t c[15];  // c[k] = 1/k! in Q62
};
constexpr TaylorQ62 make_taylor_q62() noexcept {
  TaylorQ62 t{};
  for (int k = 0; k < 15; ++k) t.c[k] = inverse_factorial_q62(k);
  return t;
}
inline constexpr TaylorQ62 kTaylorQ62 = make_taylor_q62();

// Fraction of a turn of the angle raw / 2^F rad, as a 64-bit fraction (2^64 = one turn).
// |raw| * kInvTwoPiQ64 is a 95-bit product; its bits F..F+63 are the fraction mod 1.
template <int F>
constexpr std::uint64_t angle_to_turns(std::int32_t raw) noexcept {
  const std::int64_t wide = raw;
  const std::uint64_t magnitude = static_cast<std::uint64_t>(wide < 0 ? -wide : wide);  // <= 2^31
  const std::uint64_t high = magnitude * (kInvTwoPiQ64 >> 32);     // weight 2^32
  const std::uint64_t low = magnitude * (kInvTwoPiQ64 & kLow32);   // weight 1
  const std::uint64_t bits0_63 = low + (high << 32);
  const std::uint64_t carry = bits0_63 < low ? 1U : 0U;
  const std::uint64_t bits64_95 = (high >> 32) + carry;
  const std::uint64_t turns = (bits64_95 << (64 - F)) | (bits0_63 >> F);
  return raw < 0 ? std::uint64_t{0} - turns : turns;  // unsigned negation: mod 2^64
}

// angle = quadrant * pi/2 + (negative ? -theta : theta), theta in [0, pi/4] as Q62 rad.
struct ReducedAngle {
  unsigned quadrant;
  bool negative;
  std::uint64_t theta_q62;
};
// The same split with theta still in turns: theta = magnitude * 2*pi / 2^64 rad, magnitude <= 2^61.
struct ReducedTurns {
  unsigned quadrant;
  bool negative;
  std::uint64_t magnitude;
};
constexpr ReducedTurns split_turns(std::uint64_t turns) noexcept {
  constexpr std::uint64_t kEighthTurn = std::uint64_t{1} << 61;
  const std::uint64_t shifted = turns + kEighthTurn;  // wraps mod one turn
  const std::uint64_t offset = shifted & (kOneQ62 - 1U);  // [0, 1/4 turn)
  const bool negative = offset < kEighthTurn;
  // |offset - 1/8 turn| <= 2^61
  const std::uint64_t magnitude = negative ? kEighthTurn - offset : offset - kEighthTurn;
  return ReducedTurns{static_cast<unsigned>(shifted >> 62), negative, magnitude};
}
constexpr ReducedAngle reduce_turns(std::uint64_t turns) noexcept {
  const ReducedTurns r = split_turns(turns);
  // theta = magnitude * 2*pi / 2^64 rad, so theta * 2^62 = magnitude * (pi/2).
  return ReducedAngle{r.quadrant, r.negative, mul_shift62(r.magnitude, kPiQ61)};
}

// Taylor series on [0, pi/4] in Q62 (unsigned Horner: every bracket stays positive because
// z < 0.62 and c[k] / c[k+2] >= 6). Truncation error: sin < (pi/4)^15/15! = 2.0e-14,
// cos < (pi/4)^16/16! = 1.0e-15; each floor in mul_shift62 adds < 2^-62.
constexpr std::uint64_t sin_kernel_q62(std::uint64_t theta) noexcept {
  const std::uint64_t z = mul_shift62(theta, theta);
  const std::uint64_t* c = kTaylorQ62.c;
  std::uint64_t s = c[13];
  for (int k = 11; k >= 3; k -= 2) s = c[k] - mul_shift62(z, s);
  s = kOneQ62 - mul_shift62(z, s);
  return mul_shift62(theta, s);
}
constexpr std::uint64_t cos_kernel_q62(std::uint64_t theta) noexcept {
  const std::uint64_t z = mul_shift62(theta, theta);
  const std::uint64_t* c = kTaylorQ62.c;
  std::uint64_t s = c[14];
  for (int k = 12; k >= 2; k -= 2) s = c[k] - mul_shift62(z, s);
  return kOneQ62 - mul_shift62(z, s);
}

// Round a Q62 magnitude <= 1.0 to Q<F>, ties away from zero, then apply the sign.
template <int F>
constexpr Q<F> q62_to_q(std::uint64_t magnitude, bool negative) noexcept {
  constexpr int kShift = 62 - F;
  const std::int64_t rounded =
      static_cast<std::int64_t>((magnitude + (std::uint64_t{1} << (kShift - 1))) >> kShift);
  return Q<F>::from_raw(static_cast<std::int32_t>(negative ? -rounded : rounded));  // |.| <= 2^F
}

// atan(2^-i) in Q61, rounded to nearest (300-bit series). For i >= 21 the cubic term is below
// half a unit, so the rounded value is exactly 2^(61-i).
constexpr std::int64_t kAtanPow2Q61[21] = {
    1811004864519280711LL, 1069098597953152948LL, 564882337777596249LL, 286743094836456889LL,
    143927976672616092LL,  72034151524184357LL,   36025865417378411LL,  18014032019027246LL,
    9007153442175927LL,    4503593900760542LL,    2251799097857775LL,   1125899817364151LL,
    562949942236502LL,     281474975312555LL,     140737488180565LL,    70368744155819LL,
    35184372086101LL,      17592186044075LL,      8796093022165LL,      4398046511099LL,
    2199023255551LL};
constexpr std::int64_t atan_pow2_q61(int i) noexcept {
  return i < 21 ? kAtanPow2Q61[i] : (std::int64_t{1} << (61 - i));
}

// floor(v / 2^shift) without shifting a negative value.
constexpr std::int64_t floor_shift_right(std::int64_t v, int shift) noexcept {
  return v >= 0 ? v >> shift : -1 - ((-1 - v) >> shift);
}

}  // namespace detail

template <int F>
constexpr Q<F> abs(Q<F> x) noexcept {
  return x.raw() < 0 ? -x : x;  // -lowest() saturates (counted)
}

template <int F>
constexpr Q<F> abs2(Q<F> x) noexcept {
  return x * x;
}

template <int F>
constexpr Q<F> min(Q<F> a, Q<F> b) noexcept {
  return b < a ? b : a;
}

template <int F>
constexpr Q<F> max(Q<F> a, Q<F> b) noexcept {
  return a < b ? b : a;
}

// A Q value is always finite (Eigen and the core may ask).
template <int F>
constexpr bool isfinite(Q<F>) noexcept {
  return true;
}
template <int F>
constexpr bool isnan(Q<F>) noexcept {
  return false;
}
template <int F>
constexpr bool isinf(Q<F>) noexcept {
  return false;
}

// Largest integer <= x (exact, never overflows: lowest() is an integer).
template <int F>
constexpr Q<F> floor(Q<F> x) noexcept {
  const std::int64_t r = x.raw();
  const std::int64_t one = Q<F>::kOneRaw;
  const std::int64_t whole = r >= 0 ? r >> F : -((-r + one - 1) >> F);
  return Q<F>::saturate(whole * one);
}

// Smallest integer >= x; saturates (counted) above the largest representable integer.
template <int F>
constexpr Q<F> ceil(Q<F> x) noexcept {
  const std::int64_t r = x.raw();
  const std::int64_t one = Q<F>::kOneRaw;
  const std::int64_t whole = r >= 0 ? (r + one - 1) >> F : -((-r) >> F);
  return Q<F>::saturate(whole * one);
}

// Correctly rounded square root (<= 0.5 LSB): round(sqrt(raw * 2^F)) by the bitwise integer
// square root (no division). Negative input -> 0 and a domain error.
template <int F>
constexpr Q<F> sqrt(Q<F> x) noexcept {
  if (x.raw() < 0) {
    detail::note_domain_error();
    return Q<F>{};
  }
  const std::uint64_t n = static_cast<std::uint64_t>(x.raw()) << F;  // < 2^61
  std::uint64_t root = 0;
  std::uint64_t remainder = n;
  std::uint64_t bit = std::uint64_t{1} << 62;
  while (bit > remainder) bit >>= 2;
  while (bit != 0) {
    if (remainder >= root + bit) {
      remainder -= root + bit;
      root = (root >> 1) + bit;
    } else {
      root >>= 1;
    }
    bit >>= 2;
  }
  // root = floor(sqrt(n)), remainder = n - root^2. sqrt(n) >= root + 1/2 <=> n >= root^2 + root + 1
  // (n is an integer; a tie is impossible).
  if (remainder > root) ++root;
  return Q<F>::from_raw(static_cast<std::int32_t>(root));  // < 2^30.5
}

template <int F>
constexpr Q<F> sin(Q<F> x) noexcept {
  const detail::ReducedAngle a = detail::reduce_turns(detail::angle_to_turns<F>(x.raw()));
  const bool odd = (a.quadrant & 1U) != 0;
  const std::uint64_t magnitude =
      odd ? detail::cos_kernel_q62(a.theta_q62) : detail::sin_kernel_q62(a.theta_q62);
  // sin(k pi/2 + t) = sin t, cos t, -sin t, -cos t for k = 0..3.
  const bool negative = odd ? (a.quadrant == 3) : ((a.quadrant == 2) != a.negative);
  return detail::q62_to_q<F>(magnitude, negative);
}

template <int F>
constexpr Q<F> cos(Q<F> x) noexcept {
  const detail::ReducedAngle a = detail::reduce_turns(detail::angle_to_turns<F>(x.raw()));
  const bool odd = (a.quadrant & 1U) != 0;
  const std::uint64_t magnitude =
      odd ? detail::sin_kernel_q62(a.theta_q62) : detail::cos_kernel_q62(a.theta_q62);
  // cos(k pi/2 + t) = cos t, -sin t, -cos t, sin t for k = 0..3.
  const bool negative = odd ? ((a.quadrant == 1) != a.negative) : (a.quadrant == 2);
  return detail::q62_to_q<F>(magnitude, negative);
}

template <int F>
struct SinCos {
  Q<F> sin;
  Q<F> cos;
};

// Both from one range reduction; bit-identical to sin(x) and cos(x).
template <int F>
constexpr SinCos<F> sincos(Q<F> x) noexcept {
  const detail::ReducedAngle a = detail::reduce_turns(detail::angle_to_turns<F>(x.raw()));
  const std::uint64_t s = detail::sin_kernel_q62(a.theta_q62);
  const std::uint64_t c = detail::cos_kernel_q62(a.theta_q62);
  const bool odd = (a.quadrant & 1U) != 0;
  const bool sin_negative = odd ? (a.quadrant == 3) : ((a.quadrant == 2) != a.negative);
  const bool cos_negative = odd ? ((a.quadrant == 1) != a.negative) : (a.quadrant == 2);
  return SinCos<F>{detail::q62_to_q<F>(odd ? c : s, sin_negative),
                   detail::q62_to_q<F>(odd ? s : c, cos_negative)};
}

namespace detail {

// The short kernels of sincos_fast: Q32 (2^32 = 1.0), one 32x32->64 multiply per product.
constexpr std::uint32_t mulhi32(std::uint32_t a, std::uint32_t b) noexcept {
  return static_cast<std::uint32_t>((std::uint64_t{a} * b) >> 32);
}
constexpr std::uint32_t inverse_factorial_q32(int k) noexcept {
  std::uint64_t factorial = 1;
  for (int i = 2; i <= k; ++i) factorial *= static_cast<std::uint64_t>(i);
  return static_cast<std::uint32_t>(((std::uint64_t{1} << 32) + factorial / 2) / factorial);
}
// (pi/2) * 2^31 rounded to nearest, from pi * 2^61.
constexpr std::uint32_t kHalfPiQ31 = static_cast<std::uint32_t>((kPiQ61 + (1ULL << 30)) >> 31);

// |error| of sincos_q32 against the exact sin and cos of theta = magnitude * 2*pi / 2^64, in
// units of 2^-32. Derivation (each floor < 1 unit, each coefficient within 0.5, z < 0.62):
// theta in Q32 is within 3.1 (m30's truncation pi/2, the constant 0.5, the floor 1), so
// z = theta^2 within 5.9; the Horner brackets c - z * p accumulate 1.5 + 0.62 e_p (+ the z error
// times p): the sine's bracket P = 1/6 - ... within 3.5 (truncation after x^11: 0.06), the
// cosine's 1/2 - ... within 3.7 (+ 0.8 truncation after x^10); then z * P within 4.2 and
// theta * (z * P) within 4.6, so sin within 3.1 + 4.6 = 7.7, and 1 - z * (1/2 - ...) within
// 1 + 5.9 / 2 + 0.62 * 4.5 = 6.8. tests/fixed/test_q_math.cpp measures it against long double.
constexpr std::uint32_t kSinCosQ32ErrorBound = 8;
// The Q62 kernels of sincos are within 2.1e-14 rad (< 1e-4 units of 2^-32) of the same exact
// values; a Q32 magnitude farther than kSinCosQ32ErrorBound + 1 from a rounding tie of Q<F>
// therefore rounds as the Q62 one does.
constexpr std::uint32_t kSinCosQ32TieMargin = kSinCosQ32ErrorBound + 1;

struct SinCosQ32 {
  std::uint64_t sin, cos;  // magnitudes, 2^32 = 1.0 (cos 0 = 2^32 exactly)
};
constexpr SinCosQ32 sincos_q32(std::uint64_t magnitude) noexcept {
  const std::uint32_t m30 = static_cast<std::uint32_t>(magnitude >> 30);  // <= 2^31
  const std::uint32_t t =
      static_cast<std::uint32_t>((std::uint64_t{m30} * kHalfPiQ31) >> 31);  // theta, < 0.79
  const std::uint32_t z = mulhi32(t, t);
  constexpr std::uint32_t c3 = inverse_factorial_q32(3), c5 = inverse_factorial_q32(5),
                          c7 = inverse_factorial_q32(7), c9 = inverse_factorial_q32(9),
                          c11 = inverse_factorial_q32(11);
  constexpr std::uint32_t c2 = inverse_factorial_q32(2), c4 = inverse_factorial_q32(4),
                          c6 = inverse_factorial_q32(6), c8 = inverse_factorial_q32(8),
                          c10 = inverse_factorial_q32(10);
  // Unsigned Horner as in the Q62 kernels: every bracket stays positive.
  const std::uint32_t ps = c3 - mulhi32(z, c5 - mulhi32(z, c7 - mulhi32(z, c9 - mulhi32(z, c11))));
  const std::uint32_t pc = c2 - mulhi32(z, c4 - mulhi32(z, c6 - mulhi32(z, c8 - mulhi32(z, c10))));
  return SinCosQ32{std::uint64_t{t} - mulhi32(t, mulhi32(z, ps)),
                   (std::uint64_t{1} << 32) - mulhi32(z, pc)};
}

// A Q32 magnitude within kSinCosQ32TieMargin of a tie of rounding to Q<F>.
template <int F>
constexpr bool near_rounding_tie(std::uint64_t magnitude_q32) noexcept {
  constexpr std::uint32_t kMask = (std::uint32_t{1} << (32 - F)) - 1U;
  constexpr std::uint32_t kHalf = std::uint32_t{1} << (31 - F);
  const std::uint32_t rem = static_cast<std::uint32_t>(magnitude_q32) & kMask;
  return rem + kSinCosQ32TieMargin - kHalf <= 2U * kSinCosQ32TieMargin;
}
template <int F>
constexpr Q<F> q32_to_q(std::uint64_t magnitude, bool negative) noexcept {
  const std::int32_t rounded = static_cast<std::int32_t>(
      (magnitude + (std::uint64_t{1} << (31 - F))) >> (32 - F));  // <= 2^F
  return Q<F>::from_raw(negative ? -rounded : rounded);
}

}  // namespace detail

// Bit-identical to sincos(x), cheaper for F <= 24: the short Q32 kernels above (11 32-bit
// multiplies for the pair, after the same exact reduction) give both magnitudes within 2^-29;
// when either lies within that (plus the Q62 kernels' error) of a rounding tie of Q<F>, which
// happens for about 2 * 9 / 2^(32-F) of the inputs (0.4 % each at F = 20), the result is
// sincos(x) itself. Otherwise both round as the Q62 values do.
template <int F>
constexpr SinCos<F> sincos_fast(Q<F> x) noexcept {
  if constexpr (F > 24) {
    return sincos(x);
  } else {
    const detail::ReducedTurns a = detail::split_turns(detail::angle_to_turns<F>(x.raw()));
    const detail::SinCosQ32 k = detail::sincos_q32(a.magnitude);
    if (detail::near_rounding_tie<F>(k.sin) || detail::near_rounding_tie<F>(k.cos))
      return sincos(x);
    const bool odd = (a.quadrant & 1U) != 0;
    const bool sin_negative = odd ? (a.quadrant == 3) : ((a.quadrant == 2) != a.negative);
    const bool cos_negative = odd ? ((a.quadrant == 1) != a.negative) : (a.quadrant == 2);
    return SinCos<F>{detail::q32_to_q<F>(odd ? k.cos : k.sin, sin_negative),
                     detail::q32_to_q<F>(odd ? k.sin : k.cos, cos_negative)};
  }
}

// Angle of (x, y) in [-pi, pi] rad. CORDIC vectoring in int64: the point is scaled by a power
// of two (exact; atan2 is scale invariant) so the larger coordinate is in [2^57, 2^58); after
// N = F + 5 iterations the residual angle is <= atan(2^-(N-1)) < 2^-(F+4) rad = 1/16 LSB.
template <int F>
constexpr Q<F> atan2(Q<F> y, Q<F> x) noexcept {
  std::int64_t xs = x.raw();
  std::int64_t ys = y.raw();
  if (xs == 0 && ys == 0) return Q<F>{};
  std::int64_t angle_q61 = 0;
  if (xs < 0) {  // rotate by pi into the right half plane
    angle_q61 = ys >= 0 ? static_cast<std::int64_t>(detail::kPiQ61)
                        : -static_cast<std::int64_t>(detail::kPiQ61);
    xs = -xs;
    ys = -ys;
  }
  std::int64_t largest = xs > (ys < 0 ? -ys : ys) ? xs : (ys < 0 ? -ys : ys);  // in [1, 2^31]
  for (int step = 32; step > 0; step /= 2) {
    if (largest < (std::int64_t{1} << (58 - step))) {
      const std::int64_t scale = std::int64_t{1} << step;
      largest *= scale;
      xs *= scale;
      ys *= scale;
    }
  }
  // |x|, |y| stay below 1.65 * sqrt(2) * 2^58 < 2^60.
  for (int i = 0; i < F + 5; ++i) {
    const std::int64_t dx = detail::floor_shift_right(ys, i);
    const std::int64_t dy = detail::floor_shift_right(xs, i);
    if (ys >= 0) {
      xs += dx;
      ys -= dy;
      angle_q61 += detail::atan_pow2_q61(i);
    } else {
      xs -= dx;
      ys += dy;
      angle_q61 -= detail::atan_pow2_q61(i);
    }
  }
  // |angle_q61| <= pi * 2^61 + 2^40 < 2^63 - 2^60: the rounding cannot overflow.
  return Q<F>::saturate(detail::round_shift_right(angle_q61, 61 - F));
}

}  // namespace nldo::fixed
