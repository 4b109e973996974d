// Stop category 0 over CAN: ControlLoop with the collision detector -> CanBackend (the CiA 402
// master) -> LoopbackBus -> DriveEmulator (4 CST drives) -> the SCARA plant, pushed on joint 2
// (index 1) by an external torque. The detecting cycle's write() carries zero torque (the loop
// writes zero before it disables), which the drives apply at that cycle's SYNC; the next
// cycle's write() carries the controlword shutdown of CanBackend::disable(), and at its SYNC
// every drive is out of operation enabled, its power stage off.
#include <gtest/gtest.h>

#include <memory>

#include "nldo_fw/contact_reaction.hpp"
#include "nldo_fw/control_loop.hpp"
#include "nldo_hal/can/can_backend.hpp"
#include "nldo_hal/can/loopback_bus.hpp"
#include "nldo_sim/can/drive_emulator.hpp"
#include "nldo_sim/can/master_config_bridge.hpp"
#include "nldo_sim/can/pumped_transport.hpp"
#include "nldo_sim/can/scara_coupling.hpp"
#include "scara_can_rig.hpp"

namespace nldo::test {
namespace {

using namespace can_rig;
using Bus = hal::can::LoopbackBus<1024, 4>;
using Endpoint = Bus::Endpoint;
using Emu = sim::can::DriveEmulator<4, Endpoint>;

// The study plant with an external joint torque added to the drives' torque.
struct PushedPlant {
  static constexpr int kDof = 4;
  using Vector = Vec<double, 4>;
  PushedPlant(const model::Scara<double>& m) : inner(m, sim::scara_friction_table2(), 2.0, 10) {}
  const auto& state() const { return inner.state(); }
  void advance(const Vector& tau, double period_s) { inner.advance(tau + external, period_s); }
  void hold() { inner.hold(); }
  Plant inner;
  Vector external = Vector::Zero();
};
using PushedCoupling = sim::can::PlantCoupling<PushedPlant>;

struct Pump {
  sim::can::SimTime* time;
  Emu* emu;
  PushedCoupling* coupling;
  void operator()(std::uint32_t elapsed_us) noexcept {
    time->now_us += elapsed_us;
    emu->poll(time->now_us, *coupling);
  }
};
using Transport = sim::can::PumpedTransport<Endpoint, Pump>;
using Backend = hal::can::CanBackend<4, double, Transport, sim::can::SimClock>;
using Sup = fw::DetectorSupervisor<model::Scara<double>>;
using Loop = fw::ControlLoop<Backend, Ctl, 16, Sup>;

constexpr int kPushedJoint = 1;
constexpr double kPushAt = 3.0;  // s, mid-manoeuvre (T = 10 s)

TEST(CanContactReaction, StopCategory0ReachesTheDrivesAtTheNextSync) {
  const hal::can::CanMasterConfig machine = scara_fd_machine();
  const model::Scara<double> plant_model, ctl_model;
  PushedPlant plant(plant_model);
  PushedCoupling coupling{plant, kPeriodS, sim::can::PlantClock::kSync};
  sim::can::SimTime time;
  auto bus = std::make_unique<Bus>();
  Endpoint master_ep, drive_ep;
  auto emu = std::make_unique<Emu>();
  ASSERT_TRUE(bus->attach(master_ep) && bus->attach(drive_ep));
  Emu::Config ec;
  ASSERT_TRUE(sim::can::emulator_config_from(machine, ec));
  Endpoint* drive_buses[] = {&drive_ep};
  ASSERT_TRUE(emu->configure(ec, drive_buses, 1).ok());
  coupling.publish(*emu);
  emu->power_on();
  auto transport = std::make_unique<Transport>(master_ep, Pump{&time, emu.get(), &coupling});
  Transport* transports[] = {transport.get()};
  auto backend = std::make_unique<Backend>(machine, transports, 1, sim::can::SimClock{&time});
  Ctl ctl(ctl_model);
  Sup sup(ctl_model);
  auto loop = std::make_unique<Loop>(*backend, ctl, &sup);

  // Thresholds: the study's free-motion |tau_d^| stays below 5 N.m on every joint over CAN
  // (checked below until the push); the push is 3 x the collision level on joint 2.
  contact::DetectorConfig<4> dc;
  dc.level[0].static_part = V4::Constant(5.0);
  dc.level[1].static_part = V4::Constant(10.0);
  ASSERT_TRUE(sup.configure(dc).ok());
  Loop::Config lc;
  lc.reaction.kind = fw::ReactionKind::kStop0;
  ASSERT_EQ(loop->configure(lc, nldo_config(95.8)), fw::LoopError::kNone)
      << backend->last_error().detail.c_str();
  emu->poll(time.now_us, coupling);
  ASSERT_EQ(loop->request_enable(), fw::LoopError::kNone);

  const long push_k = std::lround(kPushAt / kPeriodS);
  long detected = -1;
  for (long k = 0; k < push_k + 500 && detected < 0; ++k) {
    plant.external.setZero();
    if (k >= push_k) plant.external(kPushedJoint) = 30.0;
    const auto r = loop->cycle(reference_at(static_cast<double>(k) * kPeriodS));
    Loop::Record rec;
    while (loop->telemetry().pop(rec)) {}
    if (r.state == fw::LoopState::kFault) {
      detected = k;
      EXPECT_EQ(r.error, fw::LoopError::kCollisionStop0);
      EXPECT_TRUE(r.event.present);
      EXPECT_EQ(r.event.joint, kPushedJoint);
      EXPECT_TRUE(r.torque.isZero(0.0));
      EXPECT_GE(k, push_k) << "a detection before the push: free motion crossed the threshold";
      // Before this cycle's SYNC is processed, the drives still run.
      EXPECT_TRUE(emu->all_operation_enabled());
    } else {
      ASSERT_EQ(r.state, fw::LoopState::kRunning) << k << ": " << fw::to_string(r.error);
    }
    emu->poll(time.now_us, coupling);
    time.now_us += 1000;
  }
  ASSERT_GE(detected, push_k);
  // At the detecting cycle's SYNC: zero torque on every drive (the zero command went first).
  for (int i = 0; i < 4; ++i) EXPECT_EQ(emu->applied_torque(i), 0.0) << i;
  // The next cycle's write carries the controlword shutdown: out of operation enabled at its SYNC.
  const auto next = loop->cycle(reference_at(static_cast<double>(detected + 1) * kPeriodS));
  EXPECT_EQ(next.state, fw::LoopState::kFault);
  emu->poll(time.now_us, coupling);
  std::printf("over CAN: detected %ld cycles after the push; drive states one cycle later:",
              detected - push_k);
  for (int i = 0; i < 4; ++i) {
    std::printf(" %s;", to_string(emu->drive_state(i)));
    EXPECT_FALSE(emu->operation_enabled(i)) << i;
    EXPECT_EQ(emu->applied_torque(i), 0.0) << i;
  }
  std::printf("\n");
  EXPECT_EQ(loop->counters().fault_count(fw::LoopError::kCollisionStop0), 1u);
}

}  // namespace
}  // namespace nldo::test
