// PHANToM parameter identification of Appendix B (host_sim/include/nldo_sim/ident): the
// regressor against the model, RLS against batch least squares, the log checks, the CLI, and
// recovery of the Table 5 parameters from simulated logs with noise and encoder quantisation.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include <sys/wait.h>

#include "nldo_sim/ident/cli.hpp"
#include "nldo_sim/ident/least_squares.hpp"

namespace nldo::sim::ident {
namespace {

using V2 = Eigen::Vector2d;
using Alpha = Eigen::Matrix<double, 8, 1>;

Alpha alpha_of(const model::PhantomParams& p) {
  Alpha a;
  for (int i = 0; i < 8; ++i) a(i) = p.alpha[i];
  return a;
}

std::string temp_path(const std::string& name) {
  const char* dir = std::getenv("TMPDIR");
  return std::string(dir ? dir : "/tmp") + "/nldo_ident_" + name;
}

// ---------------------------------------------------------------------------------------------
// (B.2) against model/phantom.hpp: Y alpha = M qdd + V at random states, to rounding. Both
// sides are sums of <= 8 products of numbers <= 30 in size (qd <= 3, qdd <= 30) with
// |alpha| <= 0.16: rounding <= ~16 eps * 30 = 1e-13 in absolute terms; 1e-13 is asserted.
TEST(IdentRegressor, MatchesModelAtRandomStates) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> uq(-3.1, 3.1), uv(-3.0, 3.0), ua(-30.0, 30.0);
  for (const model::PhantomParams& p : {model::phantom_table5_central(), model::phantom_table5_uncertainty()}) {
    const model::Phantom<double> m(p);
    model::Phantom<double>::Data d{};
    model::DynamicsTerms<double, 2> t{};
    double worst = 0.0;
    for (int k = 0; k < 500; ++k) {
      const V2 q(uq(rng), uq(rng)), qd(uv(rng), uv(rng)), qdd(ua(rng), ua(rng));
      model::compute_terms(m, d, q, qd, t);
      const V2 lhs = full_regressor(JointSample{q(0), q(1), qd(0), qd(1)}, qdd(0), qdd(1)) * alpha_of(p);
      const V2 rhs = t.mass * qdd + t.nonlinear;
      worst = std::max(worst, (lhs - rhs).cwiseAbs().maxCoeff());
    }
    EXPECT_LE(worst, 1e-13);
  }
}

// Y = dH/dt + G: along q(t) = (sin 1.3t, 0.7 + sin 0.9t) the central difference of H with step
// h = 1e-4 s has truncation error h^2/6 |H'''| <= 1e-8 * 3 (|H'''| <= ~20 here) and rounding
// eps |H| / h ~ 1e-12: 1e-7 is asserted.
TEST(IdentRegressor, MomentumSplitIsTheTimeDerivative) {
  auto state = [](double t) {
    return JointSample{std::sin(1.3 * t), 0.7 + std::sin(0.9 * t), 1.3 * std::cos(1.3 * t), 0.9 * std::cos(0.9 * t)};
  };
  const double h = 1e-4;
  double worst = 0.0;
  for (double t = 0.0; t < 10.0; t += 0.37) {
    const JointSample s = state(t);
    const Regressor<8> dh = (momentum_regressor<8>(state(t + h)) - momentum_regressor<8>(state(t - h))) / (2.0 * h);
    const Regressor<8> y = full_regressor(s, -1.69 * std::sin(1.3 * t), -0.81 * std::sin(0.9 * t));
    worst = std::max(worst, (dh + static_regressor<8>(s) - y).cwiseAbs().maxCoeff());
  }
  EXPECT_LE(worst, 1e-7);
}

// ---------------------------------------------------------------------------------------------
// RLS with lambda = 1 is the batch solution with the same prior. Synthetic rows (normal
// entries, well conditioned: equilibrated condition ~ 2), 4000 samples: the two differ only by
// rounding, ~ n eps cond ~ 1e-12 relative; 1e-9 is asserted.
TEST(IdentLeastSquares, RlsEqualsBatchWithTheSamePrior) {
  std::mt19937_64 rng(3);
  std::normal_distribution<double> n01(0.0, 1.0);
  Alpha theta_true;
  for (int i = 0; i < 8; ++i) theta_true(i) = 0.1 * (i + 1) * (i % 2 ? -1.0 : 1.0);
  RecursiveLeastSquares<8>::Config c;
  c.initial_covariance = 10.0;  // a prior that matters, so the comparison includes it
  RecursiveLeastSquares<8> rls(c);
  BatchLeastSquares<8> batch;
  for (int k = 0; k < 4000; ++k) {
    Regressor<8> phi;
    for (int r = 0; r < 2; ++r)
      for (int i = 0; i < 8; ++i) phi(r, i) = n01(rng);
    const V2 y = phi * theta_true + 0.05 * V2(n01(rng), n01(rng));
    ASSERT_TRUE(rls.update(phi, y));
    batch.add(phi, y);
  }
  batch.add_prior(c.initial_covariance, c.initial_theta);
  const auto sol = batch.solve();
  ASSERT_TRUE(sol.ok);
  EXPECT_LT(sol.condition, 3.0);
  EXPECT_LE((rls.theta() - sol.theta).norm() / sol.theta.norm(), 1e-9);
  // P = (A^T A + P0^-1)^-1: same argument.
  EXPECT_LE((rls.covariance() - sol.inverse_normal).norm() / sol.inverse_normal.norm(), 1e-9);
  // and the estimate itself: noise 0.05 over 8000 rows gives std ~ 0.05 / sqrt(8000) = 6e-4.
  EXPECT_LE((rls.theta() - theta_true).cwiseAbs().maxCoeff(), 5.0 * 6e-4);
  EXPECT_EQ(rls.counters().rows, 8000u);
}

// A forgetting factor follows a parameter change; lambda = 1 averages it. After the switch at
// k = 2000 the lambda = 0.99 estimate has a memory of 1/(1 - 0.99) = 100 samples: 1000
// samples later the old value weighs 0.99^1000 = 4e-5.
TEST(IdentLeastSquares, ForgettingFollowsAChangeAndCapsTheCovariance) {
  std::mt19937_64 rng(5);
  std::normal_distribution<double> n01(0.0, 1.0);
  RecursiveLeastSquares<8>::Config c;
  c.lambda = 0.99;
  RecursiveLeastSquares<8> forget(c), keep{};
  Alpha a = Alpha::Constant(1.0), b = Alpha::Constant(-1.0);
  for (int k = 0; k < 3000; ++k) {
    Regressor<8> phi;
    for (int r = 0; r < 2; ++r)
      for (int i = 0; i < 8; ++i) phi(r, i) = n01(rng);
    const V2 y = phi * (k < 2000 ? a : b);
    forget.update(phi, y);
    keep.update(phi, y);
  }
  // Noise-free rows: the error is the old data's relative weight 4e-5 times |a - b| = 2, times
  // an O(1) factor: 1e-3 asserted.
  EXPECT_LE((forget.theta() - b).cwiseAbs().maxCoeff(), 1e-3);
  EXPECT_GT((keep.theta() - b).cwiseAbs().minCoeff(), 0.3);  // the mixture: not the new value
  // No excitation: P / lambda would grow as 0.99^-k without the cap (x 1e13 in 3000 steps,
  // from trace P ~ 0.04 to far above the cap 8 p0 = 8e4).
  const double cap = 8.0 * c.initial_covariance;
  for (int k = 0; k < 3000; ++k) forget.update(Regressor<8>::Zero(), V2::Zero());
  EXPECT_LE(forget.covariance().trace(), cap);
  EXPECT_GT(forget.counters().forgetting_skipped, 0u);
}

TEST(IdentLeastSquares, RejectsNonFiniteRowsAndKeepsTheState) {
  RecursiveLeastSquares<8> rls;
  Regressor<8> phi = Regressor<8>::Ones();
  ASSERT_TRUE(rls.update(phi, V2(1.0, 1.0)));
  const Alpha before = rls.theta();
  phi(1, 3) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(rls.update(phi, V2(1.0, 1.0)));
  EXPECT_EQ(rls.counters().rejected_rows, 1u);
  EXPECT_EQ(rls.counters().rows, 3u);  // 2 + the finite first row of the second sample
  EXPECT_TRUE(rls.theta().allFinite());
  EXPECT_TRUE(rls.covariance().allFinite());
  EXPECT_FALSE(rls.update(Regressor<8>::Ones(), V2(std::numeric_limits<double>::infinity(), 0.0)));
  EXPECT_EQ(rls.counters().rejected_rows, 2u);
  (void)before;
}

// ---------------------------------------------------------------------------------------------
// The excitation: Appendix B frequencies, inside the robot file's limits with margin.
TEST(IdentExcitation, DefaultDesignIsInsideTheLimits) {
  const JointLimits lim{};
  const Excitation e = default_excitation(lim);
  EXPECT_TRUE(e.validate(lim).ok());
  for (int j = 0; j < 2; ++j) {
    EXPECT_NEAR(e.velocity_bound(j), 0.9 * lim.velocity_max[j], 1e-12);
    double qmin = 1e9, qmax = -1e9, vmax = 0;
    for (double t = 0.0; t < 200.0; t += 1e-3) {
      const Excitation::State s = e.at(t);
      qmin = std::min(qmin, s.q[j]);
      qmax = std::max(qmax, s.q[j]);
      vmax = std::max(vmax, std::fabs(s.qd[j]));
    }
    EXPECT_LE(vmax, e.velocity_bound(j) + 1e-12);
    EXPECT_GE(qmin, lim.position_min[j]);
    EXPECT_LE(qmax, lim.position_max[j]);
  }
  Excitation bad = e;
  bad.frequency_hz[1][3] = 1.5;
  const Status too_fast = bad.validate(lim);
  ASSERT_FALSE(too_fast.ok());
  EXPECT_NE(too_fast.error().message.find("joint 3"), std::string::npos) << too_fast.error().message;
  bad = e;
  bad.amplitude[0][0] *= 2.0;  // velocity bound 1.44 rad/s
  const Status too_large = bad.validate(lim);
  ASSERT_FALSE(too_large.ok());
  EXPECT_NE(too_large.error().message.find("joint 1"), std::string::npos) << too_large.error().message;
}

// ---------------------------------------------------------------------------------------------
// Log files.
TEST(IdentLog, RoundTripsBitExactly) {
  Log log;
  for (int k = 0; k < 50; ++k) log.rows.push_back(LogRow{k * 1e-3, std::sin(0.1 * k) / 3.0, 0.7 + 1e-17 * k, -1.0 / (k + 3.0), 1e-300 * k});
  const std::string p = temp_path("roundtrip.csv");
  ASSERT_TRUE(write_log(p, log).ok());
  const Result<Log> r = read_log(p);
  ASSERT_TRUE(r.ok()) << r.error().message;
  ASSERT_EQ(r.value().rows.size(), log.rows.size());
  for (std::size_t k = 0; k < log.rows.size(); ++k) {
    EXPECT_EQ(r.value().rows[k].t_s, log.rows[k].t_s);
    EXPECT_EQ(r.value().rows[k].q1_rad, log.rows[k].q1_rad);
    EXPECT_EQ(r.value().rows[k].q3_rad, log.rows[k].q3_rad);
    EXPECT_EQ(r.value().rows[k].tau1_nm, log.rows[k].tau1_nm);
    EXPECT_EQ(r.value().rows[k].tau3_nm, log.rows[k].tau3_nm);
  }
  std::remove(p.c_str());
}

// A file that cannot be written is an error naming the path, for the log and the robot file.
TEST(IdentLog, UnwritablePathIsAnErrorNamingIt) {
  const std::string p = temp_path("no_such_dir/log.csv");
  const Status log_written = write_log(p, Log{});
  ASSERT_FALSE(log_written.ok());
  EXPECT_NE(log_written.error().message.find(p), std::string::npos) << log_written.error().message;
  const Status robot_written = write_robot_json(p, IdentResult{}, IdentifyOptions{});
  ASSERT_FALSE(robot_written.ok());
  EXPECT_NE(robot_written.error().message.find(p), std::string::npos) << robot_written.error().message;
}

Result<CliOptions> parse(std::vector<const char*> args) {
  args.insert(args.begin(), "nldo_identify");
  return parse_cli(static_cast<int>(args.size()), args.data());
}

// The parsers return their errors (no exception) and name the option or the field.
TEST(IdentCli, ErrorsAreReturnedAndNameTheOption) {
  const Result<CliOptions> good = parse({"--log", "a.csv", "--out", "r.json", "--lambda", "0.999"});
  ASSERT_TRUE(good.ok()) << good.error().message;
  EXPECT_EQ(good.value().identify.lambda, 0.999);
  const Result<CliOptions> lambda = parse({"--log", "a.csv", "--out", "r.json", "--lambda", "2"});
  ASSERT_FALSE(lambda.ok());
  EXPECT_NE(lambda.error().message.find("--lambda must be in (0, 1]"), std::string::npos) << lambda.error().message;
  const Result<CliOptions> unknown = parse({"--bogus"});
  ASSERT_FALSE(unknown.ok());
  EXPECT_NE(unknown.error().message.find("'--bogus'"), std::string::npos) << unknown.error().message;
  EXPECT_FALSE(parse({"--log", "a.csv"}).ok());  // --log needs --out
  // --help before a bad option: the options, with help set (the usage is printed, exit 0).
  const Result<CliOptions> help = parse({"--help", "--bogus"});
  ASSERT_TRUE(help.ok());
  EXPECT_TRUE(help.value().help);
}

TEST(IdentSimulation, BadOptionsAreReturnedAsAnError) {
  SimulationOptions o;
  o.duration_s = 0.0;
  const Result<Simulation> s = simulate_log(o);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.error().message.find("duration must be in (0, 3600] s"), std::string::npos) << s.error().message;
}

