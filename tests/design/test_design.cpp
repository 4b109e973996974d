// nldo_design: reproductions of the paper's numbers, the LMI designs, the sampled-data check,
// bad-file errors. Tolerances are argued at each check.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <sstream>
#include <string>

#include "design.hpp"
#include "nldo/core/constants.hpp"
#include "nldo/model/puma560.hpp"

using namespace nldo_design;

namespace {

const std::string kRobots = NLDO_DESIGN_ROBOTS;
const std::string kSpecs = NLDO_DESIGN_SPECS;
using nldo::kPi;

struct Case {
  Robot robot;
  Spec spec;
  std::vector<std::unique_ptr<DynModel>> models;
  Bounds b;
};

Case load(const std::string& robot, const std::string& spec, const std::string& spec_patch = "") {
  Case c;
  c.robot = load_robot(kRobots + "/" + robot).value();
  std::string text;
  {
    std::ifstream f(kSpecs + "/" + spec);
    std::stringstream ss;
    ss << f.rdbuf();
    text = ss.str();
  }
  if (!spec_patch.empty()) {  // crude merge: replace the closing brace
    text = text.substr(0, text.rfind('}')) + ", " + spec_patch + "}";
  }
  c.spec = parse_spec(text, spec, c.robot).value();
  c.models = make_models(c.robot, c.spec.parameter_box);
  c.b = compute_bounds(c.models, c.spec.q_min, c.spec.q_max, c.spec.qd_max, c.spec.grid_points).value();
  return c;
}

// --- 2. bounds ---------------------------------------------------------------------------------

TEST(DesignBounds, ScaraReproducesSigmaAndZeta) {
  const Case c = load("scara.json", "scara_beta6.json");
  ASSERT_EQ(c.b.active, std::vector<int>({1}));  // M depends on q2 only
  // Grid h = 2 pi / 20000: sampled extrema within O(h^2) of the exact ones (smooth at the
  // extremum), far below the 4th printed digit; the margins are O(h).
  EXPECT_NEAR(c.b.sigma2.sampled, 14.992, 5e-4);   // errata: 14.992 at q2 = 0
  EXPECT_NEAR(c.b.sigma1.sampled, 0.0574, 5e-5);
  EXPECT_NEAR(c.b.zeta.sampled, (1 + std::sqrt(2.0)) / 2 * 4.8 * 2.0, 1e-6);  // 5.794 qd2max = 11.59
  EXPECT_NEAR(c.b.dm_norm[0].sampled, 5.794, 5e-4);
  // The certified bounds lie above (below for sigma1) the exact values, by a stated margin.
  EXPECT_GE(c.b.sigma2.bound, 14.9924);
  EXPECT_LT(c.b.sigma2.margin, 2e-3);
  EXPECT_LE(c.b.sigma1.bound, c.b.sigma1.sampled);
  EXPECT_LT(c.b.sigma1.margin, 1e-5);
  EXPECT_GE(c.b.zeta.bound, (1 + std::sqrt(2.0)) / 2 * 4.8 * 2.0);
  EXPECT_NEAR(c.b.zeta_triangle, c.b.zeta.bound, 1e-9);  // one active joint: the two coincide
}

TEST(DesignBounds, PhantomCentralAndUncertaintyBox) {
  // Over q3 in [-pi, pi] with the model form of phantom.hpp: (74)-(75) exactly.
  const std::string ws = "\"workspace\": {\"q_min\": [-1.0, -3.141592653589793], \"q_max\": [1.0, 3.141592653589793]}";
  const Case c = load("phantom.json", "phantom_beta1.json", ws);
  EXPECT_NEAR(c.b.sigma2.sampled, 0.0132, 5e-5);  // printed to 3 significant digits
  EXPECT_NEAR(c.b.zeta.sampled, 0.0138, 5e-5);
  EXPECT_LT(c.b.sigma1.sampled, 0.0);             // M11 < 0 near q3 = -2.5: a workspace must exclude it
  // (58), beta = 1: (0.0138 + 2 * 0.0132) / 2 = 0.0201 -> the paper's 0.02.
  EXPECT_NEAR(0.5 * (c.b.zeta.sampled + 2.0 * c.b.sigma2.sampled), 0.0201, 1e-4);
  // Uncertainty box: 64 parameter vertices; the worst case is larger than the central one.
  const Case u = load("phantom.json", "phantom_beta1.json", ws + ", \"parameter_box\": true");
  EXPECT_EQ(u.b.models, 64);
  EXPECT_GT(u.b.sigma2.sampled, c.b.sigma2.sampled);
  EXPECT_GT(u.b.zeta.sampled, c.b.zeta.sampled);
  std::printf("PHANToM box: max||M|| %.5f, max||dM/dt|| %.5f\n", u.b.sigma2.sampled, u.b.zeta.sampled);
}

// --- 3./4. analytical gain and the sampled-data check ------------------------------------------

TEST(DesignAnalytical, ScaraBeta6Gives95_75AndIsStableAt1kHz) {
  Case c = load("scara.json", "scara_beta6.json", "\"use_margin\": false");
  Design d = design_observer(c.models, c.robot, c.spec, c.b).value();
  EXPECT_NEAR(d.y(0, 0), 95.75, 5e-3);  // errata: 95.75 (paper rounds to 95.8)
  EXPECT_NEAR(d.rate_verified, 6.0, 1e-3);
  sampled_data_check(c.models, c.spec, c.b, d);
  EXPECT_TRUE(d.sd_ok);
  // y < 2 sigma1 / dt = 114.8; multiplier 1 - dt y / sigma1 = -0.67 (errata).
  EXPECT_NEAR(2.0 * c.b.sigma1.sampled / c.spec.period_s, 114.8, 0.05);
  EXPECT_NEAR(d.sd_multiplier, -0.67, 0.01);
}

int run_tool(const std::vector<std::string>& args, std::string& out, std::string& err) {
  std::vector<const char*> argv = {"nldo_design"};
  for (const std::string& a : args) argv.push_back(a.c_str());
  return run(static_cast<int>(argv.size()), argv.data(), out, err);
}

TEST(DesignSampledData, AcceptsY95_8RejectsY120AtOneKilohertz) {
  std::string out, err;
  const std::vector<std::string> base = {"--robot", kRobots + "/scara.json", "--spec", kSpecs + "/scara_beta6.json"};
  std::vector<std::string> a = base;
  a.insert(a.end(), {"--y", "95.8"});
  EXPECT_EQ(run_tool(a, out, err), 0) << err;
  a = base;
  a.insert(a.end(), {"--y", "120"});
  out.clear();
  err.clear();
  EXPECT_EQ(run_tool(a, out, err), 3);
  EXPECT_NE(err.find("unstable at the configured rate"), std::string::npos) << err;
  // At 2 kHz, 120 is fine (limit 229.6).
  a.insert(a.end(), {"--period", "0.0005"});
  err.clear();
  EXPECT_EQ(run_tool(a, out, err), 0) << err;
}

// One whole period from sample to torque (CiA 402 CST with the SYNC after the RPDOs): the
// recursion e+ = e - dt l e- is stable only for dt l < 1, so the limit for Y = y I halves to
// sigma1 / dt = 57.4 at 1 kHz. The paper's 95.8 is refused, 40 (the CAN test's) accepted; the
// in-process loop shows both (CanClosedLoop.TheCstDelayHalvesTheObserverGainLimit).
TEST(DesignSampledData, OnePeriodOfActuationDelayHalvesTheLimit) {
  std::string out, err;
  const std::vector<std::string> base = {"--robot", kRobots + "/scara.json", "--spec", kSpecs + "/scara_beta6.json",
                                         "--actuation-delay", "1"};
  std::vector<std::string> a = base;
  a.insert(a.end(), {"--y", "95.8"});
  EXPECT_EQ(run_tool(a, out, err), 3);
  EXPECT_NE(err.find(">= 1 (need Y below 1 sigma1 / dt = 57.39"), std::string::npos) << err;
  EXPECT_NE(err.find("cycle sync_before_read"), std::string::npos) << err;
  a = base;
  a.insert(a.end(), {"--y", "40"});
  out.clear();
  err.clear();
  EXPECT_EQ(run_tool(a, out, err), 0) << err;
  EXPECT_NE(out.find("actuation delay 1 period(s): need dt lambda_max(Y M^-1) < 1"), std::string::npos) << out;
  a.insert(a.end(), {"--verify"});
  err.clear();
  EXPECT_EQ(run_tool(a, out, err), 2) << err;
  EXPECT_NE(err.find("--verify simulates the zero-order-hold loop only"), std::string::npos) << err;
  a = base;
  a.insert(a.end(), {"--y", "40", "--actuation-delay", "2"});
  err.clear();
  EXPECT_NE(run_tool(a, out, err), 0);
  EXPECT_NE(err.find("'actuation_delay_periods': must be 0 (zero-order hold) or 1"), std::string::npos) << err;
}

// --- 5. LMIs on CSDP ---------------------------------------------------------------------------

TEST(DesignLmi, MinGainForRateBetaReproduces58) {
  Case c = load("scara.json", "scara_beta6.json", "\"use_margin\": false, \"method\": \"lmi_min_gain\"");
  const Design d = design_observer(c.models, c.robot, c.spec, c.b).value();
  const double y58 = 0.5 * (c.b.zeta.sampled + 2.0 * 6.0 * c.b.sigma2.sampled);
  // Solver tolerance: CSDP's relative gap ~1e-8; the golden search over s ends within
  // 0.02 * 0.618^40 of the optimum; the acceptance check allows 1e-6 (scaled): 1e-4 relative.
  EXPECT_LT((d.y - y58 * Eigen::MatrixXd::Identity(4, 4)).norm(), 1e-4 * y58) << d.y;
  EXPECT_GE(d.rate_verified, 6.0 - 1e-3);
  EXPECT_GT(d.min_29_eig, -1e-9);  // (29) holds at every verification sample with Gamma
}

TEST(DesignLmi, MaxRateUnderCapInvertsTheAnalyticalGain) {
  Case c = load("scara.json", "scara_beta6.json", "\"use_margin\": false, \"method\": \"lmi_max_rate\", \"nu\": 95.748");
  const Design d = design_observer(c.models, c.robot, c.spec, c.b).value();
  // Scalar case: rate = (2 nu - zeta) / (2 sigma2) = 6.0 at nu = 95.748; s <= 0.9999 nu costs
  // 2e-4 relative.
  EXPECT_NEAR(d.rate_designed, (2 * 95.748 - c.b.zeta.sampled) / (2 * c.b.sigma2.sampled), 2e-3);
  EXPECT_LE(d.y_norm, 95.748 * (1 + 1e-6));
}

TEST(DesignLmi, SampledLmiIsNoLargerThan58AndVerifies29) {
  Case c = load("scara.json", "scara_beta6.json", "\"use_margin\": false, \"method\": \"lmi_sampled\"");
  const Design d = design_observer(c.models, c.robot, c.spec, c.b).value();
  const double y58 = 0.5 * (c.b.zeta.sampled + 2.0 * 6.0 * c.b.sigma2.sampled);
  EXPECT_LE(d.y_norm, y58 * (1 + 1e-4));
  EXPECT_GE(d.rate_verified, 6.0 * (1 - 1e-3));
  std::printf("sampled LMI: ||Y|| %.4f vs (58) %.4f, %ld samples, %d CSDP solves\n", d.y_norm, y58, d.lmi_samples, d.lmi_solves);
}

// --- 1. inputs ---------------------------------------------------------------------------------

TEST(DesignInputs, PumaFileHasTheNumbersOfPuma560Hpp) {
  const Robot r = load_robot(kRobots + "/puma560.json").value();
  const auto ref = nldo::model::puma560_with_drives_description();
  ASSERT_EQ(r.n, 6);
  for (int i = 0; i < 6; ++i) {
    const auto& l = ref.links[i];
    const ChainLinkJson& j = r.links[static_cast<size_t>(i)];
    EXPECT_NEAR(j.alpha, l.alpha, 1e-15);
    EXPECT_EQ(j.a, l.a);
    EXPECT_EQ(j.d, l.d);
    EXPECT_EQ(j.mass, l.mass);
    EXPECT_EQ(j.com[0], l.com.x);
    EXPECT_EQ(j.com[1], l.com.y);
    EXPECT_EQ(j.com[2], l.com.z);
    EXPECT_EQ(j.inertia[0], l.inertia.xx);
    EXPECT_EQ(j.inertia[1], l.inertia.yy);
    EXPECT_EQ(j.inertia[2], l.inertia.zz);
    EXPECT_NEAR(r.q_min(i), l.position_min, 1e-13);
    EXPECT_NEAR(r.q_max(i), l.position_max, 1e-13);
    EXPECT_EQ(r.qd_max(i), l.velocity_max);
    EXPECT_EQ(j.armature, l.armature);  // G^2 Jm evaluated in the same order: bit-identical
    EXPECT_GT(j.armature, 0.18);
  }
}

// The message of the error a parse returns; a failure if it returns a value.
template <class T>
std::string error_of(const Result<T>& r, const std::string& input) {
  if (r) {
    ADD_FAILURE() << "no error for " << input;
    return "";
  }
  return r.error().message;
}

std::string expect_error(const std::string& text) { return error_of(parse_robot(text, "bad.json"), text); }

const char* kChain =
    R"({"name": "one", "model": "chain", "gravity": [0, 0, -9.81], "links": [
       {"type": "revolute", "alpha": 0, "a": 0, "theta": 0, "d": 0, "axis_sign": 1, "mass": MASS,
        "com": [0.1, 0, 0], "inertia": {"xx": IXX, "yy": 0.01, "zz": 0.01, "xy": 0, "xz": 0, "yz": 0}}],
       "limits": {"position_min": [QMIN], "position_max": [1.0], "velocity_max": [1.0], "torque_max": [5.0]}})";

