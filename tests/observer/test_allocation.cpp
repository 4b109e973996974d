// Allocation-free step: replaces the global operator new/delete with counting versions and
// asserts that a full SCARA step (models + observer + CTC + limits) touches no heap. Eigen's
// own heap path is separately disabled by EIGEN_NO_MALLOC (it would assert).
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <new>

#include "support/scara_fixture.hpp"

#include "support/counting_operator_new.hpp"  // this executable's operator new counts

namespace nldo::test {
namespace {

TEST(Allocation, CountingHookSeesAnAllocation) {
  // Teeth: the hook itself works.
  g_allocations = 0;
  g_counting = true;
  int* p = new int(3);
  g_counting = false;
  delete p;
  EXPECT_EQ(g_allocations.load(), 1);
}

TEST(Allocation, ScaraControlStepIsAllocationFree) {
  const model::Scara<double> scara;
  control::JointController<model::Scara<double>> ctl(scara);
  control::JointController<model::Scara<double>>::Config cfg;
  cfg.gains.kp = Vec4::Constant(2.0);
  cfg.gains.kv = Vec4::Constant(1.5);
  cfg.observer.y = observer::scalar_gain<4>(95.8);
  ASSERT_EQ(ctl.configure(cfg), observer::ConfigError::kNone);
  Vec4 q = Vec4::Zero(), qd = Vec4::Zero();
  g_allocations = 0;
  g_counting = true;
  for (int k = 0; k < 1000; ++k) {
    const auto ref = sim::pick_and_place<4>(kScaraFinal, kScaraDuration, 1e-3 * k);
    const auto out = ctl.step(q, qd, ref);
    q += 1e-3 * qd;
    qd += 1e-3 * out.torque_command * 0.01;
  }
  g_counting = false;
  EXPECT_EQ(g_allocations.load(), 0);
}

}  // namespace
}  // namespace nldo::test
