// The SCARA closed-form inertia solve (model/scara_inertia_solver.hpp) that the firmware's
// instruction budget relies on: exact agreement with a dense solve in double, a derived
// rounding bound in Q16.16, refusal of matrices that are not positive definite or lack the
// SCARA pattern, and the solver selection (core/inertia_solver.hpp).
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <cmath>
#include <type_traits>

#include "nldo/core/inertia_solver.hpp"
#include "nldo/fixed.hpp"
#include "nldo/model/scara.hpp"
#include "nldo/model/serial_chain.hpp"

namespace {

using nldo::model::Scara;
using nldo::model::ScaraInertiaSolver;
using Q16 = nldo::fixed::Q<16>;

TEST(ScaraInertiaSolver, SelectedForTheScaraOnly) {
  static_assert(std::is_same_v<nldo::inertia_solver_t<Scara<double>>, ScaraInertiaSolver<double>>);
  static_assert(std::is_same_v<nldo::inertia_solver_t<nldo::model::SerialChain<6, float>>,
                               nldo::Ldlt<float, 6>>);
  SUCCEED();
}

// Against a pivoted LU in double on the same M: both are exact up to double rounding, so
// 1e-12 relative is far above their difference (condition number of M ~ 1e3) and far below
// any structural error (a wrong coupling term changes x by O(1)).
TEST(ScaraInertiaSolver, MatchesDenseSolveInDouble) {
  const Scara<double> robot;
  Scara<double>::Data data;
  ScaraInertiaSolver<double> solver;
  int cases = 0;
  for (double q2 = -3.0; q2 <= 3.0; q2 += 0.25) {
    robot.update_configuration(data, Eigen::Vector4d(0.3, q2, 0.05, -0.7));
    Eigen::Matrix4d m;
    robot.mass_matrix(data, m);
    ASSERT_TRUE(solver.factor(m)) << "q2 = " << q2;
    const Eigen::Vector4d b(1.5, -2.0, 58.8, 0.3);
    Eigen::Vector4d x;
    solver.solve(b, x);
    const Eigen::Vector4d reference = m.partialPivLu().solve(b);
    EXPECT_LE((x - reference).norm(), 1e-12 * reference.norm()) << "q2 = " << q2;
    Eigen::Vector4d aliased = b;
    solver.solve(aliased, aliased);  // x may alias b
    EXPECT_EQ(aliased, x);
    ++cases;
  }
  EXPECT_EQ(cases, 25);
}

// Q16.16: compared with the exact solve of the SAME (already rounded) Q matrix, so only the
// solver's own rounding is measured. u = 2^-16. Error sources, each bounded from the values:
//   det = s11 s22 - s12^2: two rounded products, |e_det| <= u;
//   1/det rounded: |e_inv| <= u / det^2 (from e_det) + u / 2;
//   num = s22 r1 - s12 r2 (x1; x2 alike): two rounded products, |e_num| <= u;
//   x1 = num * inv rounded: |e_x1| <= |num| |e_inv| + inv |e_num| + u / 2;
//   x3 = b3 * (1/f): |e| <= |b3| u / 2 + u / 2;  x4 = b4 * (1/e) + x1 + x2:
//   |e_x4| <= |b4| u / 2 + u / 2 + |e_x1| + |e_x2|  (the sums are exact).
TEST(ScaraInertiaSolver, Q16RoundingWithinDerivedBound) {
  const Scara<Q16> robot;
  Scara<Q16>::Data data;
  ScaraInertiaSolver<Q16> solver;
  const double u = 1.0 / 65536.0;
  double worst_lsb = 0.0;
  for (double q2 = -3.0; q2 <= 3.0; q2 += 0.5) {
    Eigen::Matrix<Q16, 4, 1> q;
    q << Q16(0.3), Q16(q2), Q16(0.05), Q16(-0.7);
    robot.update_configuration(data, q);
    Eigen::Matrix<Q16, 4, 4> m;
    robot.mass_matrix(data, m);
    ASSERT_TRUE(solver.factor(m));
    Eigen::Matrix<Q16, 4, 1> b;
    b << Q16(1.5), Q16(-2.0), Q16(58.8), Q16(0.3);
    Eigen::Matrix<Q16, 4, 1> x;
    solver.solve(b, x);

    const Eigen::Matrix4d md = m.cast<double>();
    const Eigen::Vector4d bd = b.cast<double>();
    const Eigen::Vector4d exact = md.partialPivLu().solve(bd);
    const double s11 = md(0, 0) - md(3, 3), s12 = md(0, 1) - md(3, 3), s22 = md(1, 1) - md(3, 3);
    const double det = s11 * s22 - s12 * s12, inv = 1.0 / det;
    const double r1 = bd(0) + bd(3), r2 = bd(1) + bd(3);
    const double e_inv = u / (det * det) + u / 2;
    const double e_x1 = std::abs(s22 * r1 - s12 * r2) * e_inv + inv * u + u / 2;
    const double e_x2 = std::abs(s11 * r2 - s12 * r1) * e_inv + inv * u + u / 2;
    const double bound[4] = {e_x1, e_x2, std::abs(bd(2)) * u / 2 + u / 2,
                             std::abs(bd(3)) * u / 2 + u / 2 + e_x1 + e_x2};
    for (int i = 0; i < 4; ++i) {
      const double err = std::abs(static_cast<double>(x(i)) - exact(i));
      EXPECT_LE(err, bound[i]) << "q2 = " << q2 << ", x" << i + 1;
      EXPECT_LT(bound[i], 64 * u) << "the bound itself must be tight enough to matter";
      worst_lsb = std::max(worst_lsb, err / u);
    }
  }
  EXPECT_GT(worst_lsb, 0.0);  // rounding happens: the comparison is not trivially exact
}

TEST(ScaraInertiaSolver, RefusesNonPositiveDefiniteAndForeignMatrices) {
  const Scara<double> robot;
  Scara<double>::Data data;
  robot.update_configuration(data, Eigen::Vector4d(0.0, 0.4, 0.0, 0.0));
  Eigen::Matrix4d m;
  robot.mass_matrix(data, m);
  ScaraInertiaSolver<double> solver;
  ASSERT_TRUE(solver.factor(m));

  Eigen::Matrix4d foreign = m;
  foreign(0, 2) = foreign(2, 0) = 1e-3;  // couples joint 3: not the SCARA pattern
  EXPECT_FALSE(solver.factor(foreign));
  EXPECT_FALSE(ScaraInertiaSolver<double>::has_scara_structure(foreign));

  Eigen::Matrix4d bad_f = m;
  bad_f(2, 2) = 0.0;  // joint 3 without mass
  EXPECT_FALSE(solver.factor(bad_f));

  Eigen::Matrix4d bad_e = m;  // joint 4 inertia <= 0 (the couplings follow e)
  bad_e(3, 3) = -0.1;
  bad_e(0, 3) = bad_e(1, 3) = bad_e(3, 0) = bad_e(3, 1) = 0.1;
  EXPECT_FALSE(solver.factor(bad_e));

  // Joints 1-2 block singular after eliminating joint 4: s11 s22 = s12^2.
  Eigen::Matrix4d singular = m;
  const double e = m(3, 3);
  singular(0, 0) = e + 4.0;
  singular(1, 1) = e + 1.0;
  singular(0, 1) = singular(1, 0) = e + 2.0;
  EXPECT_FALSE(solver.factor(singular));
  EXPECT_LE(singular.eigenvalues().real().minCoeff(), 1e-12);  // it really is not PD
}

}  // namespace
