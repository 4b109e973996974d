// The SCARA study of section 5: ranking of the three cases, determinism, the sampled-data
// stability limit, and the command-line parser.
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "nldo_sim/scara_study.hpp"

namespace nldo::sim {
namespace {

// The three cases at the paper's settings (T = 10 s: the RMS is defined over 0 <= t <= T and
// the ranking is a property of that manoeuvre, so these are not shortened), run once.
class ScaraStudy : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    for (const StudyCase c : {StudyCase::kNone, StudyCase::kLiuPeng, StudyCase::kNldo}) {
      StudyOptions o;
      o.study_case = c;
      o.keep_log = false;
      results_[static_cast<int>(c)] = run_scara_study(o);
    }
  }
  static const StudyResult& result(StudyCase c) { return results_[static_cast<int>(c)]; }
  static StudyResult results_[3];
};
StudyResult ScaraStudy::results_[3];

TEST_F(ScaraStudy, AllThreeCasesStableWithPaperGainAt1kHz) {
  // Y = 95.8 I: dt * y / sigma1 = 1e-3 * 95.8 / 0.0574 = 1.67 < 2 (errata): stable.
  for (int c = 0; c < 3; ++c) {
    const StudyResult& r = results_[c];
    EXPECT_TRUE(r.stable) << case_name(r.study_case) << ": " << r.message;
    EXPECT_EQ(r.samples, 10001u);  // 0 <= t <= 10 s at 1 ms
    EXPECT_EQ(r.faulted_steps, 0u);
    EXPECT_EQ(r.fallback_solves, 0u);
  }
}

TEST_F(ScaraStudy, NoDobIsFarWorseThanEitherObserver) {
  const StudyResult& none = result(StudyCase::kNone);
  for (const StudyCase c : {StudyCase::kLiuPeng, StudyCase::kNldo}) {
    const StudyResult& r = result(c);
    // "Far worse": the paper's smallest no-DOB / DOB ratio is 2.5 (joint 1, 9.11e-2 / 3.70e-2).
    // A factor 2.5 per joint is therefore what the paper claims; measured here it is >= 4.
    for (int j = 0; j < 4; ++j)
      EXPECT_GT(none.rms_position(j), 2.5 * r.rms_position(j)) << case_name(c) << " joint " << j + 1;
  }
}

TEST_F(ScaraStudy, NoDobJoints2And4NeverBreakAwayAsInThePaper) {
  // Without a DOB the CTC's joint-2 and joint-4 torques stay below F_s (2.8, 0.7 N.m), so the
  // joints stick for the whole manoeuvre and the RMS error is that of the reference itself
  // (q = 0). That is what the paper's 2.38e-1 and 3.29e-1 show; within 5 % (joint 2 in the
  // paper did creep slightly, its friction handling is not stated).
  const StudyResult& none = result(StudyCase::kNone);
  EXPECT_EQ(none.stuck_fraction[1], 1.0);
  EXPECT_EQ(none.stuck_fraction[3], 1.0);
  EXPECT_NEAR(none.rms_position(1), 2.38e-1, 0.05 * 2.38e-1);
  EXPECT_NEAR(none.rms_position(3), 3.29e-1, 0.05 * 3.29e-1);
}

TEST_F(ScaraStudy, ProposedNldoAtLeastAsGoodAsLiuPeng) {
  const StudyResult& lp = result(StudyCase::kLiuPeng);
  const StudyResult& nl = result(StudyCase::kNldo);
  // Position (Table 3) on the coupled joints 1, 2, 4, where M^ = M matters (Liu & Peng's
  // constant diagonal M^ ignores the off-diagonal terms): the paper's ordering, strictly.
  for (const int j : {0, 1, 3}) EXPECT_LT(nl.rms_position(j), lp.rms_position(j)) << "joint " << j + 1;
  // Joint 3 (decoupled, M33 = p4 = 6 constant): Liu & Peng's K3 = 23.95 is a faster observer
  // than the NLDO's y / p4 = 15.97, so it is measured slightly better there (the paper has the
  // reverse, 4.91e-3 vs 3.89e-3). Bounded: within a factor 2 of each other.
  EXPECT_LT(nl.rms_position(2), 2.0 * lp.rms_position(2));
  EXPECT_LT(nl.rms_position.norm(), lp.rms_position.norm());
  // Disturbance (Table 4): the NLDO is better on joints 1, 2, 4; on joint 3 both are nearly
  // equal as in the paper (9.63e-2 vs 9.74e-2): within 10 %.
  for (const int j : {0, 1, 3}) EXPECT_LT(nl.rms_disturbance(j), lp.rms_disturbance(j)) << "joint " << j + 1;
  EXPECT_NEAR(nl.rms_disturbance(2), lp.rms_disturbance(2), 0.1 * lp.rms_disturbance(2));
}

StudyOptions short_noisy_run() {
  // 2 s covers the break-away at the start (stick -> slip on every joint) with noise and
  // quantisation in the loop: what determinism has to survive. The full 10 s is not needed.
  StudyOptions o;
  o.study_case = StudyCase::kNldo;
  o.duration_s = 2.0;
  o.noise_std = 1e-5;
  o.velocity_noise_std = 1e-3;
  o.quantization_counts = 1 << 20;
  return o;
}

