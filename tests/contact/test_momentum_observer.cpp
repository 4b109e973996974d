// The generalized-momentum observer (contact/momentum_observer.hpp): its exact first-order rate,
// its tracking error on a moving arm within the bound its discretisation leaves, the same
// samples through KDL's ChainExternalWrenchEstimator, C^T qd against Mdot qd - C qd, the NLDO
// swapped in through the same calls, and Q<F>.
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <cstdio>
#include <vector>

#include "kdl_contact_reference.hpp"
#include "model/test_chains.hpp"
#include "nldo/analysis/q_error_bound.hpp"
#include "nldo/contact/collision_detector.hpp"
#include "nldo/contact/momentum_observer.hpp"
#include "nldo/contact/momentum_terms.hpp"
#include "nldo/fixed/q.hpp"
#include "nldo/model/puma560.hpp"
#include "nldo/model/scara.hpp"
#include "nldo/model/scara_chain.hpp"
#include "nldo/observer/disturbance_observer.hpp"

namespace {

namespace model = nldo::model;
namespace contact = nldo::contact;
using nldo::SquareMat;
using nldo::StepError;
using nldo::Vec;
using V6 = Vec<double, 6>;
using M6 = SquareMat<double, 6>;
using Chain6 = model::SerialChain<6, double>;

constexpr double kT = 1e-3;     // sample period, s
constexpr double kGain = 50.0;  // K_I, 1/s: T K = 0.05

nldo::observer::ObserverConfig<6> gain_config(double k) {
  nldo::observer::ObserverConfig<6> c;
  c.y = M6::Identity() * k;
  c.period_s = kT;
  return c;
}

// A PUMA 560 under computed-torque control along a smooth path, simulated by RK4
// (10 substeps per sample, torque held over the sample), with a constant external torque
// switched on at sample k_on. Records what an estimator sees at each sample.
struct Samples {
  std::vector<V6> q, qd, tau, tau_ext;
};

Samples simulate(const Chain6& plant, int samples, int k_on, const V6& tau_ext_on) {
  Samples s;
  Chain6::Data d;
  V6 q0;
  q0 << 0.2, -0.6, 0.9, 0.3, 0.7, -0.4;
  V6 q = q0, qd = V6::Zero();
  auto accel = [&](const V6& qq, const V6& vv, const V6& tau) {
    M6 m;
    V6 n;
    plant.update_configuration(d, qq);
    plant.mass_matrix(d, m);
    plant.nonlinear_effects(d, vv, n);
    return V6(m.ldlt().solve(tau - n));
  };
  for (int k = 0; k < samples; ++k) {
    const double t = k * kT;
    // Reference q0 + a(t) sin(w t), a = 0.3 (1 - e^{-t/0.2}): starts at rest, smooth.
    V6 qr, qdr, qddr;
    const double a = 0.3 * (1.0 - std::exp(-t / 0.2)), ad = 0.3 / 0.2 * std::exp(-t / 0.2),
                 add = -ad / 0.2;
    for (int i = 0; i < 6; ++i) {
      const double w = 1.5 + 0.3 * i, sw = std::sin(w * t), cw = std::cos(w * t);
      qr(i) = q0(i) + a * sw;
      qdr(i) = a * w * cw + ad * sw;
      qddr(i) = -a * w * w * sw + 2.0 * ad * w * cw + add * sw;
    }
    M6 m;
    V6 n;
    plant.update_configuration(d, q);
    plant.mass_matrix(d, m);
    plant.nonlinear_effects(d, qd, n);
    const V6 tau = m * (qddr + 100.0 * (qr - q) + 20.0 * (qdr - qd)) + n;  // computed torque
    const V6 ext = k >= k_on ? tau_ext_on : V6::Zero();
    s.q.push_back(q);
    s.qd.push_back(qd);
    s.tau.push_back(tau);
    s.tau_ext.push_back(ext);
    const int sub = 10;
    const double h = kT / sub;
    for (int j = 0; j < sub; ++j) {
      const V6 u = tau + ext;
      const V6 k1v = accel(q, qd, u), k1q = qd;
      const V6 k2v = accel(q + 0.5 * h * k1q, qd + 0.5 * h * k1v, u), k2q = qd + 0.5 * h * k1v;
      const V6 k3v = accel(q + 0.5 * h * k2q, qd + 0.5 * h * k2v, u), k3q = qd + 0.5 * h * k2v;
      const V6 k4v = accel(q + h * k3q, qd + h * k3v, u), k4q = qd + h * k3v;
      q += h / 6.0 * (k1q + 2.0 * k2q + 2.0 * k3q + k4q);
      qd += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
    }
  }
  return s;
}

// The swap: any estimator with update(model, data, q, qd, tau) and estimate(qd).
template <class Estimator, class Model>
std::vector<V6> run(Estimator& est, const Model& m, const Samples& s) {
  typename Model::Data d{};
  std::vector<V6> out;
  for (std::size_t k = 0; k < s.q.size(); ++k) {
    EXPECT_EQ(est.update(m, d, s.q[k], s.qd[k], s.tau[k]), StepError::kNone);
    out.push_back(est.estimate(s.qd[k]));
  }
  return out;
}

const Chain6& puma() {
  static const Chain6 c(model::puma560_with_drives_description());
  return c;
}

// C^T qd of the evaluator is Mdot qd - C qd with Mdot = C + C^T (the skew property the chain's
// tests check), and equals qd^T (dM/dq_k) qd / 2 by central differences of M (h = 1e-6:
// truncation h^2 |M'''| < 1e-11, rounding eps |M| / h < 1e-9 for |M| < 10).
TEST(MomentumTerms, CoriolisTransposeIsTheKineticEnergyGradient) {
  const contact::ChainMomentumModel<6, double> mm(puma());
  nldo::test::Sampler<6> s(model::puma560_with_drives_description(), 3);
  Chain6::Data d;
  double worst = 0.0;
  for (int trial = 0; trial < 50; ++trial) {
    const V6 q = s.position(), qd = s.velocity();
    contact::MomentumTerms<double, 6> t;
    mm.terms(d, q, qd, t);
    for (int k = 0; k < 6; ++k) {
      V6 qp = q, qm = q;
      qp(k) += 1e-6;
      qm(k) -= 1e-6;
      M6 mp, mmn;
      puma().update_configuration(d, qp);
      puma().mass_matrix(d, mp);
      puma().update_configuration(d, qm);
      puma().mass_matrix(d, mmn);
      const double fd = 0.5 * qd.dot((mp - mmn) / 2e-6 * qd);
      worst = std::max(worst, std::fabs(fd - t.coriolis_transpose_qd(k)));
    }
  }
  EXPECT_LE(worst, 1e-8);
}

// The O(N) recursion (v_i x S_i) . sum_{j>=i} I_j v_j against the Christoffel C of the chain, on
// three arms (prismatic joints, general twists and offsets in the mixed 7-DOF chain). Values
// below 100 N.m from O(N^2) operations of the O(N^3) reference: 1e-11 is rounding.
template <int N>
void recursion_agrees(const model::ChainDescription<N>& desc, unsigned seed) {
  const model::SerialChain<N, double> chain(desc);
  const contact::ChainMomentumModel<N, double> reference(chain);
  const contact::RecursiveChainMomentumModel<N, double> fast(chain, desc);
  nldo::test::Sampler<N> s(desc, seed);
  typename model::SerialChain<N, double>::Data d;
  double worst = 0.0, scale = 0.0;
  for (int trial = 0; trial < 200; ++trial) {
    const Vec<double, N> q = s.position(), qd = s.velocity();
    contact::MomentumTerms<double, N> a, b;
    reference.terms(d, q, qd, a);
    fast.terms(d, q, qd, b);
    worst =
        std::max(worst, (a.coriolis_transpose_qd - b.coriolis_transpose_qd).cwiseAbs().maxCoeff());
    scale = std::max(scale, a.coriolis_transpose_qd.cwiseAbs().maxCoeff());
  }
  std::printf("C^T qd, O(N) vs Christoffel (N = %d): max diff %.2e N.m (max |C^T qd| %.2f)\n", N,
              worst, scale);
  EXPECT_LE(worst, 1e-11);
}

TEST(MomentumTerms, RecursiveCoriolisTransposeAgreesWithTheChristoffelMatrix) {
  recursion_agrees(model::puma560_with_drives_description(), 21);
  recursion_agrees(nldo::test::mixed7_description(), 22);
  recursion_agrees(nldo::test::rpr_description(), 23);
}

// In Q16.16 within the rounding bound QErrorBound derives for each state (the same template
// run on the analysis scalar), no saturation.
TEST(MomentumTerms, RecursiveCoriolisTransposeInFixedPointWithinItsBound) {
  using Q = nldo::fixed::Q<16>;
  using nldo::analysis::QErrorBound;
  nldo::fixed::reset_counters();
  const auto desc = model::puma560_with_drives_description();
  const model::SerialChain<6, double> ce(desc);
  const model::SerialChain<6, Q> cq(desc);
  const contact::ChainCoriolisTranspose<6, double> te(desc);
  const contact::ChainCoriolisTranspose<6, Q> tq(desc);
  nldo::test::Sampler<6> s(desc, 24);
  model::SerialChain<6, double>::Data de;
  model::SerialChain<6, Q>::Data dq;
  int violations = 0;
  double worst = 0.0, worst_bound = 0.0;
  const double lsb = std::ldexp(1.0, -16);
  for (int trial = 0; trial < 200; ++trial) {
    const V6 q0 = s.position(), qd0 = s.velocity();
    Vec<Q, 6> q, qd;
    V6 qe, qde;
    for (int i = 0; i < 6; ++i) {
      q(i) = Q(q0(i));
      qd(i) = Q(qd0(i));
      qe(i) = static_cast<double>(q(i));
      qde(i) = static_cast<double>(qd(i));
    }
    V6 oe;
    Vec<Q, 6> oq;
    ce.update_configuration(de, qe);
    te.compute(de, qde, oe);
    cq.update_configuration(dq, q);
    tq.compute(dq, qd, oq);
    nldo::analysis::QErrorBoundScope scope(16);
    const model::SerialChain<6, QErrorBound> cb(desc);
    const contact::ChainCoriolisTranspose<6, QErrorBound> tb(desc);
    model::SerialChain<6, QErrorBound>::Data db;
    Vec<QErrorBound, 6> qb, qdb, ob;
    for (int i = 0; i < 6; ++i) {
      qb(i) = QErrorBound::interval(qe(i), qe(i));
      qdb(i) = QErrorBound::interval(qde(i), qde(i));
    }
    cb.update_configuration(db, qb);
    tb.compute(db, qdb, ob);
    for (int i = 0; i < 6; ++i) {
      const double e = std::fabs(static_cast<double>(oq(i)) - oe(i));
      worst = std::max(worst, e / lsb);
      worst_bound = std::max(worst_bound, ob(i).err() / lsb);
      if (e > ob(i).err() + 1e-10) ++violations;  // + the double reference's own rounding
    }
  }
  std::printf("C^T qd in Q16.16: err max %.1f LSB (derived bound max %.1f LSB)\n", worst,
              worst_bound);
  EXPECT_EQ(violations, 0);
  EXPECT_EQ(nldo::fixed::counters().saturations, 0u);
}

// The SCARA's closed form against the general chain built from the same parameters.
TEST(MomentumTerms, ScaraClosedFormAgreesWithTheChain) {
  const auto desc = model::scara_chain_description(model::ScaraPhysical{});
  const model::SerialChain<4, double> chain(desc);
  const model::Scara<double> scara;
  const contact::ChainMomentumModel<4, double> a(chain);
  const contact::ScaraMomentumModel<double> b(scara);
  nldo::test::Sampler<4> s(desc, 4);
  model::SerialChain<4, double>::Data da;
  model::Scara<double>::Data db;
  double worst = 0.0;
  for (int trial = 0; trial < 100; ++trial) {
    const Vec<double, 4> q = s.position(), qd = s.velocity();
    contact::MomentumTerms<double, 4> ta, tb;
    a.terms(da, q, qd, ta);
    b.terms(db, q, qd, tb);
    worst = std::max({worst,
                      (ta.coriolis_transpose_qd - tb.coriolis_transpose_qd).cwiseAbs().maxCoeff(),
                      (ta.gravity - tb.gravity).cwiseAbs().maxCoeff(),
                      (ta.mass - tb.mass).cwiseAbs().maxCoeff()});
  }
  // Values below 20 (N.m, kg m^2) from ~100 operations each: 1e-12 is rounding.
  EXPECT_LE(worst, 1e-12);
}

// At rest holding tau = G - tau_ext the observer is exactly r_k = (1 - (1 - T K)^k) tau_ext.
// Rounding: four operations per sample on values below |G| + |tau_ext| < 200, each within
// 2.2e-16 relative, accumulated over k samples at most: 4 * 2.2e-16 * 200 * k.
TEST(MomentumObserver, ConvergesAtTheFirstOrderRateKI) {
  const contact::ChainMomentumModel<6, double> mm(puma());
  contact::MomentumObserver<double, 6> mo;
  ASSERT_EQ(mo.configure(gain_config(kGain)), contact::MomentumConfigError::kNone);
  V6 q;
  q << 0.1, -0.5, 0.8, 0.2, 0.6, -0.3;
  Chain6::Data d;
  V6 g;
  puma().update_configuration(d, q);
  puma().gravity(d, g);
  V6 ext;
  ext << 12.0, -20.0, 8.0, 1.5, -1.0, 0.5;
  const V6 tau = g - ext;
  double worst = 0.0, bound = 0.0;
  int reached_63 = -1;
  for (int k = 0; k < 2000; ++k) {
    ASSERT_EQ(mo.update(mm, d, q, V6::Zero(), tau), StepError::kNone);
    const V6 expected = (1.0 - std::pow(1.0 - kT * kGain, k)) * ext;
    const double e = (mo.estimate(V6::Zero()) - expected).cwiseAbs().maxCoeff();
    worst = std::max(worst, e);
    bound = 4 * 2.2e-16 * 200 * (k + 1);
    ASSERT_LE(e, bound) << "sample " << k;
    if (reached_63 < 0 && mo.estimate(V6::Zero())(1) <= (1.0 - std::exp(-1.0)) * ext(1))
      reached_63 = k;
  }
  // The time constant: 1 - 1/e is reached after 1 / -ln(1 - T K) samples (19.5 ~ 1 / (K T)).
  EXPECT_EQ(reached_63, static_cast<int>(std::ceil(-1.0 / std::log(1.0 - kT * kGain))));
  std::printf(
      "rate test: |r_k - (1-(1-TK)^k) tau_ext| max %.2e; 63 %% after %d samples (1/(K T) = %.0f)\n",
      worst, reached_63, 1.0 / (kGain * kT));
}

// On the moving arm: e_k = r_k - r*_k with r*_{k+1} = (1 - TK) r*_k + TK tau_ext,k obeys
// e_{k+1} = (1 - TK) e_k + K delta_k, delta_k = integral over the sample of (beta - beta_k),
// beta = C^T qd - G (the torque is held, so its rectangle is exact). |delta_k| <= T |beta_{k+1}
// - beta_k| / 2 for a beta linear over the sample; the geometric sum gives |e| <= max |beta_{k+1} -
// beta_k| / 2, taken twice for the curvature, plus the RK4 plant's error (< 1e-9 N.m).
TEST(MomentumObserver, TracksAStepOnAMovingArmWithinTheDiscretisationBound) {
  V6 ext;
  ext << 6.0, -10.0, 4.0, 0.8, -0.5, 0.3;
  const Samples s = simulate(puma(), 1500, 500, ext);
  const contact::ChainMomentumModel<6, double> mm(puma());
  contact::MomentumObserver<double, 6> mo;
  ASSERT_EQ(mo.configure(gain_config(kGain)), contact::MomentumConfigError::kNone);
  const std::vector<V6> r = run(mo, mm, s);
  Chain6::Data d;
  double dbeta = 0.0;
  V6 prev_beta = V6::Zero();
  for (std::size_t k = 0; k < s.q.size(); ++k) {
    contact::MomentumTerms<double, 6> t;
    mm.terms(d, s.q[k], s.qd[k], t);
    const V6 beta = t.coriolis_transpose_qd - t.gravity;
    if (k > 0) dbeta = std::max(dbeta, (beta - prev_beta).cwiseAbs().maxCoeff());
    prev_beta = beta;
  }
  V6 pred = V6::Zero();
  double worst = 0.0;
  for (std::size_t k = 0; k < r.size(); ++k) {
    worst = std::max(worst, (r[k] - pred).cwiseAbs().maxCoeff());
    pred = (1.0 - kT * kGain) * pred + kT * kGain * s.tau_ext[k];
  }
  const double bound = dbeta + 1e-9;
  std::printf("moving arm: |r - r*| max %.2e N.m (bound %.2e); final error %.2e N.m\n", worst,
              bound, (r.back() - ext).cwiseAbs().maxCoeff());
  EXPECT_LE(worst, bound);
}

// KDL's ChainExternalWrenchEstimator on the same samples. It differs in two ways: Mdot is the
// backward difference (M_k - M_{k-1}) / T, and sample k's torque enters its integral before
// r_k is formed (r_{k-1} in the integrand). Subtracting the two recursions,
//     d_{k+1} = (1 - TK) d_k + TK [(tau + beta~)_{k+1} - (tau + beta)_k],
// beta~ = Mdot_fd qd - C qd - G its beta, and d_0 = T K (tau_0 + beta~_0) (KDL's first sample
// already integrates tau_0). So |d_k| <= (1 - TK)^k |d_0| + max over j of
// |(tau + beta~)_{j+1} - (tau + beta)_j|, all computed from the samples, plus the two models'
// agreement (tests/model: < 1e-9).
TEST(MomentumObserver, AgreesWithKdlsExternalWrenchEstimator) {
  V6 ext;
  ext << 6.0, -10.0, 4.0, 0.8, -0.5, 0.3;
  // KDL's chain has no drive armature (tests/model/kdl_chain.hpp): the link-side PUMA.
  const Chain6 arm(model::puma560_description());
  const Samples s = simulate(arm, 1500, 500, ext);
  const contact::ChainMomentumModel<6, double> mm(arm);
  contact::MomentumObserver<double, 6> mo;
  ASSERT_EQ(mo.configure(gain_config(kGain)), contact::MomentumConfigError::kNone);
  const std::vector<V6> r = run(mo, mm, s);
  nldo::test::KdlContactReference kdl(model::puma560_description());
  kdl.start_estimator(1.0 / kT, kGain, s.q[0].data(), s.qd[0].data());
  Chain6::Data d;
  // First pass: the bound's terms from the samples.
  double step_max = 0.0, d0 = 0.0;
  {
    M6 m_prev;
    V6 prev_sum = V6::Zero();
    for (std::size_t k = 0; k < s.q.size(); ++k) {
      contact::MomentumTerms<double, 6> t;
      mm.terms(d, s.q[k], s.qd[k], t);
      V6 n;
      arm.update_configuration(d, s.q[k]);
      arm.nonlinear_effects(d, s.qd[k], n);
      if (k == 0) m_prev = t.mass;
      const V6 beta_kdl = (t.mass - m_prev) / kT * s.qd[k] - n;
      if (k == 0) d0 = (kT * kGain * (s.tau[0] + beta_kdl)).cwiseAbs().maxCoeff();
      if (k > 0)
        step_max = std::max(step_max, (s.tau[k] + beta_kdl - prev_sum).cwiseAbs().maxCoeff());
      prev_sum = s.tau[k] + t.coriolis_transpose_qd - t.gravity;
      m_prev = t.mass;
    }
  }
  double worst_ratio = 0.0, worst = 0.0, err_own = 0.0, err_kdl = 0.0;
  for (std::size_t k = 0; k < s.q.size(); ++k) {
    V6 rk;
    ASSERT_EQ(kdl.estimator_step(s.q[k].data(), s.qd[k].data(), s.tau[k].data(), rk.data()), 0);
    const double diff = (r[k] - rk).cwiseAbs().maxCoeff();
    const double bound = std::pow(1.0 - kT * kGain, static_cast<double>(k)) * d0 + step_max + 1e-9;
    worst = std::max(worst, diff);
    worst_ratio = std::max(worst_ratio, diff / bound);
    EXPECT_LE(diff, bound) << "sample " << k;
    if (k >= 1000) {  // 10 time constants after the step
      err_own = std::max(err_own, (r[k] - ext).cwiseAbs().maxCoeff());
      err_kdl = std::max(err_kdl, (rk - ext).cwiseAbs().maxCoeff());
    }
  }
  std::printf(
      "vs KDL: |r - r_KDL| max %.2e N.m (d_0 %.2e, step bound %.2e, diff/bound <= %.2f); "
      "10 tau after the step: |r - tau_ext| %.2e (nldo MO), %.2e (KDL)\n",
      worst, d0, step_max, worst_ratio, err_own, err_kdl);
}

// The NLDO behind the same calls (the swap). At rest with Y = y I its error obeys
// e_{k+1} = (I - T y M^-1) e_k: |e_k| <= rho^k |e_0|, rho = max |1 - T y / lambda_i(M)|.
TEST(MomentumObserver, TheNldoSwapsInThroughTheSameCalls) {
  V6 q;
  q << 0.1, -0.5, 0.8, 0.2, 0.6, -0.3;
  Chain6::Data d;
  V6 g;
  M6 m;
  puma().update_configuration(d, q);
  puma().gravity(d, g);
  puma().mass_matrix(d, m);
  V6 ext;
  ext << 12.0, -20.0, 8.0, 1.5, -1.0, 0.5;
  Samples s;
  for (int k = 0; k < 3000; ++k) {
    s.q.push_back(q);
    s.qd.push_back(V6::Zero());
    s.tau.push_back(g - ext);
    s.tau_ext.push_back(ext);
  }
  const double y = 10.0;
  nldo::observer::DisturbanceObserver<double, 6> nldo_obs;
  ASSERT_EQ(nldo_obs.configure(gain_config(y)), nldo::observer::ConfigError::kNone);
  contact::MomentumObserver<double, 6> mo;
  ASSERT_EQ(mo.configure(gain_config(kGain)), contact::MomentumConfigError::kNone);
  const std::vector<V6> a = run(nldo_obs, puma(), s);
  const std::vector<V6> b = run(mo, contact::ChainMomentumModel<6, double>(puma()), s);
  const Eigen::SelfAdjointEigenSolver<M6> eig(m);
  const double rho = std::max(std::fabs(1.0 - kT * y / eig.eigenvalues().minCoeff()),
                              std::fabs(1.0 - kT * y / eig.eigenvalues().maxCoeff()));
  for (std::size_t k = 0; k < a.size(); k += 100) {
    // estimate() after update k is tau_d^_{k+1} for the NLDO, r_k for the momentum observer.
    EXPECT_LE((a[k] - ext).norm(), std::pow(rho, k + 1) * ext.norm() + 1e-9) << k;
    EXPECT_LE((b[k] - ext).norm(), std::pow(1.0 - kT * kGain, k) * ext.norm() + 1e-9) << k;
  }
}

TEST(MomentumObserver, RejectsBadConfigurationAndInput) {
  contact::MomentumObserver<double, 6> mo;
  auto c = gain_config(kGain);
  c.period_s = 0.0;
  EXPECT_EQ(mo.configure(c), contact::MomentumConfigError::kBadPeriod);
  c = gain_config(kGain);
  c.y(0, 1) = 1.0;
  EXPECT_EQ(mo.configure(c), contact::MomentumConfigError::kGainNotDiagonal);
  c = gain_config(2.0 / kT);
  EXPECT_EQ(mo.configure(c), contact::MomentumConfigError::kSampledUnstable);
  c = gain_config(kGain);
  c.y(2, 2) = std::nan("");
  EXPECT_EQ(mo.configure(c), contact::MomentumConfigError::kNonFiniteGain);
  ASSERT_EQ(mo.configure(gain_config(kGain)), contact::MomentumConfigError::kNone);
  const contact::ChainMomentumModel<6, double> mm(puma());
  Chain6::Data d;
  V6 bad = V6::Zero();
  bad(3) = std::nan("");
  EXPECT_EQ(mo.update(mm, d, V6::Zero(), bad, V6::Zero()), StepError::kNonFiniteInput);
  EXPECT_EQ(mo.counters().rejected_inputs, 1u);
  EXPECT_EQ(mo.counters().updates, 0u);
  EXPECT_EQ(mo.estimate(V6::Zero()), V6::Zero());
}

// Q16.16 at rest: e_{k+1} = (1 - TK_q) e_k + delta_k with one rounding of the product
// (TK)(tau - G + r) per sample, |delta| <= 1/2 LSB: |e| <= (1/2 LSB) / (T K_q) for the formula
// evaluated with the Q values of TK, tau and G (the observer's own inputs). Twice the same run
// is bit-identical.
TEST(MomentumObserver, FixedPointAtTheDerivedBoundAndBitExact) {
  using Q = nldo::fixed::Q<16>;
  using VQ = Vec<Q, 6>;
  nldo::fixed::reset_counters();
  const model::SerialChain<6, Q> chain(model::puma560_with_drives_description());
  const contact::ChainMomentumModel<6, Q> mm(chain);
  V6 qv, extv;
  qv << 0.1, -0.5, 0.8, 0.2, 0.6, -0.3;
  extv << 12.0, -20.0, 8.0, 1.5, -1.0, 0.5;
  VQ q, ext;
  for (int i = 0; i < 6; ++i) {
    q(i) = Q(qv(i));
    ext(i) = Q(extv(i));
  }
  model::SerialChain<6, Q>::Data d;
  VQ g;
  chain.update_configuration(d, q);
  chain.gravity(d, g);
  const VQ tau = g - ext;
  auto run_q = [&](std::vector<VQ>& out) {
    contact::MomentumObserver<Q, 6> mo;
    EXPECT_EQ(mo.configure(gain_config(kGain)), contact::MomentumConfigError::kNone);
    for (int k = 0; k < 1000; ++k) {
      EXPECT_EQ(mo.update(mm, d, q, VQ::Zero(), tau), StepError::kNone);
      out.push_back(mo.estimate(VQ::Zero()));
    }
    return mo.dt_gain()(0);
  };
  std::vector<VQ> a, b;
  const double tk = static_cast<double>(run_q(a));
  run_q(b);
  const double lsb = std::ldexp(1.0, -16);
  double worst = 0.0;
  V6 pred = V6::Zero();
  for (std::size_t k = 0; k < a.size(); ++k) {
    for (int i = 0; i < 6; ++i) {
      EXPECT_EQ(a[k](i).raw(), b[k](i).raw());
      const double tau_ext_q = static_cast<double>(g(i)) - static_cast<double>(tau(i));
      if (k > 0) pred(i) = (1.0 - tk) * pred(i) + tk * tau_ext_q;
      worst = std::max(worst, std::fabs(static_cast<double>(a[k](i)) - pred(i)));
    }
  }
  // pred is formed recursively in the same order: r_k uses the integral up to k - 1.
  std::printf("Q16.16 rate test: |r - r*| max %.2f LSB (bound %.1f LSB)\n", worst / lsb, 0.5 / tk);
  EXPECT_LE(worst, 0.5 * lsb / tk + 1e-12);
  EXPECT_EQ(nldo::fixed::counters().saturations, 0u);
}

}  // namespace

