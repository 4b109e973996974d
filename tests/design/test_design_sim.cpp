// nldo_design, the parts beyond the paper: drive armature in the chain model, the 6-DOF PUMA 560
// and the mixed R-P-R designs verified in closed-loop simulation, and the URDF import.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <random>
#include <sstream>
#include <string>

#include "design.hpp"
#include "nldo/core/constants.hpp"
#include "nldo/model/puma560.hpp"

using namespace nldo_design;

namespace {

const std::string kRobots = NLDO_DESIGN_ROBOTS;
const std::string kSpecs = NLDO_DESIGN_SPECS;
const std::string kHere = NLDO_DESIGN_TEST_DIR;

using Chain6 = nldo::model::SerialChain<6, double>;

double drives_armature(int i) { return nldo::model::puma560_with_drives_description().links[i].armature; }

// --- armature (serial_chain.hpp) ---------------------------------------------------------------

TEST(ChainArmature, AddsExactlyTheDiagonalAndNothingElse) {
  const Chain6 links(nldo::model::puma560_description());
  const Chain6 drives(nldo::model::puma560_with_drives_description());
  Chain6::Data d1{}, d2{};
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int trial = 0; trial < 20; ++trial) {
    Chain6::Vector q, qd, qdd;
    for (int i = 0; i < 6; ++i) {
      q(i) = 3.0 * u(rng);
      qd(i) = 2.0 * u(rng);
      qdd(i) = 5.0 * u(rng);
    }
    links.update_configuration(d1, q);
    drives.update_configuration(d2, q);
    Chain6::Matrix m1, m2;
    links.mass_matrix(d1, m1);
    drives.mass_matrix(d2, m2);
    for (int r = 0; r < 6; ++r)
      for (int c = 0; c < 6; ++c) {
        if (r != c) {
          EXPECT_EQ(m1(r, c), m2(r, c));  // same operations: bit-identical
        } else {
          const double a = drives_armature(r);
          // One rounded addition: |error| <= ulp(M_ii + a) / 2 <= 2^-53 (M_ii + a).
          EXPECT_NEAR(m2(r, r), m1(r, r) + a, 0x1p-52 * (m1(r, r) + a));
        }
      }
    Chain6::Vector n1, n2, t1, t2;
    links.nonlinear_effects(d1, qd, n1);
    drives.nonlinear_effects(d2, qd, n2);
    for (int i = 0; i < 6; ++i) EXPECT_EQ(n1(i), n2(i));  // qdd = 0: the armature term is absent
    links.inverse_dynamics(d1, qd, qdd, t1);
    drives.inverse_dynamics(d2, qd, qdd, t2);
    // tau = M qdd + N on both sides: the difference is armature * qdd up to two roundings of tau.
    for (int i = 0; i < 6; ++i)
      EXPECT_NEAR(t2(i) - t1(i), drives_armature(i) * qdd(i), 1e-13 * (std::abs(t1(i)) + std::abs(t2(i)) + 1.0));
  }
}

TEST(ChainArmature, ValidationRejectsNegativeAndNonFinite) {
  auto d = nldo::model::puma560_with_drives_description();
  int bad = -1;
  d.links[3].armature = -1e-3;
  EXPECT_EQ(nldo::model::validate(d, &bad), nldo::model::ChainError::kNegativeArmature);
  EXPECT_EQ(bad, 3);
  d.links[3].armature = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(nldo::model::validate(d, &bad), nldo::model::ChainError::kNonFinite);
  d.links[3].armature = 0.0;
  EXPECT_EQ(nldo::model::validate(d, &bad), nldo::model::ChainError::kNone);
}

std::string one_link(const std::string& drive) {
  return R"({"name": "one", "model": "chain", "gravity": [0, 0, -9.81], "links": [
       {"type": "revolute", "alpha": 0, "a": 0, "theta": 0, "d": 0, "axis_sign": 1, "mass": 1.0, )" + drive + R"(
        "com": [0.1, 0, 0], "inertia": {"xx": 0.01, "yy": 0.01, "zz": 0.01, "xy": 0, "xz": 0, "yz": 0}}],
       "limits": {"position_min": [-1], "position_max": [1.0], "velocity_max": [1.0], "torque_max": [5.0]}})";
}

// The message of the error a parse returns; a failure if it returns a value.
template <class T>
std::string error_of(const Result<T>& r) {
  if (r) {
    ADD_FAILURE() << "no error";
    return "";
  }
  return r.error().message;
}

std::string robot_error(const std::string& text) { return error_of(parse_robot(text, "bad.json")); }

