// Contact thresholds derived by the design tool (host_sim/design/contact_thresholds.hpp): the
// parts compose as the argument says, the bounds they rest on hold, errors name the field, and
// the latency bound matches the exact first-order recursion.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <random>
#include <sstream>
#include <string>

#include "contact_thresholds.hpp"
#include "design.hpp"
#include "linalg.hpp"

namespace nldo_design {
namespace {

const std::string kRobots = NLDO_DESIGN_ROBOTS;
const std::string kSpecs = NLDO_DESIGN_SPECS;

std::string read(const std::string& path) {
  std::ifstream f(path);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

// The SCARA of section 5 with its spec: bounds and the two detection designs, computed once.
struct Rig {
  Robot robot;
  Spec spec;
  std::vector<std::unique_ptr<DynModel>> models;
  Bounds bounds;
  Design monotone, fastest;
};

const Rig& scara() {
  static const Rig* rig = [] {
    auto* r = new Rig;
    r->robot = load_robot(kRobots + "/scara.json").value();
    r->spec = load_spec(kSpecs + "/scara_beta6.json", r->robot).value();
    r->models = make_models(r->robot, false);
    r->bounds = compute_bounds(r->models, r->spec.q_min, r->spec.q_max, r->spec.qd_max, r->spec.grid_points).value();
    r->monotone = design_detection_observer(r->models, r->robot, r->spec, r->bounds, true).value();
    r->fastest = design_detection_observer(r->models, r->robot, r->spec, r->bounds, false).value();
    return r;
  }();
  return *rig;
}

ContactSpec scara_contact(ContactEstimator e) {
  ContactSpec c;
  c.estimator = e;
  c.coulomb = (VectorXd(4) << 2.0, 1.5, 3.0, 0.2).finished();
  c.viscous = (VectorXd(4) << 1.0, 0.8, 5.0, 0.05).finished();
  c.payload_torque = (VectorXd(4) << 2.0, 1.0, 2.0, 0.0).finished();
  c.model_error = 0.1;
  c.disturbance_rate = (VectorXd(4) << 20.0, 10.0, 5.0, 1.0).finished();
  c.encoder_step = VectorXd::Constant(4, 6e-6);
  c.noise_amplitude = VectorXd::Constant(4, 2e-6);
  return c;
}

TEST(ContactDetectionGain, MonotoneDesignIsAtTheCapAndTheFastestBalancesTheVertices) {
  const Rig& r = scara();
  const double sigma1 = r.bounds.sigma1.bound, sigma2 = r.bounds.sigma2.bound, dt = r.spec.period_s;
  const double y = r.monotone.y(0, 0);
  // Every mode monotone: dt y / sigma1 <= 1 (the cap), and at the cap (below it the rate is the
  // slow vertex's, rho = 1 - dt y / sigma2, growing with y), within the search's 1e-6.
  EXPECT_LE(dt * r.monotone.sd_bound, 1.0);
  EXPECT_NEAR(y, sigma1 / dt, 1e-5 * sigma1 / dt);
  EXPECT_NEAR(r.monotone.sl_rho, 1.0 - dt * y / sigma2, 1e-6);
  // The unrestricted search goes past the cap (its fast mode rings) and is faster.
  EXPECT_GT(r.fastest.y(0, 0), y);
  EXPECT_GT(r.fastest.rate_sampled_lmi, r.monotone.rate_sampled_lmi);
  // Without delay the unrestricted optimum balances the vertices: y* = 2 / (dt (1/sigma1 + 1/sigma2)).
  EXPECT_NEAR(r.fastest.y(0, 0), 2.0 / (dt * (1.0 / sigma1 + 1.0 / sigma2)), 1e-4 * r.fastest.y(0, 0));
  // Its noise path rings: the thresholds carry the gain dt mu / (2 - dt mu) of the fast vertex.
  ContactSpec c = scara_contact(ContactEstimator::kNldo);
  const ContactThresholds t = derive_contact_thresholds(r.models, r.spec, r.bounds, r.fastest, c).value();
  const double a = dt * r.fastest.sl_mu_max;
  EXPECT_NEAR(t.noise_lowpass_gain, a / (2.0 - a), 1e-9 * t.noise_lowpass_gain);
  const ContactThresholds tm = derive_contact_thresholds(r.models, r.spec, r.bounds, r.monotone, c).value();
  EXPECT_DOUBLE_EQ(tm.noise_lowpass_gain, 1.0);
}

// The matrix detection design on the SCARA (contact_thresholds.hpp), computed once.
const DetectionDesign& scara_matrix() {
  static const DetectionDesign* d = [] {
    const Rig& r = scara();
    return new DetectionDesign(design_matrix_detection(r.models, r.spec, r.bounds, scara_contact(ContactEstimator::kNldo)).value());
  }();
  return *d;
}

// eig(Y M^-1(q)) at fresh random q of the box (not the design's samples).
template <typename F>
void at_fresh_q(const Rig& r, int count, F f) {
  std::mt19937_64 rng(0x66726573685f71ull);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const int n = r.robot.n;
  VectorXd q(n);
  MatrixXd m(n, n);
  for (int k = 0; k < count; ++k) {
    for (int i = 0; i < n; ++i) q(i) = r.spec.q_min(i) + (r.spec.q_max(i) - r.spec.q_min(i)) * u(rng);
    r.models.front()->mass(q, m);
    f(m);
  }
}

// Y = y Mbar equalises the modes: the spread of eig(Mbar M^-1) is far below sigma2/sigma1, every
// mode is monotone at fresh q, and the slowest is far faster than the scalar design's.
void modes_near_y_and_monotone() {
  const Rig& r = scara();
  const DetectionDesign& d = scara_matrix();
  const double dt = r.spec.period_s;
  // Y symmetric positive definite, Y = y Mbar.
  EXPECT_LE((d.design.y - d.design.y.transpose()).cwiseAbs().maxCoeff(), 1e-12 * d.design.y.norm());
  EXPECT_LE((d.design.y - d.y * d.m_bar).cwiseAbs().maxCoeff(), 1e-12 * d.design.y.norm());
  // The chosen Mbar is no worse than the box centre's (it is kept otherwise), and the spread is
  // below the scalar gain's sigma2 / sigma1 (on the SCARA 261; measured, can fail).
  EXPECT_LE(d.spread, d.spread_centre);
  EXPECT_LT(d.spread, 0.1 * d.spread_scalar);
  EXPECT_NEAR(d.spread, d.lambda_max / d.lambda_min, 1e-12 * d.spread);
  // At the samples the monotone cap holds with its margin; at fresh q every eigenvalue of
  // Y M^-1 is real, positive (Y > 0, M > 0) and dt lambda <= 1: the margin covers the points
  // between samples (can fail if the sampling misses a peak of lambda_max by > 5 %).
  EXPECT_LE(dt * d.y * d.lambda_max, 1.0 - kMonotoneMargin + 1e-12);
  double lo = 1e300, hi = 0;
  at_fresh_q(r, 2000, [&](const MatrixXd& m) {
    const VectorXd e = generalized_eigenvalues(d.design.y, m);
    ASSERT_EQ(e.size(), 4);
    lo = std::min(lo, e(0));
    hi = std::max(hi, e(3));
  });
  EXPECT_GT(lo, 0.0);
  EXPECT_LE(dt * hi, 1.0);
  // Every mode is near y: within the sampled range (5 % allowance for points between samples).
  EXPECT_GE(lo, 0.95 * d.y * d.lambda_min);
  EXPECT_LE(hi, 1.05 * d.y * d.lambda_max);
  // The slowest certified rate, against the scalar monotone design's (3.8 /s on the SCARA).
  EXPECT_GT(d.rate, 10.0 * r.monotone.rate_sampled_lmi);
}

// The full-matrix certificate: P > 0, lambda_min(P) = 1, ||A(q)||_P <= rho at the samples (by
// construction); at fresh q measured: the contraction there is within 10 % of the certified
// rate (a test of the 4096 samples' coverage; it fails if A(q) between them contracts less).
// rho is no better than the spectral radius at the vertices (no P can beat it), and the least
// rho of the bisection is no worse than the relaxed rho the thresholds use.
void certificate_holds_at_fresh_configurations() {
  const Rig& r = scara();
  const DetectionDesign& d = scara_matrix();
  const MatrixCertificate& c = d.certificate;
  const double dt = r.spec.period_s;
  ASSERT_EQ(c.p.rows(), 4);
  const VectorXd ep = linalg::symmetric_eigenvalues(c.p);
  EXPECT_NEAR(ep(0), 1.0, 1e-9);
  EXPECT_NEAR(c.coupling, std::sqrt(ep(3) / ep(0)), 1e-9 * c.coupling);
  EXPECT_LT(c.rho, 1.0);
  EXPECT_GE(c.rho_least, c.spectral_lower - 1e-12);
  EXPECT_LE(c.rho_least, c.rho + 1e-12);
  EXPECT_DOUBLE_EQ(d.design.sl_rho, c.rho);
  EXPECT_NEAR(d.rate, -std::log(c.rho) / dt, 1e-9 * d.rate);
  // ||A||_P^2 = lambda_max((A' P A) P^-1).
  double worst = 0;
  at_fresh_q(r, 2000, [&](const MatrixXd& m) {
    const MatrixXd a = MatrixXd::Identity(4, 4) - dt * d.design.y * linalg::inverse(m);
    const MatrixXd apa = a.transpose() * c.p * a;
    worst = std::max(worst, std::sqrt(generalized_eigenvalues(0.5 * (apa + apa.transpose()), c.p)(3)));
  });
  EXPECT_LT(worst, 1.0);
  EXPECT_GE(-std::log(worst) / dt, 0.9 * d.rate) << "worst " << worst << " rho " << c.rho;
}

// On symmetric vertices P = I is optimal (||A|| = spectral radius): the certificate's least rho
// is the vertices' spectral radius within the bisection's tolerance.
TEST(ContactMatrixDetection, CertificateOfSymmetricVerticesIsTheSpectralRadius) {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<MatrixXd> a;
  const double radius = 0.9;
  for (int k = 0; k < 6; ++k) {
    MatrixXd b(3, 3);
    for (int i = 0; i < 9; ++i) b.data()[i] = u(rng);
    MatrixXd s = 0.5 * (b + b.transpose());
    s *= radius / linalg::spectral_norm(s);
    a.push_back(s);
  }
  const MatrixCertificate c = sampled_matrix_certificate(a, a, 1e-9, 0);
  EXPECT_NEAR(c.spectral_lower, radius, 1e-12);
  EXPECT_NEAR(c.rho_least, radius, 1e-6);  // tol 1e-9 on the bracket, the solver's accuracy on P
  EXPECT_LT(c.rho, 1.0);
}

// The criterion: the least gains whose latency bound for 3 x the threshold is within the target.
// The momentum observer's K is exact: T K = 1 - (1 - 1/k_eff)^(1/n) on every joint, the bound is
// the target, and 1 % less K misses it (the crossing moves past n samples).
void gains_are_the_least_within_the_latency_target() {
  const Rig& r = scara();
  const DetectionDesign& d = scara_matrix();
  ContactSpec c = scara_contact(ContactEstimator::kNldo);
  EXPECT_LE(d.latency_bound_s, c.latency_target_s + 1e-12);
  const ContactThresholds tn = derive_contact_thresholds(r.models, r.spec, r.bounds, d.design, c).value();
  EXPECT_DOUBLE_EQ(tn.latency_bound_s, d.latency_bound_s);
  // The thresholds use the matrix certificate: its rho and c = sqrt(cond P).
  EXPECT_DOUBLE_EQ(tn.rho, d.design.sl_rho);
  EXPECT_NEAR(tn.coupling, d.certificate.coupling, 1e-9 * tn.coupling);
  EXPECT_DOUBLE_EQ(tn.theorem2_tracking, 0.0);
  c.estimator = ContactEstimator::kMomentum;
  c.momentum_gain = d.momentum_gain;
  const ContactThresholds tm = derive_contact_thresholds(r.models, r.spec, r.bounds, d.design, c).value();
  EXPECT_LE(tm.latency_bound_s, c.latency_target_s + 1e-12);
  for (int i = 1; i < 4; ++i) EXPECT_DOUBLE_EQ(d.momentum_gain(i), d.momentum_gain(0));
  c.momentum_gain = 0.99 * d.momentum_gain;
  const ContactThresholds slower = derive_contact_thresholds(r.models, r.spec, r.bounds, d.design, c).value();
  EXPECT_GT(slower.latency_bound_s, c.latency_target_s);
}

// The NLDO's noise part with a full Y: the direct |Y| delta plus the frozen l1 response
// G |Y| delta, G >= I on the diagonal (sum_j A^j (I - A) = I telescopes), so noise_i is at least
// twice the direct term; and it bounds the filtered copy simulated at fresh frozen q with the
// worst sign sequence of a joint.
void noise_part_bounds_the_frozen_response() {
  const Rig& r = scara();
  const DetectionDesign& d = scara_matrix();
  const ContactSpec c = scara_contact(ContactEstimator::kNldo);
  const ContactThresholds t = derive_contact_thresholds(r.models, r.spec, r.bounds, d.design, c).value();
  const VectorXd direct = d.design.y.cwiseAbs() * t.velocity_noise;
  for (int i = 0; i < 4; ++i) EXPECT_GE(t.noise(i), 2.0 * direct(i) * (1.0 - 1e-12)) << i;
  EXPECT_GE(t.noise_lowpass_gain, 1.0);
  const double dt = r.spec.period_s;
  at_fresh_q(r, 20, [&](const MatrixXd& m) {
    const MatrixXd step = dt * d.design.y * linalg::inverse(m), a = MatrixXd::Identity(4, 4) - step;
    // sum_j |(A^j (I - A))_il| direct_l: the largest |copy_i| over sign sequences of w_l.
    MatrixXd term = step, sum = MatrixXd::Zero(4, 4);
    for (int j = 0; j < 5000; ++j) {
      sum += term.cwiseAbs();
      term = a * term;
    }
    const VectorXd copy = sum * direct;
    // 5 %: G is the maximum over 256 box samples, these q are others.
    for (int i = 0; i < 4; ++i) EXPECT_LE(direct(i) + copy(i), t.noise(i) * (1.0 + 0.05)) << i;
  });
}

// The claims on the SCARA's matrix detection design, one test: the design (scara_matrix()) is
// the expensive part and is computed once per process. Each claim runs in its own function, so
// a failed ASSERT ends only that claim, and its trace names it.
TEST(ContactMatrixDetection, ScaraDesignClaims) {
  {
    SCOPED_TRACE("ModesNearYAndMonotone");
    modes_near_y_and_monotone();
  }
  {
    SCOPED_TRACE("CertificateHoldsAtFreshConfigurations");
    certificate_holds_at_fresh_configurations();
  }
  {
    SCOPED_TRACE("GainsAreTheLeastWithinTheLatencyTarget");
    gains_are_the_least_within_the_latency_target();
  }
  {
    SCOPED_TRACE("NoisePartBoundsTheFrozenResponse");
    noise_part_bounds_the_frozen_response();
  }
}

TEST(ContactThresholds, PartsComposeAsTheArgument) {
  const Rig& r = scara();
  for (ContactEstimator e : {ContactEstimator::kNldo, ContactEstimator::kMomentum}) {
    ContactSpec c = scara_contact(e);
    c.margin = 1.25;
    c.collision_factor = 1.5;
    const ContactThresholds t = derive_contact_thresholds(r.models, r.spec, r.bounds, r.monotone, c).value();
    const double scale = 1.0 / (1.0 - c.model_error);
    for (int i = 0; i < 4; ++i) {
      const double rest = t.friction(i) + t.payload(i) + t.tracking(i) + t.reversal(i) + t.noise(i);
      EXPECT_DOUBLE_EQ(t.level[0].static_part(i), c.margin * rest / (1.0 - kArmFraction));
      EXPECT_DOUBLE_EQ(t.friction(i), scale * c.coulomb(i));
      EXPECT_DOUBLE_EQ(t.payload(i), scale * c.payload_torque(i));
      EXPECT_DOUBLE_EQ(t.level[0].velocity_gain(i), c.margin * scale * c.viscous(i));
      EXPECT_DOUBLE_EQ(t.level[0].model_gain(i), c.margin * c.model_error * scale);
      EXPECT_DOUBLE_EQ(t.level[1].static_part(i), 1.5 * t.level[0].static_part(i));
      EXPECT_DOUBLE_EQ(t.level[1].velocity_gain(i), 1.5 * t.level[0].velocity_gain(i));
      EXPECT_DOUBLE_EQ(t.level[1].model_gain(i), 1.5 * t.level[0].model_gain(i));
      EXPECT_DOUBLE_EQ(t.velocity_noise(i), (6e-6 + 4e-6) / r.spec.period_s);
    }
    EXPECT_NEAR(t.rate, -std::log(t.rho) / r.spec.period_s, 1e-12 * t.rate);
  }
}

TEST(ContactThresholds, NldoPartsFromTheDesign) {
  const Rig& r = scara();
  const ContactSpec c = scara_contact(ContactEstimator::kNldo);
  const ContactThresholds t = derive_contact_thresholds(r.models, r.spec, r.bounds, r.monotone, c).value();
  const double y = r.monotone.y(0, 0), T = r.spec.period_s;
  EXPECT_DOUBLE_EQ(t.rho, r.monotone.sl_rho);
  EXPECT_NEAR(t.coupling, 1.0, 1e-12);  // Y = y I: X is a multiple of I
  for (int i = 0; i < 4; ++i) {
    EXPECT_NEAR(t.tracking(i), c.disturbance_rate.norm() * T / (1.0 - t.rho), 1e-9 * t.tracking(i));
    EXPECT_NEAR(t.reversal(i), 2.0 * c.coulomb.norm() / (1.0 - c.model_error), 1e-12 * t.reversal(i));
    // direct y delta_i plus the low-passed copy ||Y delta||
    EXPECT_NEAR(t.noise(i), y * t.velocity_noise(i) + y * t.velocity_noise.norm(), 1e-9 * t.noise(i));
    EXPECT_LE(T * r.monotone.sl_mu_max, 1.0);  // monotone: the filtered copy's gain is 1
  }
}

TEST(ContactThresholds, MomentumNoiseBoundsMassTimesVelocityError) {
  const Rig& r = scara();
  const ContactSpec c = scara_contact(ContactEstimator::kMomentum);
  const ContactThresholds t = derive_contact_thresholds(r.models, r.spec, r.bounds, r.monotone, c).value();
  // K from the NLDO design's contraction: the same rho per sample.
  EXPECT_NEAR(t.rho, r.monotone.sl_rho, 1e-12);
  // The noise part is 2 K_i max |(M^ delta)_i| (sampled + 10 %): it bounds 2 K_i |(M^(q) delta)_i|
  // at fresh random q of the box, with any delta of the same size bound.
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  VectorXd q(4);
  MatrixXd m(4, 4);
  for (int k = 0; k < 2000; ++k) {
    for (int i = 0; i < 4; ++i) q(i) = r.spec.q_min(i) + (r.spec.q_max(i) - r.spec.q_min(i)) * u(rng);
    r.models.front()->mass(q, m);
    const VectorXd md = m.cwiseAbs() * t.velocity_noise;
    for (int i = 0; i < 4; ++i) EXPECT_LE(2.0 * t.momentum_gain(i) * md(i), t.noise(i));
  }
  for (int i = 0; i < 4; ++i) {
    EXPECT_NEAR(t.tracking(i), c.disturbance_rate(i) / t.momentum_gain(i), 1e-12 * t.tracking(i));
    EXPECT_DOUBLE_EQ(t.reversal(i), 2.0 * c.coulomb(i) / (1.0 - c.model_error));
  }
}

// The latency bound against the exact scalar lag of the momentum observer at rest: r after a
// step of k th is (1 - (1 - TK)^n) k th; the threshold grows by G |r| (the compensation puts r
// into the applied torque); onset debounce - 1 samples after the first sample above.
TEST(ContactThresholds, LatencyBoundMatchesTheFirstOrderRecursion) {
  const Rig& r = scara();
  ContactSpec c = scara_contact(ContactEstimator::kMomentum);
  for (double k : {1.5, 2.0, 3.0, 5.0, 10.0}) {
    for (int debounce : {1, 3, 5}) {
      c.debounce_samples = debounce;
      c.excess_factor = k;
      const ContactThresholds t = derive_contact_thresholds(r.models, r.spec, r.bounds, r.monotone, c).value();
      const double th = t.level[0].static_part(0), g = t.level[0].model_gain(0), a = 1.0 - t.rho;
      double est = 0.0;
      int n = 0;
      while (!(est > th + g * est) && n < 100000) {
        est = est + a * (k * th - est);
        ++n;
      }
      const double measured = r.spec.period_s * (n + debounce - 1);
      EXPECT_LE(measured, t.latency_bound_s + 1e-12) << "k = " << k;
      EXPECT_GE(measured, t.latency_bound_s - r.spec.period_s - 1e-12) << "k = " << k;  // tight within a sample
      EXPECT_DOUBLE_EQ(contact_latency_bound(t, k), t.latency_bound_s);
    }
  }
  // k (1 - G) <= 1: the step never crosses the growing threshold.
  const ContactThresholds t = derive_contact_thresholds(r.models, r.spec, r.bounds, r.monotone, c).value();
  EXPECT_TRUE(std::isinf(contact_latency_bound(t, 1.0 / (1.0 - t.level[0].model_gain(0)))));
}

TEST(ContactThresholds, ErrorsNameTheField) {
  const Rig& r = scara();
  auto message = [&](const ContactSpec& c) {
    const Result<ContactThresholds> t = derive_contact_thresholds(r.models, r.spec, r.bounds, r.monotone, c);
    return t ? std::string() : t.error().message;
  };
  ContactSpec c = scara_contact(ContactEstimator::kNldo);
  c.coulomb = VectorXd::Zero(3);
  EXPECT_NE(message(c).find("contact.coulomb: needs 4 entries"), std::string::npos) << message(c);
  c = scara_contact(ContactEstimator::kNldo);
  c.viscous(2) = -1.0;
  EXPECT_NE(message(c).find("contact.viscous[2]"), std::string::npos) << message(c);
  c = scara_contact(ContactEstimator::kNldo);
  c.model_error = 1.0;
  EXPECT_NE(message(c).find("contact.model_error"), std::string::npos) << message(c);
  c = scara_contact(ContactEstimator::kNldo);
  c.margin = 0.5;
  EXPECT_NE(message(c).find("contact.margin"), std::string::npos) << message(c);
  c = scara_contact(ContactEstimator::kMomentum);
  c.momentum_gain = VectorXd::Constant(4, 1500.0);  // T K = 1.5: not a monotone lag
  EXPECT_NE(message(c).find("contact.momentum_gain[0]"), std::string::npos) << message(c);
  // A design without the sampled certificate (rho >= 1) is refused for the NLDO.
  Design broken = r.monotone;
  broken.sl_rho = 1.0;
  const Result<ContactThresholds> t =
      derive_contact_thresholds(r.models, r.spec, r.bounds, broken, scara_contact(ContactEstimator::kNldo));
  ASSERT_FALSE(t);
  EXPECT_NE(t.error().message.find("sampled Lyapunov certificate"), std::string::npos);
}

TEST(ContactSpecFile, ParsesAndNamesBadFields) {
  const Rig& r = scara();
  const std::string good = R"({"coulomb": [1, 1, 1, 1], "viscous": [0, 0, 0, 0], "payload_torque": [1, 1, 1, 0],
      "disturbance_rate": [1, 1, 1, 1], "encoder_step": [1e-6, 1e-6, 1e-6, 1e-6],
      "noise_amplitude": [0, 0, 0, 0], "model_error": 0.05, "debounce_samples": 4})";
  const Result<ContactSpec> c = parse_contact_spec(good, "good.json", r.robot);
  ASSERT_TRUE(c) << c.error().message;
  EXPECT_EQ(c.value().debounce_samples, 4);
  EXPECT_DOUBLE_EQ(c.value().model_error, 0.05);
  const Result<ContactSpec> missing = parse_contact_spec(R"({"coulomb": [1, 1, 1, 1]})", "m.json", r.robot);
  ASSERT_FALSE(missing);
  EXPECT_NE(missing.error().message.find("contact.viscous: missing"), std::string::npos) << missing.error().message;
  const Result<ContactSpec> unknown = parse_contact_spec(
      good.substr(0, good.size() - 1) + R"(, "treshold": 3})", "u.json", r.robot);
  ASSERT_FALSE(unknown);
  EXPECT_NE(unknown.error().message.find("unknown field contact.treshold"), std::string::npos);
  const Result<ContactSpec> bad = parse_contact_spec(R"({"coulomb": [1, 1, "x", 1]})", "b.json", r.robot);
  ASSERT_FALSE(bad);
  EXPECT_NE(bad.error().message.find("contact.coulomb[2]: not a number"), std::string::npos) << bad.error().message;
}

// The tool's --contact section: the SCARA files in the tree produce a report and a JSON object
// with both estimators (specs/puma560_contact.json is the PUMA's; its design takes longer).
TEST(ContactTool, ScaraReportAndJson) {
  const std::string json_path = ::testing::TempDir() + "/scara_contact.json";
  const char* argv[] = {"nldo_design", "--robot", nullptr, "--spec", nullptr, "--contact", nullptr, "--json", nullptr};
  const std::string robot = kRobots + "/scara.json", spec = kSpecs + "/scara_beta6.json",
                    contact = kSpecs + "/scara_contact.json";
  argv[2] = robot.c_str();
  argv[4] = spec.c_str();
  argv[6] = contact.c_str();
  argv[8] = json_path.c_str();
  std::string out, err;
  ASSERT_EQ(run(9, argv, out, err), 0) << err;
  EXPECT_NE(out.find("Contact thresholds (nldo)"), std::string::npos);
  EXPECT_NE(out.find("Contact thresholds (momentum)"), std::string::npos);
  EXPECT_NE(out.find("Detection gain (matrix): Y = y Mbar"), std::string::npos);
  const std::string j = read(json_path);
  EXPECT_NE(j.find("\"contact\""), std::string::npos);
  EXPECT_NE(j.find("\"latency_bound_s\""), std::string::npos);
  EXPECT_NE(j.find("\"m_bar\""), std::string::npos);
  EXPECT_NE(j.find("\"rho_least\""), std::string::npos);
}

}  // namespace
}  // namespace nldo_design
