// The class nldo::fixed::Q<FracBits>: a saturating fixed-point scalar for the freestanding core.
// Part of nldo/fixed/q.hpp, which users include: it brings the math functions and the Eigen
// integration with the type, so Q cannot meet Eigen without its traits.
//
// Value = raw / 2^FracBits, raw an int32_t; FracBits in 1..30 (Q16.16 is Q<16>, Q2.29 is Q<29>).
// Range [-2^(31-F), 2^(31-F) - 2^-F], resolution 1 LSB = 2^-F.
//
// Chosen behaviour (like CNL / fpm, but saturating and counted):
//  - Conversions are explicit in both directions. double/float -> Q rounds to nearest, ties
//    away from zero; out of range saturates; NaN -> 0 (a domain error); +-Inf saturates.
//    Q -> double is exact; Q -> float rounds once (IEEE round to nearest even).
//  - Products and quotients are computed exactly in int64 and rounded to nearest, ties away
//    from zero. The rule is symmetric, so (-a)*b == -(a*b) and (-a)/b == -(a/b) whenever the
//    result does not saturate (round-half-up would bias every negative product by +0.5 LSB).
//  - Every result outside the int32 range saturates to INT32_MIN / INT32_MAX and increments
//    counters().saturations: +, -, *, /, unary minus (-INT32_MIN), conversions, q_cast.
//  - x / 0 returns INT32_MAX for x > 0, INT32_MIN for x < 0, 0 for 0/0, and increments
//    counters().divisions_by_zero.
//  - Shifts only ever apply to non-negative values; negative values are handled by explicit
//    magnitude/sign arithmetic in int64, so nothing is implementation-defined or UB.
//
// The counters are one C++17 inline global. The control loop using Q is single-threaded;
// the counters are plain (non-atomic) integers, so Q arithmetic must not run concurrently in
// an interrupt and in the main loop. Each counter saturates at UINT32_MAX instead of wrapping.
//
// Freestanding: no heap, exceptions, RTTI, iostream or OS calls; every function is noexcept.
#pragma once

#include <cstdint>
#include <type_traits>

#include "nldo/core/scalar.hpp"

#ifndef NLDO_Q_INLINE
#define NLDO_Q_INLINE
#endif

namespace nldo::fixed {

// Events recorded by Q arithmetic since the last reset_counters().
struct ArithmeticCounters {
  std::uint32_t saturations;        // a result (or conversion) clipped to INT32_MIN/INT32_MAX
  std::uint32_t divisions_by_zero;  // x / 0
  std::uint32_t domain_errors;      // NaN converted, sqrt of a negative value
};

namespace detail {

// The one global instance (constant-initialised to zero, lives in .bss).
inline ArithmeticCounters g_arithmetic_counters{0U, 0U, 0U};

inline void saturating_increment(std::uint32_t& counter) noexcept {
  if (counter != UINT32_MAX) {
    ++counter;
  }
}

// Not constexpr on purpose: reaching one of these during constant evaluation (an overflowing
// constexpr expression) is a compile error instead of a silently clipped constant.
inline void note_saturation() noexcept { saturating_increment(g_arithmetic_counters.saturations); }
inline void note_division_by_zero() noexcept {
  saturating_increment(g_arithmetic_counters.divisions_by_zero);
}
inline void note_domain_error() noexcept {
  saturating_increment(g_arithmetic_counters.domain_errors);
}

constexpr std::int64_t kInt32Max = INT32_MAX;
constexpr std::int64_t kInt32Min = INT32_MIN;

// Round v / 2^shift to nearest, ties away from zero. shift in 1..62, |v| + 2^(shift-1) < 2^63.
// Works on the magnitude so only non-negative values are shifted.
NLDO_Q_INLINE constexpr std::int64_t round_shift_right(std::int64_t v, int shift) noexcept {
  const std::int64_t half = std::int64_t{1} << (shift - 1);
  return v >= 0 ? (v + half) >> shift : -((-v + half) >> shift);
}

}  // namespace detail

inline const ArithmeticCounters& counters() noexcept { return detail::g_arithmetic_counters; }

inline void reset_counters() noexcept {
  detail::g_arithmetic_counters = ArithmeticCounters{0U, 0U, 0U};
}

template <int FracBits>
class Q {
  static_assert(FracBits >= 1 && FracBits <= 30, "Q<FracBits>: FracBits must be in 1..30");

