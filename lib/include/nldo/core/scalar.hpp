// Scalar-generic helpers: the core is written once for double, float and the Q fixed-point
// type. Conversions are explicit everywhere; math functions are found by ADL
// (`using std::sin; sin(x)`), so the Q type supplies its own integer implementations.
#pragma once

#include <cmath>
#include <cstdint>
#include <type_traits>

namespace nldo {

// Converts a double constant (a model parameter, a gain) into the working scalar.
template <class Scalar>
constexpr Scalar from_double(double value) {
  return static_cast<Scalar>(value);
}

template <class Scalar>
constexpr double to_double(Scalar value) {
  return static_cast<double>(value);
}

// A Q value is always finite; a float or double may carry NaN or Inf from a sensor.
template <class Scalar>
constexpr bool is_finite(Scalar value) {
  if constexpr (std::is_floating_point_v<Scalar>) {
    return std::isfinite(value);
  } else {
    (void)value;
    return true;
  }
}

// Number of arithmetic events (saturations, divisions by zero, domain errors) the scalar type
// has recorded so far. Floating point records none; the Q type specialises this with its
// counters (nldo/fixed/q.hpp). A step compares the count before and after to detect a
// saturated step: no saturation ever passes unnoticed.
template <class Scalar, class Enable = void>
struct ArithmeticEvents {
  static std::uint32_t count() { return 0; }
};

}  // namespace nldo
