// The damped least-squares wrench estimate (contact/wrench_estimator.hpp), the Jacobi
// eigenvalues it reports its conditioning with, and the external-torque estimate
// (contact/external_torque.hpp), in double and Q<F>.
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>

#include "model/test_chains.hpp"
#include "nldo/contact/external_torque.hpp"
#include "nldo/contact/symmetric_eigenvalues.hpp"
#include "nldo/contact/wrench_estimator.hpp"
#include "nldo/fixed/q.hpp"
#include "nldo/model/chain_jacobian.hpp"
#include "nldo/model/puma560.hpp"
#include "nldo/model/scara_chain.hpp"

namespace {

namespace model = nldo::model;
namespace contact = nldo::contact;
using nldo::Mat;
using nldo::SquareMat;
using nldo::StepError;
using nldo::Vec;
using V6 = Vec<double, 6>;

Mat<double, 6, 6> puma_jacobian(const V6& q, const model::Point3<double>& p = {0.0, 0.0, 0.1}) {
  static const auto desc = model::puma560_description();
  static const model::SerialChain<6, double> chain(desc);
  static const model::ChainJacobian<6, double> jac(desc);
  model::SerialChain<6, double>::Data d;
  chain.update_configuration(d, q);
  Mat<double, 6, 6> J;
  EXPECT_EQ(jac.jacobian(d, 5, p, J), model::JacobianError::kNone);
  return J;
}

TEST(SymmetricEigenvalues, AgreeWithEigensSolver) {
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  double worst = 0.0;
  for (int trial = 0; trial < 200; ++trial) {
    Mat<double, 6, 6> b;
    for (int i = 0; i < 36; ++i) b.data()[i] = u(rng);
    const SquareMat<double, 6> a = b * b.transpose();
    Vec<double, 6> mine = contact::symmetric_eigenvalues<double, 6>(a);
    std::sort(mine.data(), mine.data() + 6);
    const Eigen::SelfAdjointEigenSolver<SquareMat<double, 6>> ref(a);
    worst = std::max(worst, (mine - ref.eigenvalues()).cwiseAbs().maxCoeff() / a.norm());
  }
  // Six sweeps of a 6 x 6: converged to rounding (both methods are backward stable: a few
  // tens of ulp of |A|).
  EXPECT_LE(worst, 1e-13);
}

// Away from singularities the adaptive damping is off and tau = J^T F gives F back to rounding
// (the solve of an SPD system of condition kappa: 1e-12 kappa relative).
TEST(WrenchEstimator, RecoversTheWrenchAwayFromSingularities) {
  contact::WrenchEstimator<double, 6, 6> est;
  ASSERT_TRUE(est.configure({0.05, 0.04, 6}).ok());
  std::mt19937 rng(2);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  int checked = 0;
  for (int trial = 0; trial < 200; ++trial) {
    V6 q;
    for (int i = 0; i < 6; ++i) q(i) = 1.5 * u(rng);
    if (std::fabs(std::sin(q(4))) < 0.3) continue;  // keep off the wrist singularity
    const Mat<double, 6, 6> J = puma_jacobian(q);
    V6 f;
    for (int i = 0; i < 6; ++i) f(i) = (i < 3 ? 50.0 : 5.0) * u(rng);
    contact::WrenchEstimate<double, 6> out;
    ASSERT_EQ(est.estimate(J, J.transpose() * f, out), contact::WrenchError::kNone);
    const Eigen::JacobiSVD<Mat<double, 6, 6>> svd(J);
    const double smin = svd.singularValues().minCoeff();
    if (smin < 0.04) continue;
    ++checked;
    EXPECT_EQ(out.damping, 0.0);
    const double kappa = svd.singularValues().maxCoeff() / smin;
    EXPECT_LE((out.wrench - f).norm(), 1e-12 * kappa * kappa * f.norm());
    EXPECT_NEAR(out.sigma_min, smin, 1e-12);
    EXPECT_NEAR(out.manipulability, std::sqrt((J * J.transpose()).determinant()), 1e-10);
  }
  EXPECT_GT(checked, 50);
}

// Constant damping: |F^ - F| <= lambda^2 / (sigma_min^2 + lambda^2) |F|, and the bias is real.
TEST(WrenchEstimator, ConstantDampingBiasIsWithinItsBound) {
  contact::WrenchEstimator<double, 6, 6> est;
  const double lambda = 0.05;
  ASSERT_TRUE(est.configure({lambda, 0.0, 6}).ok());
  V6 q;
  q << 0.3, -0.7, 1.1, 0.4, 0.9, -0.2;
  const Mat<double, 6, 6> J = puma_jacobian(q);
  V6 f;
  f << 30.0, -20.0, 10.0, 2.0, -1.0, 0.5;
  contact::WrenchEstimate<double, 6> out;
  ASSERT_EQ(est.estimate(J, J.transpose() * f, out), contact::WrenchError::kNone);
  const double s = out.sigma_min;
  const double err = (out.wrench - f).norm();
  EXPECT_LE(err, lambda * lambda / (s * s + lambda * lambda) * f.norm() + 1e-9);
  EXPECT_GT(err, 0.0);
  EXPECT_EQ(out.damping, lambda);
}

// At the wrist singularity (q5 = 0: axes 4 and 6 aligned) sigma_min is 0, the adaptive damping
// is at its maximum, and the estimate stays bounded: sigma / (sigma^2 + lambda^2) <= 1 / (2 lambda)
// per singular direction, so |F^| <= |tau| / (2 lambda).
TEST(WrenchEstimator, DampsAtTheWristSingularity) {
  contact::WrenchEstimator<double, 6, 6> est;
  const double lambda = 0.05;
  ASSERT_TRUE(est.configure({lambda, 0.04, 6}).ok());
  V6 q;
  q << 0.3, -0.7, 1.1, 0.4, 0.0, -0.2;
  const Mat<double, 6, 6> J = puma_jacobian(q);
  V6 tau;
  tau << 5.0, -3.0, 2.0, 1.0, 0.5, -0.7;
  contact::WrenchEstimate<double, 6> out;
  ASSERT_EQ(est.estimate(J, tau, out), contact::WrenchError::kNone);
  EXPECT_LE(out.sigma_min, 1e-7);
  EXPECT_NEAR(out.damping, lambda, 1e-9);
  EXPECT_LE(out.wrench.norm(), tau.norm() / (2 * lambda) + 1e-9);
  EXPECT_LE(out.manipulability, 1e-7);
  EXPECT_EQ(est.counters().damped, 1u);
}

// The SCARA has 4 joints: a 6-row J J^T is singular whatever q (rows wx, wy are zero), so the
// undamped solve reports it; the 4 rows of (61) are regular.
TEST(WrenchEstimator, ReportsAnUndampedSingularSystem) {
  const auto desc = model::scara_chain_description(model::ScaraPhysical{});
  const model::SerialChain<4, double> chain(desc);
  const model::ChainJacobian<4, double> jac(desc);
  model::SerialChain<4, double>::Data d;
  Vec<double, 4> q;
  q << 0.3, 1.0, 0.1, 0.2;
  chain.update_configuration(d, q);
  Mat<double, 6, 4> J;
  ASSERT_EQ(jac.jacobian(d, 3, {}, J), model::JacobianError::kNone);
  contact::WrenchEstimator<double, 6, 4> six;
  ASSERT_TRUE(six.configure({0.0, 0.0, 6}).ok());
  contact::WrenchEstimate<double, 6> out6;
  EXPECT_EQ(six.estimate(J, Vec<double, 4>::Ones(), out6),
            contact::WrenchError::kNotPositiveDefinite);
  EXPECT_EQ(six.counters().not_positive_definite, 1u);
  Mat<double, 4, 4> J4;
  J4 << J.row(0), J.row(1), J.row(2), J.row(5);
  contact::WrenchEstimator<double, 4, 4> four;
  ASSERT_TRUE(four.configure({0.0, 0.0, 6}).ok());
  contact::WrenchEstimate<double, 4> out4;
  Vec<double, 4> f;
  f << 20.0, -10.0, 15.0, 1.0;  // fx, fy, fz, nz at the tool
  ASSERT_EQ(four.estimate(J4, J4.transpose() * f, out4), contact::WrenchError::kNone);
  EXPECT_LE((out4.wrench - f).norm(), 1e-10);
}

TEST(WrenchEstimator, RejectsBadConfigurationAndInput) {
  contact::WrenchEstimator<double, 6, 6> est;
  EXPECT_EQ(est.configure({-1.0, 0.0, 6}).code, contact::WrenchConfigError::kBadDamping);
  EXPECT_EQ(est.configure({0.1, std::nan(""), 6}).code, contact::WrenchConfigError::kBadThreshold);
  EXPECT_EQ(est.configure({0.1, 0.0, 0}).code, contact::WrenchConfigError::kBadSweeps);
  EXPECT_GT(est.configure({0.1, 0.0, 0}).detail.size(), 0u);
  ASSERT_TRUE(est.configure({0.05, 0.04, 6}).ok());
  Mat<double, 6, 6> J = puma_jacobian(V6::Constant(0.3));
  J(2, 3) = std::nan("");
  contact::WrenchEstimate<double, 6> out;
  out.wrench = V6::Constant(9.0);
  EXPECT_EQ(est.estimate(J, V6::Ones(), out), contact::WrenchError::kNonFiniteInput);
  EXPECT_EQ(out.wrench, V6::Constant(9.0));
  EXPECT_EQ(est.counters().rejected_inputs, 1u);
}

// Q16.16 against double on the 4-row SCARA problem (forces up to 50 N, J entries < 1 m), the
// same rounded inputs on both sides, constant damping (so lambda is the same constant in both).
// First-order perturbation bound of the SPD solve A F = b, A = J J^T + lambda^2 I:
// |dF| <= (|db| + |dA| |F|) / lambda_min(A), with
//   db: each of the R entries of J tau is N products rounded by 1/2 LSB: |db| <= sqrt(R) N/2 LSB;
//   dA: each entry of J J^T is N rounded products and lambda^2 one more rounding, and the
//       unpivoted LDL^T in Q (Higham, "Accuracy and Stability", thm 10.3, with the unit roundoff
//       replaced by the 1/2-LSB absolute rounding of each of its <= R products per entry,
//       relative to max |A_ij|) adds R LSB max|A_ij|: |dA| <= R ((N + 1)/2 + R max(1, |A|max)) LSB;
// lambda_min(A) = sigma_min^2 + lambda^2 from the double run; the output rounds by 1/2 LSB.
TEST(WrenchEstimator, FixedPointAgreesWithDouble) {
  using Q = nldo::fixed::Q<16>;
  nldo::fixed::reset_counters();
  const auto desc = model::scara_chain_description(model::ScaraPhysical{});
  const model::SerialChain<4, double> chain(desc);
  const model::ChainJacobian<4, double> jac(desc);
  model::SerialChain<4, double>::Data d;
  contact::WrenchEstimator<double, 4, 4> ed;
  contact::WrenchEstimator<Q, 4, 4> eq;
  ASSERT_TRUE(ed.configure({0.05, 0.0, 6}).ok());
  ASSERT_TRUE(eq.configure({0.05, 0.0, 6}).ok());
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const double lsb = std::ldexp(1.0, -16);
  double worst_ratio = 0.0, worst_n = 0.0;
  for (int trial = 0; trial < 200; ++trial) {
    Vec<double, 4> q;
    q << 2.5 * u(rng), 0.3 + 2.0 * std::fabs(u(rng)), 0.15 + 0.1 * u(rng), 3.0 * u(rng);
    chain.update_configuration(d, q);
    Mat<double, 6, 4> J;
    ASSERT_EQ(jac.jacobian(d, 3, {}, J), model::JacobianError::kNone);
    Mat<double, 4, 4> Jd;
    Jd << J.row(0), J.row(1), J.row(2), J.row(5);
    Mat<Q, 4, 4> Jq;
    for (int i = 0; i < 16; ++i) {
      Jq.data()[i] = Q(Jd.data()[i]);
      Jd.data()[i] = static_cast<double>(Jq.data()[i]);  // the same input on both sides
    }
    Vec<double, 4> f;
    f << 50.0 * u(rng), 50.0 * u(rng), 50.0 * u(rng), 5.0 * u(rng);
    Vec<double, 4> tau = Jd.transpose() * f;
    Vec<Q, 4> tq;
    for (int i = 0; i < 4; ++i) {
      tq(i) = Q(tau(i));
      tau(i) = static_cast<double>(tq(i));
    }
    contact::WrenchEstimate<double, 4> od;
    contact::WrenchEstimate<Q, 4> oq;
    ASSERT_EQ(ed.estimate(Jd, tau, od), contact::WrenchError::kNone);
    ASSERT_EQ(eq.estimate(Jq, tq, oq), contact::WrenchError::kNone);
    const double lam_min = od.sigma_min * od.sigma_min + od.damping * od.damping;
    const double a_max = (Jd * Jd.transpose()).cwiseAbs().maxCoeff() + od.damping * od.damping;
    const double db = std::sqrt(4.0) * 4 / 2.0 * lsb;
    const double dA = 4 * ((4 + 1) / 2.0 + 4 * std::max(1.0, a_max)) * lsb;
    const double bound = (db + dA * od.wrench.norm()) / lam_min + lsb / 2;
    double e = 0.0;
    for (int i = 0; i < 4; ++i)
      e = std::max(e, std::fabs(static_cast<double>(oq.wrench(i)) - od.wrench(i)));
    worst_ratio = std::max(worst_ratio, e / bound);
    worst_n = std::max(worst_n, e);
    EXPECT_LE(e, bound) << "trial " << trial;
  }
  std::printf("Q16.16 wrench: |F_q - F| max %.2e N (%.0f LSB), error / bound max %.2f\n", worst_n,
              worst_n / lsb, worst_ratio);
  EXPECT_EQ(nldo::fixed::counters().saturations, 0u);
}

TEST(ExternalTorque, SubtractsTheModelledFriction) {
  Vec<double, 3> fv, fc, band;
  fv << 2.0, 1.0, 0.5;
  fc << 3.0, 1.5, 0.8;
  band << 0.01, 0.01, 0.02;
  const contact::ViscousCoulombFriction<double, 3> friction(fv, fc, band);
  Vec<double, 3> qd, tau_ext_true, q = Vec<double, 3>::Zero();
  qd << 0.5, -0.005, 0.0;
  tau_ext_true << 4.0, -2.0, 1.0;
  // What an estimator sees: tau_d = tau_ext - tau_f.
  Vec<double, 3> tau_f;
  tau_f << 2.0 * 0.5 + 3.0, 1.0 * -0.005 + 1.5 * -0.5, 0.0;
  const Vec<double, 3> tau_d = tau_ext_true - tau_f;
  Vec<double, 3> tau_ext;
  ASSERT_EQ(contact::external_torque(tau_d, q, qd, friction, tau_ext), StepError::kNone);
  EXPECT_LE((tau_ext - tau_ext_true).cwiseAbs().maxCoeff(), 1e-15);
  const contact::NoModelledDisturbance<double, 3> none;
  const contact::ModelledParts<contact::ViscousCoulombFriction<double, 3>,
                               contact::NoModelledDisturbance<double, 3>>
      both{friction, none};
  ASSERT_EQ(contact::external_torque(tau_d, q, qd, both, tau_ext), StepError::kNone);
  EXPECT_LE((tau_ext - tau_ext_true).cwiseAbs().maxCoeff(), 1e-15);
  qd(0) = std::nan("");
  const Vec<double, 3> before = tau_ext;
  EXPECT_EQ(contact::external_torque(tau_d, q, qd, none, tau_ext), StepError::kNonFiniteInput);
  EXPECT_EQ(tau_ext, before);
}

}  // namespace