std::string chain(const std::string& mass, const std::string& ixx, const std::string& qmin) {
  std::string s = kChain;
  s.replace(s.find("MASS"), 4, mass);
  s.replace(s.find("IXX"), 3, ixx);
  s.replace(s.find("QMIN"), 4, qmin);
  return s;
}

TEST(DesignInputs, BadFilesNameTheField) {
  EXPECT_TRUE(parse_robot(chain("1.0", "0.01", "-1.0"), "ok.json").ok());
  EXPECT_NE(expect_error(chain("-1.0", "0.01", "-1.0")).find("links[0].mass"), std::string::npos);
  EXPECT_NE(expect_error(chain("1.0", "-0.01", "-1.0")).find("links[0].inertia"), std::string::npos);
  // Found by fuzz_parsers: the rigid-body check (here xx > yy + zz) named the robot, not the file.
  const std::string triangle = expect_error(chain("1.0", "0.05", "-1.0"));
  EXPECT_EQ(triangle.rfind("bad.json: field 'links[0].inertia': ", 0), 0u) << triangle;
  const std::string empty_ws = expect_error(chain("1.0", "0.01", "2.0"));
  EXPECT_NE(empty_ws.find("limits.position_min[0]"), std::string::npos) << empty_ws;
  EXPECT_NE(empty_ws.find("empty workspace"), std::string::npos);
  EXPECT_NE(expect_error(chain("1.0", "0.01", "-400")).find("degrees"), std::string::npos);  // units
  std::string missing = chain("1.0", "0.01", "-1.0");
  missing.replace(missing.find("\"axis_sign\": 1, "), 16, "");
  EXPECT_NE(expect_error(missing).find("links[0].axis_sign"), std::string::npos) << expect_error(missing);
  // Spec: empty workspace box and a rate given as a period.
  const Robot r = parse_robot(chain("1.0", "0.01", "-1.0"), "ok.json").value();
  const std::string period = R"({"method": "analytical", "beta": 1, "sample_period_s": 1000})";
  EXPECT_NE(error_of(parse_spec(period, "spec.json", r), period).find("sample_period_s"), std::string::npos);
  const std::string box = R"({"method": "analytical", "beta": 1, "sample_period_s": 0.001,
                              "workspace": {"q_min": [0.5], "q_max": [0.5]}})";
  EXPECT_NE(error_of(parse_spec(box, "spec.json", r), box).find("workspace.q_min[0]"), std::string::npos);
}

