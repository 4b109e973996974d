// Eigen integration for nldo::fixed::Q, part of nldo/fixed/q.hpp (include that one). It must be
// seen before any Eigen dense code is instantiated with Q: without these specialisations Eigen
// still compiles and is silently wrong (IsSigned false makes numext::abs the identity, so pivoting picks the wrong
// row; epsilon()/highest()/numeric_limits::min() are 0).
//
// Provided:
//  - std::numeric_limits<Q<F>>: min() = epsilon() = 1 LSB (LDLT::solve uses min() as the
//    tolerance below which a pivot counts as zero), lowest() = INT32_MIN raw, max() = INT32_MAX.
//  - Eigen::NumTraits<Q<F>>: signed, not integer, not complex; Real = NonInteger = Q<F>.
//  - Eigen::internal::cast_impl so .cast<>() works for Q <-> double, float, int and between Q
//    formats (same rounding and saturation as the explicit conversions / q_cast; Q -> int
//    truncates toward zero like static_cast<int>(double)).
//  - abs, sqrt, min, max, isfinite, ... come from nldo/fixed/q_math.hpp by ADL.
//
// Do not use isApprox / isMuchSmallerThan with Q: the relative tolerance times a Q value
// underflows to 0 at Q16.16 resolution. Compare raw values with integer tolerances.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <limits>

#include "nldo/fixed/q_math.hpp"
#include "nldo/fixed/q_type.hpp"

namespace std {

template <int F>
class numeric_limits<nldo::fixed::Q<F>> {
  using Q = nldo::fixed::Q<F>;

 public:
  static constexpr bool is_specialized = true;
  static constexpr bool is_signed = true;
  static constexpr bool is_integer = false;
  static constexpr bool is_exact = true;  // every value is a dyadic rational
  static constexpr bool has_infinity = false;
  static constexpr bool has_quiet_NaN = false;
  static constexpr bool has_signaling_NaN = false;
  static constexpr float_denorm_style has_denorm = denorm_absent;
  static constexpr bool has_denorm_loss = false;
  static constexpr float_round_style round_style = round_to_nearest;  // ties away from zero
  static constexpr bool is_iec559 = false;
  static constexpr bool is_bounded = true;
  static constexpr bool is_modulo = false;  // saturates
  static constexpr int digits = 31;         // significant bits of the int32 storage
  static constexpr int digits10 = 9;        // as int32_t
  static constexpr int max_digits10 = 0;
  static constexpr int radix = 2;
  static constexpr int min_exponent = 0;
  static constexpr int min_exponent10 = 0;
  static constexpr int max_exponent = 0;
  static constexpr int max_exponent10 = 0;
  static constexpr bool traps = false;
  static constexpr bool tinyness_before = false;

  static constexpr Q min() noexcept { return Q::from_raw(1); }  // smallest positive: 1 LSB
  static constexpr Q lowest() noexcept { return Q::lowest(); }
  static constexpr Q max() noexcept { return Q::highest(); }
  static constexpr Q epsilon() noexcept { return Q::from_raw(1); }
  static constexpr Q round_error() noexcept {  // 0.5 (LSB)
    return Q::from_raw(std::int32_t{1} << (F - 1));
  }
  static constexpr Q infinity() noexcept { return Q{}; }
  static constexpr Q quiet_NaN() noexcept { return Q{}; }
  static constexpr Q signaling_NaN() noexcept { return Q{}; }
  static constexpr Q denorm_min() noexcept { return Q::from_raw(1); }
};

}  // namespace std

namespace Eigen {

template <int F>
struct NumTraits<nldo::fixed::Q<F>> : GenericNumTraits<nldo::fixed::Q<F>> {
  using Real = nldo::fixed::Q<F>;
  using NonInteger = nldo::fixed::Q<F>;
  using Nested = nldo::fixed::Q<F>;
  using Literal = nldo::fixed::Q<F>;

  enum {
    IsComplex = 0,
    IsInteger = 0,
    IsSigned = 1,
    RequireInitialization = 1,  // the default constructor sets 0
    ReadCost = 1,
    AddCost = 2,  // add + saturation test
    MulCost = 4   // 32x32->64 multiply, rounding, saturation test
  };