namespace {

// A saturation while the model is evaluated (qd = 200 rad/s: qd^2 leaves the Q16.16 range in
// C^T qd, while K M qd with K = 1/s stays inside it) fails the step with the code and a
// counter, and the state stays unchanged.
TEST(MomentumObserver, FixedPointSaturationInTheModelFailsTheStep) {
  using Q = nldo::fixed::Q<16>;
  using VQ = Vec<Q, 6>;
  const auto desc = model::puma560_with_drives_description();
  const model::SerialChain<6, Q> chain(desc);
  const contact::RecursiveChainMomentumModel<6, Q> mm(chain, desc);
  model::SerialChain<6, Q>::Data d;
  contact::MomentumObserver<Q, 6> mo;
  ASSERT_EQ(mo.configure(gain_config(1.0)), contact::MomentumConfigError::kNone);
  const VQ zero = VQ::Zero();
  ASSERT_EQ(mo.update(mm, d, zero, zero, zero), StepError::kNone);
  const VQ before = mo.estimate(zero);
  VQ fast = zero;
  fast(0) = Q(200.0);
  fast(1) = Q(200.0);
  EXPECT_EQ(mo.update(mm, d, zero, fast, zero), StepError::kArithmeticSaturation);
  EXPECT_EQ(mo.counters().saturated_steps, 1u);
  EXPECT_EQ(mo.counters().updates, 1u);
  for (int i = 0; i < 6; ++i) EXPECT_EQ(mo.estimate(zero)(i).raw(), before(i).raw());
}

}  // namespace

