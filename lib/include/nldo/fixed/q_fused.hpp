// Part of nldo/fixed/q.hpp (include that one). Fused sums of products for Q, found by ADL from
// the generic forms in nldo/core/fused.hpp: a*b + c*d, a*b - c*d, a*b + c*d + e*f, s + a*b + c*d,
// s + a*b - c*d, s - a*b + c*d, s + (a*b - c*d).
//
// Rounding: the sum is formed exactly in int64 (each product of two raws is exact, |.| <= 2^62;
// an addend s enters as s.raw * 2^F), then rounded ONCE to nearest, ties away from zero (the
// rule of Q's product), then saturated and counted like every Q result. So the result is the
// exact sum of the products rounded once: within 1/2 LSB, where the same expression written
// with Q's operators rounds each product (up to 1/2 LSB per product) and checks each partial
// sum. The partial sums are not Q values and never saturate; only the result does.
//
// Cost (Cortex-M3): one SMULL/SMLAL per product, then one round and one range check; the
// products are summed modulo 2^64 (unsigned, so defined). That sum is exact whenever the
// rounded result fits int32: at most three products (or two and an addend) are summed, so
// |exact sum| <= 3 * 2^62, and a wrapped sum would have a magnitude >= 2^62, which rounds to
// a magnitude of at least 2^(62-F) - 1 >= 2^32 - 1 and fails the range check. Out of range, a cold out-of-line path
// recomputes the sum's sign with overflow checks and saturates (counted).
#pragma once

#include <cstdint>

#include "nldo/fixed/q_type.hpp"

