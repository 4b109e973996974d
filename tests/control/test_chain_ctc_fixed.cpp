// The computed torque (62) of a SerialChain in fixed point against double, within the bound
// derived by analysis::computed_torque_bound (nldo/analysis/step_error_bound.hpp), at 1,000
// seeded states per arm spanning the design tool's CTC box (docs/design-tool.md: the tracking
// error |e| <= 0.1, |e'| <= the velocity limit, |qdd_ref| <= twice it, Kp = 400, Kv = 40), in
// the certified formats (PUMA Q<18> and the firmware's Q<20>, R-P-R Q<16>, SCARA chain Q<17>).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>

#include "model/test_chains.hpp"
#include "nldo/analysis/step_error_bound.hpp"
#include "nldo/control/computed_torque.hpp"
#include "nldo/fixed/q.hpp"
#include "nldo/model/puma560.hpp"
#include "nldo/model/scara_chain.hpp"

namespace {

using nldo::Vec;
namespace model = nldo::model;
namespace analysis = nldo::analysis;
namespace control = nldo::control;

// The design tool's default CTC box and gains (host_sim/design/design.cpp, finalize_spec).
constexpr double kKp = 400.0, kKv = 40.0, kErrorMax = 0.1;

template <int F, int N>
void ctc_within_bound(const char* name, const model::ChainDescription<N>& desc, unsigned seed) {
  using Q = nldo::fixed::Q<F>;
  const double lsb = std::ldexp(1.0, -F);
  const model::SerialChain<N, Q> chain_q(desc);
  const model::SerialChain<N, double> chain_d(desc);
  const model::SerialChain<N, float> chain_f(desc);  // for comparison (no bound derived here)
  typename model::SerialChain<N, Q>::Data dq;
  typename model::SerialChain<N, double>::Data dd;
  typename model::SerialChain<N, float>::Data dfl;
  nldo::test::Sampler<N> sampler(desc, seed);
  std::mt19937 rng(seed + 1000);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  const Vec<double, N> kp = Vec<double, N>::Constant(kKp), kv = Vec<double, N>::Constant(kKv);
  control::ComputedTorqueGains<Q, N> gq;
  gq.kp = kp.template cast<Q>();
  gq.kv = kv.template cast<Q>();
  control::ComputedTorqueGains<double, N> gd;
  gd.kp = kp;
  gd.kv = kv;
  control::ComputedTorqueGains<float, N> gf;
  gf.kp = kp.template cast<float>();
  gf.kv = kv.template cast<float>();
  double float_worst = 0, worst = 0, worst_bound = 0, worst_ratio = 0, torque_max = 0, magnitude = 0;
  int violations = 0, uncertified = 0;
  nldo::fixed::reset_counters();
  for (int k = 0; k < 1000; ++k) {
    const Vec<double, N> q0 = sampler.position(), qd0 = sampler.velocity();
    Vec<double, N> e, ed, qdd;
    for (int i = 0; i < N; ++i) {
      e(i) = kErrorMax * unit(rng);
      ed(i) = desc.links[i].velocity_max * unit(rng);
      qdd(i) = 2.0 * desc.links[i].velocity_max * unit(rng);
    }
    const Vec<Q, N> q = q0.template cast<Q>(), qd = qd0.template cast<Q>();
    control::Reference<Q, N> rq;
    rq.q = Vec<double, N>(q0 + e).template cast<Q>();
    rq.qd = Vec<double, N>(qd0 + ed).template cast<Q>();
    rq.qdd = qdd.template cast<Q>();
    // The double reference on the same Q inputs.
    const Vec<double, N> qe = q.template cast<double>(), qde = qd.template cast<double>();
    control::Reference<double, N> rd;
    rd.q = rq.q.template cast<double>();
    rd.qd = rq.qd.template cast<double>();
    rd.qdd = rq.qdd.template cast<double>();
    model::DynamicsTerms<Q, N> tq;
    model::DynamicsTerms<double, N> td;
    model::compute_terms(chain_q, dq, q, qd, tq);
    model::compute_terms(chain_d, dd, qe, qde, td);
    const Vec<double, N> uq = control::computed_torque(tq, gq, rq, q, qd).template cast<double>();
    const Vec<double, N> ud = control::computed_torque(td, gd, rd, qe, qde);
    model::DynamicsTerms<float, N> tf;
    const Vec<float, N> qf = qe.template cast<float>(), qdf = qde.template cast<float>();
    model::compute_terms(chain_f, dfl, qf, qdf, tf);
    control::Reference<float, N> rf;
    rf.q = rd.q.template cast<float>();
    rf.qd = rd.qd.template cast<float>();
    rf.qdd = rd.qdd.template cast<float>();
    const Vec<double, N> uf = control::computed_torque(tf, gf, rf, qf, qdf).template cast<double>();
    float_worst = std::fmax(float_worst, (uf - ud).cwiseAbs().maxCoeff());
    const analysis::CtcErrorBound<N> b = analysis::computed_torque_bound(desc, F, kp, kv, rd, qe, qde);
    if (!b.fits) ++uncertified;
    magnitude = std::fmax(magnitude, b.max_magnitude);
    for (int i = 0; i < N; ++i) {
      const double err = std::fabs(uq(i) - ud(i));
      // The double reference: ~N^2 + 300 operations on values below 1e4 (2.2e-16 relative
      // each): below 1e-9, an upper bound on its own error.
      if (err > b.err(i) + 1e-9) ++violations;
      worst = std::fmax(worst, err / lsb);
      worst_bound = std::fmax(worst_bound, b.err(i) / lsb);
      worst_ratio = std::fmax(worst_ratio, err / b.err(i));
      torque_max = std::fmax(torque_max, std::fabs(ud(i)));
    }
  }
  std::printf("%-12s Q<%d> CTC: err max %6.2f LSB (bound %8.2f, measured/bound <= %.3f); |tau| <= %.1f, "
              "any value <= %.1f of range %.0f\n",
              name, F, worst, worst_bound, worst_ratio, torque_max, magnitude, std::ldexp(1.0, 31 - F));
  std::printf("%-12s Q<%d> CTC: max |tau - double| %.3e N.m; float %.3e N.m (Q / float = %.0f)\n", name, F, worst * lsb,
              float_worst, worst * lsb / float_worst);
  EXPECT_EQ(violations, 0) << name << " Q<" << F << ">";
  EXPECT_EQ(uncertified, 0) << name << " Q<" << F << ">: a state whose ranges do not fit the format";
  EXPECT_EQ(nldo::fixed::counters().saturations, 0u) << name << " Q<" << F << ">";
  EXPECT_GT(worst, 0.0);
}

TEST(ChainComputedTorqueFixed, PumaWithinTheDerivedBound) {
  ctc_within_bound<18>("PUMA+drives", model::puma560_with_drives_description(), 41);
  ctc_within_bound<20>("PUMA+drives", model::puma560_with_drives_description(), 42);
}
TEST(ChainComputedTorqueFixed, RprWithinTheDerivedBound) { ctc_within_bound<16>("R-P-R", nldo::test::rpr_description(), 43); }
TEST(ChainComputedTorqueFixed, ScaraChainWithinTheDerivedBound) {
  ctc_within_bound<17>("SCARA chain", model::scara_chain_description(model::ScaraPhysical{}), 44);
}

}  // namespace
