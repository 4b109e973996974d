// Derived rounding-error bounds of the control step's two outputs in Q<F>, for a SerialChain:
// the computed torque (control/computed_torque.hpp) and the disturbance estimate tau_d^ of the
// modified observer (observer/disturbance_observer.hpp, diagonal Y = y I), per step and
// accumulated over a run. Both run the step's own operations on QErrorBound
// (q_error_bound.hpp), so every product rounding, rounded constant and the chain's own error
// enters as Q<F> performs it. Off-line analysis (tests, the design tool): header-only and
// allocation-free like the rest of the core, but it uses QErrorBound's global context, so it is
// single-threaded and not for the 1 kHz path. docs/fixed-point.md gives the numbers.
//
// Computed torque: computed_torque() itself runs on QErrorBound with the chain's M^ and N^ and
// the gains converted as the controller converts them; the result's err is the bound.
//
// Observer. observer_update() below is DisturbanceObserver::update's arithmetic (modified
// observer, diagonal Y) written once for any scalar; a test holds it bit-identical to the class
// in Q. With z the state, the exact update on the same (Q) inputs is the affine map
//     f(z) = z + dtY M^-1 (N^ - tau - z - Y qd),   linear part A = I - dtY M^-1 =: I - B,
// and the Q update from a Q state z_Q is f(z_Q) + delta. The analysis splits delta as
//     delta = B eps + eta,
//   with x_Q the Q solve, x~ = M^_Q^-1 w_Q the exact solve of its Q inputs, w the exact
//   N^ - tau - tau_d^ at z_Q and M^ the exact inertia:  x_Q - x = M^-1 eps + d,
//   eps = w_Q - w - dM^ x~  (M^ x~ = w_Q - dM^ x~), bounded per entry by err(w) + |dM^| |x~|
//         with err(w), |dM^| the chain's and the subtraction's errors;
//   d   = x_Q - x~, the LDL^T solve's own rounding, bounded by running the solve again on the
//         Q values of M^ and w as exact inputs (that run's intervals also bound |x~|);
//   eta = dt y d + the rounding of dtY x_Q (1/2 LSB) + |dtY_Q - dtY| |x_Q| (the rounded gain).
// The error e = z_Q - z then obeys e+ = A e + B eps + eta. A and B are functions of the same
// symmetric M^ (Y = y I), so with M^'s eigenvalues l_i (a_i = 1 - dt y / l_i, b_i = dt y / l_i)
//     ||e+|| <= sup_{|u| = 1} (||e|| ||A u|| + ||eps|| ||B u||) + ||eta||        (2-norms)
// and the sup, of r sqrt(sum a_i^2 s_i) + E sqrt(sum b_i^2 s_i) over the simplex s_i = u_i^2,
// lies on an edge of the convex hull of the points (a_i^2, b_i^2) (the function is increasing
// in both sums): a one-dimensional concave maximisation per pair of eigenvalues.
// Why not ||e+|| <= max|a_i| ||e|| + max|b_i| ||eps||: eps is the large part (the chain's own
// error), it enters through the fast modes (b_i up to dt y / sigma1) while the slow mode
// contracts by only 1 - dt y / sigma2, so the triangle inequality makes eps accumulate by
// cond(M^) (44 for the PUMA); errors in orthogonal modes add in quadrature, and the sup keeps
// that: an eps of constant size settles at about (b_max / sqrt(2 b_min)) ||eps|| (1.7 ||eps||
// for the PUMA) instead of cond(M^) ||eps||. eta, injected straight into z, settles at
// ||eta|| / b_min = ||eta|| sigma2 / (dt y): the e / (beta dt) argument with beta = y / sigma2.
// tau_d^ = z + Y qd then carries ||e|| plus the error of the product Y qd.
#pragma once

#include <cmath>

#include "nldo/analysis/q_error_bound.hpp"
#include "nldo/contact/symmetric_eigenvalues.hpp"
#include "nldo/control/computed_torque.hpp"
#include "nldo/core/ldlt.hpp"
#include "nldo/core/types.hpp"
#include "nldo/model/dynamics_terms.hpp"
#include "nldo/model/serial_chain.hpp"

