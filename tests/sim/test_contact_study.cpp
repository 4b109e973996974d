// The contact study (nldo_sim/contact_study.hpp): the obstacle model and the statistics, and a
// reduced study asserting the targets that must hold on every run (docs/contact-study.md).
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "nldo_sim/contact_study.hpp"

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
  const char* good[] = {"nldo_contact_study", "--arm", "puma", "--runs", "7", "--seed", "3"};
  const auto g = cs::parse_cli(7, good);
  ASSERT_TRUE(g) << g.error().message;
  EXPECT_EQ(g.value().study.free_runs, 7);
  EXPECT_EQ(g.value().study.contact_runs, 7);
  EXPECT_EQ(g.value().study.seed, 3u);
  ASSERT_EQ(g.value().arms.size(), 1u);
}

// A reduced PUMA study (a coarser bounds grid, few runs; the full 200 + 200 is in the docs).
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
  const auto result = cs::run_contact_study(o);
  ASSERT_TRUE(result) << result.error().message;
  const cs::StudyResult& r = result.value();
  ASSERT_EQ(r.runs.size(), 4u);
  int impacts = 0, pushes = 0;
  for (const cs::RunRecord& run : r.runs) {
    ASSERT_TRUE(run.stable) << "run " << run.index;
    if (!run.contact) {
      EXPECT_LE(run.max_velocity_ratio, 1.0) << "free motion stays in the design's velocity box";
    }
    for (int e = 0; e < cs::kEstimators; ++e) {
      const cs::EstimatorRun& er = run.est[e];
      if (!run.contact) {
        EXPECT_LT(er.peak_ratio, 1.0) << cs::estimator_name(e) << " free run " << run.index;
        EXPECT_EQ(er.onsets[0], 0) << cs::estimator_name(e) << " free run " << run.index;
        continue;
      }
      const double k = e == 0 ? run.k_excess : run.k_excess_mo;
      if (run.impact && k >= 3.0) {
        EXPECT_TRUE(er.detected) << cs::estimator_name(e) << " impact " << run.index << " k = " << k;
        if (er.detected) {
          EXPECT_LE(er.latency_s, er.excess_peak_s + er.latency_bound_s + 1e-12)
              << cs::estimator_name(e) << " impact " << run.index;
        }
      }
    }
    if (run.contact && run.impact) ++impacts;
    if (run.contact && !run.impact) {
      ++pushes;
      // The 10 % force target is a measured one (docs/contact-study.md: not met at p95 by the
      // NLDO on the PUMA); here only that the estimate exists and is finite.
      EXPECT_TRUE(std::isfinite(run.force_error_rel)) << "push " << run.index;
      EXPECT_GE(run.force_error_rel, 0.0) << "push " << run.index;
    }
  }
  EXPECT_GT(impacts, 0);
  EXPECT_GT(pushes, 0);
}

}  // namespace