TEST(IdentLog, NamesTheProblem) {
  const Result<Log> ok = parse_log("# comment\ntau3,q3,extra,t,q1,tau1\n1,2,x,0,3,4\n", "f");
  ASSERT_TRUE(ok.ok()) << ok.error().message;
  EXPECT_EQ(ok.value().rows[0].tau3_nm, 1.0);
  EXPECT_EQ(ok.value().rows[0].q1_rad, 3.0);
  const Result<Log> missing = parse_log("t_s,q1_rad,q3_rad,tau1_nm\n0,0,0,0\n", "f");
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.error().message.find("missing column 'tau3_nm'"), std::string::npos)
      << missing.error().message;
  const Result<Log> nonfinite =
      parse_log("t_s,q1_rad,q3_rad,tau1_nm,tau3_nm\n0,0,0,0,0\n0.001,nan,0,0,0\n", "f");
  ASSERT_FALSE(nonfinite.ok());
  EXPECT_NE(nonfinite.error().message.find("f:3: column q1_rad: non-finite"), std::string::npos)
      << nonfinite.error().message;
  const Result<Log> garbage = parse_log("t_s,q1_rad,q3_rad,tau1_nm,tau3_nm\n0,0,0,0,1x\n", "f");
  ASSERT_FALSE(garbage.ok());
  EXPECT_NE(garbage.error().message.find("not a number"), std::string::npos)
      << garbage.error().message;
  const Result<Log> fields = parse_log("t_s,q1_rad,q3_rad,tau1_nm,tau3_nm\n0,0,0,0\n", "f");
  ASSERT_FALSE(fields.ok());
  EXPECT_NE(fields.error().message.find("expected 5 fields"), std::string::npos)
      << fields.error().message;
  EXPECT_FALSE(parse_log("", "f").ok());
  const Result<Log> absent = read_log(temp_path("does_not_exist.csv"));
  ASSERT_FALSE(absent.ok());
  EXPECT_NE(absent.error().message.find("does_not_exist.csv: cannot open"), std::string::npos)
      << absent.error().message;
}