// Every public loader and step returns its error (no exception leaves the API) and the
// message names the file and the field, or the step and the condition.
TEST(DesignInputs, LoadersReturnErrorsThatNameTheFileAndField) {
  const std::string missing = ::testing::TempDir() + "/nldo_design_no_such_file.json";
  EXPECT_NE(error_of(load_robot(missing), missing).find("nldo_design_no_such_file.json: cannot open"),
            std::string::npos);
  const std::string not_json = R"({"name": "one", )";
  EXPECT_NE(error_of(parse_robot(not_json, "bad.json"), not_json).find("bad.json: not valid JSON"),
            std::string::npos);
  const std::string no_model = R"({"name": "one"})";
  EXPECT_NE(error_of(parse_robot(no_model, "bad.json"), no_model).find("bad.json: field 'model'"),
            std::string::npos);
  const Robot r = parse_robot(chain("1.0", "0.01", "-1.0"), "ok.json").value();
  EXPECT_NE(error_of(load_spec(missing, r), missing).find("cannot open"), std::string::npos);
  EXPECT_NE(error_of(parse_spec("[1, 2]", "spec.json", r), "[1, 2]").find("spec.json: expected a JSON object"),
            std::string::npos);
  // A field of the wrong JSON type: nlohmann::json's own error, returned with the field's name.
  const std::string flag = R"({"method": "analytical", "beta": 1, "sample_period_s": 0.001, "use_margin": "yes"})";
  const std::string flag_error = error_of(parse_spec(flag, "spec.json", r), flag);
  EXPECT_NE(flag_error.find("spec.json: field 'use_margin'"), std::string::npos) << flag_error;
}

