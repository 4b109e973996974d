// Certified fixed-point ranges of the whole control step (control/joint_controller.hpp): the
// model's own code (compute_terms), the computed torque (control/computed_torque.hpp) and the
// observer's estimate and update (the operations of DisturbanceObserver::update, as
// observer_update in step_error_bound.hpp, with the model's M^ solver of
// core/inertia_solver.hpp: the generic LDL^T, or a closed form such as the SCARA's) run on
// QErrorBound intervals over sub-boxes of the position box, with every other input an
// interval over its own box:
//   qd        [-velocity_max, velocity_max]   (optionally cut into pieces too)
//   tau       [-torque_max, torque_max]       the applied torque (after the limiter)
//   z         [-(d + |Y| v), d + |Y| v]       d = disturbance_max, v = velocity_max: the state
//                                             z = tau_d^ - Y qd when |tau_d^| <= d (plus the
//                                             rounding of Y qd in Q)
//   qdd_d     [-qdd_max, qdd_max]             reference acceleration
//   e, e'     [-e_max, e_max], [-ed_max, ed_max]: q_d - q and qd_d - qd. The CTC forms these
//             differences exactly in Q; the analysis passes them as q_d, qd_d with q = qd = 0
//             to the core's computed_torque, whose other operations are then the firmware's.
// Every value formed is recorded (QErrorBoundScope); the named intermediates (StepQuantity)
// also get their own largest magnitude (interval and rounding error). choose_step_frac_bits()
// picks the finest Q<F> whose range holds margin x the largest: no operation of the step can
// then saturate for any input in the boxes. Off-line (tests, the design tool); the method is
// in docs/fixed-point.md.
//
// Interval LDL^T over a wide box loses its pivots (each pivot's interval feeds the next
// through l^2 d: dependency), so a box whose factor is not certified is halved along its
// widest joint with bisect[i]; the caller sets how often every box is halved first, which
// tightens the solve's bounds towards those of the linear map w -> M^-1 w.
// tau_d^ = z + Y qd, formed from the two boxes, would be d + 2 |Y| v wide (z and Y qd are not
// correlated in the analysis); the premise |tau_d^| <= d bounds it to d (see certify_step).
#pragma once

#include <algorithm>
#include <cmath>
#include <type_traits>

#include "nldo/analysis/q_error_bound.hpp"
#include "nldo/control/computed_torque.hpp"
#include "nldo/core/inertia_solver.hpp"
#include "nldo/core/ldlt.hpp"
#include "nldo/core/types.hpp"
#include "nldo/model/dynamics_terms.hpp"