// Rows with a smooth, exciting motion but arbitrary torques (only the checks run).
Log synthetic_log(double duration_s, double period_s, bool move_q3) {
  Log log;
  const long n = std::lround(duration_s / period_s);
  for (long k = 0; k < n; ++k) {
    const double t = static_cast<double>(k) * period_s;
    log.rows.push_back(LogRow{t, 0.4 * std::sin(2.0 * kPi * 0.3 * t), move_q3 ? 0.6 + 0.4 * std::sin(2.0 * kPi * 0.45 * t) : 0.6,
                              0.01 * std::sin(2.0 * kPi * 0.7 * t), 0.1});
  }
  return log;
}

TEST(IdentChecks, RefusesShortNonUniformAndIllConditionedLogs) {
  const IdentifyOptions o{};
  const Result<IdentResult, IdentFailure> short_log =
      identify(synthetic_log(10.5, 1e-3, true), o);  // 9.5 s after skipping
  ASSERT_FALSE(short_log.ok());
  EXPECT_EQ(short_log.error().code, IdentError::kTooShort);
  EXPECT_NE(short_log.error().message.find("at least 10.000 s"), std::string::npos)
      << short_log.error().message;

  Log jitter = synthetic_log(12.0, 1e-3, true);
  jitter.rows[5000].t_s += 2e-6;  // 0.2 % of T
  const Result<IdentResult, IdentFailure> j = identify(jitter, o);
  ASSERT_FALSE(j.ok());
  EXPECT_EQ(j.error().code, IdentError::kNonUniformTime);
  EXPECT_NE(j.error().message.find("t = 4.999"), std::string::npos) << j.error().message;

  // q3 fixed: s3 and c3 columns are constant (proportional), a2..a5 are not separable: refused
  // with the condition number in the message.
  const Result<IdentResult, IdentFailure> still = identify(synthetic_log(12.0, 1e-3, false), o);
  ASSERT_FALSE(still.ok());
  EXPECT_EQ(still.error().code, IdentError::kIllConditioned);
  EXPECT_GT(still.error().condition, o.max_condition);
  EXPECT_NE(still.error().message.find("condition number"), std::string::npos)
      << still.error().message;

  IdentifyOptions bad = o;
  bad.lambda = 1.5;
  EXPECT_EQ(identify(synthetic_log(12.0, 1e-3, true), bad).error().code, IdentError::kBadOptions);
}