TEST(DesignSteps, ReturnErrorsThatNameTheCondition) {
  // compute_bounds needs a model.
  const std::vector<std::unique_ptr<DynModel>> none;
  const Eigen::VectorXd one = Eigen::VectorXd::Ones(1);
  EXPECT_NE(error_of(compute_bounds(none, -one, one, one, 100), "no models").find("no model"), std::string::npos);
  // design_observer: PHANToM over q3 in [-pi, pi], where M^ is not positive definite.
  const std::string ws = "\"workspace\": {\"q_min\": [-1.0, -3.141592653589793], \"q_max\": [1.0, 3.141592653589793]}";
  const Case c = load("phantom.json", "phantom_beta1.json", ws);
  const std::string pd = error_of(design_observer(c.models, c.robot, c.spec, c.b), "phantom");
  EXPECT_NE(pd.find("M^ is not positive definite"), std::string::npos) << pd;
  EXPECT_NE(pd.find("'workspace'"), std::string::npos) << pd;
  // solve_lmi: a variable that appears in no block.
  Lmi lmi;
  lmi.nvars = 2;
  lmi.c = Eigen::VectorXd::Ones(2);
  lmi.add(lmi.add_block(1), 1, 0, 0, 1.0);
  EXPECT_NE(error_of(solve_lmi(lmi), "lmi").find("variable 2 appears nowhere"), std::string::npos);
  // verify_in_simulation: a bad option.
  const Case s = load("scara.json", "scara_beta6.json");
  VerifyOptions o;
  o.substeps = 0;
  const std::string sub = error_of(verify_in_simulation(s.models, s.robot, s.spec, s.b, Design{}, o), "verify");
  EXPECT_NE(sub.find("substeps must be >= 1"), std::string::npos) << sub;
}

}  // namespace