namespace nldo::analysis {

// The boxes of the step's inputs (position, velocity, applied torque, |tau_d^|, the CTC's
// reference acceleration and tracking errors) and its gains (the observer's Y, CTC kp, kd).
template <int N>
struct StepBox {
  Vec<double, N> position_min = Vec<double, N>::Zero(), position_max = Vec<double, N>::Zero();
  Vec<double, N> velocity_max = Vec<double, N>::Zero(), torque_max = Vec<double, N>::Zero();
  Vec<double, N> disturbance_max = Vec<double, N>::Zero();
  Vec<double, N> qdd_max = Vec<double, N>::Zero(), e_max = Vec<double, N>::Zero(), ed_max = Vec<double, N>::Zero();
  Vec<double, N> kp = Vec<double, N>::Zero(), kd = Vec<double, N>::Zero();
  SquareMat<double, N> y = SquareMat<double, N>::Identity();  // the observer's Y
  double period_s = 1e-3;
};

// The named intermediates, in the order the step forms them.
enum StepQuantity : int {
  kStepMass,             // M^
  kStepNonlinear,        // N^ = C qd + G
  kStepCtcAccel,         // v = qdd_d + Kd e' + Kp e
  kStepCtcMassAccel,     // M^ v
  kStepCtcTorque,        // M^ v + N^
  kStepYqd,              // Y qd
  kStepState,            // z (the input box)
  kStepEstimate,         // tau_d^ = z + Y qd
  kStepCommand,          // u = tau_ctc - tau_d^, before the limiter
  kStepResidual,         // w = N^ - tau - tau_d^
  kStepFactorL,          // LDL^T: L (below the diagonal)
  kStepFactorD,          // LDL^T: pivots D
  kStepFactorDInv,       // LDL^T: 1 / D
  kStepForward,          // forward substitution L^-1 w, every partial value
  kStepScaled,           // D^-1 L^-1 w
  kStepSolve,            // back substitution M^-1 w, every partial value
  kStepDtYx,             // dt Y M^-1 w
  kStepStateNext,        // z + dt Y M^-1 w
  kStepQuantities
};

inline const char* step_quantity_name(int q) {
  constexpr const char* kNames[kStepQuantities] = {
      "M^", "N^ = C qd + G", "CTC v = qdd_d + Kd e' + Kp e", "CTC M^ v", "CTC tau = M^ v + N^", "Y qd",
      "z (state box)", "tau_d^ = z + Y qd", "u = tau_ctc - tau_d^ (before limits)", "w = N^ - tau - tau_d^",
      "LDL^T factor L", "LDL^T pivots D", "LDL^T 1/D", "forward substitution L^-1 w", "D^-1 L^-1 w",
      "back substitution M^-1 w", "dt Y M^-1 w", "z + dt Y M^-1 w"};
  return q >= 0 && q < kStepQuantities ? kNames[q] : "?";
}

struct StepCertificate {
  int frac_bits = 0;
  long boxes = 0;
  long leaves = 0;             // boxes analysed after bisection
  long unfactored_boxes = 0;   // sub-boxes where the LDL^T could not certify every pivot > 0
  long solve_mismatches = 0;   // the recorded LDL^T stages against Ldlt::solve (0: the same)
  double max_magnitude = 0.0;  // every value the step forms, rounding error included
  // Largest |value| + rounding error of each StepQuantity over the boxes.
  double bound[kStepQuantities] = {};
  bool fits() const { return unfactored_boxes == 0 && max_magnitude < std::ldexp(1.0, 31 - frac_bits); }
};

namespace detail {

inline void raise_step(StepCertificate& c, int q, const QErrorBound& v) {
  c.bound[q] = std::fmax(c.bound[q], v.magnitude() + v.err());
}
template <class V>
inline void raise_step_all(StepCertificate& c, int q, const V& v) {
  for (int i = 0; i < v.size(); ++i) raise_step(c, q, v(i));
}

// Ldlt::solve's operations in its order, recording each stage's values (partial values too).
template <int N>
void ldlt_solve_recorded(const Ldlt<QErrorBound, N>& f, const Vec<QErrorBound, N>& b, Vec<QErrorBound, N>& x,
                         StepCertificate& c) {
  Vec<QErrorBound, N> y = b;
  for (int i = 0; i < N; ++i)
    for (int k = 0; k < i; ++k) {
      y(i) -= f.l(i, k) * y(k);
      raise_step(c, kStepForward, y(i));
    }
  raise_step_all(c, kStepForward, y);
  for (int i = 0; i < N; ++i) y(i) = y(i) * f.d_inv(i);
  raise_step_all(c, kStepScaled, y);
  for (int i = N - 1; i >= 0; --i)
    for (int k = i + 1; k < N; ++k) {
      y(i) -= f.l(k, i) * y(k);
      raise_step(c, kStepSolve, y(i));
    }
  raise_step_all(c, kStepSolve, y);
  x = y;
}

}  // namespace detail

// How the boxes are cut: per joint, the position interval into position[i] and the velocity
// interval into velocity[i] pieces (a joint no value depends on needs 1).
// A box whose LDL^T is not certified is halved (along the widest joint with bisect[i]) up to
// `bisections` times before it counts as unfactored.
inline constexpr int kMaxStepBisections = 40;
template <int N>
struct StepSplits {
  int position[N], velocity[N];
  bool bisect[N];
  int bisections = 0;      // <= kMaxStepBisections
  int min_bisections = 0;  // every box is halved at least this often
  static StepSplits uniform(int p, int v = 1, int bisections = 0) {
    StepSplits s{};
    for (int i = 0; i < N; ++i) {
      s.position[i] = p;
      s.velocity[i] = v;
      s.bisect[i] = true;
    }
    s.bisections = bisections;
    return s;
  }
};

// The step over the boxes at Q<frac_bits>. make_model() returns the model for QErrorBound
// (e.g. model::SerialChain<N, QErrorBound>(desc)); it is called inside the analysis scope.
template <int N, class MakeModel>
StepCertificate certify_step(MakeModel make_model, const StepBox<N>& box, int frac_bits, const StepSplits<N>& splits) {
  using B = QErrorBound;
  QErrorBoundScope scope(frac_bits);
  const auto model = make_model();
  using Model = std::remove_const_t<decltype(model)>;
  static_assert(std::is_same_v<typename Model::Scalar, B> && Model::kDof == N, "a model on QErrorBound, N joints");
  using Solver = inertia_solver_t<Model>;
  typename Model::Data data;
  model::DynamicsTerms<B, N> terms;
  // The inputs and constants, as the controller holds them (gains converted once to Q).
  Vec<B, N> qd, tau, z, zero_q;
  control::Reference<B, N> ref;
  control::ComputedTorqueGains<B, N> gains;
  // Y and dt Y as configure() forms them (dt Y in double, converted once); a diagonal Y is
  // applied as N products, as the observer does.
  const SquareMat<B, N> y = box.y.template cast<B>(), dt_y = (box.period_s * box.y).template cast<B>();
  const bool diagonal = box.y.isDiagonal(0.0);
  auto times = [diagonal](const SquareMat<B, N>& m, const Vec<B, N>& v) -> Vec<B, N> {
    if (diagonal) return m.diagonal().cwiseProduct(v);
    return m * v;
  };
  for (int i = 0; i < N; ++i) qd(i) = B::interval(-box.velocity_max(i), box.velocity_max(i));
  Vec<B, N> y_qd_box;  // Y qd over the whole velocity box, its Q rounding included
  {
    const QErrorBoundScope apart(frac_bits);
    y_qd_box = times(y, qd);
  }
  for (int i = 0; i < N; ++i) {
    tau(i) = B::interval(-box.torque_max(i), box.torque_max(i));
    // z = tau_d^ - Y qd in Q, |tau_d^| <= d: |z| <= d + |Y qd as Q forms it|.
    const double zm = box.disturbance_max(i) + y_qd_box(i).magnitude() + y_qd_box(i).err();
    z(i) = B::interval(-zm, zm);
    zero_q(i) = B(0);
    ref.q(i) = B::interval(-box.e_max(i), box.e_max(i));
    ref.qd(i) = B::interval(-box.ed_max(i), box.ed_max(i));
    ref.qdd(i) = B::interval(-box.qdd_max(i), box.qdd_max(i));
    gains.kp(i) = B(box.kp(i));
    gains.kv(i) = B(box.kd(i));
  }
  StepCertificate c;
  c.frac_bits = frac_bits;
  c.boxes = 1;
  for (int i = 0; i < N; ++i) c.boxes *= static_cast<long>(splits.position[i]) * splits.velocity[i];
  detail::raise_step_all(c, kStepState, z);
  // Sub-interval k of n of [lo, hi]; the last one ends exactly at hi.
  auto piece = [](double lo, double hi, int k, int n) {
    const double width = (hi - lo) / n;
    return B::interval(lo + width * static_cast<double>(k), k + 1 == n ? hi : lo + width * static_cast<double>(k + 1));
  };
  // One leaf box: every operation of the step, recorded.
  auto leaf = [&](const Vec<B, N>& q, const Vec<B, N>& qdb) {
    model::compute_terms(model, data, q, qdb, terms);
    for (int i = 0; i < N; ++i)
      for (int j = 0; j < N; ++j) detail::raise_step(c, kStepMass, terms.mass(i, j));
    detail::raise_step_all(c, kStepNonlinear, terms.nonlinear);
    // Computed torque: v and M^ v as computed_torque forms them, then the core's function.
    const Vec<B, N> accel = ref.qdd + gains.kv.cwiseProduct(ref.qd - zero_q) + gains.kp.cwiseProduct(ref.q - zero_q);
    detail::raise_step_all(c, kStepCtcAccel, accel);
    const Vec<B, N> m_accel = terms.mass * accel;
    detail::raise_step_all(c, kStepCtcMassAccel, m_accel);
    const Vec<B, N> tau_ctc = control::computed_torque(terms, gains, ref, zero_q, zero_q);
    detail::raise_step_all(c, kStepCtcTorque, tau_ctc);
    // The estimate and the command before the limiter (JointController::step).
    const Vec<B, N> y_qd = times(y, qdb);
    detail::raise_step_all(c, kStepYqd, y_qd);
    // tau_d^ = z + Y qd, as estimate() forms it. z and Y qd are not correlated in the analysis
    // (their sum's interval is d + 2 |Y| v wide), but the premise |tau_d^| <= d bounds the sum
    // itself: it is formed in a scope of its own and its interval cut to [-d, d] (its
    // rounding error, that of Y qd, is kept).
    Vec<B, N> tau_hat;
    for (int i = 0; i < N; ++i) {
      B sum;
      {
        const QErrorBoundScope apart(frac_bits);
        sum = z(i) + y_qd(i);
      }
      const double d = box.disturbance_max(i);
      tau_hat(i) = B::interval(std::fmax(sum.lo(), -d), std::fmin(sum.hi(), d), sum.err());
    }
    detail::raise_step_all(c, kStepEstimate, tau_hat);
    const Vec<B, N> u = tau_ctc - tau_hat;
    detail::raise_step_all(c, kStepCommand, u);
    // The observer's update with the applied torque (DisturbanceObserver::update), with the
    // model's own M^ solver (core/inertia_solver.hpp) as the controller uses it.
    Solver solver;
    if (!solver.factor(terms.mass)) {
      ++c.unfactored_boxes;
      return;
    }
    const Vec<B, N> w = terms.nonlinear - tau - tau_hat;
    detail::raise_step_all(c, kStepResidual, w);
    Vec<B, N> x;
    if constexpr (std::is_same_v<Solver, Ldlt<B, N>>) {
      for (int j = 0; j < N; ++j) {
        detail::raise_step(c, kStepFactorD, solver.d(j));
        detail::raise_step(c, kStepFactorDInv, solver.d_inv(j));
        for (int i = j + 1; i < N; ++i) detail::raise_step(c, kStepFactorL, solver.l(i, j));
      }
      detail::ldlt_solve_recorded(solver, w, x, c);
      Vec<B, N> x_core;
      {
        const QErrorBoundScope apart(frac_bits);
        solver.solve(w, x_core);
      }
      for (int i = 0; i < N; ++i)
        if (!(x_core(i) == x(i))) ++c.solve_mismatches;
    } else {
      // A closed form (its intermediates count in max_magnitude; only M^-1 w is named).
      solver.solve(w, x);
      detail::raise_step_all(c, kStepSolve, x);
    }
    const Vec<B, N> dt_y_x = times(dt_y, x);
    detail::raise_step_all(c, kStepDtYx, dt_y_x);
    const Vec<B, N> z_next = z + dt_y_x;
    detail::raise_step_all(c, kStepStateNext, z_next);
    ++c.leaves;
  };
  // Whether the LDL^T certifies every pivot of M^ over q: tried in a scope of its own, so a
  // box that is cut further leaves no record (its halves are analysed instead).
  auto factors = [&](const Vec<B, N>& q, const Vec<B, N>& qdb) {
    const QErrorBoundScope trial(frac_bits);
    model::compute_terms(model, data, q, qdb, terms);
    Solver solver;
    return solver.factor(terms.mass);
  };
  struct Pending {
    double lo[N], hi[N];
    int depth;
  };
  Pending stack[kMaxStepBisections + 1];  // depth first: at most max_depth + 1 pending
  const int max_depth = std::min(splits.bisections, kMaxStepBisections);
  for (long b = 0; b < c.boxes; ++b) {
    Vec<B, N> q;
    long rest = b;
    for (int i = 0; i < N; ++i) {
      const int n = splits.position[i], m = splits.velocity[i];
      q(i) = piece(box.position_min(i), box.position_max(i), static_cast<int>(rest % n), n);
      rest /= n;
      qd(i) = piece(-box.velocity_max(i), box.velocity_max(i), static_cast<int>(rest % m), m);
      rest /= m;
    }
    // Depth first: a box whose factor is not certified is halved along its widest joint that
    // M^ depends on, up to splits.bisections times.
    int top = 0;
    for (int i = 0; i < N; ++i) {
      stack[0].lo[i] = q(i).lo();
      stack[0].hi[i] = q(i).hi();
    }
    stack[0].depth = 0;
    while (top >= 0) {
      const Pending p = stack[top--];
      for (int i = 0; i < N; ++i) q(i) = B::interval(p.lo[i], p.hi[i]);
      int widest = -1;
      for (int i = 0; i < N; ++i)
        if (splits.bisect[i] && (widest < 0 || p.hi[i] - p.lo[i] > p.hi[widest] - p.lo[widest])) widest = i;
      if (p.depth >= max_depth || widest < 0 || (p.depth >= splits.min_bisections && factors(q, qd))) {
        leaf(q, qd);
        continue;
      }
      const double mid = 0.5 * (p.lo[widest] + p.hi[widest]);
      Pending low = p, high = p;
      low.hi[widest] = mid;
      high.lo[widest] = mid;
      low.depth = high.depth = p.depth + 1;
      stack[++top] = high;
      stack[++top] = low;
    }
  }
  c.max_magnitude = c.unfactored_boxes > 0 ? HUGE_VAL : scope.max_magnitude();
  return c;
}

// The largest F in 1..max_frac_bits with margin * max_magnitude < 2^(31-F), checked by the
// analysis at that F (the rounding part of each magnitude depends on F); 0 when none fits.
// The interval part does not depend on F, so the search starts where it alone still fits.
template <int N, class MakeModel>
StepCertificate choose_step_frac_bits(MakeModel make_model, const StepBox<N>& box, double margin, const StepSplits<N>& splits,
                                      int max_frac_bits = 30) {
  StepCertificate c = certify_step<N>(make_model, box, max_frac_bits, splits);
  int f = max_frac_bits;
  if (std::isfinite(c.max_magnitude) && c.max_magnitude > 0.0)
    f = std::min(f, static_cast<int>(std::floor(31.0 - std::log2(margin * c.max_magnitude))));
  for (; f >= 1; --f) {
    if (f != c.frac_bits) c = certify_step<N>(make_model, box, f, splits);
    if (c.unfactored_boxes == 0 && margin * c.max_magnitude < std::ldexp(1.0, 31 - f)) return c;
  }
  c = certify_step<N>(make_model, box, 1, splits);
  c.frac_bits = 0;
  return c;
}

}  // namespace nldo::analysis