TEST(ChainArmature, RobotFileFieldsAreCheckedAndNamed) {
  EXPECT_EQ(parse_robot(one_link(""), "ok.json").value().links[0].armature, 0.0);
  EXPECT_EQ(parse_robot(one_link(R"("armature": 0.25,)"), "ok.json").value().links[0].armature, 0.25);
  EXPECT_EQ(parse_robot(one_link(R"("motor_inertia": 1e-4, "gear_ratio": -50,)"), "ok.json").value().links[0].armature,
            50.0 * 50.0 * 1e-4);
  EXPECT_NE(robot_error(one_link(R"("armature": -0.1,)")).find("links[0].armature"), std::string::npos);
  EXPECT_NE(robot_error(one_link(R"("armature": 0.1, "motor_inertia": 1e-4, "gear_ratio": 10,)")).find("not both"),
            std::string::npos);
  EXPECT_NE(robot_error(one_link(R"("motor_inertia": 1e-4,)")).find("links[0].gear_ratio"), std::string::npos);
  EXPECT_NE(robot_error(one_link(R"("motor_inertia": 200, "gear_ratio": 10,)")).find("wrong units"), std::string::npos);
}

// --- designs verified in simulation ------------------------------------------------------------

struct Case {
  Robot robot;
  Spec spec;
  std::vector<std::unique_ptr<DynModel>> models;
  Bounds b;
  Design d;
};

Case design(const std::string& robot, const std::string& spec) {
  Case c;
  c.robot = load_robot(kRobots + "/" + robot).value();
  c.spec = load_spec(kSpecs + "/" + spec, c.robot).value();
  c.models = make_models(c.robot, c.spec.parameter_box);
  c.b = compute_bounds(c.models, c.spec.q_min, c.spec.q_max, c.spec.qd_max, c.spec.grid_points).value();
  c.d = design_observer(c.models, c.robot, c.spec, c.b).value();
  sampled_data_check(c.models, c.spec, c.b, c.d);
  return c;
}

// The PUMA design is shared by two tests (its bounds take most of the design time).
const Case& puma() {
  static const Case c = design("puma560.json", "puma560_beta2.json");
  return c;
}

void print(const Case& c, const VerifyResult& v) {
  std::printf("%s: sigma1 %.4g sigma2 %.4g zeta %.4g | ||Y|| %.4g, rate certified %.4g, sampled-data %.4g,"
              " sampled Lyapunov %.4g | dt*lambda %.4g | measured %.4g (worst %.4g, ||e|| %.4g, ||e||_X %.4g) /s,"
              " envelope excess %.3g (P: %.3g), |qd|/qdmax %.3f\n",
              c.robot.name.c_str(), c.b.sigma1.bound, c.b.sigma2.bound, c.b.zeta.bound, c.d.y_norm,
              c.d.rate_certified, c.d.rate_sampled_data, c.d.rate_sampled_lmi, c.spec.period_s * c.d.sd_bound,
              v.rate_measured, v.rate_worst, v.error_rate_measured, v.rate_measured_p, v.envelope_excess,
              v.envelope_excess_p, v.max_velocity_ratio);
}

// The claims checked for both arms:
// - the design is accepted at 1 kHz (sampled-data condition with margin), its continuous
//   guarantee is at least beta and the sampled-data guarantee is positive (it is below beta: the
//   O(dt) terms cost 21 % on the PUMA, 55 % on the R-P-R arm whose sigma1 is small);
// - the simulated sqrt(W) stays below the envelope env_k built from the sampled-data rate and the
//   measured forward-Euler residual (verify.cpp derives it; a violation is any excess > 0, the
//   first sample is exactly 0);
// - the fitted decay rate of sqrt(W) and the worst running rate are >= beta (the guarantee is a
//   lower bound: the fit may be faster, never slower);
// - the run stayed in the boxes the bounds hold on (else the envelope would prove nothing);
// - the discrete-time Lyapunov rate is at least beta (1 kHz keeps the requested rate), the
//   ||e||_X envelope holds (a theorem for this loop, as the W one) and the fitted decay of
//   ||e||_X is no slower than that certified rate.
void expect_verified(const Case& c, const VerifyResult& v) {
  EXPECT_TRUE(c.d.sd_ok);
  EXPECT_GE(c.d.rate_certified, c.spec.beta * (1 - 1e-6));
  EXPECT_GT(c.d.rate_sampled_data, 0.0);
  EXPECT_LE(v.envelope_excess, 0.0);
  EXPECT_GE(v.rate_measured, c.spec.beta);
  EXPECT_GE(v.rate_worst, c.spec.beta);
  EXPECT_GT(v.window_samples, 200);  // the fit spans > 0.2 s of decay, not a few samples
  // Two decades at least: e^-(beta T) = e^-5 at the shortest run (PUMA, T = 2.5 s) before the
  // conditioning of W and the sampling floor (the PUMA ends at 1e-3 of the start, floor-limited).
  EXPECT_LT(v.error_final, 1e-2 * v.error0);
  EXPECT_TRUE(v.in_workspace);
  EXPECT_LE(v.max_velocity_ratio, 1.0);
  EXPECT_EQ(v.faults, 0u);
  EXPECT_GE(c.d.rate_sampled_lmi, c.spec.beta);
  EXPECT_TRUE(v.p_envelope);
  EXPECT_LE(v.envelope_excess_p, 0.0);
  EXPECT_GE(v.rate_measured_p, c.d.rate_sampled_lmi);
}

