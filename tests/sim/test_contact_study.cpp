// The contact study (nldo_sim/contact_study.hpp): the obstacle model and the statistics, and a
// reduced study asserting the targets that must hold on every run (docs/contact-study.md).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "nldo/contact/momentum_observer.hpp"
#include "nldo/contact/momentum_terms.hpp"
#include "nldo/model/puma560.hpp"
#include "nldo/model/serial_chain.hpp"
#include "nldo_sim/contact_study.hpp"
#if NLDO_CONTACT_HAVE_KDL
#include "nldo_sim/kdl_contact.hpp"
#endif

namespace cs = nldo::sim::contact_study;

namespace {

TEST(ContactObstacle, SpringDamperBallPushesOnlyWhenPenetrating) {
  cs::Obstacle o;
  o.center[0] = 1.0;
  o.radius = 0.1;
  o.stiffness = 1e4;
  o.damping = 50;
  double f[3];
  // Outside (|x - c| >= R): no force, whatever the velocity.
  const double out[3] = {0.85, 0.0, 0.0}, towards[3] = {3.0, 4.0, 0.0};
  cs::obstacle_force(o, out, towards, f);
  EXPECT_EQ(f[0], 0.0);
  EXPECT_EQ(f[1], 0.0);
  // Inside at x = c + r n with n = (-0.6, -0.8, 0), r = 0.094: penetration d = 6e-3 m; moving
  // in at n.v = -(1.8 + 3.2) = -5 m/s, so d' = 5: |F| = k d + c d' along n (outward).
  const double in[3] = {1.0 - 0.094 * 0.6, -0.094 * 0.8, 0.0};
  cs::obstacle_force(o, in, towards, f);
  const double push = 1e4 * 6e-3 + 50 * 5.0;
  EXPECT_NEAR(f[0], -0.6 * push, 1e-9 * push);
  EXPECT_NEAR(f[1], -0.8 * push, 1e-9 * push);
  EXPECT_EQ(f[2], 0.0);
  // Leaving fast enough that k d + c d' < 0: the damper does not pull.
  const double away[3] = {-3.0, -4.0, 0.0};  // d' = -5: 60 - 250 < 0
  cs::obstacle_force(o, in, away, f);
  EXPECT_EQ(f[0], 0.0);
  EXPECT_EQ(f[1], 0.0);
}

TEST(ContactStatistics, PercentileInterpolatesOrderStatistics) {
  // 1..101 shuffled: the p-th percentile of 0..100 spaced values is 1 + p.
  std::vector<double> v;
  for (int i = 0; i < 101; ++i) v.push_back(static_cast<double>((i * 37) % 101 + 1));
  EXPECT_DOUBLE_EQ(cs::percentile(v, 0), 1.0);
  EXPECT_DOUBLE_EQ(cs::percentile(v, 50), 51.0);
  EXPECT_DOUBLE_EQ(cs::percentile(v, 95), 96.0);
  EXPECT_DOUBLE_EQ(cs::percentile(v, 100), 101.0);
  EXPECT_DOUBLE_EQ(cs::percentile({2.0, 4.0}, 25), 2.5);  // a quarter of the way
  EXPECT_TRUE(std::isnan(cs::percentile({}, 50)));
}

TEST(ContactStatistics, RocCountsRunsAboveEachScale) {
  cs::StudyResult r;
  const double free_peaks[4] = {0.2, 0.4, 0.9, 1.6}, contact_peaks[4] = {0.8, 2.5, 5.0, 12.0};
  for (double p : free_peaks) {
    cs::RunRecord run;
    run.est[0].peak_ratio = p;
    r.runs.push_back(run);
  }
  for (double p : contact_peaks) {
    cs::RunRecord run;
    run.contact = true;
    run.est[0].peak_ratio = p;
    r.runs.push_back(run);
  }
  const std::vector<cs::RocPoint> pts = cs::roc(r, 0, {0.3, 1.0, 3.0, 20.0});
  ASSERT_EQ(pts.size(), 4u);
  EXPECT_DOUBLE_EQ(pts[0].false_alarm_rate, 0.75);  // 0.4, 0.9, 1.6 > 0.3
  EXPECT_DOUBLE_EQ(pts[0].detection_rate, 1.0);
  EXPECT_DOUBLE_EQ(pts[1].false_alarm_rate, 0.25);
  EXPECT_DOUBLE_EQ(pts[1].detection_rate, 0.75);
  EXPECT_DOUBLE_EQ(pts[2].false_alarm_rate, 0.0);
  EXPECT_DOUBLE_EQ(pts[2].detection_rate, 0.5);
  EXPECT_DOUBLE_EQ(pts[3].detection_rate, 0.0);
}

TEST(ContactStudyCli, NamesBadOptions) {
  const char* bad_arm[] = {"nldo_contact_study", "--arm", "kuka"};
  const auto a = cs::parse_cli(3, bad_arm);
  ASSERT_FALSE(a);
  EXPECT_NE(a.error().message.find("--arm must be scara, puma or all"), std::string::npos);
  const char* bad_runs[] = {"nldo_contact_study", "--runs", "2.5"};
  const auto r = cs::parse_cli(3, bad_runs);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("--runs must be a whole number"), std::string::npos);
  const char* few[] = {"nldo_contact_study", "--m-samples", "100"};
  const auto m = cs::parse_cli(3, few);
  ASSERT_FALSE(m);
  EXPECT_NE(m.error().message.find("--m-samples must be a whole number in [256, 1e6]"), std::string::npos);
  const char* good[] = {"nldo_contact_study", "--arm", "puma", "--runs", "7", "--seed", "3", "--m-samples", "512",
                        "--lmi-grid-points", "16"};
  const auto g = cs::parse_cli(11, good);
  ASSERT_TRUE(g) << g.error().message;
  EXPECT_EQ(g.value().study.free_runs, 7);
  EXPECT_EQ(g.value().study.contact_runs, 7);
  EXPECT_EQ(g.value().study.seed, 3u);
  EXPECT_EQ(g.value().study.m_samples, 512);
  EXPECT_EQ(g.value().study.lmi_grid_points, 16);
  ASSERT_EQ(g.value().arms.size(), 1u);
}