// ---------------------------------------------------------------------------------------------
// Recovery from simulated logs (the Table 5 central values in the plant).
Simulation simulate(double duration_s, double noise_rad, double counts, bool friction) {
  SimulationOptions s;
  s.duration_s = duration_s;
  s.noise_rad = noise_rad;
  s.counts_per_rev = counts;
  s.friction = friction;
  // Without friction the dynamics are smooth and the torque is held: RK4 at 0.5 ms has a local
  // error ~ h^5 |q^(5)| ~ 1e-16 rad. With stick-slip, 10 substeps as in the section 6 study.
  s.substeps = friction ? 10 : 2;
  return simulate_log(s).value();
}

Result<IdentResult, IdentFailure> identify_with(const Log& log, double smoothing_hz,
                                                bool friction_columns) {
  IdentifyOptions io;
  io.smoothing_cutoff_hz = smoothing_hz;
  io.friction_columns = friction_columns;
  return identify(log, io);
}

void print(const char* what, const IdentResult& r) {
  const model::PhantomParams c = model::phantom_table5_central();
  std::printf("%s: condition %.4g, residual RMS %.3g / %.3g N.m, kappa %.3g / %.3g, %ld samples, RLS-batch(prior) %.2e\n",
              what, r.condition, r.residual_rms[0], r.residual_rms[1], r.kappa[0], r.kappa[1], r.rows_used,
              r.max_rls_vs_batch_prior);
  for (int i = 0; i < 8; ++i)
    std::printf("  alpha%d true % .5e  RLS % .6e  err %+.3e (%+.3f %%)  halfwidth %.3e (%.2f %%)  batch % .6e\n", i + 1,
                c.alpha[i], r.alpha[i], r.alpha[i] - c.alpha[i], 100.0 * (r.alpha[i] - c.alpha[i]) / std::fabs(c.alpha[i]),
                r.alpha_halfwidth[i], 100.0 * r.alpha_halfwidth[i] / std::fabs(c.alpha[i]), r.alpha_batch[i]);
  if (r.has_friction)
    std::printf("  friction viscous1 %.4e Coulomb1 %.4e viscous3 %.4e Coulomb3 %.4e (halfwidths %.2e %.2e %.2e %.2e)\n",
                r.friction[0], r.friction[1], r.friction[2], r.friction[3], r.friction_halfwidth[0],
                r.friction_halfwidth[1], r.friction_halfwidth[2], r.friction_halfwidth[3]);
}

