// The observer against the paper's theorems (closed loop of figure 3 on the SCARA), and its
// error paths. Bounds are computed from the theorems, not fitted.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <limits>
#include <vector>

#include "support/scara_fixture.hpp"

namespace nldo::test {
namespace {

using Controller = control::JointController<model::Scara<double>>;
constexpr double kDt = 1e-3;

Controller::Config scara_config(const Mat4& y) {
  Controller::Config c;
  c.gains.kp = Vec4::Constant(2.0);
  c.gains.kv = Vec4::Constant(1.5);
  c.observer.y = y;
  c.observer.period_s = kDt;
  return c;
}

// Theorem 1/2 quantities for a general Y = X^-1 (not only y I):
//   gamma = lambda_min(X + X' - zeta ||X||^2 I)  (a Gamma satisfying (29), since
//           X' Mdot X <= ||Mdot|| X'X <= zeta ||X||^2 I),
//   rate  = gamma / (2 sigma2 ||X||^2),
//   c0    = sqrt(W(0) / (sigma1 lambda_min(X'X))),  W(0) = dtau0' X' M(q0) X dtau0    (39).
struct TheoremBounds {
  double rate = 0, c0 = 0, level_ratio = 0;  // level_ratio = sqrt(sigma2 ||X||^2 / (sigma1 lmin(X'X)))
};

TheoremBounds theorem_bounds(const Mat4& y, const Vec4& dtau0, double zeta) {
  const model::Scara<double> scara;
  double sigma1 = 0, sigma2 = 0;
  scara_inertia_bounds(scara, sigma1, sigma2);
  const Mat4 x = y.inverse();
  const double x_norm2 = Eigen::JacobiSVD<Mat4>(x).singularValues()(0);
  const double xn2 = x_norm2 * x_norm2;
  const Mat4 g = x + x.transpose() - zeta * xn2 * Mat4::Identity();
  const double gamma = Eigen::SelfAdjointEigenSolver<Mat4>(g).eigenvalues()(0);
  const double lmin_xtx = Eigen::SelfAdjointEigenSolver<Mat4>(x.transpose() * x).eigenvalues()(0);
  model::Scara<double>::Data d;
  Mat4 m0;
  scara.update_configuration(d, Vec4::Zero());
  scara.mass_matrix(d, m0);
  const Vec4 xd = x * dtau0;
  TheoremBounds b;
  b.rate = gamma / (2.0 * sigma2 * xn2);
  b.c0 = std::sqrt(xd.dot(m0 * xd) / (sigma1 * lmin_xtx));
  b.level_ratio = std::sqrt(sigma2 * xn2 / (sigma1 * lmin_xtx));
  return b;
}

struct Trace {
  std::vector<double> t, error;   // ||tau_d - tau_d^|| per sample
  double max_qd2 = 0.0;           // for zeta = 5.794 qd2max
  double max_residual = 0.0;      // max ||e_k||, see below
};

// Closed loop with M^ = M (exact model) and a disturbance tau_d(t) on the plant.
// Sampling residual: the observer is the forward-Euler sample of a continuous law, so its
// discrete error obeys dtau_{k+1} = (I - dt Y M^-1(q_k)) dtau_k + (tau_d,k+1 - tau_d,k) - e_k,
//   e_k = Y [(qd_{k+1} - qd_k) - dt M^-1(q_k) (u_k + tau_d,k - N_k)],
// so e_k / dt acts as an extra disturbance rate. It is computed here exactly as defined.
template <class Dist>
Trace run_closed_loop(const Mat4& y, Dist&& tau_d, double duration_s) {
  const model::Scara<double> scara;
  Controller ctl(scara);
  EXPECT_EQ(ctl.configure(scara_config(y)), observer::ConfigError::kNone);
  sim::RigidPlant<model::Scara<double>> plant(scara);
  model::Scara<double>::Data md;
  model::DynamicsTerms<double, 4> terms;
  Trace tr;
  const int steps = static_cast<int>(duration_s / kDt + 0.5);
  for (int k = 0; k <= steps; ++k) {
    const double t = k * kDt;
    const auto s = plant.state();
    const auto out = ctl.step(s.q, s.qd, sim::pick_and_place<4>(kScaraFinal, kScaraDuration, t));
    EXPECT_EQ(out.error, StepError::kNone);
    tr.t.push_back(t);
    tr.error.push_back((tau_d(t) - out.tau_hat).norm());
    tr.max_qd2 = std::fmax(tr.max_qd2, std::fabs(s.qd(1)));
    plant.advance(out.torque_command, kDt, 10, [&](double ts, const Vec4&, const Vec4&) { return tau_d(ts); });
    model::compute_terms(scara, md, s.q, s.qd, terms);
    const Vec4 predicted = terms.mass.ldlt().solve(out.torque_command + tau_d(t) - terms.nonlinear);
    tr.max_residual = std::fmax(tr.max_residual, (y * ((plant.state().qd - s.qd) - kDt * predicted)).norm());
  }
  return tr;
}

double zeta_for(double qd2max) {
  const model::Scara<double> scara;
  return 0.5 * (1.0 + std::sqrt(2.0)) * scara.lumped_parameters().p2 * qd2max;  // (67), errata
}

// Largest excess of the error over c0 exp(-rate t) + radius (<= 0 means within the bound).
double max_excess(const Trace& tr, double c0, double rate, double radius) {
  double worst = -1e300;
  for (std::size_t i = 0; i < tr.t.size(); ++i)
    worst = std::fmax(worst, tr.error[i] - (c0 * std::exp(-rate * tr.t[i]) + radius));
  return worst;
}

const Vec4 kConstantDisturbance = (Vec4() << 3.0, -2.0, 4.0, 0.5).finished();  // N.m, N.m, N, N.m

TEST(ObserverTheorem1, PaperGainTracksConstantDisturbanceWithinEnvelopeAtRateBeta) {
  const Mat4 y = observer::scalar_gain<4>(95.8);
  const Trace tr = run_closed_loop(y, [](double) { return kConstantDisturbance; }, 3.0);
  const TheoremBounds b = theorem_bounds(y, kConstantDisturbance, zeta_for(tr.max_qd2));
  EXPECT_GE(b.rate, 6.0);  // (58) with beta = 6 guarantees at least beta
  // Sampling residual as a disturbance rate kappa_s = max||e||/dt: bounded by Theorem 2's
  // level-set argument with theta -> 1, radius level_ratio * kappa_s / rate.
  const double floor = b.level_ratio * (tr.max_residual / kDt) / b.rate;
  std::printf("rate %.3f /s, c0 %.3f, sampling floor %.2e N.m, final error %.2e N.m\n", b.rate, b.c0,
              floor, tr.error.back());
  EXPECT_LE(max_excess(tr, b.c0, 6.0, floor), 0.0);
  EXPECT_LT(floor, 1e-3);  // the floor is small against the 5.7 N.m initial error
}

TEST(ObserverTheorem1, EnvelopeCheckHasTeethTooSlowGainViolatesRateBeta) {
  // y = 30 gives lambda_min(Y M^-1) = 30/15 = 2 < 6: the beta = 6 envelope must be violated.
  const Mat4 y = observer::scalar_gain<4>(30.0);
  const Trace tr = run_closed_loop(y, [](double) { return kConstantDisturbance; }, 2.0);
  const TheoremBounds b = theorem_bounds(observer::scalar_gain<4>(95.8), kConstantDisturbance, zeta_for(tr.max_qd2));
  EXPECT_GT(max_excess(tr, b.c0, 6.0, 1e-3), 0.1);
}

TEST(ObserverTheorem1, GeneralNonSymmetricGainChenNikoobinStructureConverges) {
  // Y = c * lower-triangular ones (49): not symmetric, not diagonal.
  const Mat4 y = observer::chen_nikoobin_gain<4>(60.0);
  const Trace tr = run_closed_loop(y, [](double) { return kConstantDisturbance; }, 4.0);
  const TheoremBounds b = theorem_bounds(y, kConstantDisturbance, zeta_for(tr.max_qd2));
  ASSERT_GT(b.rate, 0.0);  // (29) holds with this Y: Theorem 1 applies
  const double floor = b.level_ratio * (tr.max_residual / kDt) / b.rate;
  EXPECT_LE(max_excess(tr, b.c0, b.rate, floor), 0.0);
  EXPECT_LT(tr.error.back(), 0.05 * kConstantDisturbance.norm());
}

TEST(ObserverTheorem2, RampDisturbanceStaysWithinUltimateBound) {
  // ||d tau_d / dt|| = kappa; Theorem 2 with Gamma = gamma I: radius 2 kappa sigma2 ||X||^2 /
  // (theta lambda_min(Gamma)) = kappa / (theta rate) for Y = y I; rate (1 - theta) * rate.
  const double kappa = 2.0;  // N.m/s
  const Vec4 dir = Vec4::Constant(0.5);  // unit vector
  auto dist = [&](double t) { return Vec4(kConstantDisturbance + kappa * t * dir); };
  const Mat4 y = observer::scalar_gain<4>(95.8);
  const Trace tr = run_closed_loop(y, dist, 4.0);
  const TheoremBounds b = theorem_bounds(y, kConstantDisturbance, zeta_for(tr.max_qd2));
  const double theta = 0.5;
  const double floor = b.level_ratio * (tr.max_residual / kDt) / b.rate;
  const double radius = kappa / (theta * b.rate);
  std::printf("ramp: radius %.3f N.m, final error %.4f N.m\n", radius, tr.error.back());
  EXPECT_LE(max_excess(tr, b.c0, (1.0 - theta) * b.rate, radius + floor), 0.0);
  // Teeth: the error does not vanish under a ramp: it tends to M(q) kappa dir / y, whose norm
  // is at most sigma2 kappa / y = 0.31 N.m (0.21 measured).
  EXPECT_GT(tr.error.back(), 0.01);
}

// --- error paths ---------------------------------------------------------------------------

struct ObserverFixture : ::testing::Test {
  model::Scara<double> scara;
  model::Scara<double>::Data data;
  observer::DisturbanceObserver<double, 4> obs;
  InputBounds<double, 4> bounds;
  Vec4 q = (Vec4() << 0.1, 0.2, 0.005, 0.3).finished();
  Vec4 qd = (Vec4() << 0.3, -0.2, 0.01, 0.1).finished();
  Vec4 tau = (Vec4() << 1.0, 0.5, -50.0, 0.1).finished();

