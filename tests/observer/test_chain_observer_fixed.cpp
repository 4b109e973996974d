// The chain observer's tau_d^ in fixed point against double, within the bound derived by
// nldo/analysis/step_error_bound.hpp, for the PUMA 560 with drives, the R-P-R arm and the SCARA
// as a chain, in the formats the design tool certifies (docs/design-tool.md: PUMA Q<18>, R-P-R
// Q<16>, SCARA Q<17>) and the PUMA firmware's and study's Q<20>:
//   - one update from 1,000 seeded states spanning the design boxes (q, qd in the joint limits,
//     the applied torque and tau_d^ anywhere in +-torque_max, the design tool's default box);
//   - the observer replayed in Q on the quantised samples of a double closed-loop run over a
//     large manoeuvre, against the double observer on the same samples, within the
//     accumulated bound; over the replay the analysis' copy of the update
//     (analysis::observer_update) stays bit-identical to DisturbanceObserver's.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include "model/test_chains.hpp"
#include "nldo/analysis/step_error_bound.hpp"
#include "nldo/control/joint_controller.hpp"
#include "nldo/fixed/q.hpp"
#include "nldo/model/puma560.hpp"
#include "nldo/model/scara_chain.hpp"
#include "nldo/observer/disturbance_observer.hpp"
#include "nldo/observer/special_cases.hpp"
#include "nldo_hal/sim/pick_and_place.hpp"
#include "nldo_hal/sim/rigid_plant.hpp"
#include "nldo_sim/puma_plant.hpp"

