// Eigenvalues of a small symmetric matrix by cyclic Jacobi rotations (Golub & Van Loan,
// "Matrix Computations", sec. 8.5), for the conditioning of J J^T (wrench_estimator.hpp).
//
// A fixed number of sweeps (each sweep annihilates every off-diagonal entry once): Jacobi
// converges quadratically, and for n <= 6 six sweeps reach double rounding level, so the cost is
// bounded and the result deterministic (an exactly diagonal matrix ends the sweeps early).
// Every rotation is formed without overflow in fixed point: with d = a_qq - a_pp the tangent
//     t = u / (1 + sqrt(1 + u^2)),          u = 2 a_pq / d, if |2 a_pq| <= |d|
//     t = sgn(th) / (|th| + sqrt(th^2 + 1)), th = d / (2 a_pq), otherwise
// has |u|, |th| <= 1, so no square exceeds 2 and no quotient exceeds 1 (Q<F> for F <= 29).
// Scalar double, float or Q<F>; header-only, allocation-free.
#pragma once

#include <cmath>

#include "nldo/core/types.hpp"

namespace nldo::contact {

// Overwrites a with a (nearly) diagonal matrix similar to it; returns its diagonal.
template <class Scalar, int N>
Vec<Scalar, N> symmetric_eigenvalues(SquareMat<Scalar, N> a, int sweeps = 6) {
  using std::abs;
  using std::sqrt;
  const Scalar zero(0), one(1), two(2);
  for (int sweep = 0; sweep < sweeps; ++sweep) {
    bool diagonal = true;
    for (int p = 0; p < N - 1; ++p) {
      for (int q = p + 1; q < N; ++q) {
        const Scalar apq = a(p, q);
        if (apq == zero) continue;
        diagonal = false;
        const Scalar d = a(q, q) - a(p, p);
        const Scalar two_apq = two * apq;
        Scalar t;
        if (abs(two_apq) <= abs(d)) {
          const Scalar u = two_apq / d;
          t = u / (one + sqrt(one + u * u));
        } else {
          const Scalar th = d / two_apq;
          const Scalar mag = one / (abs(th) + sqrt(th * th + one));
          t = th < zero ? Scalar(-mag) : mag;
        }
        const Scalar c = one / sqrt(t * t + one);
        const Scalar s = t * c;
        const Scalar tau = s / (one + c);
        const Scalar t_apq = t * apq;
        a(p, p) = a(p, p) - t_apq;
        a(q, q) = a(q, q) + t_apq;
        a(p, q) = zero;
        a(q, p) = zero;
        for (int r = 0; r < N; ++r) {
          if (r == p || r == q) continue;
          const Scalar g = a(r, p), h = a(r, q);
          const Scalar rp = g - s * (h + g * tau);
          const Scalar rq = h + s * (g - h * tau);
          a(r, p) = rp;
          a(p, r) = rp;
          a(r, q) = rq;
          a(q, r) = rq;
        }
      }
    }
    if (diagonal) break;
  }
  return a.diagonal();
}

}  // namespace nldo::contact
