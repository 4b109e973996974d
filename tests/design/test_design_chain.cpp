// nldo_design: the chain range certificate in the fixed-point analysis, and the discrete-time
// (sampled) Lyapunov rate with the design objective that maximises it. Tolerances are argued
// at each check.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>
#include <string>

#include "design.hpp"
#include "linalg.hpp"
#include "nldo/analysis/chain_certificate.hpp"

using namespace nldo_design;

namespace {

const std::string kRobots = NLDO_DESIGN_ROBOTS;
const std::string kSpecs = NLDO_DESIGN_SPECS;
const std::string kHere = NLDO_DESIGN_TEST_DIR;

struct Case {
  Robot robot;
  Spec spec;
  std::vector<std::unique_ptr<DynModel>> models;
  Bounds b;
  Design d;
};

std::string read(const std::string& path) {
  std::ifstream f(path);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

Case design(const std::string& robot, const std::string& spec, const std::string& spec_patch = "") {
  Case c;
  c.robot = load_robot(kRobots + "/" + robot).value();
  std::string text = read(kSpecs + "/" + spec);
  if (!spec_patch.empty()) text = text.substr(0, text.rfind('}')) + ", " + spec_patch + "}";
  c.spec = parse_spec(text, spec, c.robot).value();
  c.models = make_models(c.robot, c.spec.parameter_box);
  c.b = compute_bounds(c.models, c.spec.q_min, c.spec.q_max, c.spec.qd_max, c.spec.grid_points)
            .value();
  c.d = design_observer(c.models, c.robot, c.spec, c.b).value();
  sampled_data_check(c.models, c.spec, c.b, c.d);
  return c;
}

int run_tool(const std::vector<std::string>& args, std::string& out, std::string& err) {
  std::vector<const char*> argv = {"nldo_design"};
  for (const std::string& a : args) argv.push_back(a.c_str());
  return run(static_cast<int>(argv.size()), argv.data(), out, err);
}

// --- chain range certificate -------------------------------------------------------------------

// The R-P-R arm as the core's ChainDescription, boxed by the spec (what the tool certifies).
nldo::model::ChainDescription<3> rpr_description(const Case& c) {
  nldo::model::ChainDescription<3> d{};
  d.gravity = nldo::model::Vector3d{c.robot.gravity[0], c.robot.gravity[1], c.robot.gravity[2]};
  for (int i = 0; i < 3; ++i) {
    const ChainLinkJson& l = c.robot.links[static_cast<size_t>(i)];
    d.links[i] = nldo::model::LinkDescription{
        l.alpha,
        l.a,
        l.theta,
        l.d,
        l.prismatic ? nldo::JointType::kPrismatic : nldo::JointType::kRevolute,
        l.axis_sign,
        l.mass,
        {l.com[0], l.com[1], l.com[2]},
        {l.inertia[0], l.inertia[1], l.inertia[2], l.inertia[3], l.inertia[4], l.inertia[5]},
        c.spec.q_min(i),
        c.spec.q_max(i),
        c.spec.qd_max(i),
        l.armature};
  }
  return d;
}

TEST(DesignChainCertificate, RprListsEveryIntermediateAndUsesTheCertifiedFormat) {
  const Case c = design("rpr_arm.json", "rpr_arm_beta3.json");
  const FixedPoint f = fixed_point_analysis(c.robot, c.spec, c.b, c.d).value();
  ASSERT_TRUE(f.chain.present);
  ASSERT_EQ(f.chain.items.size(), 9u);
  EXPECT_EQ(f.frac_bits, std::min(f.observer_frac_bits, f.chain.frac_bits));
  // The same certificate computed here from the core: the tool reports exactly its numbers.
  const auto desc = rpr_description(c);
  const nldo::analysis::ChainCertificate cert =
      nldo::analysis::certify_chain(desc, f.chain.frac_bits, 3);
  EXPECT_EQ(f.chain.max_magnitude, cert.max_magnitude);
  EXPECT_EQ(f.chain.items[5].bound, cert.link_force);
  EXPECT_EQ(f.chain.items[7].bound, cert.mass_matrix);
  EXPECT_EQ(f.chain.items[8].bound, cert.nonlinear_effects);
  EXPECT_EQ(f.chain.mass_matrix_err_lsb, cert.mass_matrix_err_lsb);
  // The chosen F holds margin x every value formed; the next finer one does not, unless the
  // observer's own ranges are what stops it.
  EXPECT_LT(c.spec.fixed_point_margin * cert.max_magnitude,
            std::ldexp(1.0, 31 - f.chain.frac_bits));
  if (f.chain.frac_bits < f.observer_frac_bits) {
    const double finer =
        nldo::analysis::certify_chain(desc, f.chain.frac_bits + 1, 3).max_magnitude;
    EXPECT_GE(c.spec.fixed_point_margin * finer, std::ldexp(1.0, 30 - f.chain.frac_bits));
  }
  // Exact values the boxes contain bound the certified ones from below: |cos| reaches 1 (joint 1
  // passes 0), the composite mass of link 1 is the arm's mass, |N^_i| at rest is the gravity
  // torque at the box's middle.
  EXPECT_EQ(f.chain.items[0].bound, 1.0);
  EXPECT_GE(f.chain.items[2].bound,
            c.robot.links[0].mass + c.robot.links[1].mass + c.robot.links[2].mass);
  VectorXd g;
  c.models[0]->nonlinear(0.5 * (c.spec.q_min + c.spec.q_max), VectorXd::Zero(3), g);
  EXPECT_GE(f.chain.items[8].bound, g.cwiseAbs().maxCoeff());

  // Through the tool: the JSON lists the items with their LSB and relative precision, the
  // header carries the certified format.
  const std::string dir = ::testing::TempDir();
  std::string out, err;
  ASSERT_EQ(
      run_tool({"--robot", kRobots + "/rpr_arm.json", "--spec", kSpecs + "/rpr_arm_beta3.json",
                "--json", dir + "/rpr.json", "--header", dir + "/rpr.hpp"},
               out, err),
      0)
      << err;
  EXPECT_NE(out.find("chain range certificate"), std::string::npos);
  EXPECT_NE(out.find("composite first moment"), std::string::npos);
  const nlohmann::json j = nlohmann::json::parse(read(dir + "/rpr.json"));
  const nlohmann::json& cc = j.at("fixed_point").at("chain_certificate");
  EXPECT_EQ(cc.at("frac_bits").get<int>(), f.chain.frac_bits);
  EXPECT_EQ(cc.at("items").size(), 9u);
  const double lsb = std::ldexp(1.0, -f.frac_bits);
  for (const auto& it : cc.at("items")) {
    EXPECT_EQ(it.at("lsb").get<double>(), lsb);
    EXPECT_DOUBLE_EQ(it.at("relative_lsb").get<double>(), lsb / it.at("bound").get<double>());
  }
  EXPECT_EQ(cc.at("mass_matrix_error_lsb").get<double>(), f.chain.mass_matrix_err_lsb);
  EXPECT_EQ(j.at("fixed_point").at("frac_bits").get<int>(), f.frac_bits);
  EXPECT_NE(read(dir + "/rpr.hpp").find("kFracBits = " + std::to_string(f.frac_bits) + ";"),
            std::string::npos);
  std::printf("R-P-R: observer Q<%d>, chain Q<%d>, max %.4g, M^ err %.3g LSB, N^ err %.3g LSB\n",
              f.observer_frac_bits, f.chain.frac_bits, f.chain.max_magnitude,
              f.chain.mass_matrix_err_lsb, f.chain.nonlinear_effects_err_lsb);
}

// The fixture's second link has xx = yy = 1e9 kg m^2 and zz = 0.01 on vertical joint axes: M^
// and N^ see only zz (and the masses of 1 kg), so the observer / CTC ranges fit int32, but the
// CRBA composite inertia carries xx = 1e9 exactly (xx = yy: the same about any vertical-axis
// rotation), beyond 2^30 / margin 2 = 5.4e8 even at Q<1>.
TEST(DesignChainCertificate, ARobotWhoseRangesExceedInt32IsRefusedNamingTheQuantity) {
  std::string out, err;
  const int code = run_tool({"--robot", kHere + "/fixtures/heavy_link.json", "--spec",
                             kHere + "/fixtures/heavy_link_spec.json"},
                            out, err);
  EXPECT_EQ(code, 5) << err;
  EXPECT_NE(err.find("cannot be met in int32"), std::string::npos) << err;
  EXPECT_NE(err.find("composite inertia <= "), std::string::npos) << err;
  EXPECT_EQ(err.find("M^ (CRBA)"), std::string::npos) << err;
  EXPECT_EQ(err.find("link force"), std::string::npos) << err;
  EXPECT_EQ(err.find("observer / CTC ranges need"), std::string::npos) << err;  // not that refusal
}

// --- the discrete-time Lyapunov rate -----------------------------------------------------------

// For Y = y I and no delay the certificate has a closed form: P = X, and the rate is set by the
// worse of the two vertices, rho = max(1 - dt y / sigma2, dt y / sigma1 - 1).
double closed_form_rho(double y, double sigma1, double sigma2, double dt) {
  return std::max(std::abs(1.0 - dt * y / sigma2), std::abs(1.0 - dt * y / sigma1));
}

// The SCARA with the paper's Y = 95.8 I: the W-based sampled bound is negative (its dt c term,
// 1/sigma1 = 17.4 and ||Y|| / sigma1 = 1669 times zeta, outweighs Gamma), while the
// discrete-time certificate gives 6.41 /s, which the simulation's decay must not undercut.
TEST(DesignSampledLyapunov, ScaraY95_8HasAPositiveSampledRateThatTheSimulationKeeps) {
  Case c = design("scara.json", "scara_beta6.json", "\"method\": \"given\", \"y\": 95.8");
  const double s1 = c.b.sigma1.bound, s2 = c.b.sigma2.bound, dt = c.spec.period_s;
  ASSERT_TRUE(c.d.sl_valid);
  // P = I (of the reduced problem) attains the vertices' spectral radius, the lower bound for
  // every P: no bisection step, and rho equal to the closed form up to the rounding of the few
  // operations that form it (1e-14 relative).
  EXPECT_NEAR(c.d.sl_rho, closed_form_rho(95.8, s1, s2, dt), 1e-14);
  EXPECT_EQ(c.d.sl_rho, c.d.sl_spectral_lower);
  EXPECT_GT(c.d.rate_sampled_lmi, 0.0);
  EXPECT_LT(c.d.rate_sampled_data, 0.0);  // the W bound: no guarantee
  // No certificate can claim more than the slowest frozen mode, y / sigma2 in continuous time.
  EXPECT_LE(c.d.rate_sampled_lmi, -std::log(1.0 - dt * 95.8 / s2) / dt * (1 + 1e-12));
  const VerifyResult v =
      verify_in_simulation(c.models, c.robot, c.spec, c.b, c.d, VerifyOptions{}).value();
  std::printf(
      "SCARA Y = 95.8 I: continuous %.4g, sampled W %.4g, sampled Lyapunov %.4g | measured ||e||_X "
      "%.4g,"
      " sqrt(W) %.4g /s, excess %.3g\n",
      c.d.rate_certified, c.d.rate_sampled_data, c.d.rate_sampled_lmi, v.rate_measured_p,
      v.rate_measured, v.envelope_excess_p);
  // The envelope ||e_k||_X <= env_k is a theorem for this loop (verify_loop_impl.hpp): any excess
  // > 0 is a violation. Above its floor the envelope decays at rho per period, so the fitted
  // decay of ||e||_X over that window must be at least the certified rate.
  EXPECT_TRUE(v.p_envelope);
  EXPECT_FALSE(v.w_envelope);
  EXPECT_LE(v.envelope_excess_p, 0.0);
  EXPECT_GE(v.rate_measured_p, c.d.rate_sampled_lmi);
  EXPECT_GT(v.window_samples, 200);
  EXPECT_TRUE(v.in_workspace);
  EXPECT_EQ(v.faults, 0u);
}

// With one period of actuation delay the reduced state is [e; e-], P2 is 2 x 2 and CSDP finds
// it; the certified rho must be what P2 gives at every mu between the vertices (the Schur form
// is affine in mu, so the vertices suffice) and no better than the vertices' spectral radius.
TEST(DesignSampledLyapunov, DelayUsesTheTwoByTwoLmiAndHoldsBetweenTheVertices) {
  Case c = design("scara.json", "scara_beta6.json",
                  "\"method\": \"given\", \"y\": 40, \"actuation_delay_periods\": 1");
  ASSERT_TRUE(c.d.sl_valid);
  ASSERT_EQ(c.d.sl_p2.rows(), 2);
  EXPECT_GT(c.d.sl_lmi_solves, 0);
  EXPECT_LT(c.d.sl_rho, 1.0);
  EXPECT_GE(c.d.sl_rho, c.d.sl_spectral_lower);
  const double dt = c.spec.period_s;
  const MatrixXd& p = c.d.sl_p2;
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  double worst = -1e300;
  for (int k = 0; k <= 200; ++k) {
    const double t = k <= 1 ? k : u(rng);
    const double mu = c.d.sl_mu_min + t * (c.d.sl_mu_max - c.d.sl_mu_min);
    MatrixXd a(2, 2);
    a << 1.0, -dt * mu, 1.0, 0.0;
    // rho^2 P - A' P A >= 0: its least eigenvalue, relative to ||P|| (the check is in doubles
    // on entries of size ||P||: 1e-12 relative).
    const MatrixXd g = c.d.sl_rho * c.d.sl_rho * p - a.transpose() * p * a;
    worst = std::max(worst, -linalg::symmetric_eigenvalues(g)(0) / linalg::spectral_norm(p));
  }
  EXPECT_LE(worst, 1e-12);
  std::printf(
      "SCARA Y = 40 I, one period of delay: rho %.9f (vertex spectral radius %.9f), rate %.4g /s, "
      "%d CSDP solves\n",
      c.d.sl_rho, c.d.sl_spectral_lower, c.d.rate_sampled_lmi, c.d.sl_lmi_solves);
}

// The design objective: Y = y I with the largest certified sampled rate. Without delay its
// optimum balances the two vertices, y* = 2 / (dt (1/sigma1 + 1/sigma2)); the golden search
// ends within 1e-6 y_hi of it (y_hi = 2 sigma1 / dt, 1.004 y*). rho is piecewise linear in y
// with slopes of at most dt / sigma1, so rho is within 1e-6 y_hi dt / sigma1 = 2e-6 of the
// optimum, the rate within 2e-6 / (rho dt) = 2.1e-3 /s below it (never above). The simulation
// must keep the rate.
TEST(DesignSampledLyapunov, MaxSampledRateObjectiveMeetsBetaInSimulation) {
  Case c = design("scara.json", "scara_beta6.json", "\"method\": \"sampled_max_rate\"");
  const double s1 = c.b.sigma1.bound, s2 = c.b.sigma2.bound, dt = c.spec.period_s;
  const double y_star = 2.0 / (dt * (1.0 / s1 + 1.0 / s2));
  EXPECT_NEAR(c.d.y(0, 0), y_star, 1.01e-6 * 2.0 * s1 / dt);
  EXPECT_GE(c.d.rate_sampled_lmi, c.spec.beta);
  const double best = -std::log(closed_form_rho(y_star, s1, s2, dt)) / dt;
  EXPECT_LE(c.d.rate_sampled_lmi, best + 1e-9);
  EXPECT_GE(c.d.rate_sampled_lmi, best - 2.2e-3);
  EXPECT_TRUE(c.d.sd_ok);
  EXPECT_GE(c.d.rate_certified, 0.0);  // (29) holds too: the continuous guarantee exists
  const VerifyResult v =
      verify_in_simulation(c.models, c.robot, c.spec, c.b, c.d, VerifyOptions{}).value();
  std::printf(
      "SCARA sampled_max_rate: y %.6g, continuous %.4g, sampled Lyapunov %.4g | measured ||e||_X "
      "%.4g /s,"
      " excess %.3g\n",
      c.d.y(0, 0), c.d.rate_certified, c.d.rate_sampled_lmi, v.rate_measured_p,
      v.envelope_excess_p);
  EXPECT_LE(v.envelope_excess_p, 0.0);
  EXPECT_GE(v.rate_measured_p, c.d.rate_sampled_lmi);
  EXPECT_GE(v.rate_measured_p, c.spec.beta);
  EXPECT_TRUE(v.in_workspace);
  EXPECT_EQ(v.faults, 0u);
}

TEST(DesignSampledLyapunov, MaxSampledRateRefusesABetaItCannotReachAndOptimisesWithDelay) {
  // Without delay the best rate is -ln(rho(y*)) / dt = 7.66 /s for the SCARA: beta = 50 is refused.
  const Robot r = load_robot(kRobots + "/scara.json").value();
  std::string text = read(kSpecs + "/scara_beta6.json");
  text = text.substr(0, text.rfind('}')) + ", \"method\": \"sampled_max_rate\", \"beta\": 50}";
  const Spec s = parse_spec(text, "spec", r).value();
  const auto models = make_models(r, false);
  const Bounds b = compute_bounds(models, s.q_min, s.q_max, s.qd_max, s.grid_points).value();
  const Result<Design> refused = design_observer(models, r, s, b);
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.error().message.find("below beta = 50"), std::string::npos)
      << refused.error().message;
  // With one period of delay: the found y is no worse than its neighbours 1 % away.
  Case c =
      design("scara.json", "scara_beta6.json",
             "\"method\": \"sampled_max_rate\", \"beta\": 0.01, \"actuation_delay_periods\": 1");
  EXPECT_TRUE(c.d.sd_ok);
  const double y = c.d.y(0, 0);
  for (double f : {0.99, 1.01}) {
    Design other = c.d;
    other.y = f * y * MatrixXd::Identity(4, 4);
    sampled_rate_certificate(c.spec, c.b, other);
    // Both are certified with rho resolved to 1e-12 (rates to 1e-9 /s); the search's own
    // resolution (1e-6 y_hi in y) is far inside 1 %.
    EXPECT_LE(other.rate_sampled_lmi, c.d.rate_sampled_lmi + 1e-6);
  }
  std::printf("SCARA sampled_max_rate, one period of delay: y %.5g, rate %.4g /s\n", y,
              c.d.rate_sampled_lmi);
}

}  // namespace