[[maybe_unused]] double worst_error_over_halfwidth(const IdentResult& r) {
  const model::PhantomParams c = model::phantom_table5_central();
  double w = 0.0;
  for (int i = 0; i < 8; ++i) w = std::max(w, std::fabs(r.alpha[i] - c.alpha[i]) / r.alpha_halfwidth[i]);
  return w;
}

// Noise-free, no quantisation: what is left is the method's own error. With the smoothing at
// fc = 20 Hz the smoother is transparent in the excitation band (1 - |S|^2 <= 2.5e-5 at 1.4 Hz)
// and the only approximation is the trapezoid O(T^2 G'') ~ (2 pi 3 Hz x 1 ms)^2 / 12 = 3e-5:
// the filter L in discrete time adds nothing (filters.hpp). Asserted: 1e-3 relative (0.1 %),
// with the condition number (~1e3) as the amplification of a 1e-6 equation error.
// At the default fc = 4 Hz the products in the regressor lose their content near fc on the
// angle side only (filters.hpp): that error scales as (f/fc)^4 (measured 1.6 % on alpha5 at
// 4 Hz, 0.006 % at 20 Hz); asserted: 3 % on alpha1..alpha5, 0.1 % on alpha6..alpha8 (linear
// or gravity terms, where S acts identically on both sides).
TEST(IdentRecovery, NoiseFreeLogIsExactToTheMethodsError) {
  const Simulation sim = simulate(30.0, 0.0, 0.0, false);
  EXPECT_EQ(sim.torque_clipped, 0u);
  const model::PhantomParams c = model::phantom_table5_central();
  const Result<IdentResult, IdentFailure> wide_result = identify_with(sim.log, 20.0, false);
  ASSERT_TRUE(wide_result.ok()) << wide_result.error().message;
  const IdentResult& wide = wide_result.value();
  print("noise-free, fc = 20 Hz", wide);
  for (int i = 0; i < 8; ++i) EXPECT_LE(std::fabs(wide.alpha[i] - c.alpha[i]), 1e-3 * std::fabs(c.alpha[i])) << "alpha" << i + 1;
  const Result<IdentResult, IdentFailure> dflt_result =
      identify_with(sim.log, IdentifyOptions{}.smoothing_cutoff_hz, false);
  ASSERT_TRUE(dflt_result.ok()) << dflt_result.error().message;
  const IdentResult& dflt = dflt_result.value();
  print("noise-free, default fc", dflt);
  for (int i = 0; i < 8; ++i)
    EXPECT_LE(std::fabs(dflt.alpha[i] - c.alpha[i]), (i < 5 ? 3e-2 : 1e-3) * std::fabs(c.alpha[i])) << "alpha" << i + 1;
  // RLS equals the batch solution with its prior to rounding on these real rows too: the
  // equilibrated condition ~5e2 times the unequilibrated column scales (~1e2) times eps and
  // the accumulation over 3e4 updates (sqrt: ~2e2) ~ 1e-9; 1e-6 asserted.
  EXPECT_LE(wide.max_rls_vs_batch_prior, 1e-6);
  EXPECT_LE(dflt.max_rls_vs_batch_prior, 1e-6);
}

