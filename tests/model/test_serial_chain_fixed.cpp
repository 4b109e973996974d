// SerialChain in fixed point. QErrorBound (nldo/analysis/q_error_bound.hpp) bounds the rounding
// error of every value a scalar-generic computation forms; here it is checked against Q<F>
// itself operation by operation, then on the whole chain: M^ (CRBA) and N^ (RNEA) in Q<F>
// against double at 1,000 seeded states per arm, each entry within the bound derived for that
// state, with no saturation; and the box certificate (chain_certificate.hpp) against the
// values the arms reach.
#include <gtest/gtest.h>

#include <cstdio>
#include <random>

#include "nldo/analysis/chain_certificate.hpp"
#include "nldo/fixed/q.hpp"
#include "nldo/model/puma560.hpp"
#include "nldo/model/scara_chain.hpp"
#include "test_chains.hpp"

namespace {

using nldo::SquareMat;
using nldo::Vec;
using nldo::analysis::QErrorBound;
using nldo::analysis::QErrorBoundScope;
namespace model = nldo::model;
namespace analysis = nldo::analysis;
using nldo::test::rpr_description;

// ---- the analysis scalar against Q, one operation at a time ----------------------------------

template <int F>
void check_operations(unsigned seed) {
  using Q = nldo::fixed::Q<F>;
  QErrorBoundScope scope(F);
  std::mt19937 rng(seed);
  // Operands up to a quarter of the square root of the range: no product saturates.
  const double amplitude = std::fmin(20.0, 0.25 * std::sqrt(std::ldexp(1.0, 31 - F)));
  std::uniform_real_distribution<double> value(-amplitude, amplitude);
  int outside = 0, checked = 0;
  double worst_product_lsb = 0.0;
  // The reference is one double operation (or std::sin) on the inputs: within an ulp of the
  // real result, so the comparison allows 1e-15 relative (~4 ulp) beyond the bound.
  auto expect_within = [&](const QErrorBound& b, Q q, double exact) {
    ++checked;
    const double slack = 1e-15 * std::fabs(exact);
    const bool in_interval = exact >= b.lo() - slack && exact <= b.hi() + slack;
    const bool in_error = std::fabs(static_cast<double>(q) - exact) <= b.err() + slack;
    if (!in_interval || !in_error) ++outside;
  };
  for (int k = 0; k < 20000; ++k) {
    const double a = value(rng), b = value(rng);
    const QErrorBound ab(a), bb(b);  // constants: their exact conversion error
    const Q aq(a), bq(b);
    expect_within(ab, aq, a);
    expect_within(ab + bb, aq + bq, a + b);
    expect_within(ab - bb, aq - bq, a - b);
    expect_within(-ab, -aq, -a);
    const QErrorBound p = ab * bb;
    expect_within(p, aq * bq, a * b);
    worst_product_lsb = std::max(worst_product_lsb, std::fabs(static_cast<double>(aq * bq) - a * b) / std::ldexp(1.0, -F));
    // Products with an exact integer are not rounded (a sign, a factor 2).
    const QErrorBound two(2);
    const QErrorBound p2 = ab * two;
    // No rounding term (1/2 LSB): only the analysis' own widening of 2^-50 per operation.
    EXPECT_LE(p2.err(), 2.0 * ab.err() * (1.0 + 1e-14));
    // Quotients (the LDL^T's 1 / pivot): where the exact quotient stays well inside the range.
    if (std::fabs(b) > 1e-3 && std::fabs(a / b) < 0.25 * std::ldexp(1.0, 31 - F)) expect_within(ab / bb, aq / bq, a / b);
    // A comparison the analysis calls certain holds for the Q values.
    if (ab > bb) {
      ++checked;
      if (!(aq > bq)) ++outside;
    }
    const auto s = nldo::sin_cos(ab);
    const auto sq = nldo::sin_cos(aq);
    expect_within(s.sin, sq.sin, std::sin(a));
    expect_within(s.cos, sq.cos, std::cos(a));
    // An input interval: any Q value inside it, against the exact value at that same input.
    const double lo = std::min(a, b), hi = std::max(a, b);
    const QErrorBound in = QErrorBound::interval(lo, hi);
    Q mid(0.5 * (lo + hi));
    if (static_cast<double>(mid) < lo || static_cast<double>(mid) > hi) continue;  // an interval under 1 LSB
    const double m = static_cast<double>(mid);
    expect_within(in * in, mid * mid, m * m);
    expect_within(nldo::sin_cos(in).sin, nldo::sin_cos(mid).sin, std::sin(m));
  }
  EXPECT_EQ(outside, 0) << "of " << checked << " results in Q<" << F << ">";
  // The product of two converted constants (each within 1/2 LSB) is within
  // |a| 1/2 + |b| 1/2 + 1/4 + 1/2 LSB <= amplitude + 3/4 LSB; the bound is not vacuous either:
  // products of this size are off by several LSB.
  EXPECT_LE(worst_product_lsb, amplitude + 0.75);
  EXPECT_GT(worst_product_lsb, 1.0);
}

TEST(QErrorBound, BoundsEveryQ16Operation) { check_operations<16>(1); }
TEST(QErrorBound, BoundsEveryQ24Operation) { check_operations<24>(2); }

TEST(QErrorBound, ScopeRecordsTheLargestMagnitudeAndTheRange) {
  {
    QErrorBoundScope scope(20);  // range 2^11 = 2048
    const QErrorBound a = QErrorBound::interval(-30.0, 40.0);
    const QErrorBound b = a * a;  // [-1200, 1600]
    EXPECT_GE(scope.max_magnitude(), 1600.0);
    EXPECT_LT(scope.max_magnitude(), 1600.01);
    EXPECT_TRUE(scope.fits());
    const QErrorBound c = b + b;  // 3200 > 2048
    EXPECT_GE(c.hi(), 3200.0);
    EXPECT_FALSE(scope.fits());
    {
      QErrorBoundScope inner(16);
      EXPECT_EQ(inner.max_magnitude(), 0.0);
    }
    EXPECT_FALSE(scope.fits()) << "an inner scope restores the outer record";
  }
}

TEST(QErrorBound, ADivisorIntervalThatCanReachZeroCertifiesNothing) {
  QErrorBoundScope scope(16);
  const QErrorBound one(1);
  const QErrorBound q = one / QErrorBound::interval(-0.5, 2.0);
  EXPECT_FALSE(scope.fits());
  EXPECT_FALSE(q.err() < 1e300);
  // A pivot that is positive but within its error of zero is not certainly positive.
  EXPECT_FALSE(QErrorBound::interval(1e-6, 1e-6, 2e-6) > QErrorBound(0));
  EXPECT_TRUE(QErrorBound::interval(1e-3, 2e-3, 1e-4) > QErrorBound(0));
}

TEST(QErrorBound, SineIntervalHoldsCrestsAndTroughs) {
  QErrorBoundScope scope(16);
  const double pi = nldo::kPi;
  const auto s1 = nldo::sin_cos(QErrorBound::interval(0.1, pi - 0.1));  // holds pi/2
  EXPECT_EQ(s1.sin.hi(), 1.0);
  EXPECT_NEAR(s1.sin.lo(), std::sin(0.1), 1e-12);
  EXPECT_NEAR(s1.cos.lo(), -std::cos(0.1), 1e-12);
  EXPECT_NEAR(s1.cos.hi(), std::cos(0.1), 1e-12);
  const auto s2 = nldo::sin_cos(QErrorBound::interval(-4.0, -3.0));  // holds -pi: cos = -1
  EXPECT_EQ(s2.cos.lo(), -1.0);
  const auto s3 = nldo::sin_cos(QErrorBound::interval(-10.0, 10.0));
  EXPECT_EQ(s3.sin.lo(), -1.0);
  EXPECT_EQ(s3.sin.hi(), 1.0);
}

// ---- the chain ---------------------------------------------------------------------------------


// The certificate's settings: the design tool's default margin, 3 sub-boxes per joint.
constexpr double kMargin = 2.0;
constexpr int kSplits = 3;

struct PointStats {
  double m_err_lsb = 0, n_err_lsb = 0;      // measured max |Q - double|
  double m_bound_lsb = 0, n_bound_lsb = 0;  // derived bound, max over the states
  double m_ratio = 0, n_ratio = 0;          // max of measured / bound
  double m_abs = 0, n_abs = 0;              // max |M_ij|, |N_i| reached (double)
  double point_magnitude = 0;               // max over the states of every value formed
  int violations = 0;
  std::uint32_t saturations = 0;
};

// M^ and N^ at `states` seeded states (uniform in the position and velocity limits) in Q<F>,
// in double on the same Q inputs, and the bound of each entry at that state.
template <int F, int N>
PointStats point_checks(const model::ChainDescription<N>& desc, int states, unsigned seed) {
  using Q = nldo::fixed::Q<F>;
  const double lsb = std::ldexp(1.0, -F);
  const model::SerialChain<N, double> exact(desc);
  const model::SerialChain<N, Q> fixed(desc);
  typename model::SerialChain<N, double>::Data de;
  typename model::SerialChain<N, Q>::Data dq;
  nldo::test::Sampler<N> sampler(desc, seed);
  PointStats st;
  nldo::fixed::reset_counters();
  for (int k = 0; k < states; ++k) {
    const Vec<double, N> q0 = sampler.position(), qd0 = sampler.velocity();
    Vec<Q, N> q, qd;
    Vec<double, N> qe, qde;
    for (int i = 0; i < N; ++i) {
      q(i) = Q(q0(i));
      qd(i) = Q(qd0(i));
      qe(i) = static_cast<double>(q(i));
      qde(i) = static_cast<double>(qd(i));
    }
    SquareMat<double, N> me;
    SquareMat<Q, N> mq;
    Vec<double, N> ne;
    Vec<Q, N> nq;
    exact.update_configuration(de, qe);
    exact.mass_matrix(de, me);
    exact.nonlinear_effects(de, qde, ne);
    fixed.update_configuration(dq, q);
    fixed.mass_matrix(dq, mq);
    fixed.nonlinear_effects(dq, qd, nq);
    QErrorBoundScope scope(F);
    const model::SerialChain<N, QErrorBound> bound_chain(desc);
    typename model::SerialChain<N, QErrorBound>::Data db;
    Vec<QErrorBound, N> qb, qdb, nb;
    for (int i = 0; i < N; ++i) {
      qb(i) = QErrorBound::interval(qe(i), qe(i));
      qdb(i) = QErrorBound::interval(qde(i), qde(i));
    }
    SquareMat<QErrorBound, N> mb;
    bound_chain.update_configuration(db, qb);
    bound_chain.mass_matrix(db, mb);
    bound_chain.nonlinear_effects(db, qdb, nb);
    st.point_magnitude = std::max(st.point_magnitude, scope.max_magnitude());
    // The double reference's own rounding: ~300 operations on values below 2e3 at 2.2e-16
    // relative each, < 2e-10: under 1/20 LSB at F = 24, and an upper bound, not a tolerance.
    constexpr double kDoubleRounding = 2e-10;
    auto check = [&](double qv, double dv, const QErrorBound& b, double& err, double& bound, double& ratio,
                     double& absmax) {
      const double e = std::fabs(qv - dv);
      err = std::max(err, e / lsb);
      bound = std::max(bound, b.err() / lsb);
      if (b.err() > 0) ratio = std::max(ratio, e / b.err());
      absmax = std::max(absmax, std::fabs(dv));
      if (e > b.err() + kDoubleRounding) ++st.violations;
    };
    for (int i = 0; i < N; ++i) {
      check(static_cast<double>(nq(i)), ne(i), nb(i), st.n_err_lsb, st.n_bound_lsb, st.n_ratio, st.n_abs);
      for (int j = 0; j < N; ++j)
        check(static_cast<double>(mq(i, j)), me(i, j), mb(i, j), st.m_err_lsb, st.m_bound_lsb, st.m_ratio, st.m_abs);
    }
  }
  st.saturations = nldo::fixed::counters().saturations;
  return st;
}

template <int F, int N>
void expect_within_bounds(const char* name, const model::ChainDescription<N>& desc, unsigned seed) {
  const PointStats s = point_checks<F>(desc, 1000, seed);
  std::printf("%-12s Q<%d>: M^ err max %5.2f LSB (bound %6.2f, measured/bound <= %.2f); "
              "N^ err max %6.2f LSB (bound %7.2f, <= %.2f)\n",
              name, F, s.m_err_lsb, s.m_bound_lsb, s.m_ratio, s.n_err_lsb, s.n_bound_lsb, s.n_ratio);
  EXPECT_EQ(s.violations, 0) << name << " Q<" << F << ">: entries outside their derived bound";
  EXPECT_EQ(s.saturations, 0u) << name << " Q<" << F << ">";
}

TEST(SerialChainFixed, PumaWithDrivesWithinTheDerivedBound) {
  expect_within_bounds<16>("PUMA+drives", model::puma560_with_drives_description(), 11);
  expect_within_bounds<20>("PUMA+drives", model::puma560_with_drives_description(), 12);
  // The coarser format the design tool's norm bounds alone allow (a comparison row of
  // docs/fixed-point.md; its step certificate gives Q<20>).
  expect_within_bounds<18>("PUMA+drives", model::puma560_with_drives_description(), 17);
}
TEST(SerialChainFixed, RprArmWithinTheDerivedBound) {
  expect_within_bounds<16>("R-P-R", rpr_description(), 13);
  expect_within_bounds<23>("R-P-R", rpr_description(), 14);
}
TEST(SerialChainFixed, ScaraChainWithinTheDerivedBound) {
  expect_within_bounds<16>("SCARA chain", model::scara_chain_description(model::ScaraPhysical{}), 15);
  expect_within_bounds<20>("SCARA chain", model::scara_chain_description(model::ScaraPhysical{}), 16);
  // The format of the norm bounds for the SCARA's closed form (a comparison row of
  // docs/fixed-point.md).
  expect_within_bounds<17>("SCARA chain", model::scara_chain_description(model::ScaraPhysical{}), 18);
}

// The certificate's format for each arm is the one the tests above instantiate, it fits, and
// nothing the arm reaches at 1,000 seeded states exceeds what the certificate bounds over the box.
template <int F, int N>
void expect_certificate(const char* name, const model::ChainDescription<N>& desc, unsigned seed) {
  const int chosen = analysis::choose_chain_frac_bits(desc, kMargin, kSplits);
  EXPECT_EQ(chosen, F) << name << ": the certified format changed; update the instantiations above";
  const analysis::ChainCertificate c = analysis::certify_chain(desc, F, kSplits);
  const PointStats s = point_checks<F>(desc, 1000, seed);
  std::printf("%-12s Q<%d> over %ld boxes: any value <= %.4g (reached %.4g), |M^| <= %.4g (%.4g), |N^| <= %.4g (%.4g); "
              "composite inertia %.4g, link force %.4g, moment %.4g; box error M^ %.0f, N^ %.0f LSB; range %.4g\n",
              name, F, c.boxes, c.max_magnitude, s.point_magnitude, c.mass_matrix, s.m_abs, c.nonlinear_effects, s.n_abs,
              c.composite_inertia, c.link_force, c.link_moment, c.mass_matrix_err_lsb, c.nonlinear_effects_err_lsb,
              std::ldexp(1.0, 31 - F));
  EXPECT_TRUE(c.fits());
  EXPECT_LT(kMargin * c.max_magnitude, std::ldexp(1.0, 31 - F));
  EXPECT_LE(s.point_magnitude, c.max_magnitude);
  EXPECT_LE(s.m_abs, c.mass_matrix);
  EXPECT_LE(s.n_abs, c.nonlinear_effects);
  // Pointwise bounds are at most the box's (same arithmetic on narrower intervals).
  EXPECT_LE(s.m_bound_lsb, c.mass_matrix_err_lsb);
  EXPECT_LE(s.n_bound_lsb, c.nonlinear_effects_err_lsb);
}

TEST(SerialChainFixed, CertificateBoundsWhatEachArmReaches) {
  expect_certificate<20>("PUMA+drives", model::puma560_with_drives_description(), 21);
  expect_certificate<23>("R-P-R", rpr_description(), 22);
  expect_certificate<20>("SCARA chain", model::scara_chain_description(model::ScaraPhysical{}), 23);
}

// A chain whose box cannot be met in int32 gets no format.
TEST(SerialChainFixed, ACertificateRefusesRangesBeyondInt32) {
  model::ChainDescription<3> d = rpr_description();
  for (auto& l : d.links) {
    l.mass *= 1e8;
    l.inertia.xx *= 1e8;
    l.inertia.yy *= 1e8;
    l.inertia.zz *= 1e8;
    l.inertia.xy *= 1e8;
  }
  EXPECT_EQ(analysis::choose_chain_frac_bits(d, kMargin, 1), 0);
  EXPECT_FALSE(analysis::certify_chain(d, 1, 1).fits());
}

}  // namespace
