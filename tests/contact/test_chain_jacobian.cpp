// The geometric Jacobian of model/chain_jacobian.hpp: against KDL's ChainJntToJacSolver, against
// central differences of forward kinematics (KDL's and its own), the SCARA's closed form (61),
// and in Q<F> within the rounding bound QErrorBound derives for each state.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "kdl_contact_reference.hpp"
#include "model/test_chains.hpp"
#include "nldo/analysis/q_error_bound.hpp"
#include "nldo/fixed/q.hpp"
#include "nldo/model/chain_jacobian.hpp"
#include "nldo/model/puma560.hpp"
#include "nldo/model/scara.hpp"
#include "nldo/model/scara_chain.hpp"

namespace {

namespace model = nldo::model;
using nldo::Mat;
using nldo::Vec;
using nldo::test::KdlContactReference;
using nldo::test::Sampler;

template <int N, class S = double>
struct Kinematics {
  explicit Kinematics(const model::ChainDescription<N>& d) : chain(d), jac(d) {}
  model::SerialChain<N, S> chain;
  model::ChainJacobian<N, S> jac;
  typename model::SerialChain<N, S>::Data data{};

  Mat<S, 6, N> jacobian(const Vec<S, N>& q, int link, const model::Point3<S>& p) {
    chain.update_configuration(data, q);
    Mat<S, 6, N> J;
    EXPECT_EQ(jac.jacobian(data, link, p, J), model::JacobianError::kNone);
    return J;
  }
  model::LinkPose<S> pose(const Vec<S, N>& q, int link) {
    chain.update_configuration(data, q);
    model::LinkPose<S> out;
    EXPECT_EQ(jac.pose(data, link, out), model::JacobianError::kNone);
    return out;
  }
};

// Largest link offset sum: a bound on every |p - o_j| (the reach), for scaling tolerances.
template <int N>
double reach(const model::ChainDescription<N>& d) {
  double r = 0.3;  // the sampled point's own offset
  for (const auto& l : d.links) r += std::fabs(l.a) + std::fabs(l.d) + 0.5;  // + prismatic travel
  return r;
}

template <int N>
void against_kdl(const char* name, const model::ChainDescription<N>& desc, unsigned seed) {
  Kinematics<N> k(desc);
  KdlContactReference kdl(desc);
  Sampler<N> s(desc, seed);
  // Both sides evaluate the same closed formulas in double: ~50 N flops on entries of size
  // <= reach, each within 2.2e-16 relative: 1e-13 reach N is a rounding bound, not a fit.
  const double tol = 1e-13 * reach(desc) * N;
  double worst = 0.0;
  for (int trial = 0; trial < 200; ++trial) {
    const Vec<double, N> q = s.position();
    const Vec<double, 3> pt = s.uniform(-0.3, 0.3).template head<3>();
    const int link = trial % N;
    const Mat<double, 6, N> J = k.jacobian(q, link, {pt(0), pt(1), pt(2)});
    Mat<double, 6, N> Jk;
    kdl.jacobian(q.data(), link, pt.data(), Jk.data());
    worst = std::max(worst, (J - Jk).cwiseAbs().maxCoeff());
    for (int j = link + 1; j < N; ++j) EXPECT_EQ(J.col(j).cwiseAbs().maxCoeff(), 0.0);
  }
  std::printf("%-12s |J - J_KDL| max %.2e (bound %.1e)\n", name, worst, tol);
  EXPECT_LE(worst, tol) << name;
}

TEST(ChainJacobian, AgreesWithKdl) {
  against_kdl("PUMA 560", model::puma560_description(), 1);
  against_kdl("mixed 7", nldo::test::mixed7_description(), 2);
  against_kdl("R-P-R", nldo::test::rpr_description(), 3);
  against_kdl("SCARA chain", model::scara_chain_description(model::ScaraPhysical{}), 4);
}

// Central differences: linear rows from the point's position (own FK and KDL's), angular rows
// from the rotation, omega^ = (R(q + h e_j) - R(q - h e_j)) R(q)^T / 2h. Truncation h^2/6 |x'''|
// (<= h^2 reach, every derivative of a revolute FK is bounded by the reach) plus rounding
// eps reach / h: with h = 1e-5, 1e-10 reach + 2e-11 reach, so 1e-9 reach bounds both.
template <int N>
void against_finite_differences(const char* name, const model::ChainDescription<N>& desc,
                                unsigned seed) {
  Kinematics<N> k(desc);
  KdlContactReference kdl(desc);
  Sampler<N> s(desc, seed);
  const double h = 1e-5;
  const double tol = 1e-9 * reach(desc);
  double worst = 0.0;
  for (int trial = 0; trial < 50; ++trial) {
    const Vec<double, N> q = s.position();
    const Vec<double, 3> pt = s.uniform(-0.3, 0.3).template head<3>();
    const int link = trial % N;
    const model::Point3<double> p{pt(0), pt(1), pt(2)};
    const Mat<double, 6, N> J = k.jacobian(q, link, p);
    const model::LinkPose<double> R0 = k.pose(q, link);
    for (int j = 0; j < N; ++j) {
      Vec<double, N> qp = q, qm = q;
      qp(j) += h;
      qm(j) -= h;
      double xp[3], xm[3];
      kdl.position(qp.data(), link, pt.data(), xp);
      kdl.position(qm.data(), link, pt.data(), xm);
      model::Point3<double> op, om;
      k.chain.update_configuration(k.data, qp);
      ASSERT_EQ(k.jac.position(k.data, link, p, op), model::JacobianError::kNone);
      k.chain.update_configuration(k.data, qm);
      ASSERT_EQ(k.jac.position(k.data, link, p, om), model::JacobianError::kNone);
      const double own[3] = {op.x - om.x, op.y - om.y, op.z - om.z};
      for (int r = 0; r < 3; ++r) {
        worst = std::max(worst, std::fabs((xp[r] - xm[r]) / (2 * h) - J(r, j)));
        worst = std::max(worst, std::fabs(own[r] / (2 * h) - J(r, j)));
      }
      const model::LinkPose<double> Rp = k.pose(qp, link), Rm = k.pose(qm, link);
      double W[3][3];
      for (int a = 0; a < 3; ++a)
        for (int b = 0; b < 3; ++b) {
          W[a][b] = 0.0;
          for (int c = 0; c < 3; ++c)
            W[a][b] += (Rp.rotation[a][c] - Rm.rotation[a][c]) * R0.rotation[b][c] / (2 * h);
        }
      worst = std::max(worst, std::fabs(W[2][1] - J(3, j)));
      worst = std::max(worst, std::fabs(W[0][2] - J(4, j)));
      worst = std::max(worst, std::fabs(W[1][0] - J(5, j)));
    }
  }
  std::printf("%-12s |J - FD(FK)| max %.2e (bound %.1e)\n", name, worst, tol);
  EXPECT_LE(worst, tol) << name;
}

TEST(ChainJacobian, AgreesWithFiniteDifferencesOfForwardKinematics) {
  against_finite_differences("PUMA 560", model::puma560_description(), 5);
  against_finite_differences("mixed 7", nldo::test::mixed7_description(), 6);
}

// (61): the closed form of scara.hpp is rows [vx, vy, vz, wz] of the chain Jacobian at the
// origin of frame 4 (the tool point on the joint-4 axis, at the end of link 2), with the
// errata's sign of J(wz, q4): the paper's M14 = M24 = -p5 (59) makes link 4 turn at
// qd1 + qd2 - qd4 (the chain's joint 4 turns about -z), while (61) prints +1.
TEST(ChainJacobian, ScaraClosedFormIsTheChainJacobianAtTheTool) {
  const auto desc = model::scara_chain_description(model::ScaraPhysical{});
  Kinematics<4> k(desc);
  const model::Scara<double> scara;
  Sampler<4> s(desc, 7);
  double worst = 0.0;
  for (int trial = 0; trial < 200; ++trial) {
    const Vec<double, 4> q = s.position();
    const Mat<double, 6, 4> J = k.jacobian(q, 3, {0.0, 0.0, 0.0});
    nldo::SquareMat<double, 4> J61;
    scara.jacobian(q, J61);
    const int rows[4] = {0, 1, 2, 5};
    EXPECT_EQ(J61(3, 3), -1.0);
    for (int r = 0; r < 4; ++r)
      worst = std::max(worst, (J.row(rows[r]) - J61.row(r)).cwiseAbs().maxCoeff());
    // The other rows (wx, wy) are zero: every SCARA axis is vertical.
    EXPECT_EQ(J.row(3).cwiseAbs().maxCoeff(), 0.0);
    EXPECT_EQ(J.row(4).cwiseAbs().maxCoeff(), 0.0);
  }
  // Both are a1 c1 + a2 c12 style sums of two products (< 1 m): a few ulp.
  EXPECT_LE(worst, 1e-15);
}

TEST(ChainJacobian, RejectsALinkOutOfRange) {
  const auto desc = model::puma560_description();
  Kinematics<6> k(desc);
  k.chain.update_configuration(k.data, Vec<double, 6>::Zero());
  Mat<double, 6, 6> J = Mat<double, 6, 6>::Constant(7.0);
  EXPECT_EQ(k.jac.jacobian(k.data, 6, {}, J), model::JacobianError::kLinkOutOfRange);
  EXPECT_EQ(k.jac.jacobian(k.data, -1, {}, J), model::JacobianError::kLinkOutOfRange);
  EXPECT_EQ(J(0, 0), 7.0) << "J must be left unchanged on an error";
  model::LinkPose<double> pose;
  EXPECT_EQ(k.jac.pose(k.data, 6, pose), model::JacobianError::kLinkOutOfRange);
}

// Q<F> against double: each entry within the error bound QErrorBound derives for that state
// (the same template run on the analysis scalar, nldo/analysis/q_error_bound.hpp), no saturation.
template <int F, int N>
void fixed_within_bound(const char* name, const model::ChainDescription<N>& desc, unsigned seed) {
  using Q = nldo::fixed::Q<F>;
  using nldo::analysis::QErrorBound;
  nldo::fixed::reset_counters();
  Kinematics<N> exact(desc);
  Kinematics<N, Q> fixed(desc);
  Sampler<N> s(desc, seed);
  double worst_lsb = 0.0, worst_bound_lsb = 0.0;
  int violations = 0;
  const double lsb = std::ldexp(1.0, -F);
  for (int trial = 0; trial < 200; ++trial) {
    const Vec<double, N> qd0 = s.position();
    const Vec<double, 3> pt0 = s.uniform(-0.3, 0.3).template head<3>();
    Vec<Q, N> qq;
    for (int i = 0; i < N; ++i) qq(i) = Q(qd0(i));
    Vec<double, N> q;
    for (int i = 0; i < N; ++i) q(i) = static_cast<double>(qq(i));  // the same input
    const model::Point3<Q> pq{Q(pt0(0)), Q(pt0(1)), Q(pt0(2))};
    const model::Point3<double> p{static_cast<double>(pq.x), static_cast<double>(pq.y),
                                  static_cast<double>(pq.z)};
    const int link = trial % N;
    const Mat<double, 6, N> Je = exact.jacobian(q, link, p);
    const Mat<Q, 6, N> Jq = fixed.jacobian(qq, link, pq);
    nldo::analysis::QErrorBoundScope scope(F);
    Kinematics<N, QErrorBound> bound(desc);
    Vec<QErrorBound, N> qb;
    for (int i = 0; i < N; ++i) qb(i) = QErrorBound::interval(q(i), q(i));
    const model::Point3<QErrorBound> pb{QErrorBound::interval(p.x, p.x),
                                        QErrorBound::interval(p.y, p.y),
                                        QErrorBound::interval(p.z, p.z)};
    const Mat<QErrorBound, 6, N> Jb = bound.jacobian(qb, link, pb);
    // The double reference's own rounding (1e-13 reach N, above) is far below 1 LSB.
    const double slack = 1e-13 * reach(desc) * N;
    for (int c = 0; c < N; ++c)
      for (int r = 0; r < 6; ++r) {
        const double e = std::fabs(static_cast<double>(Jq(r, c)) - Je(r, c));
        worst_lsb = std::max(worst_lsb, e / lsb);
        worst_bound_lsb = std::max(worst_bound_lsb, Jb(r, c).err() / lsb);
        if (e > Jb(r, c).err() + slack) ++violations;
      }
  }
  std::printf("%-12s Q<%d> J: err max %.2f LSB (derived bound max %.2f LSB)\n", name, F, worst_lsb,
              worst_bound_lsb);
  EXPECT_EQ(violations, 0) << name;
  EXPECT_EQ(nldo::fixed::counters().saturations, 0u) << name;
}

TEST(ChainJacobian, FixedPointWithinTheDerivedBound) {
  fixed_within_bound<16>("PUMA 560", model::puma560_description(), 8);
  fixed_within_bound<20>("PUMA 560", model::puma560_description(), 9);
  fixed_within_bound<16>("mixed 7", nldo::test::mixed7_description(), 10);
  fixed_within_bound<16>("SCARA chain", model::scara_chain_description(model::ScaraPhysical{}), 11);
}

}  // namespace
