// The PHANToM Omni of section 6: the model (69)-(75) against the regressor (B.2), its
// Coriolis factorisation and energy, and the simulated study (Tables 6-7 rankings, the
// sampled-data limit, determinism, float / fixed-point agreement, the CLI).
#include "nldo_sim/phantom_study.hpp"

#include "nldo/nldo.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <string>
#include <vector>

namespace nldo::sim::phantom {
namespace {

using V2 = Vec<double, 2>;
using M2 = SquareMat<double, 2>;
const model::PhantomParams kCentral = model::phantom_table5_central();

model::DynamicsTerms<double, 2> terms(const model::Phantom<double>& m, const V2& q, const V2& qd) {
  model::Phantom<double>::Data d{};
  model::DynamicsTerms<double, 2> t{};
  model::compute_terms(m, d, q, qd, t);
  return t;
}

double m11(const model::Phantom<double>& m, double q3) { return terms(m, V2(0.0, q3), V2::Zero()).mass(0, 0); }

// (B.2): Y(qdd, qd, q) in R^{2x8}.
Eigen::Matrix<double, 2, 8> regressor(const V2& q, const V2& qd, const V2& qdd) {
  const double s3 = std::sin(q(1)), c3 = std::cos(q(1)), s23 = std::sin(2 * q(1)), c23 = std::cos(2 * q(1));
  const double a1 = qdd(0), w1 = qd(0), w3 = qd(1);
  Eigen::Matrix<double, 2, 8> y;
  y << a1, a1 * c23 - 2 * w1 * w3 * s23, a1 * s23 + 2 * w1 * w3 * c23, a1 * s3 + w1 * w3 * c3,
      a1 * c3 - w1 * w3 * s3, 0, 0, 0,  //
      0, 2 * w1 * w1 * c3 * s3, -w1 * w1 * c23, -0.5 * w1 * w1 * c3, 0.5 * w1 * w1 * s3, qdd(1), s3, c3;
  return y;
}

Eigen::Matrix<double, 8, 1> alpha(const model::PhantomParams& p) {
  Eigen::Matrix<double, 8, 1> a;
  for (int i = 0; i < 8; ++i) a(i) = p.alpha[i];
  return a;
}

// M11 with (69) as printed (alpha4 c3 + alpha5 s3): only for the negative controls.
double m11_as_printed(double q3) {
  const double* a = kCentral.alpha;
  return a[0] + a[1] * std::cos(2 * q3) + a[2] * std::sin(2 * q3) + a[3] * std::cos(q3) + a[4] * std::sin(q3);
}

TEST(PhantomModel, MassPositiveDefiniteExceptInTheExcludedBand) {
  // M = diag(M11, alpha6): SPD iff M11 > 0 (alpha6 = 1.92e-3 > 0). The zero crossings of M11
  // with the central values are at -3.0320 and -2.1213 rad (computed on a 2e5-point grid):
  // bracket each within 0.01 rad, and require M11 > 0 on the rest of [-pi, pi] (grid 1e-4 rad;
  // M11 is smooth with |dM11/dq3| <= 0.0138, so between grid points it moves by < 1.4e-6, far
  // below its minimum 4e-5 at the band edges used here).
  const model::Phantom<double> ph;
  EXPECT_GT(terms(ph, V2::Zero(), V2::Zero()).mass(1, 1), 0.0);
  EXPECT_GT(m11(ph, -3.037), 0.0);
  EXPECT_LT(m11(ph, -3.027), 0.0);
  EXPECT_LT(m11(ph, -2.126), 0.0);
  EXPECT_GT(m11(ph, -2.116), 0.0);
  EXPECT_LT(m11(ph, -2.6), 0.0);  // the band is real: the workspace must exclude it
  for (double q3 = -kPi; q3 <= kPi; q3 += 1e-4) {
    if (q3 > -3.04 && q3 < -2.11) continue;
    ASSERT_GT(m11(ph, q3), 0.0) << "q3 = " << q3;
  }
  // The study's reference keeps q3 in [-0.5, 0.5], where M11 >= 4.1e-3.
  for (double q3 = -0.5; q3 <= 0.5; q3 += 1e-3) EXPECT_GT(m11(ph, q3), 4.0e-3);
}

TEST(PhantomModel, EqualsTheRegressorFormB2) {
  // M qdd + V = Y(qdd, qd, q) alpha for random states, with the central and a perturbed
  // parameter set. Each side is a sum of ~16 terms of magnitude <= 0.16 * 10 (alpha7 and
  // |qdd| <= 10, |qd|^2 <= 9 times alpha <= 6e-3): double rounding <= 16 * 1.6 * 2^-53 = 3e-15;
  // tolerance 1e-14.
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> uq(-kPi, kPi), uv(-3.0, 3.0), ua(-10.0, 10.0);
  for (const model::PhantomParams& p : {kCentral, perturbed_parameters(99)}) {
    const model::Phantom<double> ph(p);
    for (int k = 0; k < 1000; ++k) {
      const V2 q(uq(rng), uq(rng)), qd(uv(rng), uv(rng)), qdd(ua(rng), ua(rng));
      const auto t = terms(ph, q, qd);
      const V2 lhs = t.mass * qdd + t.nonlinear;
      const V2 rhs = regressor(q, qd, qdd) * alpha(p);
      ASSERT_NEAR(lhs(0), rhs(0), 1e-14) << k;
      ASSERT_NEAR(lhs(1), rhs(1), 1e-14) << k;
    }
  }
  // Negative control: (69) as printed (alpha4 c3 + alpha5 s3) does not match row 1 of (B.2)
  // at qd = 0, qdd = (1, 0): it differs by (alpha4 - alpha5)(c3 - s3), 2.9e-4 at q3 = 1 rad.
  const V2 q(0.0, 1.0);
  const double row1 = (regressor(q, V2::Zero(), V2(1.0, 0.0)) * alpha(kCentral))(0);
  EXPECT_NEAR(row1, m11(model::Phantom<double>(), 1.0), 1e-15);
  EXPECT_GT(std::fabs(row1 - m11_as_printed(1.0)), 1e-4);
}

TEST(PhantomModel, BoundsOfSection6Equations74And75) {
  // Over q3 in [-pi, pi] (grid 2e-5 rad: the maxima move by < 0.0138 * 1e-5 = 1.4e-7 between
  // grid points), central values, qd3max = 1 rad/s: max ||M^|| = 0.0132 (74) and
  // max ||dM^/dt|| = max |dM11/dq3| * 1 = 0.0138 (75), to the paper's three significant figures
  // (|error| <= 5e-5, half a unit of the last printed digit).
  const model::Phantom<double> ph;
  model::Phantom<double>::Data d{};
  double max_m = 0.0, max_dm = 0.0, max_printed = 0.0, max_fd_err = 0.0;
  for (double q3 = -kPi; q3 <= kPi; q3 += 2e-5) {
    ph.update_configuration(d, V2(0.0, q3));
    M2 m;
    ph.mass_matrix(d, m);
    max_m = std::max(max_m, std::max(std::fabs(m(0, 0)), std::fabs(m(1, 1))));  // M diagonal: ||M||_2
    max_dm = std::max(max_dm, std::fabs(ph.mass11_derivative(d)));
    max_printed = std::max(max_printed, std::fabs(m11_as_printed(q3)));
    // mass11_derivative against a central difference (h = 1e-5: truncation h^2/6 |M'''| <= 1e-12,
    // round-off 1e-18 / 1e-5 = 1e-13); tolerance 1e-10.
    max_fd_err = std::max(max_fd_err, std::fabs(ph.mass11_derivative(d) - (m11(ph, q3 + 1e-5) - m11(ph, q3 - 1e-5)) / 2e-5));
  }
  EXPECT_NEAR(max_m, 0.0132, 5e-5);
  EXPECT_NEAR(max_dm, 0.0138, 5e-5);
  EXPECT_LT(max_fd_err, 1e-10);
  // Teeth: (69) as printed gives 0.0120 (errata), outside the tolerance of (74).
  EXPECT_NEAR(max_printed, 0.0120, 5e-5);
  // (76): Y = (0.0138 + 2 * 0.0132 * beta) / 2 with beta = 1 is 0.0201 -> 0.02.
  EXPECT_NEAR(observer::analytical_gain(max_dm, 1.0, max_m), 0.02, 5e-4);
}

// C derived from V: with m' = dM11/dq3, V1 = m' qd1 qd3, V2 - G2 = -1/2 m' qd1^2. The choice
// C = [[m' qd3 / 2, m' qd1 / 2], [-m' qd1 / 2, 0]] (Christoffel symbols) gives C qd = V - G and
// Mdot - 2C = [[0, -m' qd1], [m' qd1, 0]]: skew.
M2 christoffel_c(double dm, const V2& qd) {
  M2 c;
  c << 0.5 * dm * qd(1), 0.5 * dm * qd(0), -0.5 * dm * qd(0), 0.0;
  return c;
}

TEST(PhantomModel, CoriolisFactorisationSatisfiesProperty2) {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> uq(-kPi, kPi), uv(-3.0, 3.0);
  const model::Phantom<double> ph;
  model::Phantom<double>::Data d{};
  double worst_skew = 0.0, worst_cq = 0.0, other_skew = 0.0;
  for (int k = 0; k < 500; ++k) {
    const V2 q(uq(rng), uq(rng)), qd(uv(rng), uv(rng));
    ph.update_configuration(d, q);
    V2 n, g;
    ph.nonlinear_effects(d, qd, n);
    ph.gravity(d, g);
    const M2 c = christoffel_c(ph.mass11_derivative(d), qd);
    worst_cq = std::max(worst_cq, (c * qd + g - n).cwiseAbs().maxCoeff());
    // Mdot along the motion by a central difference (h = 1e-6 s: error <= h^2 |M'''| qd^3 ~ 1e-12;
    // round-off 1e-18 / 1e-6 = 1e-12).
    const double h = 1e-6;
    const M2 mdot = (terms(ph, q + h * qd, V2::Zero()).mass - terms(ph, q - h * qd, V2::Zero()).mass) / (2 * h);
    const M2 s = mdot - 2.0 * c;
    worst_skew = std::max(worst_skew, (s + s.transpose()).cwiseAbs().maxCoeff());
    // Another factorisation with the same C qd (all of V1 on the diagonal) is not skew.
    M2 c2;
    c2 << ph.mass11_derivative(d) * qd(1), 0.0, -0.5 * ph.mass11_derivative(d) * qd(0), 0.0;
    const M2 s2 = mdot - 2.0 * c2;
    other_skew = std::max(other_skew, (s2 + s2.transpose()).cwiseAbs().maxCoeff());
  }
  EXPECT_LT(worst_cq, 1e-15);   // same sums, |terms| <= 0.16: rounding ~1e-17
  EXPECT_LT(worst_skew, 1e-9);  // finite-difference error only (above)
  EXPECT_GT(other_skew, 1e-3);  // the property is not automatic (|m' qd| up to 0.04)
}

// E = 1/2 qd^T M qd + P, with P = alpha7 (1 - c3) + alpha8 s3 (dP/dq3 = G2 = alpha7 s3 + alpha8 c3).
double energy(const model::Phantom<double>& ph, const V2& q, const V2& qd) {
  const auto t = terms(ph, q, qd);
  const model::PhantomParams& p = ph.parameters();
  return 0.5 * qd.dot(t.mass * qd) + p.alpha[6] * (1.0 - std::cos(q(1))) + p.alpha[7] * std::sin(q(1));
}

double energy_drift(bool with_friction) {
  const model::Phantom<double> ph;
  StickSlipPlant<model::Phantom<double>> plant(ph, with_friction ? omni_friction() : FrictionModel<2>{});
  StickSlipPlant<model::Phantom<double>>::State s0;
  s0.q = V2(0.3, 0.4);
  s0.qd = V2(1.0, -0.5);
  plant.set_state(s0);
  const double e0 = energy(ph, s0.q, s0.qd);
  for (int k = 0; k < 2000; ++k) plant.advance(V2::Zero(), 1e-3, 10, [](const V2&) { return V2::Zero(); });
  return (energy(ph, plant.state().q, plant.state().qd) - e0) / e0;
}

TEST(PhantomPlant, ConservesEnergyWithoutFriction) {
  // Unforced, frictionless, 2 s at h = 1e-4 s (RK4): the fastest motion is the joint-3
  // pendulum, omega = sqrt(alpha7 / alpha6) = 9.1 rad/s, so the RK4 energy error per unit time
  // is ~ omega (omega h)^4 = 6e-15 relative; with the qd1-qd3 coupling a bound of 1e-9 over 2 s
  // is generous yet 7 orders below the friction case.
  const double drift = energy_drift(false);
  std::printf("frictionless energy drift over 2 s: %.2e (relative)\n", drift);
  EXPECT_LT(std::fabs(drift), 1e-9);
  EXPECT_LT(energy_drift(true), -0.01);  // friction dissipates: the check has teeth
}

// ---------------------------------------------------------------------------------------------
// The study at its defaults (T = 20 s, Table 5 central plant, friction, 0.05 kg payload).

// ctest runs every test in its own process: the claims on these four runs are one test, one
// SCOPED_TRACE per claim, so that the four 20 s runs are made once.
TEST(PhantomStudy, PaperCasesAsMeasured) {
  PhantomResult results[4];
  for (const PhantomCase c : {PhantomCase::kNone, PhantomCase::kLiuPeng, PhantomCase::kKatsura, PhantomCase::kNldo}) {
    PhantomOptions o;
    o.study_case = c;
    o.keep_log = c == PhantomCase::kNldo;  // the NLDO log is the reference of the scalar claims
    results[static_cast<int>(c)] = run_phantom_study(o);
  }
  const auto result = [&results](PhantomCase c) -> const PhantomResult& { return results[static_cast<int>(c)]; };
  {
    SCOPED_TRACE("AllCasesStableAndInsideTheSampledDataLimit");
    for (const PhantomResult& r : results) {
      EXPECT_TRUE(r.stable) << case_name(r.study_case) << ": " << r.message;
      EXPECT_EQ(r.samples, 20001u);  // 0 <= t <= 20 s at 1 kHz
      EXPECT_EQ(r.faulted_steps, 0u);
      EXPECT_EQ(r.fallback_solves, 0u);
    }
    // dt lambda_max(Y M^-1): NLDO 1e-3 * 0.02 / alpha6 (alpha6 < M11 >= 4.1e-3 on the path),
    // Liu & Peng 1e-3 * 1, Katsura 1e-3 * 100. All far below 2.
    EXPECT_NEAR(result(PhantomCase::kNldo).dt_lambda_max, 1e-3 * 0.02 / 1.92e-3, 1e-9);
    EXPECT_NEAR(result(PhantomCase::kLiuPeng).dt_lambda_max, 1e-3, 1e-12);
    EXPECT_NEAR(result(PhantomCase::kKatsura).dt_lambda_max, 0.1, 1e-12);
    EXPECT_GT(result(PhantomCase::kNone).min_plant_m11, 4.0e-3);
  }
  {
    SCOPED_TRACE("ProposedTracksBetterThanNoDob");
    // Table 6's claim, measured here: 0.217 vs 0.424 rad (joint 1), 0.303 vs 0.354 (joint 3).
    const PhantomResult& none = result(PhantomCase::kNone);
    const PhantomResult& nl = result(PhantomCase::kNldo);
    for (int j = 0; j < 2; ++j) EXPECT_LT(nl.rms_position(j), none.rms_position(j)) << "joint " << (j ? 3 : 1);
    // Without a DOB the soft CTC (Kp M^ = 7e-3 / 2.7e-3 N.m/rad) never beats the 2.5e-3 N.m
    // break-away friction: both joints stay stuck at q = 0 and the error is the reference's own
    // RMS, A / sqrt(2) (to 1e-3 relative: the RMS over 20001 samples of a sine of 4 or 5 periods).
    EXPECT_NEAR(none.rms_position(0), 0.6 / std::sqrt(2.0), 1e-3 * 0.6);
    EXPECT_NEAR(none.rms_position(1), 0.5 / std::sqrt(2.0), 1e-3 * 0.5);
    EXPECT_GT(none.stuck_fraction[0], 0.999);
  }
  {
    SCOPED_TRACE("DisturbanceTrackingRankingAsMeasured");
    const PhantomResult& lp = result(PhantomCase::kLiuPeng);
    const PhantomResult& ka = result(PhantomCase::kKatsura);
    const PhantomResult& nl = result(PhantomCase::kNldo);
    // The paper's ranking against Liu & Peng holds (1.02e-3 vs 1.46e-3, 8.0e-4 vs 9.0e-4 N.m):
    // L = I is a 1 rad/s observer, the NLDO's L = Y M^-1 is 3.8-10.4 /s.
    for (int j = 0; j < 2; ++j) EXPECT_LT(nl.rms_disturbance(j), lp.rms_disturbance(j)) << "joint " << (j ? 3 : 1);
    // Against Katsura it does NOT (the paper: 5.52e-3 < 1.44e-2, 1.00e-2 < 2.02e-2). Measured
    // here 9.6e-4 < 1.02e-3 and 2.9e-4 < 8.0e-4: with L = g I = 100 /s the conventional DOB is
    // 10-25x faster than the NLDO's Y = 0.02 (designed for a guaranteed rate beta = 1 /s), and the
    // disturbance here (stick-slip friction, the payload along the path) varies faster than the
    // NLDO follows. Asserted as measured, so that a change of the ranking is noticed.
    for (int j = 0; j < 2; ++j) EXPECT_LT(ka.rms_disturbance(j), nl.rms_disturbance(j)) << "joint " << (j ? 3 : 1);
    // Katsura with the model's N^ also tracks the position best of all four.
    for (int j = 0; j < 2; ++j) EXPECT_LT(ka.rms_position(j), nl.rms_position(j));
  }
  {
    SCOPED_TRACE("FixedPointAndFloatAgreeWithDouble");
    const PhantomResult& dbl = result(PhantomCase::kNldo);
    ASSERT_EQ(dbl.log.size(), 20001u);
    PhantomOptions o;
    o.study_case = PhantomCase::kNldo;
    o.scalar = ScalarKind::kFixed;
    const PhantomResult q = run_phantom_study(o);
    ASSERT_TRUE(q.stable) << q.message;
    EXPECT_EQ(q.saturations, 0u);
    EXPECT_EQ(q.divisions_by_zero, 0u);
    const Agreement aq = agreement(q, dbl);
    std::printf("Q%d.%d NLDO: max |tau^ - double| = %.2e N.m, RMS position %.2f%% / %.2f%%\n", 31 - kFixedFracBits,
                kFixedFracBits, aq.max_tau_hat_diff, 100 * aq.rms_position_rel(0), 100 * aq.rms_position_rel(1));
    // The closed loops differ (each scalar drives its own plant), so stick-slip events can shift
    // by a substep; the RMS values must still agree to 2 % (measured 0.3 %), and tau_d^ to a tenth
    // of the break-away friction F_s = 2.5e-3 N.m (measured 4.7e-5 N.m = ~100 LSB).
    for (int j = 0; j < 2; ++j) {
      EXPECT_LT(aq.rms_position_rel(j), 0.02);
      EXPECT_LT(aq.rms_disturbance_rel(j), 0.02);
    }
    EXPECT_LT(aq.max_tau_hat_diff, 2.5e-4);
    EXPECT_GT(aq.max_tau_hat_diff, 0.0);  // really fixed point

    o.scalar = ScalarKind::kFloat;
    const PhantomResult f = run_phantom_study(o);
    ASSERT_TRUE(f.stable) << f.message;
    // float: 24-bit mantissa, relative 6e-8 on tau ~ 0.07 -> ~4e-9 per rounding; measured 1.3e-8.
    EXPECT_LT(agreement(f, dbl).max_tau_hat_diff, 1e-6);
  }
}

TEST(PhantomStudyChoices, KatsuraWithZeroNhatDoubleCountsGravity) {
  // The conventional DOB's N^ = 0 under a CTC that already adds N^: the observer converges to
  // tau_d - N and u subtracts it, so the plant gets N^ twice; on joint 3 the uncancelled
  // alpha7 s3 (0.16 N.m per rad) against Kp M^ = 2.7e-3 N.m/rad tips the arm over. The default
  // (model N^) is stable (PhantomStudy above); this variant must not be.
  PhantomOptions o;
  o.study_case = PhantomCase::kKatsura;
  o.katsura_nhat_zero = true;
  o.duration_s = 5.0;
  o.keep_log = false;
  const PhantomResult r = run_phantom_study(o);
  if (r.stable) {
    EXPECT_GT(r.rms_position(1), 1.0) << "expected the arm to fall";
  } else {
    EXPECT_NE(r.message.find("diverged"), std::string::npos) << r.message;
  }
}

TEST(PhantomStudyChoices, PayloadSignAsPrintedDestabilisesTheNldoButNotKatsura) {
  // (73) as printed is a negative spring of 34 rad/s^2 per rad on joint 3: the loop
  // (s^2 + 0.5 s + 1.4)(s + lambda) - 34 s is unstable for lambda = 0.02 / alpha6 = 10.4 and
  // stable for Katsura's lambda = 100 (> 65). Both predictions are checked.
  PhantomOptions o;
  o.payload_sign_printed = true;
  o.duration_s = 10.0;
  o.keep_log = false;
  o.study_case = PhantomCase::kNldo;
  const PhantomResult nl = run_phantom_study(o);
  EXPECT_FALSE(nl.stable);
  EXPECT_NE(nl.message.find("workspace"), std::string::npos) << nl.message;
  o.study_case = PhantomCase::kKatsura;
  const PhantomResult ka = run_phantom_study(o);
  EXPECT_TRUE(ka.stable) << ka.message;
}

PhantomOptions short_perturbed(std::uint64_t seed) {
  PhantomOptions o;
  o.study_case = PhantomCase::kNldo;
  o.perturb_parameters = true;
  o.seed = seed;
  o.duration_s = 3.0;  // covers the first break-aways of both joints (stick -> slip)
  o.keep_log = false;
  return o;
}

TEST(PhantomStudyDeterminism, SameSeedSameDigestOtherSeedOtherPlant) {
  const PhantomResult a = run_phantom_study(short_perturbed(5));
  const PhantomResult b = run_phantom_study(short_perturbed(5));
  ASSERT_TRUE(a.stable) << a.message;
  EXPECT_EQ(a.digest, b.digest);
  const model::PhantomParams c = kCentral, u = model::phantom_table5_uncertainty();
  for (int i = 0; i < 8; ++i) {
    EXPECT_EQ(a.plant_parameters.alpha[i], b.plant_parameters.alpha[i]);
    EXPECT_LE(std::fabs(a.plant_parameters.alpha[i] - c.alpha[i]), u.alpha[i]) << "alpha" << i + 1;
  }
  const PhantomResult other = run_phantom_study(short_perturbed(6));
  EXPECT_NE(other.digest, a.digest);
  EXPECT_NE(other.plant_parameters.alpha[0], a.plant_parameters.alpha[0]);
  EXPECT_NE(run_phantom_study([] {
              PhantomOptions o = short_perturbed(5);
              o.perturb_parameters = false;
              return o;
            }()).digest,
            a.digest);
}

TEST(PhantomStudyFixed, Q24SaturatesOnTheInverseInertia) {
  // Why Q<21>: in Q7.24 (range +-128) the LDL^T's 1 / alpha6 = 521 saturates on the first step;
  // the controller reports it as a fault instead of producing a wrong torque.
  PhantomOptions o;
  o.study_case = PhantomCase::kNldo;
  o.duration_s = 0.01;
  o.keep_log = false;
  const PhantomResult r = run_phantom_study_in<fixed::Q<24>>(o);
  EXPECT_FALSE(r.stable);
  EXPECT_NE(r.message.find("saturation"), std::string::npos) << r.message;
  EXPECT_GT(r.saturations, 0u);
}

Result<CliOptions> parse(std::vector<const char*> args) {
  args.insert(args.begin(), "nldo_phantom_study");
  return parse_cli(static_cast<int>(args.size()), args.data());
}

TEST(PhantomStudyCli, GoodOptionsParse) {
  const Result<CliOptions> p =
      parse({"--case", "katsura", "--scalar=fixed", "--duration", "5", "--seed", "7",
             "--perturb-parameters", "--payload-mass", "0.02", "--payload-sign", "printed",
             "--katsura-nhat", "zero", "--no-friction", "--y", "0.03", "--out", "/tmp/x"});
  ASSERT_TRUE(p.ok()) << p.error().message;
  const auto& o = p.value();
  ASSERT_EQ(o.cases.size(), 1u);
  EXPECT_EQ(o.cases[0], PhantomCase::kKatsura);
  ASSERT_EQ(o.scalars.size(), 2u);  // double is always the reference
  EXPECT_EQ(o.scalars[1], ScalarKind::kFixed);
  EXPECT_EQ(o.study.duration_s, 5.0);
  EXPECT_EQ(o.study.seed, 7u);
  EXPECT_TRUE(o.study.perturb_parameters);
  EXPECT_EQ(o.study.payload_mass_kg, 0.02);
  EXPECT_TRUE(o.study.payload_sign_printed);
  EXPECT_TRUE(o.study.katsura_nhat_zero);
  EXPECT_FALSE(o.study.friction);
  EXPECT_EQ(o.study.y, 0.03);
  EXPECT_EQ(o.out_dir, "/tmp/x");
  EXPECT_TRUE(validate(o.study).ok());
  const Result<CliOptions> d = parse({});
  ASSERT_TRUE(d.ok());
  EXPECT_EQ(d.value().cases.size(), 4u);
  EXPECT_EQ(d.value().out_dir, "out/phantom");
  EXPECT_EQ(d.value().study.duration_s, 20.0);
  EXPECT_TRUE(parse({"--help"}).value().help);
}

TEST(PhantomStudyCli, CommonOptionsAsInEveryStudy) {
  const Result<CliOptions> p =
      parse({"--no-plots", "--quiet", "--period-us", "500", "--substeps=20"});
  ASSERT_TRUE(p.ok()) << p.error().message;
  EXPECT_FALSE(p.value().plots);
  EXPECT_FALSE(p.value().progress);
  EXPECT_DOUBLE_EQ(p.value().study.period_s, 5e-4);
  EXPECT_EQ(p.value().study.substeps, 20);
  const Result<CliOptions> d = parse({});
  EXPECT_TRUE(d.value().plots);
  EXPECT_TRUE(d.value().progress);
  EXPECT_FALSE(parse({"--no-plots=1"}).ok());
  EXPECT_FALSE(parse({"--quiet=yes"}).ok());
  EXPECT_NE(cli_usage().find("--no-plots"), std::string::npos);
}

TEST(PhantomStudyCli, BadOptionsAreRejectedWithAMessage) {
  const std::vector<std::vector<const char*>> bad = {
      {"--bogus"},          {"--case", "foo"},       {"--case"},           {"--scalar", "int"},
      {"--duration", "-1"}, {"--duration", "abc"},   {"--seed", "1.5"},    {"--seed", "-3"},
      {"--y", "0"},         {"--payload-mass", "2"}, {"--payload-sign", "up"}, {"--katsura-nhat", "x"},
      {"--substeps", "5"},  {"--perturb-parameters=1"}, {"--out", ""},     {"positional"},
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
}  // namespace nldo::sim::phantom