// A reduced PUMA study (a coarser bounds grid, 512 samples of the box and 16 starting LMI
// vertices for the detection design instead of 4096 and 32, few runs; the full 200 + 200 is in
// the docs).
// What must hold on every run, by the derivation of the thresholds and the latency bound:
// no free-motion run reaches its derived threshold (for either estimator), and every impact
// whose torque reaches 3x the threshold is detected inside the design tool's bound.
TEST(ContactStudyReduced, PumaTargetsThatMustHold) {
  cs::StudyOptions o;
  o.arm = cs::Arm::kPuma;
  o.free_runs = 2;
  o.contact_runs = 2;  // one impact, one push
  o.seed = 11;
  o.grid_points = 600;
  o.lmi_grid_points = 16;
  o.m_samples = 512;
  const auto result = cs::run_contact_study(o);
  ASSERT_TRUE(result) << result.error().message;
  const cs::StudyResult& r = result.value();
  ASSERT_EQ(r.runs.size(), 4u);
  // KDL's column on the PUMA whenever the build has KDL; its free runs and 3x impacts are held
  // to the momentum observer's thresholds and bound (the same observer and gain, below).
  if (cs::kdl_available()) {
    EXPECT_EQ(r.estimators, 3);
    EXPECT_EQ(r.kdl, "present");
  } else {
    EXPECT_EQ(r.estimators, 2);
  }
  // The detection design (contact_thresholds.hpp): Y = y Mbar symmetric, its modes spread far
  // less than the scalar gain's (PUMA sigma2/sigma1 = 44), and both estimators' latency bounds
  // for 3x the threshold within the 10 ms target, the momentum observer's K the same on every
  // joint (so KDL's one gain is it).
  ASSERT_EQ(r.detection_y_matrix.size(), 36u);
  for (int i = 0; i < 6; ++i)
    for (int j = 0; j < 6; ++j) EXPECT_EQ(r.detection_y_matrix[6 * i + j], r.detection_y_matrix[6 * j + i]);
  EXPECT_LT(r.detection_spread, 0.25 * r.detection_spread_scalar);
  EXPECT_GT(r.detection_rate, 0.0);
  EXPECT_LE(r.detection_rate, r.detection_rate_least * (1.0 + 1e-12));
  for (int e = 0; e < 2; ++e) EXPECT_LE(r.thresholds[e].latency_bound_3x_s, 0.010 + 1e-12) << cs::estimator_name(e);
  int impacts = 0, pushes = 0;
  for (const cs::RunRecord& run : r.runs) {
    ASSERT_TRUE(run.stable) << "run " << run.index;
    if (!run.contact) {
      EXPECT_LE(run.max_velocity_ratio, 1.0) << "free motion stays in the design's velocity box";
    }
    for (int e = 0; e < r.estimators; ++e) {
      const cs::EstimatorRun& er = run.est[e];
      if (!run.contact) {
        EXPECT_LT(er.peak_ratio, 1.0) << cs::estimator_name(e) << " free run " << run.index;
        EXPECT_EQ(er.onsets[0], 0) << cs::estimator_name(e) << " free run " << run.index;
        continue;
      }
      const double k = e == 0 ? run.k_excess : run.k_excess_mo;
      if (run.impact && k >= 3.0) {
        EXPECT_TRUE(er.detected) << cs::estimator_name(e) << " impact " << run.index << " k = " << k;
        // The tool's bound is derived for the NLDO and the momentum observer's recursions; KDL's
        // (a backward-difference Mdot, the one-sample lead) is only measured against it.
        if (er.detected && e != cs::kKdl) {
          EXPECT_LE(er.latency_s, er.excess_peak_s + er.latency_bound_s + 1e-12)
              << cs::estimator_name(e) << " impact " << run.index;
        }
      }
    }
    EXPECT_EQ(run.kdl_errors, 0) << "run " << run.index;
    if (run.contact && run.impact) ++impacts;
    if (run.contact && !run.impact) {
      ++pushes;
      // The 10 % force target is a measured one (docs/contact-study.md); here only that the
      // estimate exists and is finite.
      EXPECT_TRUE(std::isfinite(run.force_error_rel)) << "push " << run.index;
      EXPECT_GE(run.force_error_rel, 0.0) << "push " << run.index;
      if (r.estimators > cs::kKdl) {
        EXPECT_TRUE(std::isfinite(run.force_error_rel_kdl)) << "push " << run.index;
        EXPECT_GE(run.force_error_rel_kdl, 0.0) << "push " << run.index;
      }
    }
  }
  EXPECT_GT(impacts, 0);
  EXPECT_GT(pushes, 0);
}

