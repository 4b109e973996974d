// Consumer of an installed nldo: the SCARA mass matrix at q2 = 0 has M(0,0) = p1 + p2.
// Exit status 0 on success.
#include <cstdio>

#include "nldo/model/scara.hpp"

#ifndef EIGEN_MPL2_ONLY
#error "nldo::nldo must propagate EIGEN_MPL2_ONLY to its consumers"
#endif
#if __cplusplus < 201703L
#error "nldo::nldo must require C++17 (cxx_std_17) of its consumers"
#endif

int main() {
  using Robot = nldo::model::Scara<double>;
  const Robot robot;
  Robot::Data data;
  Robot::Vector q = Robot::Vector::Zero();  // q2 = 0
  robot.update_configuration(data, q);
  Robot::Matrix m;
  robot.mass_matrix(data, m);

  const nldo::model::ScaraLumped& p = robot.lumped_parameters();
  const double expected = p.p1 + p.p2;
  std::printf("nldo consumer: M(0,0) = %.17g, p1 + p2 = %.17g\n", m(0, 0), expected);
  if (m(0, 0) != expected) {
    std::printf("nldo consumer: FAILED\n");
    return 1;
  }
  return 0;
}