 public:
  static constexpr int kFracBits = FracBits;
  static constexpr std::int64_t kOneRaw = std::int64_t{1} << FracBits;  // raw value of 1.0

  // Zero.
  constexpr Q() noexcept = default;

  // Round to nearest (ties away from zero) and saturate; NaN -> 0 (domain error counted),
  // +-Inf -> highest/lowest (saturation counted).
  explicit constexpr Q(double value) noexcept : raw_(from_double_raw(value)) {}
  explicit constexpr Q(float value) noexcept : raw_(from_double_raw(static_cast<double>(value))) {}

  // Any integer type (Eigen writes Scalar(0), Scalar(1), Scalar(index)); saturates.
  template <class Int, std::enable_if_t<std::is_integral_v<Int>, int> = 0>
  explicit constexpr Q(Int value) noexcept : raw_(from_integer_raw(value)) {}

  static constexpr Q from_raw(std::int32_t raw) noexcept {
    Q q;
    q.raw_ = raw;
    return q;
  }
  constexpr std::int32_t raw() const noexcept { return raw_; }

  static constexpr Q highest() noexcept { return from_raw(INT32_MAX); }
  static constexpr Q lowest() noexcept { return from_raw(INT32_MIN); }
  static constexpr Q epsilon() noexcept { return from_raw(1); }  // 1 LSB = 2^-FracBits

  // Exact (a 31-bit integer times a power of two).
  explicit constexpr operator double() const noexcept {
    return static_cast<double>(raw_) / static_cast<double>(kOneRaw);
  }
  // One rounding (the double is exact).
  explicit constexpr operator float() const noexcept {
    return static_cast<float>(static_cast<double>(*this));
  }

  // Clip an exact int64 result to the int32 range, counting a saturation if it was outside.
  NLDO_Q_INLINE static constexpr Q saturate(std::int64_t wide) noexcept {
    // One unsigned compare for both bounds: in range iff wide - INT32_MIN fits 32 bits.
    if (static_cast<std::uint64_t>(wide) - static_cast<std::uint64_t>(detail::kInt32Min) > std::uint64_t{UINT32_MAX})
      return saturate_slow(wide);
    return from_raw(static_cast<std::int32_t>(wide));
  }
  // Out of line and cold: the inlined fast path above stays a compare and a branch.
  __attribute__((noinline, cold)) static constexpr Q saturate_slow(std::int64_t wide) noexcept {
    detail::note_saturation();
    return wide > 0 ? highest() : lowest();
  }

  // --- arithmetic (exact in int64, then rounded as documented above, then saturated) ---
  // Sums and differences in 32 bits: the exact result is out of the int32 range iff the
  // 32-bit operation overflows (one flag test on a Cortex-M); the cold path forms it in int64.
  NLDO_Q_INLINE friend constexpr Q operator+(Q a, Q b) noexcept {
    std::int32_t sum = 0;
    if (__builtin_add_overflow(a.raw_, b.raw_, &sum))
      return saturate_slow(std::int64_t{a.raw_} + std::int64_t{b.raw_});
    return from_raw(sum);
  }
  NLDO_Q_INLINE friend constexpr Q operator-(Q a, Q b) noexcept {
    std::int32_t difference = 0;
    if (__builtin_sub_overflow(a.raw_, b.raw_, &difference))
      return saturate_slow(std::int64_t{a.raw_} - std::int64_t{b.raw_});
    return from_raw(difference);
  }
  NLDO_Q_INLINE constexpr Q operator-() const noexcept {
    if (raw_ == INT32_MIN) return saturate_slow(-std::int64_t{raw_});
    return from_raw(-raw_);
  }
  constexpr Q operator+() const noexcept { return *this; }

