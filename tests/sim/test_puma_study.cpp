// The PUMA 560 study (nldo_sim/puma_study.hpp): the controller in Q<20> against double in every
// case, determinism, the NLDO against no DOB, the sampled-data limit, the shared plant and the
// command-line parser.
//
// The runs here are shortened (1.5 s manoeuvre to the study's target, 2 s in all; the study's
// default is 3 s and 5 s) to keep each test within seconds under the sanitizers. The faster
// move is the harder case for the claims below: twice the speeds (up to 0.8 of the velocity
// limits, so still inside the certified box, which is asserted) and four times the
// accelerations, hence larger disturbances and larger tracking errors.
#include "nldo_sim/puma_study.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "nldo/analysis/chain_certificate.hpp"
#include "nldo/model/puma560.hpp"

namespace nldo::sim::puma {
namespace {

PumaOptions short_run(PumaCase c, ScalarKind s) {
  PumaOptions o;
  o.study_case = c;
  o.scalar = s;
  o.manoeuvre_s = 1.5;
  o.duration_s = 2.0;
  return o;
}

void expect_clean(const PumaResult& r) {
  const std::string what = std::string(case_name(r.study_case)) + "/" + scalar_name(r.scalar);
  EXPECT_TRUE(r.stable) << what << ": " << r.message;
  EXPECT_EQ(r.samples, 2001u) << what;  // 0 <= t <= 2 s at 1 ms
  EXPECT_EQ(r.faulted_steps, 0u) << what;
  EXPECT_EQ(r.saturations, 0u) << what;
  EXPECT_EQ(r.divisions_by_zero, 0u) << what;
  EXPECT_EQ(r.domain_errors, 0u) << what;
  EXPECT_EQ(r.box_violations, 0u) << what;  // the Q<20> certificate's premise
}

TEST(PumaStudy, TheFixedFormatIsTheCertifiedOne) {
  // The finest format whose range holds every intermediate of the chain over the joint-limit
  // box with a margin of 2 (3^6 sub-boxes), as the design tool and the firmware image use.
  EXPECT_EQ(analysis::choose_chain_frac_bits(model::puma560_with_drives_description(), 2.0, 3),
            kFixedFracBits);
}

// The acceptance figure: with the controller in Q<20>, the RMS tracking and
// disturbance-estimation errors within 1 % of the double loop's, per joint. Why 1 % is the
// right size: 1 % of the smallest RMS tracking error here (about 6e-4 rad on the wrist) is
// 6e-6 rad, one count of a 20-bit encoder (2 pi / 2^20 = 6.0e-6 rad), so a closer agreement
// could not be seen by the arm's own sensors; and 1 % of the smallest disturbance-estimation
// error (2e-2 N.m) is 2e-4 N.m, 0.03 % of the wrist's Coulomb friction (0.8 N.m). What the
// fixed point must not do at all -- saturate, fault, leave the certified box -- is asserted
// exactly (expect_clean). Measured: 0.02 % and 0.01 % (docs/studies.md).
class PumaFixedAgainstDouble : public ::testing::TestWithParam<PumaCase> {};

TEST_P(PumaFixedAgainstDouble, RmsErrorsWithinOnePercentAndNoSaturation) {
  const PumaResult d = run_puma_study(short_run(GetParam(), ScalarKind::kDouble));
  const PumaResult q = run_puma_study(short_run(GetParam(), ScalarKind::kFixed));
  expect_clean(d);
  expect_clean(q);
  ASSERT_TRUE(d.stable && q.stable);
  for (int i = 0; i < 6; ++i) {
    EXPECT_NEAR(q.rms_position(i), d.rms_position(i), 0.01 * d.rms_position(i))
        << "joint " << i + 1;
    EXPECT_NEAR(q.rms_disturbance(i), d.rms_disturbance(i), 0.01 * d.rms_disturbance(i))
        << "joint " << i + 1;
  }
  // The two runs are different arithmetic, not the same run twice.
  EXPECT_NE(q.digest, d.digest);
}

INSTANTIATE_TEST_SUITE_P(EveryCase, PumaFixedAgainstDouble,
                         ::testing::Values(PumaCase::kNone, PumaCase::kLinearDob, PumaCase::kNldo),
                         [](const ::testing::TestParamInfo<PumaCase>& param_info) {
                           switch (param_info.param) {
                             case PumaCase::kNone: return std::string("NoDob");
                             case PumaCase::kLinearDob: return std::string("LinearDob");
                             case PumaCase::kNldo: return std::string("Nldo");
                           }
                           return std::string("Unknown");
                         });

TEST(PumaStudy, TwoFixedPointRunsAreBitIdentical) {
  const PumaResult a = run_puma_study(short_run(PumaCase::kNldo, ScalarKind::kFixed));
  const PumaResult b = run_puma_study(short_run(PumaCase::kNldo, ScalarKind::kFixed));
  ASSERT_TRUE(a.stable && b.stable);
  EXPECT_EQ(a.samples, b.samples);
  EXPECT_EQ(a.digest, b.digest);
  EXPECT_EQ(a.rms_position, b.rms_position);
  EXPECT_EQ(a.rms_disturbance, b.rms_disturbance);
}

TEST(PumaStudy, NldoBeatsNoDobOnTrackingAndRemovesMostOfTheDisturbance) {
  PumaOptions o = short_run(PumaCase::kNone, ScalarKind::kDouble);
  o.keep_log = false;
  const PumaResult none = run_puma_study(o);
  o.study_case = PumaCase::kNldo;
  const PumaResult nldo = run_puma_study(o);
  expect_clean(none);
  expect_clean(nldo);
  for (int i = 0; i < 6; ++i) {
    EXPECT_LT(nldo.rms_position(i), none.rms_position(i)) << "joint " << i + 1;
    // Without a DOB tau_d^ = 0: its disturbance error is tau_d itself.
    EXPECT_DOUBLE_EQ(none.rms_disturbance(i), none.rms_tau_d(i)) << "joint " << i + 1;
    // The estimate removes most of the disturbance: it lags only where the disturbance changes
    // faster than the designed rate (2 /s), which on joints 1-3 leaves about a third of it in
    // this fast move (a fifth in the study's 3 s one, tests/control/test_chain_fixed_loop.cpp).
    EXPECT_LT(2.0 * nldo.rms_disturbance(i), nldo.rms_tau_d(i)) << "joint " << i + 1;
  }
}

TEST(PumaStudy, BothObserversInsideTheSampledDataLimit) {
  // dt lambda_max(Y M^-1) < 2 (errata) over the run; for the linear DOB it is the constant
  // dt y / min_i M_ii(0), and since M(q) >= lambda_min(M(q)) I the NLDO's varies with q.
  for (const PumaCase c : {PumaCase::kLinearDob, PumaCase::kNldo}) {
    PumaOptions o = short_run(c, ScalarKind::kDouble);
    o.keep_log = false;
    const PumaResult r = run_puma_study(o);
    ASSERT_TRUE(r.stable) << r.message;
    EXPECT_GT(r.dt_lambda_max, 0.0) << case_name(c);
    EXPECT_LT(r.dt_lambda_max, 2.0) << case_name(c);
    if (c == PumaCase::kLinearDob) {
      EXPECT_DOUBLE_EQ(r.dt_lambda_max, o.period_s * o.y / linear_dob_inertia().minCoeff());
    }
  }
}

TEST(PumaStudy, InvalidOptionsGiveAnUnstableResultWithTheReason) {
  PumaOptions o = short_run(PumaCase::kNldo, ScalarKind::kFixed);
  o.y = -1.0;
  const PumaResult r = run_puma_study(o);
  EXPECT_FALSE(r.stable);
  EXPECT_NE(r.message.find("y must be"), std::string::npos) << r.message;
}

TEST(PumaPlant, WithoutPayloadAndFrictionTheLumpedDisturbanceVanishes) {
  // The nominal model is the plant's arm without the payload: with neither payload nor friction
  // M^ qdd + N^ - u is zero up to the rounding of solving M qdd = u - N and multiplying back:
  // about cond(M) eps |u|, with cond(M) ~ 40 (diagonal 0.18-6.8 kg m^2 with the drives), i.e.
  // ~1e-12 N.m at |u| = 50 N.m; the bound leaves a factor 100.
  JointFriction no_friction;
  no_friction.enabled = false;
  PumaPlant plant(Payload{0.0, 0.1}, no_friction, 10);
  LumpedDisturbance lumped;
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  for (int k = 0; k < 50; ++k) {
    Vec6 q, qd, u;
    for (int i = 0; i < 6; ++i) {
      q(i) = 1.5 * unit(rng);
      qd(i) = 2.0 * unit(rng);
      u(i) = 50.0 * unit(rng);
    }
    const Vec6 tau_d = lumped(plant, q, qd, u);
    EXPECT_LT(tau_d.cwiseAbs().maxCoeff(), 1e-10 * (1.0 + u.cwiseAbs().maxCoeff()))
        << "sample " << k;
  }
  // With the payload, at rest and under zero torque, tau_d is the payload's weight seen at the
  // joints: non-zero on the joints that lift it (2 and 3 at q = 0).
  PumaPlant loaded(Payload{}, no_friction, 10);
  const Vec6 tau_d = lumped(loaded, Vec6::Zero(), Vec6::Zero(), Vec6::Zero());
  EXPECT_GT(std::fabs(tau_d(1)), 1.0);
  EXPECT_GT(std::fabs(tau_d(2)), 1.0);
}

// ---------------------------------------------------------------------------------------------
// Command line.

Result<CliOptions> parse(std::vector<const char*> args) {
  args.insert(args.begin(), "nldo_puma_study");
  return parse_cli(static_cast<int>(args.size()), args.data());
}

TEST(PumaStudyCli, DefaultsAreTheStudysDesign) {
  const Result<CliOptions> p = parse({});
  ASSERT_TRUE(p.ok()) << p.error().message;
  const CliOptions& o = p.value();
  EXPECT_EQ(o.cases.size(), 3u);
  ASSERT_EQ(o.scalars.size(), 3u);
  EXPECT_EQ(o.scalars[0], ScalarKind::kDouble);
  EXPECT_EQ(o.study.y, kDesignedY);
  EXPECT_EQ(o.out_dir, "out/puma");
  EXPECT_TRUE(o.plots);
  EXPECT_TRUE(o.progress);
}

TEST(PumaStudyCli, GoodOptionsParse) {
  const Result<CliOptions> p =
      parse({"--case",      "linear-dob",    "--scalar=q20", "--duration", "2",
             "--manoeuvre", "1.5",           "--y",          "20",         "--payload-mass",
             "0",           "--no-friction", "--out",        "/tmp/x",     "--no-plots",
             "--quiet",     "--period-us",   "500",          "--substeps", "20"});
  ASSERT_TRUE(p.ok()) << p.error().message;
  const CliOptions& o = p.value();
  ASSERT_EQ(o.cases.size(), 1u);
  EXPECT_EQ(o.cases[0], PumaCase::kLinearDob);
  ASSERT_EQ(o.scalars.size(), 2u);  // double is always the reference
  EXPECT_EQ(o.scalars[0], ScalarKind::kDouble);
  EXPECT_EQ(o.scalars[1], ScalarKind::kFixed);
  EXPECT_EQ(o.study.duration_s, 2.0);
  EXPECT_EQ(o.study.manoeuvre_s, 1.5);
  EXPECT_EQ(o.study.y, 20.0);
  EXPECT_EQ(o.study.payload.mass_kg, 0.0);
  EXPECT_FALSE(o.study.friction);
  EXPECT_EQ(o.out_dir, "/tmp/x");
  EXPECT_FALSE(o.plots);
  EXPECT_FALSE(o.progress);
  EXPECT_DOUBLE_EQ(o.study.period_s, 5e-4);
  EXPECT_EQ(o.study.substeps, 20);
  EXPECT_TRUE(parse({"--help"}).value().help);
}

TEST(PumaStudyCli, BadOptionsAreRejectedWithAMessage) {
  const std::vector<std::pair<std::vector<const char*>, const char*>> bad = {
      {{"--case", "katsura"}, "--case"},
      {{"--scalar", "q16"}, "--scalar"},
      {{"--y", "0"}, "--y"},
      {{"--manoeuvre", "-1"}, "--manoeuvre"},
      {{"--payload-mass", "30"}, "--payload-mass"},
      {{"--no-friction=1"}, "--no-friction"},
      {{"--duration"}, "--duration"},
      {{"--bogus"}, "--bogus"},
  };
  for (const auto& [args, name] : bad) {
    const Result<CliOptions> p = parse(args);
    ASSERT_FALSE(p.ok()) << name;
    EXPECT_NE(p.error().message.find(name), std::string::npos) << p.error().message;
  }
}

}  // namespace
}  // namespace nldo::sim::puma
