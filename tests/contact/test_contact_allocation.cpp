// The contact path allocates nothing: 1,000 cycles of the momentum observer, the external
// torque, the contact Jacobian, the damped wrench estimate and the detector, with detections,
// releases and resets, in double and Q16.16, under a counting operator new.
#include <gtest/gtest.h>

#include "nldo/contact/collision_detector.hpp"
#include "nldo/contact/external_torque.hpp"
#include "nldo/contact/momentum_observer.hpp"
#include "nldo/contact/momentum_terms.hpp"
#include "nldo/contact/wrench_estimator.hpp"
#include "nldo/fixed/q.hpp"
#include "nldo/model/chain_jacobian.hpp"
#include "nldo/model/puma560.hpp"

#include "support/counting_operator_new.hpp"  // this executable's operator new counts

namespace {

namespace contact = nldo::contact;
namespace model = nldo::model;
using nldo::Vec;

template <class S>
void cycles() {
  using V = Vec<S, 6>;
  const auto desc = model::puma560_description();
  const model::SerialChain<6, S> chain(desc);
  const model::ChainJacobian<6, S> jac(desc);
  const contact::RecursiveChainMomentumModel<6, S> mm(chain, desc);  // the O(N) target path
  typename model::SerialChain<6, S>::Data d{};
  contact::MomentumObserver<S, 6> mo;
  nldo::observer::ObserverConfig<6> oc;
  oc.y = nldo::SquareMat<double, 6>::Identity() * 50.0;
  ASSERT_EQ(mo.configure(oc), contact::MomentumConfigError::kNone);
  contact::WrenchEstimator<S, 6, 6> we;
  ASSERT_TRUE(we.configure({0.05, 0.04, 6}).ok());
  contact::DetectorConfig<6> dc;
  dc.level[0].static_part = Vec<double, 6>::Constant(0.5);
  dc.level[1].static_part = Vec<double, 6>::Constant(2.0);
  dc.level[0].force = 10.0;
  dc.level[1].force = 40.0;
  dc.debounce_samples = 2;
  dc.release_samples = 3;
  contact::CollisionDetector<S, 6> det;
  ASSERT_TRUE(det.configure(dc).ok());
  const contact::NoModelledDisturbance<S, 6> none;
  V q, g;
  for (int i = 0; i < 6; ++i) q(i) = S(0.2 + 0.1 * i);
  chain.update_configuration(d, q);
  chain.gravity(d, g);
  const V zero = V::Zero();
  int onsets = 0, releases = 0;
  g_allocations = 0;
  g_counting = true;
  for (std::uint32_t k = 0; k < 1000; ++k) {
    V ext = V::Zero();
    if ((k / 100) % 2 == 1) ext(1) = S(-8.0);  // contact on and off every 100 samples
    const V tau = g - ext;
    EXPECT_EQ(mo.update(mm, d, q, zero, tau), nldo::StepError::kNone);
    V tau_ext;
    EXPECT_EQ(contact::external_torque(mo.estimate(zero), q, zero, none, tau_ext),
              nldo::StepError::kNone);
    nldo::Mat<S, 6, 6> J;
    EXPECT_EQ(jac.jacobian(d, 5, {}, J), model::JacobianError::kNone);
    contact::WrenchEstimate<S, 6> w;
    EXPECT_EQ(we.estimate(J, tau_ext, w), contact::WrenchError::kNone);
    const auto s = det.step(k, tau_ext, zero, tau, &w.wrench);
    for (int i = 0; i < s.event_count; ++i)
      (s.events[i].kind == contact::EventKind::kOnset ? onsets : releases)++;
    if (k % 250 == 249) {
      det.reset();
      mo.reset();
    }
  }
  g_counting = false;
  EXPECT_EQ(g_allocations.load(), 0);
  EXPECT_GT(onsets, 5);
  EXPECT_GT(releases, 3);
}

TEST(ContactAllocation, DoubleCyclesAllocateNothing) { cycles<double>(); }
TEST(ContactAllocation, FixedPointCyclesAllocateNothing) { cycles<nldo::fixed::Q<16>>(); }

}  // namespace