namespace nldo::fixed {

namespace detail {

// Saturation of a fused sum: the sign of p0 + p1 + p2 (each |p| <= 2^62), exactly.
template <int F>
__attribute__((noinline, cold)) Q<F> saturate_fused_slow(std::int64_t p0, std::int64_t p1,
                                                         std::int64_t p2) noexcept {
  std::int64_t s01 = 0, s = 0;
  bool positive;
  if (__builtin_add_overflow(p0, p1, &s01)) {
    positive = p0 > 0;  // |p0 + p1| > 2^63 > |p2|: the sign of the sum is that of p0
  } else if (__builtin_add_overflow(s01, p2, &s)) {
    positive = p2 > 0;
  } else {
    positive = s > 0;
  }
  return Q<F>::saturate_slow(positive ? INT64_MAX : INT64_MIN);
}

// Round the exact sum of up to three terms (given modulo 2^64 as `wrapped`) to Q<F>, once, to
// nearest with ties away from zero, in unsigned arithmetic (two's complement words, nothing
// shifted is signed): floor((w + 2^(F-1) - [w < 0]) / 2^F) is round(w / 2^F) with ties away
// from zero for either sign of w. The result fits int32 iff that biased sum lies in
// [-2^(31+F), 2^(31+F)). Out of range the caller forms the terms again in its cold branch and
// saturates: the hot path keeps no product live apart from the sum and stores nothing for the
// slow path.
struct FusedRound {
  bool in_range;
  std::int32_t raw;
};
template <int F>
NLDO_Q_INLINE constexpr FusedRound round_fused(std::uint64_t wrapped) noexcept {
  // In 32-bit words (what a Cortex-M computes with): the bias enters the low word, the carry
  // the high word, and 2^(31+F) is 2^(F-1) in the high word.
  const std::uint32_t lo = static_cast<std::uint32_t>(wrapped);
  const std::uint32_t hi = static_cast<std::uint32_t>(wrapped >> 32);
  const std::uint32_t bias = (std::uint32_t{1} << (F - 1)) - (hi >> 31);
  const std::uint32_t biased_lo = lo + bias;
  const std::uint32_t biased_hi = hi + (biased_lo < bias ? 1U : 0U);
  // In range: bits F..F+31 of the biased sum are the result's two's complement bits.
  const std::uint32_t bits = (biased_lo >> F) | (biased_hi << (32 - F));
  const std::int64_t value = bits >= (std::uint32_t{1} << 31)
                                 ? static_cast<std::int64_t>(bits) - (std::int64_t{1} << 32)
                                 : static_cast<std::int64_t>(bits);
  return FusedRound{static_cast<std::uint32_t>(biased_hi + (std::uint32_t{1} << (F - 1))) <
                        (std::uint32_t{1} << F),
                    static_cast<std::int32_t>(value)};
}

template <int F>
NLDO_Q_INLINE constexpr std::int64_t product(Q<F> a, Q<F> b) noexcept {
  return std::int64_t{a.raw()} * std::int64_t{b.raw()};
}
template <int F>
NLDO_Q_INLINE constexpr std::int64_t widened(Q<F> s) noexcept {
  return std::int64_t{s.raw()} * Q<F>::kOneRaw;  // |.| <= 2^61
}
NLDO_Q_INLINE constexpr std::uint64_t wrap(std::int64_t v) noexcept {
  return static_cast<std::uint64_t>(v);
}

}  // namespace detail

template <int F>
NLDO_Q_INLINE constexpr Q<F> mul_add(Q<F> a, Q<F> b, Q<F> c, Q<F> d) noexcept {
  using namespace detail;
  const FusedRound r = round_fused<F>(wrap(product(a, b)) + wrap(product(c, d)));
  if (__builtin_expect(!r.in_range, 0)) return saturate_fused_slow<F>(product(a, b), product(c, d), 0);
  return Q<F>::from_raw(r.raw);
}
template <int F>
NLDO_Q_INLINE constexpr Q<F> mul_sub(Q<F> a, Q<F> b, Q<F> c, Q<F> d) noexcept {
  using namespace detail;
  const FusedRound r = round_fused<F>(wrap(product(a, b)) - wrap(product(c, d)));
  if (__builtin_expect(!r.in_range, 0)) return saturate_fused_slow<F>(product(a, b), -product(c, d), 0);
  return Q<F>::from_raw(r.raw);
}
template <int F>
NLDO_Q_INLINE constexpr Q<F> mul_add3(Q<F> a, Q<F> b, Q<F> c, Q<F> d, Q<F> e, Q<F> f) noexcept {
  using namespace detail;
  const FusedRound r = round_fused<F>(wrap(product(a, b)) + wrap(product(c, d)) + wrap(product(e, f)));
  if (__builtin_expect(!r.in_range, 0)) return saturate_fused_slow<F>(product(a, b), product(c, d), product(e, f));
  return Q<F>::from_raw(r.raw);
}
template <int F>
NLDO_Q_INLINE constexpr Q<F> add_mul_add(Q<F> s, Q<F> a, Q<F> b, Q<F> c, Q<F> d) noexcept {
  using namespace detail;
  const FusedRound r = round_fused<F>(wrap(widened(s)) + wrap(product(a, b)) + wrap(product(c, d)));
  if (__builtin_expect(!r.in_range, 0)) return saturate_fused_slow<F>(widened(s), product(a, b), product(c, d));
  return Q<F>::from_raw(r.raw);
}
template <int F>
NLDO_Q_INLINE constexpr Q<F> add_mul_sub(Q<F> s, Q<F> a, Q<F> b, Q<F> c, Q<F> d) noexcept {
  using namespace detail;
  const FusedRound r = round_fused<F>(wrap(widened(s)) + wrap(product(a, b)) - wrap(product(c, d)));
  if (__builtin_expect(!r.in_range, 0)) return saturate_fused_slow<F>(widened(s), product(a, b), -product(c, d));
  return Q<F>::from_raw(r.raw);
}
template <int F>
NLDO_Q_INLINE constexpr Q<F> sub_mul_add(Q<F> s, Q<F> a, Q<F> b, Q<F> c, Q<F> d) noexcept {
  using namespace detail;
  const FusedRound r = round_fused<F>(wrap(widened(s)) - wrap(product(a, b)) + wrap(product(c, d)));
  if (__builtin_expect(!r.in_range, 0)) return saturate_fused_slow<F>(widened(s), -product(a, b), product(c, d));
  return Q<F>::from_raw(r.raw);
}

template <int F>
NLDO_Q_INLINE constexpr Q<F> plus_mul_sub(Q<F> s, Q<F> a, Q<F> b, Q<F> c, Q<F> d) noexcept {
  return add_mul_sub(s, a, b, c, d);  // the same exact sum, rounded once
}

}  // namespace nldo::fixed
