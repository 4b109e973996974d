// The general chain's whole control step in fixed point, closed loop: the PUMA 560 with drives
// (SerialChain<6, Q<F>>, F certified by analysis::choose_chain_frac_bits) under the proposed
// NLDO with the designed gain Y = 23.2 I (docs/design-tool.md), against a double plant that
// carries a payload the controller does not know and joint friction, over a manoeuvre through
// a large part of the workspace. The fixed-point loop must track and estimate like the double
// loop (RMS within 1 %), with no saturation, and two runs must be bit-identical.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <type_traits>

#include "nldo/analysis/chain_certificate.hpp"
#include "nldo/control/joint_controller.hpp"
#include "nldo/fixed/q.hpp"
#include "nldo/model/puma560.hpp"
#include "nldo/observer/special_cases.hpp"
#include "nldo_hal/sim/pick_and_place.hpp"
#include "nldo_sim/puma_plant.hpp"

namespace {

using nldo::Vec;
namespace model = nldo::model;
using Vec6 = Vec<double, 6>;

constexpr double kDt = 1e-3;
constexpr double kDuration = 4.0;  // 3 s manoeuvre, then 1 s holding the target
constexpr double kManoeuvre = 3.0;
constexpr int kCertifiedF = 20;  // checked below against the certificate (margin 2, 3^6 boxes)
using QChain = nldo::fixed::Q<kCertifiedF>;

// The plant (the arm with drives, a 2 kg payload 0.1 m beyond the flange, viscous + smooth
// Coulomb joint friction), the lumped disturbance and the manoeuvre's target are the PUMA
// study's (nldo_sim/puma_plant.hpp).
namespace puma = nldo::sim::puma;

struct LoopResult {
  Vec6 rms_position = Vec6::Zero();     // RMS(q_ref - q)
  Vec6 rms_disturbance = Vec6::Zero();  // RMS(tau_d - tau_d^), tau_d the lumped disturbance
  Vec6 rms_tau_d = Vec6::Zero();
  std::uint64_t digest = 1469598103934665603ULL;  // FNV-1a over every raw output (Q only)
  std::uint32_t saturations = 0, faults = 0;
};

void digest_add(std::uint64_t& h, std::int32_t v) {
  for (int i = 0; i < 4; ++i) {
    h ^= (static_cast<std::uint32_t>(v) >> (8 * i)) & 0xFFu;
    h *= 1099511628211ULL;
  }
}

template <class Scalar>
LoopResult run_loop() {
  using Chain = model::SerialChain<6, Scalar>;
  using V = Vec<Scalar, 6>;
  const Chain chain(model::puma560_with_drives_description());
  nldo::control::JointController<Chain> ctl(chain);
  typename nldo::control::JointController<Chain>::Config cfg;
  cfg.gains.kp = V::Constant(nldo::from_double<Scalar>(100.0));  // 10 rad/s, critically damped
  cfg.gains.kv = V::Constant(nldo::from_double<Scalar>(20.0));
  cfg.observer.y = nldo::observer::scalar_gain<6>(23.2);
  EXPECT_EQ(ctl.configure(cfg), nldo::observer::ConfigError::kNone);

  puma::PumaPlant plant(puma::Payload{}, puma::JointFriction{}, 10);
  puma::LumpedDisturbance lumped_disturbance;
  LoopResult r;
  if constexpr (!std::is_floating_point_v<Scalar>) nldo::fixed::reset_counters();
  int n = 0;
  for (int k = 0; k * kDt <= kDuration; ++k) {
    const auto s = plant.state();
    const auto ref = nldo::sim::pick_and_place<6>(puma::manoeuvre_target(), kManoeuvre, k * kDt);
    nldo::control::Reference<Scalar, 6> rs;
    rs.q = ref.q.cast<Scalar>();
    rs.qd = ref.qd.cast<Scalar>();
    rs.qdd = ref.qdd.cast<Scalar>();
    const auto out = ctl.step(V(s.q.cast<Scalar>()), V(s.qd.cast<Scalar>()), rs);
    if (out.error != nldo::StepError::kNone) ++r.faults;
    const Vec6 u = out.torque_command.template cast<double>();
    // The lumped disturbance the observer estimates, M^ qdd + N^ - u with the controller's
    // nominal model and the plant's true acceleration at this sample.
    const Vec6 tau_d = lumped_disturbance(plant, s.q, s.qd, u);
    const Vec6 e = ref.q - s.q, ed = tau_d - out.tau_hat.template cast<double>();
    r.rms_position += e.cwiseProduct(e);
    r.rms_disturbance += ed.cwiseProduct(ed);
    r.rms_tau_d += tau_d.cwiseProduct(tau_d);
    ++n;
    if constexpr (!std::is_floating_point_v<Scalar>)
      for (int i = 0; i < 6; ++i) {
        digest_add(r.digest, out.torque_command(i).raw());
        digest_add(r.digest, out.tau_hat(i).raw());
      }
    plant.advance(u, kDt);
  }
  r.rms_position = (r.rms_position / n).cwiseSqrt();
  r.rms_disturbance = (r.rms_disturbance / n).cwiseSqrt();
  r.rms_tau_d = (r.rms_tau_d / n).cwiseSqrt();
  if constexpr (!std::is_floating_point_v<Scalar>) r.saturations = nldo::fixed::counters().saturations;
  return r;
}

void print(const char* name, const LoopResult& r) {
  std::printf("%-8s RMS q error (rad)", name);
  for (int i = 0; i < 6; ++i) std::printf(" %.4e", r.rms_position(i));
  std::printf("\n%-8s RMS tau_d error   ", "");
  for (int i = 0; i < 6; ++i) std::printf(" %.4e", r.rms_disturbance(i));
  std::printf("\n");
}

TEST(ChainFixedLoop, TheCertifiedFormatIsTheOneUsed) {
  EXPECT_EQ(nldo::analysis::choose_chain_frac_bits(model::puma560_with_drives_description(), 2.0, 3), kCertifiedF);
}

TEST(ChainFixedLoop, PumaInQTracksAndEstimatesLikeDouble) {
  const LoopResult d = run_loop<double>();
  const LoopResult f = run_loop<float>();
  const LoopResult q = run_loop<QChain>();
  print("double", d);
  print("float", f);
  print("Q<20>", q);
  std::printf("RMS tau_d (N.m)  ");
  for (int i = 0; i < 6; ++i) std::printf(" %.4e", d.rms_tau_d(i));
  std::printf("\nQ<20> digest %016llx, %u saturations\n", static_cast<unsigned long long>(q.digest), q.saturations);
  EXPECT_EQ(d.faults, 0u);
  EXPECT_EQ(q.faults, 0u);
  EXPECT_EQ(q.saturations, 0u);
  // The comparison is not between two idle observers: the disturbance is large and the
  // estimate removes most of it. It lags where the disturbance changes faster than the
  // designed rate (2 /s for Y = 23.2 I): on joints 1 and 2 the error is about a fifth of it.
  for (int i = 0; i < 6; ++i) EXPECT_LT(3.0 * d.rms_disturbance(i), d.rms_tau_d(i)) << "joint " << i + 1;
  double worst_position = 0, worst_disturbance = 0;
  for (int i = 0; i < 6; ++i) {
    worst_position = std::fmax(worst_position, std::fabs(q.rms_position(i) / d.rms_position(i) - 1.0));
    worst_disturbance = std::fmax(worst_disturbance, std::fabs(q.rms_disturbance(i) / d.rms_disturbance(i) - 1.0));
  }
  std::printf("Q<20> against double: RMS q error within %.3f %%, RMS tau_d error within %.3f %%\n", 100 * worst_position,
              100 * worst_disturbance);
  // The acceptance figure of the fixed-point chain: RMS tracking and disturbance errors within
  // 1 % of the double loop's, per joint.
  for (int i = 0; i < 6; ++i) {
    EXPECT_NEAR(q.rms_position(i), d.rms_position(i), 0.01 * d.rms_position(i)) << "joint " << i + 1;
    EXPECT_NEAR(q.rms_disturbance(i), d.rms_disturbance(i), 0.01 * d.rms_disturbance(i)) << "joint " << i + 1;
  }
}

TEST(ChainFixedLoop, TwoFixedPointRunsAreBitIdentical) {
  const LoopResult a = run_loop<QChain>();
  const LoopResult b = run_loop<QChain>();
  EXPECT_EQ(a.digest, b.digest);
  EXPECT_EQ(a.rms_position, b.rms_position);
}

}  // namespace