TEST(DesignVerified, Puma560WithDrivesAt1kHz) {
  const Case& c = puma();
  VerifyOptions o;
  o.duration_s = 2.5;  // sqrt(W) reaches 10x its floor after about 1 s at the measured 3 /s
  const VerifyResult v = verify_in_simulation(c.models, c.robot, c.spec, c.b, c.d, o).value();
  print(c, v);
  expect_verified(c, v);
}

TEST(DesignVerified, MixedPrismaticRevoluteArmAt1kHz) {
  const Case c = design("rpr_arm.json", "rpr_arm_beta3.json");
  EXPECT_EQ(c.robot.joint_types[1], "prismatic");
  const VerifyResult v = verify_in_simulation(c.models, c.robot, c.spec, c.b, c.d, VerifyOptions{}).value();
  print(c, v);
  expect_verified(c, v);
}

TEST(DesignVerified, EnvelopeHasTeethAGainTooSmallViolatesIt) {
  // The observer runs with Y / 5 (the PUMA's slowest mode then decays at about 1/5 of the
  // design's): sqrt(W) must leave the design's envelope and the fitted rate falls below beta.
  const Case& c = puma();
  VerifyOptions o;
  o.y_scale = 0.2;
  o.duration_s = 1.0;
  const VerifyResult v = verify_in_simulation(c.models, c.robot, c.spec, c.b, c.d, o).value();
  print(c, v);
  EXPECT_GT(v.envelope_excess, 0.05);
  EXPECT_LT(v.rate_measured, c.spec.beta);
}

// --- URDF import -------------------------------------------------------------------------------

TEST(DesignUrdf, Puma560UrdfGivesTheSameDynamicsAsTheDhFile) {
#ifndef NLDO_DESIGN_HAVE_URDF
  GTEST_SKIP() << "built without urdfdom";
#endif
  const Robot dh = load_robot(kRobots + "/puma560.json").value();
  const Robot ur = load_robot(kHere + "/puma560_urdf.json").value();
  ASSERT_EQ(ur.n, 6);
  EXPECT_EQ(ur.joint_names[2], "joint3");
  for (int i = 0; i < 6; ++i) {  // limits come from the URDF (rad), the DH file has degrees
    EXPECT_NEAR(ur.q_min(i), dh.q_min(i), 1e-12);
    EXPECT_NEAR(ur.q_max(i), dh.q_max(i), 1e-12);
    EXPECT_EQ(ur.qd_max(i), dh.qd_max(i));
    EXPECT_EQ(ur.tau_max(i), dh.tau_max(i));
  }
  const auto a = make_model(dh), b = make_model(ur);
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  MatrixXd ma, mb, da, db;
  VectorXd na, nb;
  double worst_m = 0, worst_n = 0, worst_dm = 0;
  for (int trial = 0; trial < 50; ++trial) {
    VectorXd q(6), qd(6);
    for (int i = 0; i < 6; ++i) {
      q(i) = 3.2 * u(rng);
      qd(i) = 2.0 * u(rng);
    }
    a->mass(q, ma);
    b->mass(q, mb);
    a->nonlinear(q, qd, na);
    b->nonlinear(q, qd, nb);
    worst_m = std::max(worst_m, (ma - mb).cwiseAbs().maxCoeff());
    worst_n = std::max(worst_n, (na - nb).cwiseAbs().maxCoeff());
    for (int k = 0; k < 6; ++k) {
      a->dmass(q, k, da);
      b->dmass(q, k, db);
      worst_dm = std::max(worst_dm, (da - db).cwiseAbs().maxCoeff());
    }
  }
  std::printf("URDF vs DH: max |dM| %.3g, max |dN| %.3g, max |d(dM/dq)| %.3g\n", worst_m, worst_n, worst_dm);
  // Entries are O(1..10) (N up to ~100 N.m of gravity); the two paths differ by a few dozen
  // roundings of the frame conversion (URDF rpy -> quaternion -> matrix, common normals): 1e-12.
  EXPECT_LT(worst_m, 1e-12);
  EXPECT_LT(worst_n, 1e-12 * 100.0);
  EXPECT_LT(worst_dm, 1e-12);
}

