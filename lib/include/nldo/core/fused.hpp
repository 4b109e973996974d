// Sums of products as one operation: a*b + c*d, a*b - c*d, a*b + c*d + e*f, s +- a*b +- c*d
// and s + (a*b - c*d).
// For double and float (and any scalar without its own overload) they are exactly the
// expression written, evaluated left to right, so results do not change by calling them. A
// scalar may supply a fused overload found by ADL: nldo::fixed::Q forms the sum exactly in
// int64 and rounds once (nldo/fixed/q_fused.hpp). Generic code calls them unqualified.
#pragma once

namespace nldo {

template <class S>
inline S mul_add(S a, S b, S c, S d) {
  return a * b + c * d;
}
template <class S>
inline S mul_sub(S a, S b, S c, S d) {
  return a * b - c * d;
}
template <class S>
inline S mul_add3(S a, S b, S c, S d, S e, S f) {
  return a * b + c * d + e * f;
}
// s + a*b + c*d, s + a*b - c*d and s - a*b + c*d.
template <class S>
inline S add_mul_add(S s, S a, S b, S c, S d) {
  return s + a * b + c * d;
}
template <class S>
inline S add_mul_sub(S s, S a, S b, S c, S d) {
  return s + a * b - c * d;
}
template <class S>
inline S sub_mul_add(S s, S a, S b, S c, S d) {
  return s - a * b + c * d;
}
// s + (a*b - c*d): a sum plus a difference of products (a component of s + u x v).
template <class S>
inline S plus_mul_sub(S s, S a, S b, S c, S d) {
  return s + (a * b - c * d);
}

}  // namespace nldo
