// Allocation-free step: replaces the global operator new/delete with counting versions and
// asserts that a full SCARA step (models + observer + CTC + limits) touches no heap. Eigen's
// own heap path is separately disabled by EIGEN_NO_MALLOC (it would assert).
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <new>

#include "support/scara_fixture.hpp"

namespace {
std::atomic<long> g_allocations{0};
bool g_counting = false;
}  // namespace

// GCC cannot see that these deletes pair with the malloc-based new above.
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
void* operator new(std::size_t size) {
  if (g_counting) ++g_allocations;
  if (void* p = std::malloc(size == 0 ? 1 : size)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t size) { return operator new(size); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }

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