// The required case: 60 s at 1 kHz, Gaussian noise 1e-4 rad on the angles, then the Omni's
// 15000 count/rev encoder quantisation (rms 1.2e-4 rad). Tolerance per parameter: the
// estimator's own 3-sigma halfwidth (HAC sandwich, identify.hpp): for 8 Gaussian errors the
// chance that one leaves its 3-sigma band is 2 %, and the seed is fixed (deterministic).
// alpha1..alpha5 are individually ill-determined (phi(q3) is nearly collinear over the +-0.6 rad
// arc the velocity limit allows at >= 0.2 Hz) but their combination M11(q3), which is what the
// observer design uses, is not: asserted within its own 3-sigma band (phi^T Cov phi) and that
// band below 2 % of M11 over the swept arc. The halfwidths are honest, not inflated: some
// parameter error exceeds a tenth of its halfwidth.
TEST(IdentRecovery, NoisyQuantisedLogRecoversTable5WithinStatedHalfwidths) {
  const Simulation sim = simulate(60.0, 1e-4, 15000.0, false);
  EXPECT_EQ(sim.torque_clipped, 0u);
  const JointLimits lim{};
  for (int j = 0; j < 2; ++j) {
    EXPECT_LE(sim.max_abs_qd[j], lim.velocity_max[j]);
    EXPECT_GE(sim.q_min[j], lim.position_min[j]);
    EXPECT_LE(sim.q_max[j], lim.position_max[j]);
  }
  const Result<IdentResult, IdentFailure> r_result =
      identify_with(sim.log, IdentifyOptions{}.smoothing_cutoff_hz, false);
  ASSERT_TRUE(r_result.ok()) << r_result.error().message;
  const IdentResult& r = r_result.value();
  print("noise 1e-4 rad + 15000 counts/rev, 60 s", r);
  const model::PhantomParams c = model::phantom_table5_central(), u = model::phantom_table5_uncertainty();
  for (int i = 0; i < 8; ++i) EXPECT_LE(std::fabs(r.alpha[i] - c.alpha[i]), r.alpha_halfwidth[i]) << "alpha" << i + 1;
  // alpha6..alpha8 (and the gravity pair) are well determined: far inside Table 5's ranges.
  for (int i = 5; i < 8; ++i) EXPECT_LE(r.alpha_halfwidth[i], u.alpha[i] / 3.0) << "alpha" << i + 1;
  double worst_m11 = 0.0;
  for (double q3 = sim.q_min[1]; q3 <= sim.q_max[1]; q3 += 0.01) {
    const double phi[5] = {1.0, std::cos(2 * q3), std::sin(2 * q3), std::sin(q3), std::cos(q3)};
    double m_true = 0, m_id = 0, var = 0;
    for (int i = 0; i < 5; ++i) {
      m_true += c.alpha[i] * phi[i];
      m_id += r.alpha[i] * phi[i];
      for (int j = 0; j < 5; ++j) var += phi[i] * r.alpha_covariance[i][j] * phi[j];
    }
    const double band = r.alpha_halfwidth[0] / r.alpha_std[0] * std::sqrt(var);  // confidence x sigma
    EXPECT_LE(std::fabs(m_id - m_true), band) << "q3 = " << q3;
    EXPECT_LE(band, 0.02 * m_true) << "q3 = " << q3;
    worst_m11 = std::max(worst_m11, std::fabs(m_id - m_true) / m_true);
  }
  std::printf("  M11 over q3 in [%.3f, %.3f]: worst relative error %.3e\n", sim.q_min[1], sim.q_max[1], worst_m11);
  EXPECT_GE(worst_error_over_halfwidth(r), 0.1);
  // RLS's prior (P0 = 1e4 I around 0) pulls by (A^T A)^-1 alpha / P0: negligible against the
  // noise; asserted below 1 % of each halfwidth.
  EXPECT_LE(r.max_rls_batch_difference, 1e-2);
}

