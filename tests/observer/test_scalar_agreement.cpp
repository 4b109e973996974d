// The same observer and controller code in float and in Q16.16 against double, with
// tolerances derived from the quantisation step, and fixed-point determinism.
#include "nldo/fixed.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <type_traits>
#include <vector>

#include "support/scara_fixture.hpp"

namespace nldo::test {
namespace {

using Q16 = fixed::Q<16>;
constexpr double kLsb = 1.0 / 65536.0;  // Q16.16 step
constexpr double kTs = 1e-3;  // sample period (1 kHz)

struct Sample {
  Vec4 q, qd, u;          // plant state and applied torque at sample k (from the double run)
  Vec4 tau_hat;           // double observer's estimate at k
  control::Reference<double, 4> ref;
};

// The proposed NLDO closed loop in double with a constant disturbance, recorded per sample.
std::vector<Sample> record_double_run(double duration_s) {
  const model::Scara<double> scara;
  control::JointController<model::Scara<double>> ctl(scara);
  control::JointController<model::Scara<double>>::Config cfg;
  cfg.gains.kp = Vec4::Constant(2.0);
  cfg.gains.kv = Vec4::Constant(1.5);
  cfg.observer.y = observer::scalar_gain<4>(95.8);
  EXPECT_EQ(ctl.configure(cfg), observer::ConfigError::kNone);
  sim::RigidPlant<model::Scara<double>> plant(scara);
  const Vec4 dist(3.0, -2.0, 4.0, 0.5);
  std::vector<Sample> log;
  for (int k = 0; k * kTs <= duration_s; ++k) {
    const auto s = plant.state();
    Sample smp;
    smp.ref = sim::pick_and_place<4>(kScaraFinal, kScaraDuration, k * kTs);
    const auto out = ctl.step(s.q, s.qd, smp.ref);
    smp.q = s.q;
    smp.qd = s.qd;
    smp.u = out.torque_command;
    smp.tau_hat = out.tau_hat;
    log.push_back(smp);
    plant.advance(out.torque_command, kTs, 10, [&](double, const Vec4&, const Vec4&) { return dist; });
  }
  return log;
}

// Replays the recorded (q, qd, u) through an observer in Scalar and returns the largest
// per-joint deviation of its estimate from the double observer's, over all samples.
template <class Scalar>
double replay_observer_max_error(const std::vector<Sample>& log) {
  const model::Scara<Scalar> scara;
  typename model::Scara<Scalar>::Data d;
  observer::DisturbanceObserver<Scalar, 4> obs;
  observer::ObserverConfig<4> cfg;
  cfg.y = observer::scalar_gain<4>(95.8);
  EXPECT_EQ(obs.configure(cfg), observer::ConfigError::kNone);
  double worst = 0.0;
  for (const Sample& s : log) {
    const Vec<Scalar, 4> q = s.q.cast<Scalar>(), qd = s.qd.cast<Scalar>(), u = s.u.cast<Scalar>();
    const Vec4 est = obs.estimate(qd).template cast<double>();
    worst = std::fmax(worst, (est - s.tau_hat).cwiseAbs().maxCoeff());
    EXPECT_EQ(obs.update(scara, d, q, qd, u), StepError::kNone);
  }
  return worst;
}

// Error model of the replayed observer in a format with step `lsb` (round to nearest):
//  (a) inputs: qd is quantised by lsb/2, which enters tau_d^ = z + Y qd directly: y lsb/2;
//  (b) per-step rounding injected straight into z (four products dtY_ij w_j, each <= lsb/2,
//      and the add): 2.5 lsb per step. The slowest mode of the error recursion
//      e+ = (I - dt Y M^-1) e contracts by dt y / sigma2 per step, so it accumulates to at most
//      2.5 lsb * sigma2 / (dt y);
//  (c) rounding in r = N^ - u - tau_d^ and in the solve: an error dr in r enters z as
//      dt Y M^-1 dr, i.e. mu dr per step in the mode of M^ with eigenvalue lambda, where
//      mu = dt y / lambda and the mode's multiplier is 1 - mu. A bounded (worst-case
//      alternating) injection settles at mu dr / (1 - |1 - mu|): dr for the modes with mu < 1,
//      mu / (2 - mu) dr = 5.04 dr for the ringing joint-4 mode (mu = dt y / sigma1 = 1.669);
//      dr <= y lsb/2 (qd quantisation inside tau_d^) + 8 lsb (products in N^, Y qd, subtraction);
//  (d) the solve's relative error: M^ entries carry lsb/2, so M^-1 r has relative error up to
//      cond(M^) lsb / (2 sigma1) = 261 * lsb / 0.115; times |w| dt y over the slow-mode
//      accumulation this is below 1 % of (b)+(c) for |r| <= 60 N.m and is folded into a 2x margin.
double q_observer_bound(double lsb, double y, double sigma1, double sigma2) {
  const double a = y * lsb / 2.0;
  const double b = 2.5 * lsb * sigma2 / (kTs * y);
  const double dr = y * lsb / 2.0 + 8.0 * lsb;
  const double mu = kTs * y / sigma1;
  const double c = dr * (mu > 1.0 ? mu / (2.0 - mu) : 1.0);
  return 2.0 * (a + b + c);
}

class ScalarAgreement : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { log_ = new std::vector<Sample>(record_double_run(3.0)); }
  static void TearDownTestSuite() { delete log_; }
  static std::vector<Sample>* log_;
};
std::vector<Sample>* ScalarAgreement::log_ = nullptr;

TEST_F(ScalarAgreement, FixedPointObserverTracksDoubleWithinQuantisationBound) {
  const model::Scara<double> scara;
  double sigma1 = 0, sigma2 = 0;
  scara_inertia_bounds(scara, sigma1, sigma2);
  const double bound = q_observer_bound(kLsb, 95.8, sigma1, sigma2);
  fixed::reset_counters();
  const double err = replay_observer_max_error<Q16>(*log_);
  std::printf("Q16.16 observer: max |tau_d^ - double| = %.3e N.m (%.0f LSB), bound %.3e (%.0f LSB)\n",
              err, err / kLsb, bound, bound / kLsb);
  EXPECT_LE(err, bound);
  EXPECT_GT(err, 0.0);  // it is really fixed point (a float-in-disguise would give ~1e-7)
  EXPECT_EQ(fixed::counters().saturations, 0u);
}

TEST_F(ScalarAgreement, FloatObserverTracksDoubleWithinRoundingBound) {
  // Same error model with the float step at the largest magnitude in the loop (|r| <= 64,
  // |z| <= 256): ulp(256) = 2^-15 bounds every rounding, so lsb = 2^-15 is an upper bound.
  const model::Scara<double> scara;
  double sigma1 = 0, sigma2 = 0;
  scara_inertia_bounds(scara, sigma1, sigma2);
  const double bound = q_observer_bound(std::ldexp(1.0, -15), 95.8, sigma1, sigma2);
  const double err = replay_observer_max_error<float>(*log_);
  std::printf("float observer: max |tau_d^ - double| = %.3e N.m, bound %.3e\n", err, bound);
  EXPECT_LE(err, bound);
}

TEST_F(ScalarAgreement, FixedPointComputedTorqueWithinProductRounding) {
  // u = M^ (qdd_ref + Kv e_v + Kp e) + N^: inputs quantised by lsb/2 (q, qd, refs), the
  // acceleration term carries (1 + Kv + Kp) lsb/2 + 3 roundings = 4.75 lsb; times
  // ||M row||_1 <= 14.9 + 4 products and N^ rounding (6 lsb) plus the gain of q in N^
  // (|dN/dq| <= p2 qd^2 <= 4.8 * 0.1 here): <= 14.9 * 4.75 + 10 = 81 lsb per joint.
  const model::Scara<Q16> sq;
  const model::Scara<double> sd;
  model::Scara<Q16>::Data dq;
  model::Scara<double>::Data dd;
  model::DynamicsTerms<Q16, 4> tq;
  model::DynamicsTerms<double, 4> td;
  control::ComputedTorqueGains<double, 4> gd;
  gd.kp = Vec4::Constant(2.0);
  gd.kv = Vec4::Constant(1.5);
  control::ComputedTorqueGains<Q16, 4> gq;
  gq.kp = gd.kp.cast<Q16>();
  gq.kv = gd.kv.cast<Q16>();
  double worst = 0.0;
  for (const Sample& s : *log_) {
    model::compute_terms(sd, dd, s.q, s.qd, td);
    model::compute_terms(sq, dq, Vec<Q16, 4>(s.q.cast<Q16>()), Vec<Q16, 4>(s.qd.cast<Q16>()), tq);
    control::Reference<Q16, 4> rq;
    rq.q = s.ref.q.cast<Q16>();
    rq.qd = s.ref.qd.cast<Q16>();
    rq.qdd = s.ref.qdd.cast<Q16>();
    const Vec4 uq = control::computed_torque(tq, gq, rq, Vec<Q16, 4>(s.q.cast<Q16>()), Vec<Q16, 4>(s.qd.cast<Q16>()))
                        .cast<double>();
    const Vec4 ud = control::computed_torque(td, gd, s.ref, s.q, s.qd);
    worst = std::fmax(worst, (uq - ud).cwiseAbs().maxCoeff());
  }
  std::printf("Q16.16 CTC: max |u - double| = %.1f LSB\n", worst / kLsb);
  EXPECT_LE(worst, 81.0 * kLsb);
}

std::uint64_t fnv1a(std::uint64_t h, std::int32_t v) {
  for (int i = 0; i < 4; ++i) {
    h ^= static_cast<std::uint64_t>((static_cast<std::uint32_t>(v) >> (8 * i)) & 0xFFu);
    h *= 1099511628211ULL;
  }
  return h;
}

// Closed-loop controller in Scalar against the double plant: the digest of every raw output
// (for Q) over the run, and the RMS tracking error of joint 2.
template <class Scalar>
std::uint64_t closed_loop_digest(double duration_s, double* rms_q2_error) {
  using V = Vec<Scalar, 4>;
  const model::Scara<Scalar> sq;
  const model::Scara<double> sd;
  control::JointController<model::Scara<Scalar>> ctl(sq);
  typename control::JointController<model::Scara<Scalar>>::Config cfg;
  cfg.gains.kp = Vec4::Constant(2.0).cast<Scalar>();
  cfg.gains.kv = Vec4::Constant(1.5).cast<Scalar>();
  cfg.observer.y = observer::scalar_gain<4>(95.8);
  EXPECT_EQ(ctl.configure(cfg), observer::ConfigError::kNone);
  sim::RigidPlant<model::Scara<double>> plant(sd);
  const Vec4 dist(3.0, -2.0, 4.0, 0.5);
  std::uint64_t h = 1469598103934665603ULL;
  double sum_sq = 0.0;
  int n = 0;
  for (int k = 0; k * kTs <= duration_s; ++k) {
    const auto s = plant.state();
    const auto ref = sim::pick_and_place<4>(kScaraFinal, kScaraDuration, k * kTs);
    control::Reference<Scalar, 4> rq;
    rq.q = ref.q.cast<Scalar>();
    rq.qd = ref.qd.cast<Scalar>();
    rq.qdd = ref.qdd.cast<Scalar>();
    const auto out = ctl.step(V(s.q.cast<Scalar>()), V(s.qd.cast<Scalar>()), rq);
    EXPECT_EQ(out.error, StepError::kNone);
    if constexpr (!std::is_floating_point_v<Scalar>) {
      for (int i = 0; i < 4; ++i) h = fnv1a(fnv1a(h, out.torque_command(i).raw()), out.tau_hat(i).raw());
    }
    sum_sq += (ref.q(1) - s.q(1)) * (ref.q(1) - s.q(1));
    ++n;
    plant.advance(out.torque_command.template cast<double>(), kTs, 10,
                  [&](double, const Vec4&, const Vec4&) { return dist; });
  }
  *rms_q2_error = std::sqrt(sum_sq / n);
  return h;
}

TEST(FixedPointDeterminism, TwoClosedLoopRunsAreBitIdentical) {
  double rms_a = 0, rms_b = 0, rms_double = 0;
  const std::uint64_t a = closed_loop_digest<Q16>(2.0, &rms_a);
  const std::uint64_t b = closed_loop_digest<Q16>(2.0, &rms_b);
  closed_loop_digest<double>(2.0, &rms_double);
  std::printf("fixed-point closed-loop digest %016llx, rms q2 error %.4e rad (double %.4e)\n",
              static_cast<unsigned long long>(a), rms_a, rms_double);
  EXPECT_EQ(a, b);
  EXPECT_EQ(rms_a, rms_b);
  // The fixed-point loop performs like the double loop: its RMS tracking error within 2 % (the
  // stated acceptance figure) of the double run's.
  EXPECT_NEAR(rms_a, rms_double, 0.02 * rms_double);
}

}  // namespace
}  // namespace nldo::test