  // |a*b| <= 2^62 fits int64; one 32x32->64 multiply (SMULL on Cortex-M), no division.
  // Rounded as round_shift_right does (to nearest, ties away from zero), without a branch on
  // the sign: floor((p + 2^(F-1) - [p < 0]) / 2^F) is that rounding for either sign of p, and
  // in 32-bit words the bias enters the low word and its carry the high word. The rounded value
  // fits int32 iff the biased product lies in [-2^(31+F), 2^(31+F)), one compare of the high
  // word; outside, saturate_slow gets the product (the rounded value's sign) and counts it.
  NLDO_Q_INLINE friend constexpr Q operator*(Q a, Q b) noexcept {
    const std::int64_t product = std::int64_t{a.raw_} * std::int64_t{b.raw_};
    const std::uint64_t wrapped = static_cast<std::uint64_t>(product);
    const std::uint32_t lo = static_cast<std::uint32_t>(wrapped);
    const std::uint32_t hi = static_cast<std::uint32_t>(wrapped >> 32);
    const std::uint32_t bias = (std::uint32_t{1} << (FracBits - 1)) - (hi >> 31);
    const std::uint32_t biased_lo = lo + bias;
    const std::uint32_t biased_hi = hi + (biased_lo < bias ? 1U : 0U);
    if (static_cast<std::uint32_t>(biased_hi + (std::uint32_t{1} << (FracBits - 1))) >=
        (std::uint32_t{1} << FracBits))
      return saturate_slow(product);
    // In range: bits F..F+31 of the biased product are the result's two's complement bits.
    const std::uint32_t bits = (biased_lo >> FracBits) | (biased_hi << (32 - FracBits));
    return from_raw(static_cast<std::int32_t>(
        bits >= (std::uint32_t{1} << 31) ? static_cast<std::int64_t>(bits) - (std::int64_t{1} << 32)
                                         : static_cast<std::int64_t>(bits)));
  }

  // Uses one 64-bit unsigned division (a library call on Cortex-M).
  friend constexpr Q operator/(Q a, Q b) noexcept {
    if (b.raw_ == 0) {
      detail::note_division_by_zero();
      return a.raw_ > 0 ? highest() : (a.raw_ < 0 ? lowest() : Q{});
    }
    // numerator = a * 2^F exactly (|.| <= 2^61); quotient rounded half away from zero on
    // magnitudes: floor((2n + d) / 2d) = round(n / d).
    const std::int64_t numerator = std::int64_t{a.raw_} * kOneRaw;
    const std::uint64_t n_mag = static_cast<std::uint64_t>(numerator < 0 ? -numerator : numerator);
    const std::int64_t denominator = b.raw_;
    const std::uint64_t d_mag =
        static_cast<std::uint64_t>(denominator < 0 ? -denominator : denominator);
    const std::int64_t q_mag =
        static_cast<std::int64_t>((2U * n_mag + d_mag) / (2U * d_mag));  // <= 2^61
    const bool negative = (a.raw_ < 0) != (b.raw_ < 0);
    return saturate(negative ? -q_mag : q_mag);
  }

  NLDO_Q_INLINE constexpr Q& operator+=(Q other) noexcept { return *this = *this + other; }
  NLDO_Q_INLINE constexpr Q& operator-=(Q other) noexcept { return *this = *this - other; }
  NLDO_Q_INLINE constexpr Q& operator*=(Q other) noexcept { return *this = *this * other; }
  constexpr Q& operator/=(Q other) noexcept { return *this = *this / other; }

  friend constexpr bool operator==(Q a, Q b) noexcept { return a.raw_ == b.raw_; }
  friend constexpr bool operator!=(Q a, Q b) noexcept { return a.raw_ != b.raw_; }
  friend constexpr bool operator<(Q a, Q b) noexcept { return a.raw_ < b.raw_; }
  friend constexpr bool operator<=(Q a, Q b) noexcept { return a.raw_ <= b.raw_; }
  friend constexpr bool operator>(Q a, Q b) noexcept { return a.raw_ > b.raw_; }
  friend constexpr bool operator>=(Q a, Q b) noexcept { return a.raw_ >= b.raw_; }

