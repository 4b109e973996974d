// The robot file nldo_identify writes loads in the design tool's own loader
// (host_sim/design/robot.cpp, nldo_design_lib), with the values written, the limits of
// robots/phantom.json, and a model whose M^ is that of the identified parameters.
// A separate executable: the design tool uses heap-allocating Eigen (no EIGEN_NO_MALLOC).
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <string>

#include "design.hpp"
#include "nldo/model/dynamics_terms.hpp"
#include "nldo/model/phantom.hpp"
#include "nldo_sim/ident/identify.hpp"

namespace {

using nldo::sim::ident::IdentResult;

TEST(IdentDesignLoader, WrittenRobotFileLoadsInTheDesignTool) {
  // An identification result as identify() returns it (the writer is what is under test):
  // Table 5 shifted by a tenth of each half-width, so the values cannot be the defaults.
  const nldo::model::PhantomParams c = nldo::model::phantom_table5_central(), u = nldo::model::phantom_table5_uncertainty();
  IdentResult r;
  for (int i = 0; i < 8; ++i) {
    r.alpha[i] = c.alpha[i] + 0.1 * u.alpha[i];
    r.alpha_batch[i] = r.alpha[i];
    r.alpha_halfwidth[i] = 0.25 * u.alpha[i];
  }
  r.condition = 123.0;
  r.period_s = 1e-3;
  r.rows_used = 59000;
  const std::string path = std::string(std::getenv("TMPDIR") ? std::getenv("TMPDIR") : "/tmp") + "/nldo_ident_design.json";
  ASSERT_TRUE(nldo::sim::ident::write_robot_json(path, r, nldo::sim::ident::IdentifyOptions{}, {}, "a \"quoted\" test").ok());

  const nldo_design::Robot robot = nldo_design::load_robot(path).value();
  EXPECT_EQ(robot.kind, nldo_design::RobotKind::kPhantom);
  ASSERT_EQ(robot.alpha.size(), 8u);
  for (int i = 0; i < 8; ++i) {
    EXPECT_EQ(robot.alpha[static_cast<size_t>(i)], r.alpha[i]);  // %.17g: exact round trip
    EXPECT_EQ(robot.alpha_halfwidth[static_cast<size_t>(i)], r.alpha_halfwidth[i]);
  }
  // Limits and geometry equal the project's robot file.
  const nldo_design::Robot ref = nldo_design::load_robot(std::string(NLDO_DESIGN_ROBOTS) + "/phantom.json").value();
  EXPECT_EQ(robot.l1, ref.l1);
  EXPECT_EQ(robot.l2, ref.l2);
  for (int j = 0; j < 2; ++j) {
    EXPECT_EQ(robot.q_min(j), ref.q_min(j));
    EXPECT_EQ(robot.q_max(j), ref.q_max(j));
    EXPECT_EQ(robot.qd_max(j), ref.qd_max(j));
    EXPECT_EQ(robot.tau_max(j), ref.tau_max(j));
  }
  // The design tool's model is the identified one: M^ and N^ at a few states, against
  // model::Phantom with the same alpha (same formulas, so equal to rounding: 1e-15).
  nldo::model::PhantomParams p = c;
  for (int i = 0; i < 8; ++i) p.alpha[i] = r.alpha[i];
  const nldo::model::Phantom<double> m(p);
  nldo::model::Phantom<double>::Data d{};
  nldo::model::DynamicsTerms<double, 2> t{};
  const auto dyn = nldo_design::make_model(robot);
  for (double q3 = -1.9; q3 < 3.1; q3 += 0.5) {
    Eigen::VectorXd q(2), qd(2), n(2);
    q << 0.3, q3;
    qd << 0.7, -0.4;
    Eigen::MatrixXd mm;
    dyn->mass(q, mm);
    dyn->nonlinear(q, qd, n);
    nldo::model::compute_terms(m, d, nldo::model::Phantom<double>::Vector(q(0), q(1)),
                               nldo::model::Phantom<double>::Vector(qd(0), qd(1)), t);
    EXPECT_NEAR(mm(0, 0), t.mass(0, 0), 1e-15);
    EXPECT_NEAR(mm(1, 1), t.mass(1, 1), 1e-15);
    EXPECT_NEAR(n(0), t.nonlinear(0), 1e-15);
    EXPECT_NEAR(n(1), t.nonlinear(1), 1e-15);
  }
  std::remove(path.c_str());
}

}  // namespace