namespace nldo::analysis {

// The modified observer's update with diagonal Y (y_diag, dt_y_diag its diagonals), from state
// z at one sample: the operations of DisturbanceObserver::update in the same order. Returns
// false when the LDL^T finds M^ not positive definite. x gets M^-1 (N^ - tau - tau_d^).
template <class Scalar, int N>
bool observer_update(const model::DynamicsTerms<Scalar, N>& terms, const Vec<Scalar, N>& y_diag,
                     const Vec<Scalar, N>& dt_y_diag, const Vec<Scalar, N>& z, const Vec<Scalar, N>& qd,
                     const Vec<Scalar, N>& tau, Vec<Scalar, N>& x, Vec<Scalar, N>& z_next) {
  const Vec<Scalar, N> y_qd = y_diag.cwiseProduct(qd);
  const Vec<Scalar, N> tau_hat = z + y_qd;
  Ldlt<Scalar, N> ldlt;
  if (!ldlt.factor(terms.mass)) return false;
  Vec<Scalar, N> w = terms.nonlinear - tau - tau_hat;
  ldlt.solve(w, w);
  x = w;
  z_next = z + dt_y_diag.cwiseProduct(w);
  return true;
}

template <int N>
struct CtcErrorBound {
  Vec<double, N> err = Vec<double, N>::Zero();  // |tau_ctc in Q<F> - exact| per joint
  double max_magnitude = 0.0;                   // every value formed, error included
  bool fits = false;                            // below the range 2^(31-F): no saturation
};

// The CTC torque's bound at one state. q, qd and the references are Q inputs (err 0); kp, kv
// are converted to Q<F> (their rounding counts), as the controller's configuration does.
template <int N>
CtcErrorBound<N> computed_torque_bound(const model::ChainDescription<N>& desc, int frac_bits,
                                       const Vec<double, N>& kp, const Vec<double, N>& kv,
                                       const control::Reference<double, N>& ref, const Vec<double, N>& q,
                                       const Vec<double, N>& qd) {
  using B = QErrorBound;
  QErrorBoundScope scope(frac_bits);
  const model::SerialChain<N, B> chain(desc);
  typename model::SerialChain<N, B>::Data data;
  Vec<B, N> qb, qdb;
  control::Reference<B, N> rb;
  control::ComputedTorqueGains<B, N> gb;
  for (int i = 0; i < N; ++i) {
    qb(i) = B::interval(q(i), q(i));
    qdb(i) = B::interval(qd(i), qd(i));
    rb.q(i) = B::interval(ref.q(i), ref.q(i));
    rb.qd(i) = B::interval(ref.qd(i), ref.qd(i));
    rb.qdd(i) = B::interval(ref.qdd(i), ref.qdd(i));
    gb.kp(i) = B(kp(i));
    gb.kv(i) = B(kv(i));
  }
  model::DynamicsTerms<B, N> terms;
  model::compute_terms(chain, data, qb, qdb, terms);
  const Vec<B, N> tau = control::computed_torque(terms, gb, rb, qb, qdb);
  CtcErrorBound<N> r;
  for (int i = 0; i < N; ++i) r.err(i) = tau(i).err();
  r.max_magnitude = scope.max_magnitude();
  r.fits = scope.fits();
  return r;
}

template <int N>
struct ObserverStepBound {
  Vec<double, N> eps = Vec<double, N>::Zero();       // w-space error (enters as dtY M^-1 eps)
  Vec<double, N> eta = Vec<double, N>::Zero();       // rounding injected straight into z
  // The solve's own rounding d, as dt y d into z or as M^ d into eps (either split is exact).
  Vec<double, N> eta_solve = Vec<double, N>::Zero(), eps_solve = Vec<double, N>::Zero();
  Vec<double, N> y_qd_err = Vec<double, N>::Zero();  // error of Y qd in tau_d^ = z + Y qd
  Vec<double, N> eigenvalues = Vec<double, N>::Zero();  // of M^ at this state
  double dt_y = 0.0;
  double max_magnitude = 0.0;
  bool positive_definite = false;  // the analysed LDL^T certified every pivot > 0
  bool fits = false;
  // The per-step local error |delta_i| <= eta_i + ||B|| ||eps|| with ||B|| = dt y / l_min.
  double local(int i) const {
    const double b = dt_y / eigenvalues.minCoeff();
    return std::fmin(eta(i) + eta_solve(i) + b * eps.norm(), eta(i) + b * (eps + eps_solve).norm());
  }
};

// One update's error terms at one sample: q, qd, tau are the Q inputs; the Q state z_Q can be
// anywhere in [z_lo, z_hi] (a point for one step from a known state; the reference's state
// widened by the accumulated bound in a replay). y is the scalar gain of Y = y I, dt the period.
template <int N>
ObserverStepBound<N> observer_step_bound(const model::ChainDescription<N>& desc, int frac_bits, double y, double dt,
                                         const Vec<double, N>& q, const Vec<double, N>& qd,
                                         const Vec<double, N>& tau, const Vec<double, N>& z_lo,
                                         const Vec<double, N>& z_hi) {
  using B = QErrorBound;
  QErrorBoundScope scope(frac_bits);
  const model::SerialChain<N, B> chain(desc);
  typename model::SerialChain<N, B>::Data data;
  Vec<B, N> qb, qdb, taub, zb;
  for (int i = 0; i < N; ++i) {
    qb(i) = B::interval(q(i), q(i));
    qdb(i) = B::interval(qd(i), qd(i));
    taub(i) = B::interval(tau(i), tau(i));
    zb(i) = B::interval(z_lo(i), z_hi(i));
  }
  // As configure() forms them: Y and the product dt * y in double, each converted once.
  const B yb(y), gb(dt * y);
  model::DynamicsTerms<B, N> terms;
  model::compute_terms(chain, data, qb, qdb, terms);
  const Vec<B, N> y_qd = Vec<B, N>::Constant(yb).cwiseProduct(qdb);
  const Vec<B, N> tau_hat = zb + y_qd;
  const Vec<B, N> w = terms.nonlinear - taub - tau_hat;
  // The solve's own rounding: the Q values of M^ and w as exact inputs.
  SquareMat<B, N> mq;
  Vec<B, N> wq;
  for (int i = 0; i < N; ++i) {
    wq(i) = B::interval(w(i).lo() - w(i).err(), w(i).hi() + w(i).err());
    for (int j = 0; j < N; ++j)
      mq(i, j) = B::interval(terms.mass(i, j).lo() - terms.mass(i, j).err(), terms.mass(i, j).hi() + terms.mass(i, j).err());
  }
  ObserverStepBound<N> r;
  r.dt_y = dt * y;
  Ldlt<B, N> ldlt;
  r.positive_definite = ldlt.factor(mq);
  Vec<B, N> x;
  ldlt.solve(wq, x);
  const Vec<B, N> z_next = zb + Vec<B, N>::Constant(gb).cwiseProduct(x);
  static_cast<void>(z_next);  // formed for the magnitude record (the sum z + dtY x)
  const double lsb = std::ldexp(1.0, -frac_bits);
  Vec<double, N> x_abs, d_r;
  for (int j = 0; j < N; ++j) {
    d_r(j) = x(j).err();
    x_abs(j) = x(j).magnitude() + d_r(j);
  }
  SquareMat<double, N> m_mid;
  for (int i = 0; i < N; ++i) {
    // x(j)'s interval holds the exact solve M^_Q^-1 w_Q of the Q values.
    double e = w(i).err();
    for (int j = 0; j < N; ++j) {
      const B& m = terms.mass(i, j);
      e += m.err() * x(j).magnitude();
      m_mid(i, j) = 0.5 * (m.lo() + m.hi());
    }
    r.eps(i) = e;
    r.eta(i) = 0.5 * lsb + gb.err() * x_abs(i);
    // d either enters z straight (dt y d) or, as M^ d, through B like eps (|M^ d| <= |M^_Q| d
    // + |dM^| d): which is smaller after accumulation depends on the arm (propagate below).
    r.eta_solve(i) = r.dt_y * d_r(i);
    double md = 0.0;
    for (int j = 0; j < N; ++j) md += (terms.mass(i, j).magnitude() + 2.0 * terms.mass(i, j).err()) * d_r(j);
    r.eps_solve(i) = md;
    r.y_qd_err(i) = y_qd(i).err();
  }
  r.eigenvalues = contact::symmetric_eigenvalues<double, N>(m_mid);
  r.max_magnitude = scope.max_magnitude();
  r.fits = scope.fits() && r.positive_definite;
  return r;
}

namespace detail {

// max over t in [0, 1] of r sqrt(p0 + t (p1 - p0)) + e sqrt(q0 + t (q1 - q0)): concave in t, so
// bisection on the sign of the derivative; the end points are evaluated too.
inline double edge_max(double r, double e, double p0, double p1, double q0, double q1) {
  auto value = [&](double t) {
    return r * std::sqrt(std::fmax(0.0, p0 + t * (p1 - p0))) + e * std::sqrt(std::fmax(0.0, q0 + t * (q1 - q0)));
  };
  auto slope = [&](double t) {
    const double p = p0 + t * (p1 - p0), q = q0 + t * (q1 - q0);
    return r * (p1 - p0) / (2.0 * std::sqrt(std::fmax(p, 1e-300))) + e * (q1 - q0) / (2.0 * std::sqrt(std::fmax(q, 1e-300)));
  };
  double lo = 0.0, hi = 1.0;
  for (int k = 0; k < 64; ++k) {
    const double mid = 0.5 * (lo + hi);
    if (slope(mid) > 0.0) lo = mid;
    else hi = mid;
  }
  return std::fmax(std::fmax(value(0.0), value(1.0)), std::fmax(value(lo), value(hi)));
}

}  // namespace detail

// One step of the accumulated bound: ||e+|| <= sup_u (r ||A u|| + eps ||B u||) + eta, with
// A = I - dt y M^-1, B = dt y M^-1 and M^'s eigenvalues. Each eigenvalue is widened by a
// relative 1e-9 against the Jacobi iteration's own error; a relative 1e-12 covers the
// maximisation's.
template <int N>
double propagate_observer_error(double r, double eps, double eta, const Vec<double, N>& eigenvalues, double dt_y) {
  double a2[N], b2[N];
  for (int i = 0; i < N; ++i) {
    const double lo = eigenvalues(i) * (1.0 - 1e-9), hi = eigenvalues(i) * (1.0 + 1e-9);
    const double b_hi = dt_y / lo, b_lo = dt_y / hi;
    const double a = std::fmax(std::fabs(1.0 - b_hi), std::fabs(1.0 - b_lo));
    a2[i] = a * a;
    b2[i] = b_hi * b_hi;
  }
  double best = 0.0;
  for (int i = 0; i < N; ++i)
    for (int j = i; j < N; ++j) best = std::fmax(best, detail::edge_max(r, eps, a2[i], a2[j], b2[i], b2[j]));
  return best * (1.0 + 1e-12) + eta;
}

// The step with both splits of the solve's rounding (ObserverStepBound): the smaller bound.
template <int N>
double propagate_observer_error(double r, const ObserverStepBound<N>& b) {
  return std::fmin(propagate_observer_error<N>(r, b.eps.norm(), (b.eta + b.eta_solve).norm(), b.eigenvalues, b.dt_y),
                   propagate_observer_error<N>(r, (b.eps + b.eps_solve).norm(), b.eta.norm(), b.eigenvalues, b.dt_y));
}

// The same step with the triangle inequality only (the brief e / (beta dt) form): for comparison.
template <int N>
double propagate_observer_error_triangle(double r, double eps, double eta, const Vec<double, N>& eigenvalues,
                                         double dt_y) {
  double a = 0.0, b = 0.0;
  for (int i = 0; i < N; ++i) {
    a = std::fmax(a, std::fabs(1.0 - dt_y / eigenvalues(i)));
    b = std::fmax(b, dt_y / eigenvalues(i));
  }
  return a * r + b * eps + eta;
}

}  // namespace nldo::analysis
