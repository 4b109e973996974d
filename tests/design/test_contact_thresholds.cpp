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
  const std::string j = read(json_path);
  EXPECT_NE(j.find("\"contact\""), std::string::npos);
  EXPECT_NE(j.find("\"latency_bound_s\""), std::string::npos);
}

}  // namespace
}  // namespace nldo_design