  void SetUp() override {
    bounds.q_min = Vec4(-3, -2.5, 0.0, -3);
    bounds.q_max = Vec4(3, 2.5, 0.2, 3);
    bounds.qd_abs_max = Vec4(3, 3, 0.5, 6);
    bounds.tau_abs_max = Vec4(100, 50, 150, 10);
    observer::ObserverConfig<4> cfg;
    cfg.y = observer::scalar_gain<4>(95.8);
    ASSERT_EQ(obs.configure(cfg, observer::ObserverKind::kModified, bounds), observer::ConfigError::kNone);
    ASSERT_EQ(obs.update(scara, data, q, qd, tau), StepError::kNone);
  }
};

TEST_F(ObserverFixture, StartsAtZeroEstimateAndResetReturnsToZero) {
  observer::DisturbanceObserver<double, 4> fresh;
  observer::ObserverConfig<4> cfg;
  cfg.y = observer::scalar_gain<4>(95.8);
  ASSERT_EQ(fresh.configure(cfg), observer::ConfigError::kNone);
  EXPECT_EQ(fresh.estimate(qd), Vec4::Zero());
  EXPECT_NE(obs.estimate(qd), Vec4::Zero());  // one update moved it
  obs.reset();
  EXPECT_EQ(obs.estimate(qd), Vec4::Zero());
  // First update after reset starts from tau_d^(0) = 0: z = -Y qd, so the step equals that of
  // a fresh observer.
  ASSERT_EQ(obs.update(scara, data, q, qd, tau), StepError::kNone);
  ASSERT_EQ(fresh.update(scara, data, q, qd, tau), StepError::kNone);
  EXPECT_EQ(obs.estimate(qd), fresh.estimate(qd));
}

TEST_F(ObserverFixture, NonFiniteInputsAreRejectedAndLeaveStateUnchanged) {
  const Vec4 before = obs.state();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  for (int i = 0; i < 4; ++i) {
    for (double bad : {nan, inf, -inf}) {
      Vec4 bq = q, bqd = qd, bt = tau;
      bq(i) = bad;
      EXPECT_EQ(obs.update(scara, data, bq, qd, tau), StepError::kNonFiniteInput);
      bqd(i) = bad;
      EXPECT_EQ(obs.update(scara, data, q, bqd, tau), StepError::kNonFiniteInput);
      bt(i) = bad;
      EXPECT_EQ(obs.update(scara, data, q, qd, bt), StepError::kNonFiniteInput);
    }
  }
  EXPECT_EQ(obs.state(), before);
  EXPECT_EQ(obs.counters().rejected_inputs, 4u * 3u * 3u);
  EXPECT_EQ(obs.counters().updates, 1u);
}

TEST_F(ObserverFixture, OutOfRangeInputsAreRejectedWithTheirOwnCode) {
  const Vec4 before = obs.state();
  Vec4 bq = q;
  bq(2) = 0.25;  // prismatic joint beyond 0.2 m
  EXPECT_EQ(obs.update(scara, data, bq, qd, tau), StepError::kPositionOutOfRange);
  bq = q;
  bq(0) = -3.01;
  EXPECT_EQ(obs.update(scara, data, bq, qd, tau), StepError::kPositionOutOfRange);
  Vec4 bqd = qd;
  bqd(3) = -6.5;
  EXPECT_EQ(obs.update(scara, data, q, bqd, tau), StepError::kVelocityOutOfRange);
  Vec4 bt = tau;
  bt(1) = 50.5;
  EXPECT_EQ(obs.update(scara, data, q, qd, bt), StepError::kTorqueOutOfRange);
  EXPECT_EQ(obs.state(), before);
  EXPECT_EQ(obs.counters().rejected_inputs, 4u);
}

TEST(ObserverErrors, NonPositiveDefiniteInertiaIsReportedNotUsed) {
  const model::ConstantInertia<double, 4> bad_model(Vec4(1.0, 2.0, -0.5, 1.0));
  model::ConstantInertia<double, 4>::Data d;
  observer::DisturbanceObserver<double, 4> obs;
  ASSERT_EQ(obs.configure(observer::ObserverConfig<4>{}), observer::ConfigError::kNone);
  EXPECT_EQ(obs.update(bad_model, d, Vec4::Zero(), Vec4::Zero(), Vec4::Ones()), StepError::kSingularInertia);
  EXPECT_EQ(obs.counters().singular_inertia, 1u);
  EXPECT_EQ(obs.state(), Vec4::Zero());
}

TEST(ObserverErrors, BadConfigurationsAreRefused) {
  observer::DisturbanceObserver<double, 4> obs;
  observer::ObserverConfig<4> cfg;
  cfg.period_s = 0.0;
  EXPECT_EQ(obs.configure(cfg), observer::ConfigError::kBadPeriod);
  cfg.period_s = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(obs.configure(cfg), observer::ConfigError::kBadPeriod);
  cfg.period_s = 1e-3;
  cfg.y(2, 2) = std::numeric_limits<double>::infinity();
  EXPECT_EQ(obs.configure(cfg), observer::ConfigError::kNonFiniteGain);
  cfg.y = Mat4::Identity();
  cfg.y.row(3) = cfg.y.row(1);  // rank 3
  EXPECT_EQ(obs.configure(cfg), observer::ConfigError::kSingularGain);
}

TEST(ObserverKinds, BasicObserverWithExactAccelerationMatchesModifiedInContinuousLimit) {
  // With the true acceleration, (19) and (25) have the same error dynamics (26) = (21). At a
  // fine sample period both track a constant disturbance to the same value.
  const model::Scara<double> scara;
  model::Scara<double>::Data d;
  observer::DisturbanceObserver<double, 4> basic, modified;
  observer::ObserverConfig<4> cfg;
  cfg.y = observer::scalar_gain<4>(95.8);
  cfg.period_s = 1e-4;
  ASSERT_EQ(basic.configure(cfg, observer::ObserverKind::kBasic), observer::ConfigError::kNone);
  ASSERT_EQ(modified.configure(cfg, observer::ObserverKind::kModified), observer::ConfigError::kNone);
  sim::RigidPlant<model::Scara<double>> plant(scara);
  const Vec4 tau = (Vec4() << 2.0, 1.0, -55.0, 0.05).finished();  // open loop, slow drift
  model::DynamicsTerms<double, 4> terms;
  for (int k = 0; k < 10000; ++k) {  // 1 s
    const auto s = plant.state();
    model::compute_terms(scara, d, s.q, s.qd, terms);
    const Vec4 qdd = terms.mass.ldlt().solve(tau + kConstantDisturbance - terms.nonlinear);
    ASSERT_EQ(basic.update(terms, s.qd, tau, &qdd), StepError::kNone);
    ASSERT_EQ(modified.update(terms, s.qd, tau), StepError::kNone);
    plant.advance(tau, 1e-4, 1, [](double, const Vec4&, const Vec4&) { return kConstantDisturbance; });
  }
  const Vec4 qd = plant.state().qd;
  // Both inside Theorem 1's envelope at t = 1 s: c0 exp(-rate t) with c0, rate from (39).
  const TheoremBounds b = theorem_bounds(cfg.y, kConstantDisturbance, zeta_for(3.0));
  const double envelope = b.c0 * std::exp(-b.rate * 1.0);
  EXPECT_LT((basic.estimate(qd) - kConstantDisturbance).norm(), envelope);
  EXPECT_LT((modified.estimate(qd) - kConstantDisturbance).norm(), envelope);
  // And they are different code paths: the basic one ignores p(qd) entirely.
  EXPECT_NE(basic.estimate(qd), modified.estimate(qd));
  // The basic observer refuses to run without an acceleration.
  EXPECT_EQ(basic.update(terms, qd, tau, nullptr), StepError::kNonFiniteInput);
}

}  // namespace
}  // namespace nldo::test