const char* kTwoLink = R"(<?xml version="1.0"?>
<robot name="two">
  <link name="base"/>
  <link name="l1"><inertial><origin xyz="0.1 0 0" rpy="0 0 0"/><mass value="1"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
  <link name="l2">INERTIAL2</link>
  <link name="side"><inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.5"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
  <joint name="j1" type="TYPE1"><parent link="base"/><child link="l1"/><origin xyz="0 0 0.2" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>LIMIT1</joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0.2 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="5" velocity="2"/></joint>
  <joint name="js" type="SIDETYPE"><parent link="l1"/><child link="side"/><origin xyz="0 0.1 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/><limit lower="-1" upper="1" effort="5" velocity="2"/></joint>
</robot>)";

std::string two_link(const std::string& type1, const std::string& side_type, bool inertial2 = true) {
  std::string s = kTwoLink;
  auto sub = [&s](const std::string& key, const std::string& v) { s.replace(s.find(key), key.size(), v); };
  sub("INERTIAL2", inertial2 ? R"(<inertial><origin xyz="0.1 0 0" rpy="0 0 0"/><mass value="0.8"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>)"
                             : "");
  sub("TYPE1", type1);
  sub("LIMIT1", type1 == "continuous" || type1 == "floating" || type1 == "planar"
                    ? R"(<limit effort="5" velocity="2"/>)"
                    : R"(<limit lower="-1" upper="1" effort="5" velocity="2"/>)");
  sub("SIDETYPE", side_type);
  return s;
}

std::string urdf_error(const std::string& xml, const std::string& base = "base", const std::string& tip = "l2") {
  return error_of(robot_from_urdf(xml, "t.urdf", base, tip, Eigen::Vector3d(0, 0, -9.81)));
}

TEST(DesignUrdf, ChainsErrorsAndFixedMerging) {
#ifndef NLDO_DESIGN_HAVE_URDF
  GTEST_SKIP() << "built without urdfdom";
#endif
  const Eigen::Vector3d g(0, 0, -9.81);
  // A fixed side link is merged into l1: mass 1 + 0.5.
  const Robot r = robot_from_urdf(two_link("revolute", "fixed"), "t.urdf", "base", "l2", g).value();
  ASSERT_EQ(r.n, 2);
  EXPECT_DOUBLE_EQ(r.links[0].mass, 1.5);
  EXPECT_DOUBLE_EQ(r.links[1].mass, 0.8);
  // Axes z then y, 0.2 m apart along x: skew-perpendicular, MDH alpha = +-pi/2, a = 0.2.
  EXPECT_NEAR(std::abs(r.links[1].alpha), 1.5707963267948966, 1e-12);
  EXPECT_NEAR(r.links[1].a, 0.2, 1e-12);
  const Robot p = robot_from_urdf(two_link("prismatic", "fixed"), "t.urdf", "base", "l2", g).value();
  EXPECT_EQ(p.joint_types[0], "prismatic");
  // Continuous: revolute without position limits (NaN here; the robot file must give them).
  const Robot c = robot_from_urdf(two_link("continuous", "fixed"), "t.urdf", "base", "l2", g).value();
  EXPECT_EQ(c.joint_types[0], "revolute");
  EXPECT_TRUE(std::isnan(c.q_min(0)));
  EXPECT_EQ(c.qd_max(0), 2.0);
  // Errors name the joint or link.
  EXPECT_NE(urdf_error(two_link("floating", "fixed")).find("'j1' is floating"), std::string::npos);
  EXPECT_NE(urdf_error(two_link("planar", "fixed")).find("'j1' is planar"), std::string::npos);
  const std::string tree = urdf_error(two_link("revolute", "revolute"));
  EXPECT_NE(tree.find("not a serial chain: joint 'js'"), std::string::npos) << tree;
  const std::string inertial = urdf_error(two_link("revolute", "fixed", false));
  EXPECT_NE(inertial.find("link 'l2'"), std::string::npos) << inertial;
  EXPECT_NE(inertial.find("no <inertial>"), std::string::npos);
  EXPECT_NE(urdf_error(two_link("revolute", "fixed"), "base", "nowhere").find("tip link 'nowhere' not found"),
            std::string::npos);
  EXPECT_NE(urdf_error(two_link("revolute", "fixed"), "l2", "l1").find("is not below base link"), std::string::npos);
  EXPECT_NE(urdf_error("<robot name=\"x\"><oops/></robot").find("not a valid URDF"), std::string::npos);
}