  static constexpr Real epsilon() noexcept { return Real::epsilon(); }
  // sqrt(epsilon) = 2^-(F/2), rounded up to a whole LSB count; only for Eigen's own
  // isApprox-style defaults, which should not be used with Q.
  static constexpr Real dummy_precision() noexcept {
    return Real::from_raw(std::int32_t{1} << ((F + 1) / 2));
  }
  static constexpr Real highest() noexcept { return Real::highest(); }
  static constexpr Real lowest() noexcept { return Real::lowest(); }
  static constexpr int digits10() noexcept { return std::numeric_limits<Real>::digits10; }
  static constexpr int digits() noexcept { return std::numeric_limits<Real>::digits; }
};

namespace internal {

template <int F>
struct cast_impl<nldo::fixed::Q<F>, double> {
  static inline double run(const nldo::fixed::Q<F>& x) { return static_cast<double>(x); }
};
template <int F>
struct cast_impl<double, nldo::fixed::Q<F>> {
  static inline nldo::fixed::Q<F> run(const double& x) { return nldo::fixed::Q<F>(x); }
};
template <int F>
struct cast_impl<nldo::fixed::Q<F>, float> {
  static inline float run(const nldo::fixed::Q<F>& x) { return static_cast<float>(x); }
};
template <int F>
struct cast_impl<float, nldo::fixed::Q<F>> {
  static inline nldo::fixed::Q<F> run(const float& x) { return nldo::fixed::Q<F>(x); }
};
// Truncates toward zero, like static_cast<int>(double); the integer part always fits an int.
template <int F>
struct cast_impl<nldo::fixed::Q<F>, int> {
  static inline int run(const nldo::fixed::Q<F>& x) {
    const std::int64_t r = x.raw();
    const std::int64_t whole = r >= 0 ? r >> F : -((-r) >> F);
    return static_cast<int>(whole);
  }
};
template <int F>
struct cast_impl<int, nldo::fixed::Q<F>> {
  static inline nldo::fixed::Q<F> run(const int& x) { return nldo::fixed::Q<F>(x); }
};
template <int FromF, int ToF>
struct cast_impl<nldo::fixed::Q<FromF>, nldo::fixed::Q<ToF>> {
  static inline nldo::fixed::Q<ToF> run(const nldo::fixed::Q<FromF>& x) {
    return nldo::fixed::q_cast<ToF>(x);
  }
};

// Fixed-size storage of Q leaves its coefficients unset on default construction, as Eigen's
// storage of float and double does (Eigen documents a default-constructed matrix as
// uninitialised, and the scalar-generic code never reads one before writing it). Eigen's own
// plain_array default-constructs each element, and Q's constructor zeroes: a memset per
// temporary on the 1 kHz path, overwritten at once. One specialisation per alignment Eigen
// selects (each more specialised than Eigen's, so no ambiguity); the union keeps the array's
// elements unconstructed, and Q is trivially copyable and destructible, so copies are plain.
#define NLDO_Q_PLAIN_ARRAY(ALIGNMENT, ALIGNAS)                                          \
  template <int F, int Size, int MatrixOrArrayOptions>                                   \
  struct plain_array<nldo::fixed::Q<F>, Size, MatrixOrArrayOptions, ALIGNMENT> {         \
    union {                                                                              \
      ALIGNAS nldo::fixed::Q<F> array[Size];                                             \
    };                                                                                   \
    EIGEN_DEVICE_FUNC plain_array() {}                                                   \
    EIGEN_DEVICE_FUNC plain_array(constructor_without_unaligned_array_assert) {}         \
  };
NLDO_Q_PLAIN_ARRAY(0, )
NLDO_Q_PLAIN_ARRAY(8, alignas(8))
NLDO_Q_PLAIN_ARRAY(16, alignas(16))
NLDO_Q_PLAIN_ARRAY(32, alignas(32))
NLDO_Q_PLAIN_ARRAY(64, alignas(64))
#undef NLDO_Q_PLAIN_ARRAY

}  // namespace internal
}  // namespace Eigen