namespace {

// Detection latency from the guaranteed rate, the two estimators on the same samples (PUMA +
// drives at rest, a step tau_ext = 3 x the contact threshold on joint 2, debounce 3).
//  - MO: r_k = (1 - (1 - TK)^k) tau_ext exactly, so the onset is at
//        k* = ceil(ln(1 - th / |tau_ext|) / ln(1 - TK)) + debounce - 1, to the sample.
//  - NLDO (Y = y I): |e_k| <= rho^k |tau_ext| (above), so the onset is no later than the first
//    k with rho^k |tau_ext| < |tau_ext,2| - th, plus debounce - 1. Its rates are y / lambda_i(M):
//    with one y for all joints the heavy modes are slower by the condition number of M.
TEST(MomentumObserver, DetectionLatencyFollowsFromTheRate) {
  V6 q;
  q << 0.1, -0.5, 0.8, 0.2, 0.6, -0.3;
  Chain6::Data d;
  V6 g;
  M6 m;
  puma().update_configuration(d, q);
  puma().gravity(d, g);
  puma().mass_matrix(d, m);
  const double th = 2.0;
  V6 ext = V6::Zero();
  ext(1) = -3.0 * th;
  contact::DetectorConfig<6> dc;
  dc.level[0].static_part = V6::Constant(th);
  dc.level[1].static_part = V6::Constant(4.0 * th);
  dc.debounce_samples = 3;
  Samples s;
  for (int k = 0; k < 2000; ++k) {
    s.q.push_back(q);
    s.qd.push_back(V6::Zero());
    s.tau.push_back(g - ext);
    s.tau_ext.push_back(ext);
  }
  auto onset = [&](const std::vector<V6>& est) {
    contact::CollisionDetector<double, 6> det;
    EXPECT_TRUE(det.configure(dc).ok());
    for (std::size_t k = 0; k < est.size(); ++k) {
      const auto st = det.step(static_cast<std::uint32_t>(k), est[k], V6::Zero(), s.tau[k]);
      if (st.event_count > 0) {
        EXPECT_EQ(st.events[0].joint, 1);
        return static_cast<int>(k);
      }
    }
    return -1;
  };
  contact::MomentumObserver<double, 6> mo;
  ASSERT_EQ(mo.configure(gain_config(kGain)), contact::MomentumConfigError::kNone);
  const int k_mo = onset(run(mo, contact::ChainMomentumModel<6, double>(puma()), s));
  const int k_mo_expected = static_cast<int>(std::ceil(std::log(1.0 - th / std::fabs(ext(1))) /
                                                       std::log(1.0 - kT * kGain))) +
                            dc.debounce_samples - 1;
  EXPECT_EQ(k_mo, k_mo_expected);
  // The NLDO's fastest monotone gain at this q (T y / lambda_min(M) = 1), the same rule the
  // momentum observer's T K <= 1 follows: no tuning of one side only.
  const Eigen::SelfAdjointEigenSolver<M6> eig(m);
  const double y = eig.eigenvalues().minCoeff() / kT;
  nldo::observer::DisturbanceObserver<double, 6> nldo_obs;
  ASSERT_EQ(nldo_obs.configure(gain_config(y)), nldo::observer::ConfigError::kNone);
  const int k_nldo = onset(run(nldo_obs, puma(), s));
  const double rho = std::max(std::fabs(1.0 - kT * y / eig.eigenvalues().minCoeff()),
                              std::fabs(1.0 - kT * y / eig.eigenvalues().maxCoeff()));
  // estimate() after update k is tau_d^_{k+1} for the NLDO: the error bound is rho^(k+1).
  const int k_nldo_bound =
      static_cast<int>(std::ceil(std::log((std::fabs(ext(1)) - th) / ext.norm()) / std::log(rho))) -
      1 + dc.debounce_samples - 1;
  EXPECT_GE(k_nldo, 0);
  EXPECT_LE(k_nldo, k_nldo_bound);
  std::printf(
      "latency to a 3x-threshold step on joint 2: MO %d ms (predicted %d), NLDO %d ms "
      "(bound %d; rho = %.5f, y = %.0f, lambda(M) in [%.3f, %.3f])\n",
      k_mo + 1, k_mo_expected + 1, k_nldo + 1, k_nldo_bound + 1, rho, y,
      eig.eigenvalues().minCoeff(), eig.eigenvalues().maxCoeff());
}

}  // namespace