// A URDF import is a SerialChain like the DH files: the fixed-point analysis certifies it.
TEST(DesignUrdf, ImportedChainGetsTheChainRangeCertificate) {
#ifndef NLDO_DESIGN_HAVE_URDF
  GTEST_SKIP() << "built without urdfdom";
#endif
  const Robot r = robot_from_urdf(two_link("revolute", "fixed"), "t.urdf", "base", "l2", Eigen::Vector3d(0, 0, -9.81))
                      .value();
  const std::string text = R"({"method": "analytical", "beta": 1, "sample_period_s": 0.001, "grid_points": 400})";
  const Spec s = parse_spec(text, "spec.json", r).value();
  const auto models = make_models(r, false);
  const Bounds b = compute_bounds(models, s.q_min, s.q_max, s.qd_max, s.grid_points).value();
  const Design d = design_observer(models, r, s, b).value();
  const FixedPoint f = fixed_point_analysis(r, s, b, d).value();
  ASSERT_TRUE(f.chain.present);
  EXPECT_EQ(f.chain.boxes, 9);  // 3^2 sub-boxes
  EXPECT_GE(f.chain.frac_bits, 1);
  EXPECT_EQ(f.frac_bits, std::min(f.step.frac_bits, f.chain.frac_bits));
  // The chosen format holds margin x every value the chain forms.
  EXPECT_LT(s.fixed_point_margin * f.chain.max_magnitude, std::ldexp(1.0, 31 - f.chain.frac_bits));
  // Link 1's composite mass is the merged 1.5 kg plus link 2's 0.8 kg (exact in the box).
  EXPECT_GE(f.chain.items[2].bound, 2.3 * (1 - 1e-15));
}

// Found by fuzz_parsers: joint4's parent set to link6 closes link4 -> link5 -> link6 -> link4,
// a loop off the root that urdfdom accepts; the walk from the tip to the base never ended.
TEST(DesignUrdf, ALinkCycleIsAnErrorNotAHang) {
#ifndef NLDO_DESIGN_HAVE_URDF
  GTEST_SKIP() << "built without urdfdom";
#endif
  std::ifstream f(kHere + "/puma560.urdf");
  std::stringstream ss;
  ss << f.rdbuf();
  std::string xml = ss.str();
  const std::string from = R"(<parent link="link3"/><child link="link4"/>)";
  ASSERT_NE(xml.find(from), std::string::npos);
  xml.replace(xml.find(from), from.size(), R"(<parent link="link6"/><child link="link4"/>)");
  const std::string e = urdf_error(xml, "base_link", "tool0");
  EXPECT_EQ(e.rfind("t.urdf", 0), 0u) << e;
  EXPECT_NE(e.find("form a cycle"), std::string::npos) << e;
}

TEST(DesignUrdf, RobotFileMustGiveLimitsOfContinuousJoints) {
#ifndef NLDO_DESIGN_HAVE_URDF
  GTEST_SKIP() << "built without urdfdom";
#endif
  const std::string dir = ::testing::TempDir();
  {
    std::ofstream f(dir + "/nldo_design_cont.urdf");
    f << two_link("continuous", "fixed");
  }
  const std::string base = R"({"name": "c", "model": "urdf", "urdf": "nldo_design_cont.urdf", "base": "base", "tip": "l2")";
  const std::string m = error_of(parse_robot(base + "}", dir + "/robot.json"));  // no limits given
  EXPECT_NE(m.find("limits.position_min[0]"), std::string::npos) << m;
  EXPECT_NE(m.find("joint 'j1'"), std::string::npos) << m;
  const Robot r = parse_robot(base + R"(, "angle_unit": "deg", "limits": {"position_min": [-170, -57.29577951308232],
                                   "position_max": [170, 57.29577951308232]}})",
                              dir + "/robot.json")
                      .value();
  EXPECT_NEAR(r.q_min(0), -170.0 * nldo::kPi / 180.0, 1e-15);
  EXPECT_NEAR(r.q_max(1), 1.0, 1e-15);
  EXPECT_EQ(r.tau_max(1), 5.0);  // not overridden: the URDF's effort
}

}  // namespace