namespace {

using nldo::SquareMat;
using nldo::Vec;
namespace model = nldo::model;
namespace analysis = nldo::analysis;

constexpr double kDt = 1e-3;

// The designed gains Y = y I (docs/design-tool.md) and the torque limits of the design tool's
// robot files (host_sim/design/robots/*.json).
constexpr double kPumaY = 23.2, kRprY = 15.81, kScaraY = 95.8;
Vec<double, 6> puma_torque_max() { return (Vec<double, 6>() << 97.6, 186.4, 89.4, 24.2, 20.1, 21.3).finished(); }
Vec<double, 3> rpr_torque_max() { return Vec<double, 3>(60.0, 150.0, 20.0); }
Vec<double, 4> scara_torque_max() { return Vec<double, 4>(100.0, 50.0, 150.0, 10.0); }

// The double reference's own rounding: a few hundred operations on values below 1e4 at 2.2e-16
// relative, through a solve with cond(M^) <= 70: below 1e-9, under 1/200 LSB at F = 20; an upper
// bound on the reference's error, not a tolerance on the Q result.
constexpr double kDoubleRounding = 1e-9;

template <class Scalar, int N>
Vec<Scalar, N> quantise(const Vec<double, N>& v) {
  return v.template cast<Scalar>();
}

// ---- one update from seeded states -------------------------------------------------------------

template <int F, int N>
void one_step_within_bound(const char* name, const model::ChainDescription<N>& desc, double y,
                           const Vec<double, N>& torque_max, unsigned seed) {
  using Q = nldo::fixed::Q<F>;
  const double lsb = std::ldexp(1.0, -F);
  const model::SerialChain<N, Q> chain_q(desc);
  const model::SerialChain<N, double> chain_d(desc);
  typename model::SerialChain<N, Q>::Data dq;
  typename model::SerialChain<N, double>::Data dd;
  nldo::test::Sampler<N> sampler(desc, seed);
  std::mt19937 rng(seed + 1000);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  const Vec<Q, N> y_q = Vec<Q, N>::Constant(Q(y)), g_q = Vec<Q, N>::Constant(Q(kDt * y));
  const Vec<double, N> y_d = Vec<double, N>::Constant(y), g_d = Vec<double, N>::Constant(kDt * y);
  double worst = 0, worst_bound = 0, worst_ratio = 0, worst_local = 0;
  int violations = 0, uncertified = 0;
  nldo::fixed::reset_counters();
  for (int k = 0; k < 1000; ++k) {
    Vec<double, N> tau, tau_hat;
    for (int i = 0; i < N; ++i) {
      tau(i) = torque_max(i) * unit(rng);
      tau_hat(i) = torque_max(i) * unit(rng);
    }
    const Vec<double, N> q0 = sampler.position(), qd0 = sampler.velocity();
    const Vec<Q, N> q = quantise<Q>(q0), qd = quantise<Q>(qd0), u = quantise<Q>(tau);
    const Vec<Q, N> z = quantise<Q, N>(tau_hat - y * qd0);  // the state that gives this tau_d^
    const Vec<double, N> qe = q.template cast<double>(), qde = qd.template cast<double>(),
                         ue = u.template cast<double>(), ze = z.template cast<double>();
    model::DynamicsTerms<Q, N> tq;
    model::DynamicsTerms<double, N> td;
    model::compute_terms(chain_q, dq, q, qd, tq);
    model::compute_terms(chain_d, dd, qe, qde, td);
    Vec<Q, N> xq, zq;
    Vec<double, N> xd, zd;
    ASSERT_TRUE(analysis::observer_update(tq, y_q, g_q, z, qd, u, xq, zq));
    ASSERT_TRUE(analysis::observer_update(td, y_d, g_d, ze, qde, ue, xd, zd));
    // The estimate at the next sample (the same qd): tau_d^ = z + Y qd.
    const Vec<double, N> est_q = (zq + y_q.cwiseProduct(qd)).template cast<double>();
    const Vec<double, N> est_d = zd + y_d.cwiseProduct(qde);
    const analysis::ObserverStepBound<N> b = analysis::observer_step_bound(desc, F, y, kDt, qe, qde, ue, ze, ze);
    if (!b.fits) ++uncertified;
    for (int i = 0; i < N; ++i) {
      const double e = std::fabs(est_q(i) - est_d(i));
      const double bound = b.local(i) + b.y_qd_err(i);
      if (e > bound + kDoubleRounding) ++violations;
      worst = std::fmax(worst, e / lsb);
      worst_bound = std::fmax(worst_bound, bound / lsb);
      worst_local = std::fmax(worst_local, b.local(i) / lsb);
      worst_ratio = std::fmax(worst_ratio, e / bound);
    }
  }
  std::printf("%-12s Q<%d> one update: tau_d^ err max %6.2f LSB (bound %8.2f, of it z %8.2f; measured/bound <= %.3f)\n",
              name, F, worst, worst_bound, worst_local, worst_ratio);
  EXPECT_EQ(violations, 0) << name << " Q<" << F << ">";
  EXPECT_EQ(uncertified, 0) << name << " Q<" << F << ">: a state whose ranges the analysis did not certify";
  EXPECT_EQ(nldo::fixed::counters().saturations, 0u);
  EXPECT_GT(worst, 0.0);  // really fixed point
}

TEST(ChainObserverFixed, OneUpdateWithinTheDerivedBound) {
  one_step_within_bound<18>("PUMA+drives", model::puma560_with_drives_description(), kPumaY, puma_torque_max(), 31);
  one_step_within_bound<20>("PUMA+drives", model::puma560_with_drives_description(), kPumaY, puma_torque_max(), 32);
  one_step_within_bound<16>("R-P-R", nldo::test::rpr_description(), kRprY, rpr_torque_max(), 33);
  one_step_within_bound<17>("SCARA chain", model::scara_chain_description(model::ScaraPhysical{}), kScaraY,
                            scara_torque_max(), 34);
}

// ---- replay of a double closed-loop run --------------------------------------------------------

template <int N>
struct Recording {
  std::vector<Vec<double, N>> q, qd, u;
};

// The PUMA with drives in the closed loop of tests/control/test_chain_fixed_loop.cpp, in double:
// Kp = 100, Kv = 20, Y = 23.2 I, the study's plant (2 kg payload, joint friction) and manoeuvre
// (3 s through a large part of the workspace, then 1 s of hold).
Recording<6> record_puma() {
  using Chain = model::SerialChain<6, double>;
  namespace puma = nldo::sim::puma;
  const Chain chain(model::puma560_with_drives_description());
  nldo::control::JointController<Chain> ctl(chain);
  nldo::control::JointController<Chain>::Config cfg;
  cfg.gains.kp = Vec<double, 6>::Constant(100.0);
  cfg.gains.kv = Vec<double, 6>::Constant(20.0);
  cfg.observer.y = nldo::observer::scalar_gain<6>(kPumaY);
  EXPECT_EQ(ctl.configure(cfg), nldo::observer::ConfigError::kNone);
  puma::PumaPlant plant(puma::Payload{}, puma::JointFriction{}, 10);
  Recording<6> r;
  for (int k = 0; k * kDt <= 4.0; ++k) {
    const auto s = plant.state();
    const auto ref = nldo::sim::pick_and_place<6>(puma::manoeuvre_target(), puma::kManoeuvreS, k * kDt);
    const auto out = ctl.step(s.q, s.qd, ref);
    EXPECT_EQ(out.error, nldo::StepError::kNone);
    r.q.push_back(s.q);
    r.qd.push_back(s.qd);
    r.u.push_back(out.torque_command);
    plant.advance(out.torque_command, kDt);
  }
  return r;
}

// A chain under the NLDO in double against a rigid plant of the same chain with a disturbance
// the controller does not model: a constant part plus one that varies with time and velocity
// (offset, slow oscillation, viscous friction), over a pick-and-place manoeuvre to `target`.
template <int N>
Recording<N> record_rigid(const model::ChainDescription<N>& desc, double y, double kp, double kv,
                          const Vec<double, N>& target, const Vec<double, N>& disturbance) {
  using Chain = model::SerialChain<N, double>;
  const Chain chain(desc);
  nldo::control::JointController<Chain> ctl(chain);
  typename nldo::control::JointController<Chain>::Config cfg;
  cfg.gains.kp = Vec<double, N>::Constant(kp);
  cfg.gains.kv = Vec<double, N>::Constant(kv);
  cfg.observer.y = nldo::observer::scalar_gain<N>(y);
  EXPECT_EQ(ctl.configure(cfg), nldo::observer::ConfigError::kNone);
  nldo::sim::RigidPlant<Chain> plant(chain);
  Recording<N> r;
  for (int k = 0; k * kDt <= 4.0; ++k) {
    const auto s = plant.state();
    const auto ref = nldo::sim::pick_and_place<N>(target, 3.0, k * kDt);
    const auto out = ctl.step(s.q, s.qd, ref);
    EXPECT_EQ(out.error, nldo::StepError::kNone);
    r.q.push_back(s.q);
    r.qd.push_back(s.qd);
    r.u.push_back(out.torque_command);
    plant.advance(out.torque_command, kDt, 10, [&](double t, const Vec<double, N>&, const Vec<double, N>& v) {
      return Vec<double, N>(disturbance * (1.0 + 0.5 * std::sin(2.0 * t)) - 0.5 * v);
    });
  }
  return r;
}

struct ReplayStats {
  double err_lsb = 0, bound_lsb = 0, ratio = 0;  // tau_d^: measured max, bound max, max ratio
  double local_lsb = 0;                          // per-step local error bound, max
  double eps_lsb = 0, eta_lsb = 0;               // ||eps||, ||eta|| max
  double solve_lsb = 0;                          // ||d||, the solve's own rounding, max
  double triangle_lsb = 0;                       // the same terms accumulated by the triangle inequality
  double prior_lsb = 0;                          // the a-priori bound (from the double run alone)
  double err_abs = 0, float_err_abs = 0;         // N.m: Q and float against double
  int violations = 0, mismatches = 0, uncertified = 0;
  std::uint32_t saturations = 0;
};

// Two accumulated bounds, both from e+ = A e + B eps + eta (step_error_bound.hpp):
//   - the local terms bounded at the Q state each update starts from (a Q value, an input of
//     the analysis like q and qd): the tighter one;
//   - a priori, from the double run alone: the state anywhere within the bound so far around
//     the double observer's. Its interval arithmetic through the LDL^T solve loses the
//     correlation between the entries, so it is looser (by far on the SCARA, see the docs).
template <int F, int N>
ReplayStats replay(const model::ChainDescription<N>& desc, double y, const Recording<N>& rec) {
  using Q = nldo::fixed::Q<F>;
  const double lsb = std::ldexp(1.0, -F);
  const model::SerialChain<N, Q> chain_q(desc);
  const model::SerialChain<N, double> chain_d(desc);
  typename model::SerialChain<N, Q>::Data dq;
  typename model::SerialChain<N, double>::Data dd;
  nldo::observer::ObserverConfig<N> cfg;
  cfg.y = nldo::observer::scalar_gain<N>(y);
  cfg.period_s = kDt;
  nldo::observer::DisturbanceObserver<Q, N> obs_q;
  nldo::observer::DisturbanceObserver<double, N> obs_d;
  EXPECT_EQ(obs_q.configure(cfg), nldo::observer::ConfigError::kNone);
  EXPECT_EQ(obs_d.configure(cfg), nldo::observer::ConfigError::kNone);
  // For comparison: the same replay in float (no bound derived here).
  const model::SerialChain<N, float> chain_f(desc);
  typename model::SerialChain<N, float>::Data df;
  nldo::observer::DisturbanceObserver<float, N> obs_f;
  EXPECT_EQ(obs_f.configure(cfg), nldo::observer::ConfigError::kNone);
  const Vec<Q, N> y_q = obs_q.y().diagonal(), g_q = obs_q.dt_y().diagonal();
  Vec<Q, N> z_mirror = Vec<Q, N>::Zero();
  ReplayStats st;
  double r = 0.0, r_triangle = 0.0, r_prior = 0.0;  // accumulated bounds on ||z_Q - z||
  nldo::fixed::reset_counters();
  for (std::size_t k = 0; k < rec.q.size(); ++k) {
    const Vec<Q, N> q = quantise<Q>(rec.q[k]), qd = quantise<Q>(rec.qd[k]), u = quantise<Q>(rec.u[k]);
    const Vec<double, N> qe = q.template cast<double>(), qde = qd.template cast<double>(), ue = u.template cast<double>();
    // The state this update starts from: after reset() both observers take z = -Y qd, whose
    // Q error is that of the product.
    if (k == 0) z_mirror = -y_q.cwiseProduct(qd);
    const Vec<double, N> z_ref = k == 0 ? Vec<double, N>(-y * qde) : obs_d.state();
    const Vec<double, N> z_now = z_mirror.template cast<double>();
    const analysis::ObserverStepBound<N> b = analysis::observer_step_bound(desc, F, y, kDt, qe, qde, ue, z_now, z_now);
    if (k == 0) r = r_triangle = r_prior = b.y_qd_err.norm();
    const Vec<double, N> radius = Vec<double, N>::Constant(r_prior);
    const analysis::ObserverStepBound<N> bp =
        analysis::observer_step_bound(desc, F, y, kDt, qe, qde, ue, Vec<double, N>(z_ref - radius), Vec<double, N>(z_ref + radius));
    if (!b.fits || !bp.fits) ++st.uncertified;
    // tau_d^ at sample k (zero at k = 0 in both).
    const Vec<double, N> est_q = obs_q.estimate(qd).template cast<double>(), est_d = obs_d.estimate(qde);
    const Vec<float, N> qdf = qde.template cast<float>();
    const Vec<double, N> est_f = obs_f.estimate(qdf).template cast<double>();
    st.err_abs = std::fmax(st.err_abs, (est_q - est_d).cwiseAbs().maxCoeff());
    st.float_err_abs = std::fmax(st.float_err_abs, (est_f - est_d).cwiseAbs().maxCoeff());
    for (int i = 0; i < N && k > 0; ++i) {
      const double e = std::fabs(est_q(i) - est_d(i)), bound = r + b.y_qd_err(i);
      if (e > bound + kDoubleRounding || e > r_prior + bp.y_qd_err(i) + kDoubleRounding) ++st.violations;
      st.err_lsb = std::fmax(st.err_lsb, e / lsb);
      st.bound_lsb = std::fmax(st.bound_lsb, bound / lsb);
      st.ratio = std::fmax(st.ratio, e / bound);
      st.triangle_lsb = std::fmax(st.triangle_lsb, (r_triangle + b.y_qd_err(i)) / lsb);
      st.prior_lsb = std::fmax(st.prior_lsb, (r_prior + bp.y_qd_err(i)) / lsb);
    }
    for (int i = 0; i < N; ++i) st.local_lsb = std::fmax(st.local_lsb, b.local(i) / lsb);
    st.eps_lsb = std::fmax(st.eps_lsb, b.eps.norm() / lsb);
    st.eta_lsb = std::fmax(st.eta_lsb, b.eta.norm() / lsb);
    st.solve_lsb = std::fmax(st.solve_lsb, b.eta_solve.norm() / b.dt_y / lsb);
    // Update both, and the analysis' copy of the update in Q.
    model::DynamicsTerms<Q, N> tq;
    model::DynamicsTerms<double, N> td;
    model::compute_terms(chain_q, dq, q, qd, tq);
    model::compute_terms(chain_d, dd, qe, qde, td);
    EXPECT_EQ(obs_q.update(tq, qd, u), nldo::StepError::kNone);
    EXPECT_EQ(obs_d.update(td, qde, ue), nldo::StepError::kNone);
    model::DynamicsTerms<float, N> tf;
    model::compute_terms(chain_f, df, Vec<float, N>(qe.template cast<float>()), qdf, tf);
    EXPECT_EQ(obs_f.update(tf, qdf, Vec<float, N>(ue.template cast<float>())), nldo::StepError::kNone);
    Vec<Q, N> x, z_next;
    EXPECT_TRUE(analysis::observer_update(tq, y_q, g_q, z_mirror, qd, u, x, z_next));
    z_mirror = z_next;
    for (int i = 0; i < N; ++i)
      if (z_mirror(i).raw() != obs_q.state()(i).raw()) ++st.mismatches;
    r = analysis::propagate_observer_error<N>(r, b);
    r_triangle = analysis::propagate_observer_error_triangle<N>(r_triangle, b.eps.norm(), (b.eta + b.eta_solve).norm(),
                                                                b.eigenvalues, b.dt_y);
    r_prior = analysis::propagate_observer_error<N>(r_prior, bp);
  }
  st.saturations = nldo::fixed::counters().saturations;
  return st;
}

template <int F, int N>
void expect_replay_within_bound(const char* name, const model::ChainDescription<N>& desc, double y,
                                const Recording<N>& rec) {
  const ReplayStats s = replay<F>(desc, y, rec);
  std::printf("%-12s Q<%d> replay of %zu samples: tau_d^ err max %7.2f LSB (bound %9.1f, measured/bound <= %.4f); "
              "per-step bound %.1f LSB (||eps|| <= %.1f, ||eta|| <= %.2f, solve ||d|| <= %.1f); triangle-inequality bound %.4g LSB; "
              "a priori %.4g LSB\n",
              name, F, rec.q.size(), s.err_lsb, s.bound_lsb, s.ratio, s.local_lsb, s.eps_lsb, s.eta_lsb, s.solve_lsb, s.triangle_lsb,
              s.prior_lsb);
  std::printf("%-12s Q<%d> replay: max |tau_d^ - double| %.3e N.m; float %.3e N.m (Q / float = %.0f)\n", name, F,
              s.err_abs, s.float_err_abs, s.err_abs / s.float_err_abs);
  EXPECT_EQ(s.violations, 0) << name << " Q<" << F << ">: samples outside the accumulated bound";
  EXPECT_EQ(s.mismatches, 0) << name << " Q<" << F << ">: analysis::observer_update is not the observer's update";
  EXPECT_EQ(s.uncertified, 0) << name << " Q<" << F << ">";
  EXPECT_EQ(s.saturations, 0u) << name << " Q<" << F << ">";
  EXPECT_GT(s.err_lsb, 1.0) << "the replay is really in fixed point";
  // The tighter argument is tighter (the triangle form lets eps accumulate by cond(M^)).
  EXPECT_LT(s.bound_lsb, s.triangle_lsb);
}

TEST(ChainObserverFixed, PumaReplayWithinTheAccumulatedBound) {
  const Recording<6> rec = record_puma();
  expect_replay_within_bound<20>("PUMA+drives", model::puma560_with_drives_description(), kPumaY, rec);
  expect_replay_within_bound<18>("PUMA+drives", model::puma560_with_drives_description(), kPumaY, rec);
}

TEST(ChainObserverFixed, RprReplayWithinTheAccumulatedBound) {
  // Joint 2 is prismatic (limits -0.4 .. 0.1 m); gains as the design tool's verification.
  const Recording<3> rec = record_rigid<3>(nldo::test::rpr_description(), kRprY, 400.0, 40.0,
                                           Vec<double, 3>(2.0, -0.3, -1.5), Vec<double, 3>(3.0, -8.0, 1.0));
  expect_replay_within_bound<16>("R-P-R", nldo::test::rpr_description(), kRprY, rec);
}

TEST(ChainObserverFixed, ScaraChainReplayWithinTheAccumulatedBound) {
  // The paper's gains (Kp = 2, Kv = 1.5, Y = 95.8 I) and a larger move than section 5's.
  const auto desc = model::scara_chain_description(model::ScaraPhysical{});
  const Recording<4> rec =
      record_rigid<4>(desc, kScaraY, 2.0, 1.5, Vec<double, 4>(1.5, -1.2, 0.25, 2.0), Vec<double, 4>(3.0, -2.0, 4.0, 0.5));
  expect_replay_within_bound<17>("SCARA chain", desc, kScaraY, rec);
}

}  // namespace
