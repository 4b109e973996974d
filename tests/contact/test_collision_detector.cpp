// The collision detector (contact/collision_detector.hpp): thresholds, debounce, hysteresis,
// the two levels, the Cartesian level, isolation, event contents, configuration errors, and
// bit-exact determinism, in double and Q16.16 (every behaviour test runs in both).
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>
#include <vector>

#include "nldo/contact/collision_detector.hpp"
#include "nldo/fixed/q.hpp"
#include "nldo/model/chain_jacobian.hpp"
#include "nldo/model/puma560.hpp"

namespace {

namespace contact = nldo::contact;
using nldo::StepError;
using nldo::Vec;
constexpr int kN = 3;

template <class S>
class Detector : public ::testing::Test {};
using Scalars = ::testing::Types<double, nldo::fixed::Q<16>>;
TYPED_TEST_SUITE(Detector, Scalars);

template <class S>
Vec<S, kN> vec(double a, double b, double c) {
  Vec<S, kN> v;
  v << S(a), S(b), S(c);
  return v;
}

contact::DetectorConfig<kN> base_config() {
  contact::DetectorConfig<kN> c;
  c.level[0].static_part << 2.0, 1.5, 1.0;
  c.level[1].static_part << 6.0, 4.5, 3.0;
  c.level[0].velocity_gain << 1.0, 1.0, 0.5;
  c.level[1].velocity_gain << 2.0, 2.0, 1.0;
  c.level[0].model_gain << 0.125, 0.125, 0.125;  // exact in Q16.16: thresholds below are exact
  c.level[1].model_gain << 0.25, 0.25, 0.25;
  c.level[0].force = 20.0;
  c.level[1].force = 60.0;
  c.debounce_samples = 3;
  c.release_samples = 4;
  c.release_ratio = 0.5;
  c.estimator = contact::EstimatorId::kMomentumObserver;
  return c;
}

template <class S>
int count(const contact::DetectorStep<S, kN>& s, contact::ContactLevel l, contact::EventKind k) {
  int n = 0;
  for (int i = 0; i < s.event_count; ++i)
    if (s.events[i].level == l && s.events[i].kind == k) ++n;
  return n;
}

// th = static + velocity_gain |qd| + model_gain |tau|: joint 0's contact threshold at
// qd = 1, tau = 8 is 2 + 1 + 1 = 4. Values just above and just below it (by 1/64, many LSB of
// Q16.16 and exact in both) trigger or do not, with debounce 1.
TYPED_TEST(Detector, ThresholdHasStaticVelocityAndModelParts) {
  using S = TypeParam;
  auto c = base_config();
  c.debounce_samples = 1;
  contact::CollisionDetector<S, kN> det;
  ASSERT_TRUE(det.configure(c).ok());
  const auto qd = vec<S>(-1.0, 0.0, 0.0), tau = vec<S>(8.0, 0.0, 0.0);
  auto below = det.step(0, vec<S>(4.0 - 1.0 / 64, 0, 0), qd, tau);
  EXPECT_EQ(below.event_count, 0);
  EXPECT_EQ(below.isolated_link, -1);
  auto above = det.step(1, vec<S>(-(4.0 + 1.0 / 64), 0, 0), qd, tau);
  ASSERT_EQ(above.event_count, 1);
  EXPECT_EQ(above.events[0].joint, 0);
  EXPECT_EQ(above.events[0].level, contact::ContactLevel::kContact);
  EXPECT_EQ(static_cast<double>(above.events[0].threshold), 4.0);
  EXPECT_EQ(static_cast<double>(above.events[0].value), 4.0 + 1.0 / 64);
  // The same value at rest with no torque is far above the static part alone; at high speed
  // (qd = 5: threshold 2 + 5 + 1 = 8) it is below.
  contact::CollisionDetector<S, kN> fast;
  ASSERT_TRUE(fast.configure(c).ok());
  EXPECT_EQ(fast.step(0, vec<S>(4.5, 0, 0), vec<S>(5.0, 0, 0), tau).event_count, 0);
  EXPECT_EQ(fast.step(1, vec<S>(4.5, 0, 0), vec<S>(0.0, 0, 0), vec<S>(0, 0, 0)).event_count, 1);
}

// Debounce: debounce - 1 samples above then one below restart the count; the onset comes on
// the debounce-th consecutive sample.
TYPED_TEST(Detector, DebounceNeedsConsecutiveSamples) {
  using S = TypeParam;
  contact::CollisionDetector<S, kN> det;
  ASSERT_TRUE(det.configure(base_config()).ok());
  const auto zero = vec<S>(0, 0, 0), high = vec<S>(0, 2.0, 0);  // joint 1: th 1.5
  std::uint32_t k = 0;
  for (int i = 0; i < 2; ++i) EXPECT_EQ(det.step(k++, high, zero, zero).event_count, 0);
  EXPECT_EQ(det.step(k++, zero, zero, zero).event_count, 0);
  for (int i = 0; i < 2; ++i) EXPECT_EQ(det.step(k++, high, zero, zero).event_count, 0);
  const auto s = det.step(k, high, zero, zero);
  ASSERT_EQ(s.event_count, 1);
  EXPECT_EQ(s.events[0].sample, k);
  EXPECT_EQ(s.events[0].kind, contact::EventKind::kOnset);
  EXPECT_TRUE(s.contact);
  EXPECT_FALSE(s.collision);
  EXPECT_EQ(det.counters().onsets[0], 1u);
}

// Hysteresis: once active, values between release_ratio * th and th keep it active for ever;
// release_samples consecutive samples below release_ratio * th release it.
TYPED_TEST(Detector, HysteresisHoldsThenReleases) {
  using S = TypeParam;
  contact::CollisionDetector<S, kN> det;
  ASSERT_TRUE(det.configure(base_config()).ok());
  const auto zero = vec<S>(0, 0, 0);
  std::uint32_t k = 0;
  for (int i = 0; i < 3; ++i) det.step(k++, vec<S>(0, 0, 1.5), zero, zero);  // joint 2: th 1
  ASSERT_TRUE(det.active(contact::ContactLevel::kContact, 2));
  for (int i = 0; i < 50; ++i) {  // 0.6 is inside the band (0.5, 1)
    const auto s = det.step(k++, vec<S>(0, 0, 0.6), zero, zero);
    EXPECT_EQ(s.event_count, 0);
    EXPECT_TRUE(s.contact);
  }
  for (int i = 0; i < 3; ++i)
    EXPECT_EQ(det.step(k++, vec<S>(0, 0, 0.4), zero, zero).event_count, 0);
  EXPECT_EQ(det.step(k++, vec<S>(0, 0, 0.6), zero, zero).event_count, 0);  // count restarts
  for (int i = 0; i < 3; ++i)
    EXPECT_EQ(det.step(k++, vec<S>(0, 0, 0.4), zero, zero).event_count, 0);
  const auto s = det.step(k, vec<S>(0, 0, 0.4), zero, zero);
  ASSERT_EQ(s.event_count, 1);
  EXPECT_EQ(s.events[0].kind, contact::EventKind::kRelease);
  EXPECT_EQ(s.events[0].sample, k);
  EXPECT_FALSE(s.contact);
  EXPECT_EQ(det.counters().releases[0], 1u);
}

// Between the levels only the contact level fires; above both, both fire in the same sample.
TYPED_TEST(Detector, TwoLevelsAreIndependentChannels) {
  using S = TypeParam;
  auto c = base_config();
  c.debounce_samples = 1;
  contact::CollisionDetector<S, kN> det;
  ASSERT_TRUE(det.configure(c).ok());
  const auto zero = vec<S>(0, 0, 0);
  const auto mid = det.step(0, vec<S>(3.0, 0, 0), zero, zero);  // contact 2, collision 6
  EXPECT_EQ(count(mid, contact::ContactLevel::kContact, contact::EventKind::kOnset), 1);
  EXPECT_EQ(count(mid, contact::ContactLevel::kCollision, contact::EventKind::kOnset), 0);
  const auto both = det.step(1, vec<S>(7.0, 0, 5.0), zero, zero);
  EXPECT_EQ(count(both, contact::ContactLevel::kContact, contact::EventKind::kOnset),
            1);  // joint 2
  EXPECT_EQ(count(both, contact::ContactLevel::kCollision, contact::EventKind::kOnset), 2);
  EXPECT_TRUE(both.collision);
}

// The Cartesian channel on |f|, with the wrench copied into the event.
TYPED_TEST(Detector, CartesianForceLevel) {
  using S = TypeParam;
  auto c = base_config();
  c.debounce_samples = 1;
  contact::CollisionDetector<S, kN> det;
  ASSERT_TRUE(det.configure(c).ok());
  const auto zero = vec<S>(0, 0, 0);
  Vec<S, 6> w;
  w << S(12.0), S(-15.0), S(0.0), S(1.0), S(0.0), S(0.0);  // |f| = 19.2: below 20
  EXPECT_EQ(det.step(0, zero, zero, zero, &w).event_count, 0);
  w(2) = S(15.0);  // |f| = sqrt(594) = 24.37
  const auto s = det.step(1, zero, zero, zero, &w);
  ASSERT_EQ(s.event_count, 1);
  const auto& e = s.events[0];
  EXPECT_EQ(e.source, contact::EventSource::kCartesian);
  EXPECT_EQ(e.joint, -1);
  EXPECT_EQ(e.estimator, contact::EstimatorId::kMomentumObserver);
  EXPECT_TRUE(s.has_wrench);
  EXPECT_EQ(s.wrench, w);
  // |f| = s sqrt(sum u_i^2), u_i = f_i / s with s = 64 (the power of two above 60: exact). In
  // Q16.16 u_i rounds by 1/2 LSB, u_i^2 by |u_i| + 1/2 LSB, so the sum by sum |u_i| + 3/2 LSB;
  // the sqrt divides that by 2 sqrt(sum) and rounds (1/2 LSB); times s, one more 1/2 LSB.
  const double f = std::sqrt(594.0), sc = 64.0;
  const double lsb = std::is_same_v<S, double> ? 1e-13 : std::ldexp(1.0, -16);
  const double sum_u = (12.0 + 15.0 + 15.0) / sc;
  EXPECT_NEAR(static_cast<double>(e.value), f,
              (sc * ((sum_u + 1.5) / (2 * f / sc) + 0.5) + 0.5) * lsb);
  // Forces far above the scale are clipped at 16 s per component, never saturated.
  w << S(3000.0), S(0), S(0), S(0), S(0), S(0);
  nldo::fixed::reset_counters();
  const auto big = det.step(2, zero, zero, zero, &w);
  EXPECT_EQ(big.error, StepError::kNone);
  EXPECT_EQ(nldo::fixed::counters().saturations, 0u);
}

// Isolation on a real torque pattern: a force on PUMA link k (tau = J_k^T f) gives zero torque
// at the joints after k, so the most distal joint above its threshold is k when |tau_k| is
// above its threshold.
TYPED_TEST(Detector, IsolatesTheLinkFromTheTorquePattern) {
  using S = TypeParam;
  const auto desc = nldo::model::puma560_description();
  const nldo::model::SerialChain<6, double> chain(desc);
  const nldo::model::ChainJacobian<6, double> jac(desc);
  nldo::model::SerialChain<6, double>::Data d;
  contact::DetectorConfig<6> c;
  c.level[0].static_part = Vec<double, 6>::Constant(0.5);
  c.level[1].static_part = Vec<double, 6>::Constant(5.0);
  c.debounce_samples = 1;
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  int checked = 0;
  for (int trial = 0; trial < 300; ++trial) {
    contact::CollisionDetector<S, 6> det;
    ASSERT_TRUE(det.configure(c).ok());
    Vec<double, 6> q;
    for (int i = 0; i < 6; ++i) q(i) = 1.5 * u(rng);
    chain.update_configuration(d, q);
    const int link = trial % 6;
    nldo::Mat<double, 6, 6> J;
    ASSERT_EQ(jac.jacobian(d, link, {0.1 * u(rng), 0.1 * u(rng), 0.1 * u(rng)}, J),
              nldo::model::JacobianError::kNone);
    Vec<double, 6> w;
    w << 40 * u(rng), 40 * u(rng), 40 * u(rng), 0, 0, 0;
    const Vec<double, 6> tau = J.transpose() * w;
    if (std::fabs(tau(link)) < 0.6) continue;  // the joint of the link itself must show it
    ++checked;
    Vec<S, 6> tq, zero;
    for (int i = 0; i < 6; ++i) {
      tq(i) = S(tau(i));
      zero(i) = S(0.0);
    }
    const auto s = det.step(0, tq, zero, zero);
    EXPECT_EQ(s.isolated_link, link) << "trial " << trial;
    ASSERT_GE(s.event_count, 1);
    EXPECT_EQ(s.events[0].isolated_link, link);
  }
  EXPECT_GT(checked, 200);
}

TYPED_TEST(Detector, RejectsNonFiniteInputWithoutChangingState) {
  using S = TypeParam;
  if constexpr (std::is_same_v<S, double>) {
    contact::CollisionDetector<S, kN> det;
    ASSERT_TRUE(det.configure(base_config()).ok());
    const auto zero = vec<S>(0, 0, 0), high = vec<S>(0, 2.0, 0);
    det.step(0, high, zero, zero);
    det.step(1, high, zero, zero);
    const auto bad = det.step(2, vec<S>(std::nan(""), 0, 0), zero, zero);
    EXPECT_EQ(bad.error, StepError::kNonFiniteInput);
    EXPECT_EQ(det.counters().rejected_inputs, 1u);
    EXPECT_EQ(det.step(3, high, zero, zero).event_count, 1) << "the debounce count survived";
  } else {
    GTEST_SKIP() << "a Q value is always finite";
  }
}

TEST(DetectorConfig, EveryFaultHasACodeAndADetail) {
  contact::CollisionDetector<double, kN> det;
  auto expect = [&](const contact::DetectorConfig<kN>& c, contact::DetectorConfigError code,
                    const char* fragment) {
    const auto e = det.configure(c);
    EXPECT_EQ(e.code, code);
    EXPECT_NE(std::strstr(e.detail.c_str(), fragment), nullptr) << e.detail.c_str();
  };
  auto c = base_config();
  c.level[1].velocity_gain(2) = -1.0;
  expect(c, contact::DetectorConfigError::kBadThreshold, "level[collision].velocity_gain[2]");
  c = base_config();
  c.level[0].static_part(1) = 0.0;
  expect(c, contact::DetectorConfigError::kBadThreshold, "level[contact].static_part[1]");
  c = base_config();
  c.level[1].static_part(0) = 1.0;
  expect(c, contact::DetectorConfigError::kLevelsNotOrdered, "joint 0");
  c = base_config();
  c.level[1].force = 0.0;
  expect(c, contact::DetectorConfigError::kLevelsNotOrdered, "force");
  c = base_config();
  c.debounce_samples = 0;
  expect(c, contact::DetectorConfigError::kBadDebounce, "debounce");
  c = base_config();
  c.release_ratio = 1.5;
  expect(c, contact::DetectorConfigError::kBadReleaseRatio, "release_ratio");
  EXPECT_TRUE(det.configure(base_config()).ok());
}

// The same seeded sequence (bursts of contact-sized torques and forces) through two Q16.16
// detectors: identical events, bit for bit.
TEST(DetectorFixedPoint, RunsAreBitIdentical) {
  using Q = nldo::fixed::Q<16>;
  auto run = [](std::vector<contact::ContactEvent<Q>>& events) {
    contact::CollisionDetector<Q, kN> det;
    EXPECT_TRUE(det.configure(base_config()).ok());
    std::mt19937 rng(11);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    for (std::uint32_t k = 0; k < 5000; ++k) {
      const double burst = (k / 200) % 3 == 1 ? 6.0 : 0.5;
      Vec<Q, kN> t, v, tau;
      for (int i = 0; i < kN; ++i) {
        t(i) = Q(burst * u(rng));
        v(i) = Q(2.0 * u(rng));
        tau(i) = Q(20.0 * u(rng));
      }
      Vec<Q, 6> w;
      for (int i = 0; i < 6; ++i) w(i) = Q(10.0 * burst * u(rng));
      const auto s = det.step(k, t, v, tau, &w);
      EXPECT_EQ(s.error, StepError::kNone);
      for (int i = 0; i < s.event_count; ++i) events.push_back(s.events[i]);
    }
  };
  std::vector<contact::ContactEvent<Q>> a, b;
  run(a);
  run(b);
  ASSERT_EQ(a.size(), b.size());
  EXPECT_GT(a.size(), 20u);
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].sample, b[i].sample);
    EXPECT_EQ(a[i].joint, b[i].joint);
    EXPECT_EQ(a[i].kind, b[i].kind);
    EXPECT_EQ(a[i].level, b[i].level);
    EXPECT_EQ(a[i].value.raw(), b[i].value.raw());
    EXPECT_EQ(a[i].threshold.raw(), b[i].threshold.raw());
    EXPECT_EQ(a[i].isolated_link, b[i].isolated_link);
  }
}

}  // namespace