// Unmodelled friction biases the estimate (the regressor (B.2) has no friction). With the
// section 6 study's Omni friction in the plant (30 s; Coulomb 2e-3 N.m against joint-1
// inertial torques of ~1e-2 N.m): the unexplained friction shows in the residual (above half
// the Coulomb level, against 2e-5 N.m without friction) and alpha6 is off by more than 10 %;
// the HAC halfwidth treats the misfit as coloured noise and widens past Table 5's range, so the
// written file says the result is unusable rather than claiming a false precision. The four
// friction columns (viscous + Coulomb per joint) cut the residual at least 5-fold and the
// errors of alpha6..alpha8 at least 3-fold (stick-slip at the reversals is still not in the
// model, hence not more), and recover the Coulomb level 2e-3 N.m to 25 % (the stick-slip law
// rises to 2.5e-3 in its Stribeck region at every reversal).
TEST(IdentRecovery, UnmodelledFrictionBiasesAndFrictionColumnsReduceIt) {
  const Simulation sim = simulate(30.0, 1e-4, 15000.0, true);
  const Result<IdentResult, IdentFailure> biased_result =
      identify_with(sim.log, IdentifyOptions{}.smoothing_cutoff_hz, false);
  ASSERT_TRUE(biased_result.ok()) << biased_result.error().message;
  const IdentResult& biased = biased_result.value();
  print("friction in the plant, 8 parameters", biased);
  const Result<IdentResult, IdentFailure> fixed_result =
      identify_with(sim.log, IdentifyOptions{}.smoothing_cutoff_hz, true);
  ASSERT_TRUE(fixed_result.ok()) << fixed_result.error().message;
  const IdentResult& fixed = fixed_result.value();
  print("friction in the plant, 12 parameters", fixed);
  const model::PhantomParams c = model::phantom_table5_central(), u = model::phantom_table5_uncertainty();
  for (int j = 0; j < 2; ++j) {
    EXPECT_GT(biased.residual_rms[j], 1e-3) << "joint " << j;
    EXPECT_LE(fixed.residual_rms[j], biased.residual_rms[j] / 5.0) << "joint " << j;
  }
  EXPECT_GT(std::fabs(biased.alpha[5] - c.alpha[5]), 0.1 * c.alpha[5]);
  EXPECT_GT(biased.alpha_halfwidth[5], u.alpha[5]);
  for (int i = 5; i < 8; ++i)
    EXPECT_LE(std::fabs(fixed.alpha[i] - c.alpha[i]), std::fabs(biased.alpha[i] - c.alpha[i]) / 3.0) << "alpha" << i + 1;
  EXPECT_NEAR(fixed.friction[1], 2e-3, 0.5e-3);
  EXPECT_NEAR(fixed.friction[3], 2e-3, 0.5e-3);
}