#if NLDO_CONTACT_HAVE_KDL
using V6 = nldo::Vec<double, 6>;
using M6 = nldo::SquareMat<double, 6>;
using Chain6 = nldo::model::SerialChain<6, double>;

// KDL's joint inertia (the KDL::Joint constructor's inertia argument) is the drive armature:
// ChainDynParam's M must be ours (CRBA with the armature on the diagonal). Both are sums of
// a few hundred products of O(|M|) terms in double: 1e-12 |M|max is ~5000 ulp of the largest
// entry. Without the armature the two differ by diag(armature) exactly (the link-side chain).
TEST(ContactStudyKdl, MassMatrixCarriesTheDriveArmature) {
  const auto drives = nldo::model::puma560_with_drives_description();
  const auto link_side = nldo::model::puma560_description();
  const Chain6 ours(drives);
  nldo::sim::KdlContact kdl(drives), kdl_link(link_side);
  Chain6::Data d;
  double worst = 0.0;
  for (int s = 0; s < 50; ++s) {
    V6 q;
    for (int i = 0; i < 6; ++i) q(i) = std::sin(1.7 * s + 0.9 * i) * 2.5;  // spread over +-2.5 rad
    M6 m, mk, ml;
    ours.update_configuration(d, q);
    ours.mass_matrix(d, m);
    kdl.mass(q.data(), mk.data());
    kdl_link.mass(q.data(), ml.data());
    const double tol = 1e-12 * m.cwiseAbs().maxCoeff();
    worst = std::max(worst, (m - mk).cwiseAbs().maxCoeff());
    EXPECT_LE((m - mk).cwiseAbs().maxCoeff(), tol) << "sample " << s;
    for (int i = 0; i < 6; ++i)
      for (int j = 0; j < 6; ++j)
        EXPECT_NEAR(mk(i, j) - ml(i, j), i == j ? drives.links[i].armature : 0.0, tol) << i << "," << j;
  }
  std::printf("KDL M with armature vs CRBA M^: max |diff| %.2e\n", worst);
}