 private:
  static constexpr std::int32_t from_double_raw(double value) noexcept {
    if (value != value) {  // NaN (std::isnan is not constexpr in C++17)
      detail::note_domain_error();
      return 0;
    }
    // Exact (a power-of-two scale) unless it overflows to Inf, which the tests below saturate.
    const double scaled = value * static_cast<double>(kOneRaw);
    // Ties round away from zero: INT32_MAX + 0.5 would round to 2^31, INT32_MIN - 0.5 to
    // -2^31 - 1; both are exactly representable doubles.
    if (scaled >= 2147483647.5) {
      detail::note_saturation();
      return INT32_MAX;
    }
    if (scaled <= -2147483648.5) {
      detail::note_saturation();
      return INT32_MIN;
    }
    // |scaled| < 2^31 + 1: the truncation fits int64 and scaled - truncated is exact.
    const std::int64_t truncated = static_cast<std::int64_t>(scaled);  // toward zero
    const double fraction = scaled - static_cast<double>(truncated);   // in (-1, 1)
    std::int64_t rounded = truncated;
    if (fraction >= 0.5) {
      rounded += 1;
    } else if (fraction <= -0.5) {
      rounded -= 1;
    }
    return static_cast<std::int32_t>(rounded);  // in range by the two tests above
  }

  template <class Int>
  static constexpr std::int32_t from_integer_raw(Int value) noexcept {
    // Largest / smallest integer whose value fits: floor(INT32_MAX / 2^F), -2^(31-F).
    constexpr std::int64_t kMaxInt = detail::kInt32Max / kOneRaw;
    constexpr std::int64_t kMinInt = -(std::int64_t{1} << (31 - FracBits));
    if constexpr (std::is_signed_v<Int>) {
      const std::int64_t v = static_cast<std::int64_t>(value);
      if (v > kMaxInt) {
        detail::note_saturation();
        return INT32_MAX;
      }
      if (v < kMinInt) {
        detail::note_saturation();
        return INT32_MIN;
      }
      return static_cast<std::int32_t>(v * kOneRaw);
    } else {
      const std::uint64_t v = static_cast<std::uint64_t>(value);
      if (v > static_cast<std::uint64_t>(kMaxInt)) {
        detail::note_saturation();
        return INT32_MAX;
      }
      return static_cast<std::int32_t>(static_cast<std::int64_t>(v) * kOneRaw);
    }
  }

  std::int32_t raw_ = 0;
};

// Format conversion: rounds to nearest (ties away from zero) when dropping fraction bits,
// saturates (counted) when the value does not fit the new integer range.
template <int ToFracBits, int FromFracBits>
constexpr Q<ToFracBits> q_cast(Q<FromFracBits> value) noexcept {
  if constexpr (ToFracBits >= FromFracBits) {
    const std::int64_t scale = std::int64_t{1} << (ToFracBits - FromFracBits);
    return Q<ToFracBits>::saturate(std::int64_t{value.raw()} * scale);  // |.| <= 2^60
  } else {
    // Never overflows: rounding INT32_MAX up by one still leaves it below 2^31 after the shift.
    return Q<ToFracBits>::saturate(
        detail::round_shift_right(std::int64_t{value.raw()}, FromFracBits - ToFracBits));
  }
}

template <class T>
struct is_q : std::false_type {};
template <int FracBits>
struct is_q<Q<FracBits>> : std::true_type {};
template <class T>
inline constexpr bool is_q_v = is_q<T>::value;

}  // namespace nldo::fixed

namespace nldo {

// All three counters, summed with saturation at UINT32_MAX: a step compares count() before
// and after to detect any saturation, division by zero or domain error.
template <int FracBits>
struct ArithmeticEvents<fixed::Q<FracBits>> {
  static std::uint32_t count() noexcept {
    const fixed::ArithmeticCounters& c = fixed::counters();
    const std::uint64_t sum = std::uint64_t{c.saturations} + std::uint64_t{c.divisions_by_zero} +
                              std::uint64_t{c.domain_errors};
    return sum > UINT32_MAX ? UINT32_MAX : static_cast<std::uint32_t>(sum);
  }
};

}  // namespace nldo