// ---------------------------------------------------------------------------------------------
// The CLI, run as a program.
#ifdef NLDO_IDENTIFY_EXE
int run_exe(const std::string& args) {
  const std::string cmd = std::string(NLDO_IDENTIFY_EXE) + " " + args + " > /dev/null 2>&1";
  const int st = std::system(cmd.c_str());
  return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}

TEST(IdentCli, ExitCodes) {
  EXPECT_EQ(run_exe("--help"), kExitOk);
  EXPECT_EQ(run_exe("--bogus"), kExitBadOption);
  EXPECT_EQ(run_exe("--lambda 2 --log x.csv --out y.json"), kExitBadOption);
  EXPECT_EQ(run_exe("--log " + temp_path("missing.csv") + " --out " + temp_path("o.json")), kExitBadLog);
  const std::string still = temp_path("still.csv");
  ASSERT_TRUE(write_log(still, synthetic_log(12.0, 1e-3, false)).ok());
  EXPECT_EQ(run_exe("--log " + still + " --out " + temp_path("o.json")), kExitIllConditioned);
  std::remove(still.c_str());
  const std::string bad = temp_path("bad.csv");
  {
    std::ofstream f(bad);
    f << "t_s,q1_rad,q3_rad,tau1_nm\n0,0,0,0\n";
  }
  EXPECT_EQ(run_exe("--log " + bad + " --out " + temp_path("o.json")), kExitBadLog);
  std::remove(bad.c_str());
}

// Simulate, then identify the written file: the JSON exists and names the model.
TEST(IdentCli, SimulateThenIdentifyTheFile) {
  const std::string log = temp_path("sim.csv"), out = temp_path("robot.json");
  ASSERT_EQ(run_exe("--simulate " + log + " --duration 15 --substeps 2 --quiet"), kExitOk);
  ASSERT_EQ(run_exe("--log " + log + " --out " + out + " --quiet"), kExitOk);
  std::ifstream f(out);
  const std::string text((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("\"model\": \"phantom\""), std::string::npos);
  EXPECT_NE(text.find("\"alpha_halfwidth\": ["), std::string::npos);
  std::remove(log.c_str());
  std::remove(out.c_str());
}
#endif

}  // namespace
}  // namespace nldo::sim::ident
