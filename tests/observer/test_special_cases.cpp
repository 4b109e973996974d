// The Remark of section 3.1: earlier observers are configurations of the same code. Each test
// compares against an independent implementation of the published formula.
#include <gtest/gtest.h>

#include <cmath>

#include "support/scara_fixture.hpp"

namespace nldo::test {
namespace {

// Conventional DOB in its transfer-function form (Ohnishi 1996; Katsura et al. 2003):
//   tau_dis^ = g/(s+g) (K_tn I_ref + g J_n qd) - g J_n qd,  per joint,
// with the low-pass filter x' = g (in - x) discretised by the same forward Euler. Its sign
// convention is J qdd = K_tn I_ref - tau_dis, so tau_d^ of (15) = -tau_dis^.
struct PublishedConventionalDob {
  Vec4 x = Vec4::Zero();
  Vec4 g, jn;
  bool started = false;
  Vec4 estimate(const Vec4& qd) const { return -(x - g.cwiseProduct(jn).cwiseProduct(qd)); }
  void update(const Vec4& qd, const Vec4& torque, double dt) {
    const Vec4 in = torque + g.cwiseProduct(jn).cwiseProduct(qd);
    if (!started) x = g.cwiseProduct(jn).cwiseProduct(qd);  // tau_dis^(0) = 0
    started = true;
    x += dt * g.cwiseProduct(in - x);
  }
};

// Drives both observers with the same (q, qd, tau) sequence from an open-loop SCARA run.
template <class Model>
double max_difference_conventional(const Model& m, const Mat4& y, PublishedConventionalDob& ref) {
  typename Model::Data d;
  observer::DisturbanceObserver<double, 4> obs;
  observer::ObserverConfig<4> cfg;
  cfg.y = y;
  EXPECT_EQ(obs.configure(cfg), observer::ConfigError::kNone);
  const model::Scara<double> scara;
  sim::RigidPlant<model::Scara<double>> plant(scara);
  double worst = 0.0;
  for (int k = 0; k < 2000; ++k) {
    const auto s = plant.state();
    const Vec4 tau = (Vec4() << std::sin(0.003 * k), 0.5 * std::cos(0.002 * k), -58.0, 0.02).finished();
    EXPECT_EQ(obs.update(m, d, s.q, s.qd, tau), StepError::kNone);
    ref.update(s.qd, tau, 1e-3);
    worst = std::fmax(worst, (obs.estimate(s.qd) - ref.estimate(s.qd)).cwiseAbs().maxCoeff());
    plant.advance(tau, 1e-3, 4, [](double, const Vec4&, const Vec4&) { return Vec4::Zero(); });
  }
  return worst;
}

TEST(SpecialCases, ConventionalLinearDobReproducesTransferFunctionForm) {
  // M^ = diag{m_i}, N^ = 0, X = diag{x_i}: L = diag{1/(x_i m_i)}. Equivalent to g_i = 1/(x_i m_i).
  const Vec4 m(8.0, 2.5, 6.0, 0.06), x(0.02, 0.01, 0.005, 0.5);
  const model::ConstantInertia<double, 4> mhat(m);
  PublishedConventionalDob ref;
  ref.jn = m;
  ref.g = (x.cwiseProduct(m)).cwiseInverse();
  // Same arithmetic up to reassociation: agreement to ~1e-12 of values O(100).
  EXPECT_LT(max_difference_conventional(mhat, observer::conventional_gain<4>(x), ref), 1e-9);
}

TEST(SpecialCases, KatsuraDobWithGreac100ReproducesPublishedObserver) {
  const Vec4 jn(8.26, 2.51, 6.0, 0.06);
  const model::ConstantInertia<double, 4> mhat(jn);
  PublishedConventionalDob ref;
  ref.jn = jn;
  ref.g = Vec4::Constant(100.0);  // g_reac = 100 rad/s, K_tn = 1
  const Mat4 y = observer::katsura_gain<4>(jn, 100.0);
  EXPECT_LT(max_difference_conventional(mhat, y, ref), 1e-9);
  // And its gain matrix is L = Y M^-1 = g_reac I exactly as published.
  EXPECT_NEAR((y * jn.cwiseInverse().asDiagonal()).diagonal().maxCoeff(), 100.0, 1e-12);
  EXPECT_NEAR((y * jn.cwiseInverse().asDiagonal()).diagonal().minCoeff(), 100.0, 1e-12);
}

TEST(SpecialCases, LiuPengGainIsTheConstantDiagonalInertiaCase) {
  const Vec4 k(11.60, 38.17, 23.95, 159.67);
  const Vec4 mbar = observer::liu_peng_inertia<4>(k, 95.8);
  // The errata: K = 95.8 diag{8.26, 2.51, 4.00, 0.60}^-1 to the paper's printed digits
  // (half a unit in the last printed place of K: 0.005 -> m within 0.005 * m / k).
  const Vec4 printed(8.26, 2.51, 4.00, 0.60);
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(mbar(i), printed(i), 0.005 * printed(i) / k(i) + 0.005);
  // The framework's gain L = Y M^-1 with this M^ is exactly K.
  const Mat4 l = observer::scalar_gain<4>(95.8) * mbar.cwiseInverse().asDiagonal();
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(l(i, i), k(i), 1e-12 * k(i));
  EXPECT_EQ((l - Mat4(l.diagonal().asDiagonal())).cwiseAbs().maxCoeff(), 0.0);
}

TEST(SpecialCases, ChenNikoobinAuxiliaryVectorIsEquation48) {
  const double c = 42.0;
  const Mat4 y = observer::chen_nikoobin_gain<4>(c);
  const Vec4 qd(0.3, -0.7, 0.02, 1.1);
  // (48): p = c [qd1, qd1 + qd2, qd1 + qd2 + qd3, qd1 + ... + qd4].
  const Vec4 p48(c * qd(0), c * (qd(0) + qd(1)), c * (qd(0) + qd(1) + qd(2)), c * qd.sum());
  // In the observer p = Y qd is what tau_d^ - z adds: check through the observer itself.
  observer::DisturbanceObserver<double, 4> obs;
  observer::ObserverConfig<4> cfg;
  cfg.y = y;
  ASSERT_EQ(obs.configure(cfg), observer::ConfigError::kNone);
  const model::Scara<double> scara;
  model::Scara<double>::Data d;
  ASSERT_EQ(obs.update(scara, d, Vec4::Zero(), Vec4::Zero(), Vec4(0, 0, -58.8, 0)), StepError::kNone);
  const Vec4 p_observer = obs.estimate(qd) - obs.estimate(Vec4::Zero());
  EXPECT_LT((p_observer - p48).cwiseAbs().maxCoeff(), 1e-12);
  // L = X^-1 M^-1 with M^ = M (the exact model), as Chen et al. take it.
  EXPECT_EQ(obs.y(), y);
}

TEST(SpecialCases, AnalyticalSolution58GivesThePapersScaraGain) {
  // errata: sigma2 = 14.992, zeta = 5.794 * 2 rad/s; (58) with beta = 6 gives 95.75.
  EXPECT_NEAR(observer::analytical_gain(5.794 * 2.0, 6.0, 14.992), 95.75, 0.01);
}

}  // namespace
}  // namespace nldo::test
