// The SCARA study of section 5: ranking of the three cases, determinism, the sampled-data
// stability limit, the controller in float and Q16.16 against double, and the command-line
// parser.
#include "nldo_sim/scara_study.hpp"

#include "nldo/nldo.hpp"
#include "nldo_hal/sim/pick_and_place.hpp"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

namespace nldo::sim {
namespace {

// The three cases at the paper's settings (T = 10 s: the RMS is defined over 0 <= t <= T and
// the ranking is a property of that manoeuvre, so these are not shortened), run once: ctest runs
// every test in its own process, so the claims on these runs are one test, one SCOPED_TRACE per
// claim, rather than four tests that would each repeat the three 10 s runs.
TEST(ScaraStudy, PaperCasesAsMeasured) {
  StudyResult results[3];
  for (const StudyCase c : {StudyCase::kNone, StudyCase::kLiuPeng, StudyCase::kNldo}) {
    StudyOptions o;
    o.study_case = c;
    o.keep_log = false;
    results[static_cast<int>(c)] = run_scara_study(o);
  }
  const auto result = [&results](StudyCase c) -> const StudyResult& { return results[static_cast<int>(c)]; };
  {
    SCOPED_TRACE("AllThreeCasesStableWithPaperGainAt1kHz");
    // Y = 95.8 I: dt * y / sigma1 = 1e-3 * 95.8 / 0.0574 = 1.67 < 2 (errata): stable.
    for (int c = 0; c < 3; ++c) {
      const StudyResult& r = results[c];
      EXPECT_TRUE(r.stable) << case_name(r.study_case) << ": " << r.message;
      EXPECT_EQ(r.samples, 10001u);  // 0 <= t <= 10 s at 1 ms
      EXPECT_EQ(r.faulted_steps, 0u);
      EXPECT_EQ(r.fallback_solves, 0u);
    }
  }
  {
    SCOPED_TRACE("NoDobIsFarWorseThanEitherObserver");
    const StudyResult& none = result(StudyCase::kNone);
    for (const StudyCase c : {StudyCase::kLiuPeng, StudyCase::kNldo}) {
      const StudyResult& r = result(c);
      // "Far worse": the paper's smallest no-DOB / DOB ratio is 2.5 (joint 1, 9.11e-2 / 3.70e-2).
      // A factor 2.5 per joint is therefore what the paper claims; measured here it is >= 4.
      for (int j = 0; j < 4; ++j)
        EXPECT_GT(none.rms_position(j), 2.5 * r.rms_position(j)) << case_name(c) << " joint " << j + 1;
    }
  }
  {
    SCOPED_TRACE("NoDobJoints2And4NeverBreakAwayAsInThePaper");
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
  {
    SCOPED_TRACE("ProposedNldoAtLeastAsGoodAsLiuPeng");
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

// ---------------------------------------------------------------------------------------------
// The controller and observer in float and Q16.16 (the plant in double), whole manoeuvre.

// Every case in every scalar at the paper's settings (T = 10 s, 1 kHz, 10 kHz plant), with
// logs, run once: the nine runs take most of this file's time, so the properties below are
// checked in one test (one process: ctest runs each test in its own).
struct AllRuns {
  StudyResult runs[3][3];
  AllRuns() {
    for (const StudyCase c : {StudyCase::kNone, StudyCase::kLiuPeng, StudyCase::kNldo})
      for (const ScalarKind s : {ScalarKind::kDouble, ScalarKind::kFloat, ScalarKind::kFixed}) {
        StudyOptions o;
        o.study_case = c;
        runs[static_cast<int>(c)][static_cast<int>(s)] = run_scara_study(s, o);
      }
  }
};

const StudyResult& run(StudyCase c, ScalarKind s) {
  static const AllRuns all;
  return all.runs[static_cast<int>(c)][static_cast<int>(s)];
}

constexpr double kQ16Lsb = 1.0 / 65536.0;
constexpr double kDt = 1e-3;
constexpr double kY = 95.8;

void scara_sigmas(double& sigma1, double& sigma2) {
  const model::Scara<double> m;
  model::Scara<double>::Data d;
  sigma1 = 1e300;
  sigma2 = 0.0;
  for (int i = 0; i <= 3600; ++i) {
    Vec<double, 4> q = Vec<double, 4>::Zero();
    q(1) = -kPi + 2.0 * kPi * i / 3600.0;
    SquareMat<double, 4> mm;
    m.update_configuration(d, q);
    m.mass_matrix(d, mm);
    const Eigen::SelfAdjointEigenSolver<SquareMat<double, 4>> es(mm, Eigen::EigenvaluesOnly);
    sigma1 = std::fmin(sigma1, es.eigenvalues()(0));
    sigma2 = std::fmax(sigma2, es.eigenvalues()(3));
  }
}

// Why a replay and not the closed loop for the derived bound: in the closed loop the plant
// feeds the arithmetic error back, and with stick-slip friction that feedback is not a
// contraction everywhere. While a joint is stuck the friction absorbs any torque difference
// (tau_d = N - u there, so N^ - u - tau_d^ = N^ - tau_ctc does not depend on tau_d^: the
// estimate error integrates without decay), and a torque difference of one LSB can move a
// break-away by one plant substep, after which the two trajectories differ by a smooth but
// trajectory-dependent amount. No bound from the format alone covers that. The replay feeds
// the controller in the scalar exactly the inputs the double run's controller saw (its measured
// q, qd, the reference at t_k) and the observer the torque the double run applied, so the
// difference at each sample is the arithmetic error alone, over the whole manoeuvre (every
// stick, break-away and reversal of the real run). The closed-loop effect is then checked
// where it matters: the RMS tables (ClosedLoopRms... below).
//
// Error model of the replay in a format whose every rounding is at most lsb/2 (round to
// nearest; additions in Q are exact):
//  (a) qd is quantised by lsb/2 and enters tau_d^ = z + Y qd directly: y lsb/2.
//  (b) per-step error injected into z: the product dtY w (one non-zero product per row, dtY
//      diagonal: lsb/2; 4 with the additions in float: 2 lsb) plus the solve's own rounding
//      (L D L^T substitutions: 3 products and a division by D_ii >= sigma1 per row, whose
//      lsb/2 errors times dt y = 0.0958 are below 1 lsb): eta <= 3.5 lsb per component. The
//      error recursion is e+ = A_k e + eta with A_k = I - dt y M^-1(q_k): for Y = y I it is
//      symmetric with eigenvalues 1 - dt y / lambda in [1 - dt y / sigma1, 1 - dt y / sigma2]
//      = [-0.669, 0.9936], so ||A_k||_2 = 1 - dt y / sigma2 at every k (time-varying M is
//      covered: a product of norms) and ||e||_2 <= ||eta||_2 sigma2 / (dt y), with
//      ||eta||_2 <= 2 ||eta||_inf for 4 joints. For Liu & Peng A = I - dt K is diagonal and
//      constant: per joint 3.5 lsb / (dt K_min), K_min = 11.60.
//  (c) an offset dr in r = N^ - u - tau_d^ (qd quantisation inside tau_d^: y lsb/2; u cast to
//      the format: lsb/2; N^ from quantised q, qd and its products: 8 lsb) enters as
//      dt Y M^-1 dr, the same operator as the contraction: mode i (eigenvalue lambda_i of M,
//      mu_i = dt y / lambda_i) settles at mu_i / (1 - |1 - mu_i|) |dr_i|, i.e. |dr_i| for
//      mu_i <= 1 and mu / (2 - mu) = 5.04 |dr_i| for the ringing joint-4 mode (mu = 1.669).
//      Back to components: |e|_inf <= 2 * 5.04 * |dr|_inf. (M turns slowly with q2; the
//      frozen-mode argument neglects that: covered by the margin.) Liu & Peng: dt K_i <= 0.16,
//      every mode has mu <= 1: |dr|.
// The sum is doubled (margin for what is neglected: the solve's relative error from the
// rounding of M^'s entries, about 5e-4 |w|, and the slow rotation of M's eigenvectors).
double replay_tau_hat_bound(StudyCase c, double lsb) {
  if (c == StudyCase::kNone) return 0.0;  // tau_d^ = 0 exactly
  double sigma1 = 0, sigma2 = 0;
  scara_sigmas(sigma1, sigma2);
  const double a = kY * lsb / 2.0;
  const double dr = kY * lsb / 2.0 + lsb / 2.0 + 8.0 * lsb;
  double b = 0, cc = 0;
  if (c == StudyCase::kNldo) {
    const double mu = kDt * kY / sigma1;
    b = 2.0 * 3.5 * lsb * sigma2 / (kDt * kY);
    cc = 2.0 * (mu > 1.0 ? mu / (2.0 - mu) : 1.0) * dr;
  } else {
    b = 3.5 * lsb / (kDt * liu_peng_k().minCoeff());
    cc = dr;
  }
  return 2.0 * (a + b + cc);
}

// u = tau_ctc - tau_d^. tau_ctc = M^ (qdd_ref + Kv e_v + Kp e) + N^: the inputs (q, qd, the
// reference) are quantised by lsb/2, the acceleration term carries (1 + Kv + Kp) lsb/2 plus
// three product roundings = 4.75 lsb; times ||M row||_1 <= 14.9, plus 4 products and N^'s
// rounding (6 lsb) and the dependence of M^, N^ on the quantised q2 (|dM/dq2| <= 5.8 times
// |qdd| <= 1, |dN/dq| <= p2 qd^2 <= 4.8 * 0.25 for |qd| <= 0.5, the premise checked below):
// <= 14.9 * 4.75 + 10 = 81 lsb per joint (as in tests/observer/test_scalar_agreement.cpp).
double replay_u_bound(StudyCase c, double lsb) { return 81.0 * lsb + replay_tau_hat_bound(c, lsb); }

void expect_replay_within(StudyCase c, ScalarKind s, const StudyResult& dbl, double lsb) {
  StudyOptions o;
  o.study_case = c;
  const ReplayAgreement r = s == ScalarKind::kFloat ? replay_against_log<float>(o, dbl.log)
                                                    : replay_against_log<StudyFixed>(o, dbl.log);
  ASSERT_TRUE(r.ok) << r.message;
  EXPECT_EQ(r.samples, 10001u);
  EXPECT_EQ(r.saturations, 0u);
  // Premises of the bounds: |qd| <= 0.5 (N^'s gradient) and |z| <= y |qd| + |tau_d^| < 256
  // (the float step 2^-15 = ulp(256) bounds every float rounding in the loop).
  EXPECT_LE(r.max_abs_qd.maxCoeff(), 0.5);
  EXPECT_LT(kY * r.max_abs_qd.maxCoeff() + r.max_abs_tau_hat.maxCoeff(), 256.0);
  const double bt = replay_tau_hat_bound(c, lsb), bu = replay_u_bound(c, lsb);
  std::printf("%-8s %-6s replay: max|dtau_d^| %.2e (bound %.2e), max|du| %.2e (bound %.2e)\n", case_name(c),
              scalar_name(s), r.max_tau_hat_diff.maxCoeff(), bt, r.max_u_diff.maxCoeff(), bu);
  for (int j = 0; j < 4; ++j) {
    EXPECT_LE(r.max_tau_hat_diff(j), bt) << case_name(c) << " " << scalar_name(s) << " joint " << j + 1;
    EXPECT_LE(r.max_u_diff(j), bu) << case_name(c) << " " << scalar_name(s) << " joint " << j + 1;
  }
  if (s == ScalarKind::kFixed) {
    EXPECT_GT(r.max_u_diff.maxCoeff(), 0.0);  // really fixed point
  }
}

void FixedPointRunsWholeManoeuvreWithZeroSaturations() {
  // Q16.16: range +-32768. The largest magnitudes in the step are Y qd (<= 95.8 * 0.5) and
  // M^ a, N^ (< 100): no saturation anywhere, read from the Q counters over the whole run.
  for (const StudyCase c : {StudyCase::kNone, StudyCase::kLiuPeng, StudyCase::kNldo}) {
    const StudyResult& r = run(c, ScalarKind::kFixed);
    EXPECT_TRUE(r.stable) << case_name(c) << ": " << r.message;
    EXPECT_EQ(r.scalar, ScalarKind::kFixed);
    EXPECT_EQ(r.samples, 10001u);
    EXPECT_EQ(r.saturations, 0u) << case_name(c);
    EXPECT_EQ(r.divisions_by_zero, 0u) << case_name(c);
    EXPECT_EQ(r.domain_errors, 0u) << case_name(c);
    EXPECT_EQ(r.saturated_steps, 0u) << case_name(c);
    EXPECT_EQ(r.faulted_steps, 0u) << case_name(c);
    EXPECT_LT(r.max_abs_u.maxCoeff(), 100.0);
  }
}

void ReplayAgreementWithinBoundFromTheFormat() {
  for (const StudyCase c : {StudyCase::kNone, StudyCase::kLiuPeng, StudyCase::kNldo}) {
    const StudyResult& d = run(c, ScalarKind::kDouble);
    ASSERT_TRUE(d.stable);
    expect_replay_within(c, ScalarKind::kFixed, d, kQ16Lsb);
    expect_replay_within(c, ScalarKind::kFloat, d, std::ldexp(1.0, -15));
  }
}

void ClosedLoopRmsOfFloatAndFixedPointWithinStatedPercentOfDouble() {
  // Stated acceptance: Table 3 (position) within 2 % of the double run on every joint and
  // case; Table 4 (disturbance) within 5 %, or 65 LSB (1e-3 N.m) absolute where that is
  // larger: the NLDO's joint-4 entry is 1.2e-3 N.m, the size of the Q16.16 estimate's own
  // arithmetic error (replay: up to 2.3e-3 N.m), where a relative figure is meaningless.
  for (const StudyCase c : {StudyCase::kNone, StudyCase::kLiuPeng, StudyCase::kNldo}) {
    const StudyResult& d = run(c, ScalarKind::kDouble);
    for (const ScalarKind s : {ScalarKind::kFloat, ScalarKind::kFixed}) {
      const StudyResult& r = run(c, s);
      ASSERT_TRUE(r.stable && d.stable) << case_name(c) << " " << scalar_name(s);
      for (int j = 0; j < 4; ++j) {
        EXPECT_NEAR(r.rms_position(j), d.rms_position(j), 0.02 * d.rms_position(j))
            << case_name(c) << " " << scalar_name(s) << " joint " << j + 1;
        EXPECT_NEAR(r.rms_disturbance(j), d.rms_disturbance(j), std::fmax(0.05 * d.rms_disturbance(j), 65 * kQ16Lsb))
            << case_name(c) << " " << scalar_name(s) << " joint " << j + 1;
      }
      const Agreement a = compare_runs(d, r);
      EXPECT_TRUE(a.complete);
      std::printf("%-8s %-6s closed loop: max|dtau_d^| %.2e, max|du| %.2e, max|dq| %.2e\n", case_name(c),
                  scalar_name(s), a.max_tau_hat_diff.maxCoeff(), a.max_u_diff.maxCoeff(), a.max_q_diff.maxCoeff());
    }
  }
}

void FixedPointRunsAt1kHzAreBitIdentical() {
  // The digest nldo_scara_study prints (FNV-1a over every logged double) of a second Q16.16
  // run of the whole manoeuvre equals the first's, and so does every logged byte.
  StudyOptions o;
  o.study_case = StudyCase::kNldo;
  ASSERT_EQ(o.period_s, 1e-3);
  const StudyResult& a = run(StudyCase::kNldo, ScalarKind::kFixed);
  const StudyResult b = run_scara_study<StudyFixed>(o);
  std::printf("Q16.16 nldo digest %016llx\n", static_cast<unsigned long long>(a.digest));
  EXPECT_EQ(a.digest, b.digest);
  ASSERT_EQ(a.log.size(), b.log.size());
  for (std::size_t i = 0; i < a.log.size(); ++i)
    ASSERT_EQ(std::memcmp(&a.log[i], &b.log[i], sizeof(SampleLog)), 0) << "sample " << i;
  // The digest has teeth: the double and float runs of the same case differ from it.
  EXPECT_NE(a.digest, run(StudyCase::kNldo, ScalarKind::kDouble).digest);
  EXPECT_NE(a.digest, run(StudyCase::kNldo, ScalarKind::kFloat).digest);
}

TEST(ScaraStudyScalars, WholeManoeuvreInEveryScalar) {
  {
    SCOPED_TRACE("fixed point: the whole manoeuvre with zero saturations");
    FixedPointRunsWholeManoeuvreWithZeroSaturations();
  }
  {
    SCOPED_TRACE("replay agreement within the bound from the format");
    ReplayAgreementWithinBoundFromTheFormat();
  }
  {
    SCOPED_TRACE("closed-loop RMS of float and fixed point within the stated percent of double");
    ClosedLoopRmsOfFloatAndFixedPointWithinStatedPercentOfDouble();
  }
  {
    SCOPED_TRACE("fixed-point runs at 1 kHz are bit-identical");
    FixedPointRunsAt1kHzAreBitIdentical();
  }
}

Result<CliOptions> parse(std::vector<const char*> args) {
  args.insert(args.begin(), "nldo_scara_study");
  return parse_cli(static_cast<int>(args.size()), args.data());
}

TEST(ScaraStudyCli, GoodOptionsParse) {
  const Result<CliOptions> p =
      parse({"--case", "nldo", "--y=100", "--period-us", "500", "--substeps", "20", "--duration",
             "3", "--quantization-counts", "4096", "--noise-std", "1e-4", "--model-error", "1.1",
             "--torque-limit", "50,50,100,5", "--out", "/tmp/x"});
  ASSERT_TRUE(p.ok()) << p.error().message;
  const auto& o = p.value();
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
  EXPECT_TRUE(validate(o.study).ok());
  const Result<CliOptions> d = parse({});
  ASSERT_TRUE(d.ok());
  EXPECT_EQ(d.value().cases.size(), 3u);
  EXPECT_EQ(d.value().out_dir, "out/scara");
  EXPECT_TRUE(parse({"--help"}).value().help);
  EXPECT_EQ(d.value().scalars.size(), 3u);
  EXPECT_TRUE(d.value().plots);
  const Result<CliOptions> q = parse({"--scalar", "q16", "--no-plots"});
  ASSERT_TRUE(q.ok()) << q.error().message;
  ASSERT_EQ(q.value().scalars.size(), 2u);  // double is the reference, always run
  EXPECT_EQ(q.value().scalars[0], ScalarKind::kDouble);
  EXPECT_EQ(q.value().scalars[1], ScalarKind::kFixed);
  EXPECT_FALSE(q.value().plots);
  EXPECT_EQ(parse({"--scalar=double"}).value().scalars.size(), 1u);
  EXPECT_TRUE(d.value().progress);
  EXPECT_FALSE(parse({"--quiet"}).value().progress);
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
      {"--scalar", "int8"},
      {"--scalar"},
      {"--no-plots=1"},
      {"--quiet=1"},
      {"positional"},
  };
  for (const auto& args : bad) {
    const Result<CliOptions> p = parse(args);
    EXPECT_FALSE(p.ok()) << args[0];
    if (p) continue;
    const std::string option = std::string(args[0]).substr(0, std::string(args[0]).find('='));
    EXPECT_NE(p.error().message.find(option), std::string::npos)
        << p.error().message;  // names the option
  }
}

}  // namespace
}  // namespace nldo::sim