// KDL's estimator against the project's momentum observer on the same samples of a moving
// PUMA with drives (the study's column). Sample k's torque enters KDL's integral before r_k is
// formed and its Mdot is the backward difference, so the two recursions' difference obeys
//     d_{k+1} = (1 - TK) d_k + TK [(tau + beta~)_{k+1} - (tau + beta)_k],
// beta = C^T qd - G (ours), beta~ = Mdot_fd qd - C qd - G (KDL's, from our M: the test above),
// d_0 = T K |tau_0 + beta~_0|: |d_k| <= (1 - TK)^k d_0 + max_j |(tau + beta~)_{j+1} -
// (tau + beta)_j| (docs/contact.md). K and T are the study's (the momentum observer's design
// gain on the PUMA, 22.5 /s; 1 ms).
TEST(ContactStudyKdl, AgreesWithTheMomentumObserverOnTheDrivesPuma) {
  const double T = 1e-3, K = 22.5;
  const auto drives = nldo::model::puma560_with_drives_description();
  const Chain6 arm(drives);
  const nldo::contact::ChainMomentumModel<6, double> mm(arm);
  nldo::contact::MomentumObserver<double, 6> mo;
  nldo::observer::ObserverConfig<6> c;
  c.period_s = T;
  c.y = K * M6::Identity();
  ASSERT_EQ(mo.configure(c), nldo::contact::MomentumConfigError::kNone);
  // A smooth motion from rest (every joint a cosine, up to 1 rad/s), the inverse-dynamics torque plus a
  // constant external torque: the samples the observers see (they need not be a simulation).
  V6 ext;
  ext << 5.0, -8.0, 3.0, 0.6, -0.4, 0.2;
  const int n = 2000;
  std::vector<V6> q(n), qd(n), tau(n);
  Chain6::Data d;
  for (int k = 0; k < n; ++k) {
    const double t = k * T;
    V6 qdd, nl;
    M6 m;
    for (int i = 0; i < 6; ++i) {
      const double w = 1.0 + 0.3 * i, a = 0.4;
      // from rest (both observers start from the momentum at the first sample: zero here)
      q[k](i) = 0.2 * i - 0.5 + a * (1.0 - std::cos(w * t));
      qd[k](i) = a * w * std::sin(w * t);
      qdd(i) = a * w * w * std::cos(w * t);
    }
    arm.update_configuration(d, q[k]);
    arm.mass_matrix(d, m);
    arm.nonlinear_effects(d, qd[k], nl);
    tau[k] = m * qdd + nl - ext;  // M qdd + N = tau + tau_ext
  }
  nldo::sim::KdlContact kdl(drives);
  ASSERT_TRUE(kdl.start_estimator(1.0 / T, K, q[0].data(), qd[0].data()));
  double step_max = 0.0, d0 = 0.0;
  M6 m_prev;
  V6 prev_sum = V6::Zero();
  for (int k = 0; k < n; ++k) {
    nldo::contact::MomentumTerms<double, 6> t;
    mm.terms(d, q[k], qd[k], t);
    V6 nl;
    arm.update_configuration(d, q[k]);
    arm.nonlinear_effects(d, qd[k], nl);
    if (k == 0) m_prev = t.mass;
    const V6 beta_kdl = (t.mass - m_prev) / T * qd[k] - nl;
    if (k == 0) d0 = (T * K * (tau[0] + beta_kdl)).cwiseAbs().maxCoeff();
    if (k > 0) step_max = std::max(step_max, (tau[k] + beta_kdl - prev_sum).cwiseAbs().maxCoeff());
    prev_sum = tau[k] + t.coriolis_transpose_qd - t.gravity;
    m_prev = t.mass;
  }
  double worst = 0.0, worst_ratio = 0.0, quiet = 0.0;
  for (int k = 0; k < n; ++k) {
    ASSERT_EQ(mo.update(mm, d, q[k], qd[k], tau[k]), nldo::StepError::kNone);
    const V6 r = mo.estimate(qd[k]);
    V6 rk;
    ASSERT_EQ(kdl.estimator_step(q[k].data(), qd[k].data(), tau[k].data(), rk.data()), 0);
    const double diff = (r - rk).cwiseAbs().maxCoeff();
    // + 1e-9: the models' agreement (the mass test) times |qd| / T, and the rounding of sums
    const double bound = std::pow(1.0 - T * K, static_cast<double>(k)) * d0 + step_max + 1e-9;
    worst = std::max(worst, diff);
    worst_ratio = std::max(worst_ratio, diff / bound);
    EXPECT_LE(diff, bound) << "sample " << k;
    if (k >= n - 500) quiet = std::max(quiet, diff);  // 8 time constants in: the quiet segment
  }
  // On the quiet segment the first-sample term is gone ((1 - TK)^1500 < 1e-14): the two agree
  // to the per-sample step term, which the motion keeps small (well below any threshold).
  EXPECT_LE(quiet, step_max + 1e-9);
  std::printf("KDL vs momentum observer (PUMA + drives): max %.2e N.m (d_0 %.2e, step %.2e, ratio %.2f), "
              "last 0.5 s %.2e N.m\n", worst, d0, step_max, worst_ratio, quiet);
}
#endif

}  // namespace