TEST(ScaraStudyDeterminism, TwoRunsGiveBitIdenticalLogs) {
  const StudyResult a = run_scara_study(short_noisy_run());
  const StudyResult b = run_scara_study(short_noisy_run());
  ASSERT_TRUE(a.stable) << a.message;
  EXPECT_EQ(a.digest, b.digest);
  ASSERT_EQ(a.log.size(), b.log.size());
  for (std::size_t i = 0; i < a.log.size(); ++i)
    ASSERT_EQ(std::memcmp(&a.log[i], &b.log[i], sizeof(SampleLog)), 0) << "sample " << i;
  // The digest has teeth: another seed changes it.
  StudyOptions o = short_noisy_run();
  o.seed += 1;
  EXPECT_NE(run_scara_study(o).digest, a.digest);
}

TEST(ScaraStudySampledData, Y120DivergesAt1kHzAndIsStoppedWithoutNaN) {
  // Errata: dt * y / sigma1 < 2, i.e. y < 114.8 at 1 kHz; y = 120 diverges within 2 s. With the
  // stick-slip friction the divergence ends in a bounded Nyquist-rate limit cycle (about
  // +-13 N.m on joint 4) instead of growing without bound, so the study's ringing detector must
  // flag it (its RMS reaches the 0.5 N.m bound at ~1.4 s; stable runs stay below 4e-4 N.m).
  StudyOptions o;
  o.study_case = StudyCase::kNldo;
  o.y = 120.0;
  const StudyResult r = run_scara_study(o);
  EXPECT_FALSE(r.stable);
  EXPECT_GT(r.diverged_at_s, 0.0);
  EXPECT_LT(r.diverged_at_s, 2.0);
  EXPECT_NE(r.message.find("instability"), std::string::npos) << r.message;
  EXPECT_EQ(r.samples, r.log.size());
  EXPECT_LT(r.samples, 2001u);  // stopped early
  for (const auto& row : r.log)
    for (int i = 0; i < 4; ++i)
      ASSERT_TRUE(std::isfinite(row.q[i]) && std::isfinite(row.tau_hat[i]) && std::isfinite(row.tau_d[i]) &&
                  std::isfinite(row.u[i]));
}

TEST(ScaraStudySampledData, Y114JustBelowTheLimitStaysStable) {
  // Just below the 114.8 limit (multiplier 1 - dt y / sigma1 = -0.99 on the joint-4 mode):
  // stable, with the ringing detector far from its bound; with 120 above the limit it diverges
  // (previous test), so the limit is bracketed. 3 s covers the window in which y = 120 (and
  // 116, measured with the CLI: t = 2.15 s) is flagged.
  StudyOptions o;
  o.study_case = StudyCase::kNldo;
  o.y = 114.0;
  o.duration_s = 3.0;
  o.keep_log = false;
  const StudyResult r = run_scara_study(o);
  EXPECT_TRUE(r.stable) << r.message;
  EXPECT_LT(r.max_ringing.maxCoeff(), 0.01 * o.ringing_bound);
}

CliParse parse(std::vector<const char*> args) {
  args.insert(args.begin(), "nldo_scara_study");
  return parse_cli(static_cast<int>(args.size()), args.data());
}

TEST(ScaraStudyCli, GoodOptionsParse) {
  const CliParse p = parse({"--case", "nldo", "--y=100", "--period-us", "500", "--substeps", "20", "--duration",
                            "3", "--quantization-counts", "4096", "--noise-std", "1e-4", "--model-error",
                            "1.1", "--torque-limit", "50,50,100,5", "--out", "/tmp/x"});
  ASSERT_TRUE(p.ok) << p.error;
  const auto& o = p.options;
  ASSERT_EQ(o.cases.size(), 1u);
  EXPECT_EQ(o.cases[0], StudyCase::kNldo);
  EXPECT_EQ(o.study.y, 100.0);
  EXPECT_DOUBLE_EQ(o.study.period_s, 5e-4);
  EXPECT_EQ(o.study.substeps, 20);
  EXPECT_EQ(o.study.duration_s, 3.0);
  EXPECT_EQ(o.study.quantization_counts, 4096.0);
  EXPECT_EQ(o.study.model_error(4), 1.1);
  EXPECT_EQ(o.study.torque_limit(2), 100.0);
  EXPECT_EQ(o.out_dir, "/tmp/x");
  EXPECT_TRUE(validate(o.study).empty());
  const CliParse d = parse({});
  ASSERT_TRUE(d.ok);
  EXPECT_EQ(d.options.cases.size(), 3u);
  EXPECT_EQ(d.options.out_dir, "out/scara");
  EXPECT_TRUE(parse({"--help"}).options.help);
}

TEST(ScaraStudyCli, BadOptionsAreRejectedWithAMessage) {
  const std::vector<std::vector<const char*>> bad = {
      {"--bogus"},
      {"--case", "foo"},
      {"--case"},
      {"--y", "abc"},
      {"--y", "-1"},
      {"--y", "nan"},
      {"--substeps", "5"},
      {"--substeps", "12.5"},
      {"--period-us", "0"},
      {"--duration", "-2"},
      {"--noise-std", "-1"},
      {"--quantization-counts", "1.5"},
      {"--model-error", "1,2,3"},
      {"--model-error", "0"},
      {"--torque-limit", "1,2"},
      {"--out", ""},
      {"positional"},
  };
  for (const auto& args : bad) {
    const CliParse p = parse(args);
    EXPECT_FALSE(p.ok) << args[0];
    EXPECT_FALSE(p.error.empty()) << args[0];
  }
}

}  // namespace
}  // namespace nldo::sim
