// The contact reactions over CAN: ControlLoop with the collision detector -> CanBackend (the
// CiA 402 master) -> LoopbackBus -> DriveEmulator (4 CST drives) -> the SCARA plant, pushed on
// joint 2 (index 1) by an external torque. With sync_after_write timing a cycle's write() is
// applied by the drives at that cycle's SYNC, so "the next cycle" of a drive is the SYNC after
// the loop's decision.
//  - stop 0: the detecting cycle's write() carries zero torque (the loop writes zero before it
//    disables), applied at that cycle's SYNC; the next cycle's write() carries the controlword
//    shutdown of CanBackend::disable(), and at its SYNC every drive is out of operation
//    enabled, its power stage off.
//  - stop 1: the controller's torque on the stop ramp reaches the drives at every SYNC up to
//    stop_time (each within half a torque quantum of what the loop wrote), then zero torque at
//    the SYNC of the cycle >= stop_time, power stage off one SYNC later.
//  - reflex hold: the model's gravity alone at the detecting cycle's SYNC (zero on the three
//    horizontal joints, exactly: 0 per mille), until reset_fault(), whose disable() has every
//    drive off at the next SYNC.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <memory>

#include "nldo_fw/contact_reaction.hpp"
#include "nldo_fw/control_loop.hpp"
#include "nldo_hal/can/can_backend.hpp"
#include "nldo_hal/can/drive_scaling.hpp"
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

using Pump = sim::can::EmulatorPump<Emu, PushedCoupling>;
using Transport = sim::can::PumpedTransport<Endpoint, Pump>;
using Backend = hal::can::CanBackend<4, double, Transport, sim::can::SimClock>;
using Sup = fw::DetectorSupervisor<model::Scara<double>>;
using Loop = fw::ControlLoop<Backend, Ctl, 16, Sup>;

constexpr int kPushedJoint = 1;
constexpr double kPushAt = 3.0;  // s, mid-manoeuvre (T = 10 s)

// The in-process CAN rig; cycle() runs one loop cycle and the drives' SYNC processing.
struct Rig {
  explicit Rig(fw::ReactionKind kind, double stop_time_s = 0.05)
      : machine(scara_fd_machine()),
        plant(plant_model),
        coupling{plant, kPeriodS, sim::can::PlantClock::kSync},
        bus(std::make_unique<Bus>()),
        emu(std::make_unique<Emu>()),
        sup(ctl_model),
        ctl(ctl_model) {
    EXPECT_TRUE(bus->attach(master_ep) && bus->attach(drive_ep));
    Emu::Config ec;
    EXPECT_TRUE(sim::can::emulator_config_from(machine, ec));
    Endpoint* drive_buses[] = {&drive_ep};
    EXPECT_TRUE(emu->configure(ec, drive_buses, 1).ok());
    coupling.publish(*emu);
    emu->power_on();
    transport = std::make_unique<Transport>(master_ep, Pump{&time, emu.get(), &coupling});
    Transport* transports[] = {transport.get()};
    backend = std::make_unique<Backend>(machine, transports, 1, sim::can::SimClock{&time});
    loop = std::make_unique<Loop>(*backend, ctl, &sup);
    // Thresholds: the study's free-motion |tau_d^| stays below 5 N.m on every joint over CAN
    // (checked until the push: a detection before it fails); the push is 3 x the collision
    // level on joint 2.
    contact::DetectorConfig<4> dc;
    dc.level[0].static_part = V4::Constant(5.0);
    dc.level[1].static_part = V4::Constant(10.0);
    EXPECT_TRUE(sup.configure(dc).ok());
    Loop::Config lc;
    lc.reaction.kind = kind;
    lc.reaction.stop_time_s = stop_time_s;
    EXPECT_EQ(loop->configure(lc, nldo_config(95.8)), fw::LoopError::kNone)
        << backend->last_error().detail.c_str();
    emu->poll(time.now_us, coupling);
    EXPECT_EQ(loop->request_enable(), fw::LoopError::kNone);
    for (int i = 0; i < 4; ++i) scaling[i] = hal::can::make_scaling(machine.drives[i]);
  }
  // One cycle: the loop, then the drives process its frames and SYNC (torque applied).
  Loop::Result cycle() {
    plant.external.setZero();
    if (k >= push_k && (push_after_detection || loop->reaction_counters().collision_onsets == 0))
      plant.external(kPushedJoint) = 30.0;
    const auto r = loop->cycle(reference_at(static_cast<double>(k) * kPeriodS));
    Loop::Record rec;
    while (loop->telemetry().pop(rec)) {}
    emu->poll(time.now_us, coupling);
    time.now_us += 1000;
    ++k;
    return r;
  }
  // Runs to the cycle whose verdict is a collision onset; returns it (k is then one past it).
  Loop::Result run_to_detection() {
    Loop::Result r;
    while (k < push_k + 500) {
      r = cycle();
      if (loop->reaction_counters().collision_onsets > 0) {
        EXPECT_GE(k - 1, push_k)
            << "a detection before the push: free motion crossed the threshold";
        EXPECT_TRUE(r.event.present);
        EXPECT_EQ(r.event.joint, kPushedJoint);
        return r;
      }
      EXPECT_EQ(r.state, fw::LoopState::kRunning) << k << ": " << fw::to_string(r.error);
    }
    ADD_FAILURE() << "the push was not detected";
    return r;
  }
  // Half a torque quantum (per mille of the rated torque, through the gear) of joint i.
  double half_quantum(int i) const { return 0.5 / std::fabs(scaling[i].permille_per_joint_unit); }
  bool all_drives_off() const {
    for (int i = 0; i < 4; ++i)
      if (emu->operation_enabled(i)) return false;
    return true;
  }

  const hal::can::CanMasterConfig machine;
  const model::Scara<double> plant_model, ctl_model;
  PushedPlant plant;
  PushedCoupling coupling;
  sim::can::SimTime time;
  std::unique_ptr<Bus> bus;
  Endpoint master_ep, drive_ep;
  std::unique_ptr<Emu> emu;
  std::unique_ptr<Transport> transport;
  std::unique_ptr<Backend> backend;
  Sup sup;
  Ctl ctl;
  std::unique_ptr<Loop> loop;
  hal::can::DriveScaling scaling[4];
  // The drive's torque limit applies first (clamped, counted by the master), then rounding.
  double expected_at_drive(int i, double t) const {
    const double limit = machine.drives[i].torque_limit;
    return limit > 0.0 && std::fabs(t) > limit ? std::copysign(limit, t) : t;
  }
  const long push_k = std::lround(kPushAt / kPeriodS);
  bool push_after_detection = true;  // false: an impact, the push ends with the detection
  long k = 0;
};

TEST(CanContactReaction, StopCategory0ReachesTheDrivesAtTheNextSync) {
  auto rig = std::make_unique<Rig>(fw::ReactionKind::kStop0);
  const auto r = rig->run_to_detection();
  const long detected = rig->k - 1;
  EXPECT_EQ(r.state, fw::LoopState::kFault);
  EXPECT_EQ(r.error, fw::LoopError::kCollisionStop0);
  EXPECT_TRUE(r.torque.isZero(0.0));
  // At the detecting cycle's SYNC: zero torque on every drive (the zero command went first),
  // and the drives were still enabled (the shutdown is the next cycle's).
  for (int i = 0; i < 4; ++i) EXPECT_EQ(rig->emu->applied_torque(i), 0.0) << i;
  EXPECT_TRUE(rig->emu->all_operation_enabled());
  // The next cycle's write carries the controlword shutdown: out of operation enabled at its SYNC.
  const auto next = rig->cycle();
  EXPECT_EQ(next.state, fw::LoopState::kFault);
  std::printf("stop 0 over CAN: detected %ld cycles after the push; drive states one cycle later:",
              detected - rig->push_k);
  for (int i = 0; i < 4; ++i) {
    std::printf(" %s;", to_string(rig->emu->drive_state(i)));
    EXPECT_FALSE(rig->emu->operation_enabled(i)) << i;
    EXPECT_EQ(rig->emu->applied_torque(i), 0.0) << i;
  }
  std::printf("\n");
  EXPECT_EQ(rig->loop->counters().fault_count(fw::LoopError::kCollisionStop0), 1u);
}

TEST(CanContactReaction, StopCategory1IsControlledTorqueThenPowerOffAfterTheStopTime) {
  // Ts = 50 ms at 1 ms: the torque goes off at the first cycle >= Ts after the detection, i.e.
  // ceil(50000 us / 1000 us) = 50 cycles later; 49 cycles of controller torque in between.
  constexpr double kStopTime = 0.05;
  constexpr long kStopCycles = (50000 + 999) / 1000;
  auto rig = std::make_unique<Rig>(fw::ReactionKind::kStop1, kStopTime);
  // An impact: the 30 N.m push (the drive's own limit on joint 2) ends at the detection, so the
  // stop is the controller's to make, not a fight against a persisting force at the limit.
  rig->push_after_detection = false;
  const auto r0 = rig->run_to_detection();
  ASSERT_EQ(r0.state, fw::LoopState::kRunning);
  ASSERT_EQ(r0.reaction, fw::ReactionKind::kStop1);
  const double speed_at_detection = rig->loop->last_sample().qd.cwiseAbs().maxCoeff();
  for (long c = 1; c < kStopCycles; ++c) {
    const auto r = rig->cycle();
    ASSERT_EQ(r.state, fw::LoopState::kRunning) << c;
    EXPECT_EQ(r.reaction, fw::ReactionKind::kStop1);
    EXPECT_FALSE(r.torque.isZero(0.0)) << c;
    // What the loop wrote is what every drive applies at this cycle's SYNC.
    for (int i = 0; i < 4; ++i)
      EXPECT_LE(std::fabs(rig->emu->applied_torque(i) - rig->expected_at_drive(i, r.torque(i))),
                rig->half_quantum(i) * (1 + 1e-9))
          << "cycle " << c << " joint " << i;
    EXPECT_TRUE(rig->emu->all_operation_enabled()) << c;
  }
  EXPECT_EQ(rig->loop->reaction_counters().stop1_cycles, static_cast<EventCount>(kStopCycles - 1));
  const double speed_at_end = rig->loop->last_sample().qd.cwiseAbs().maxCoeff();
  EXPECT_LT(speed_at_end, speed_at_detection);
  const auto off = rig->cycle();  // Ts after the detection
  EXPECT_EQ(off.state, fw::LoopState::kFault);
  EXPECT_EQ(off.error, fw::LoopError::kCollisionStop1);
  for (int i = 0; i < 4; ++i) EXPECT_EQ(rig->emu->applied_torque(i), 0.0) << i;
  rig->cycle();  // the shutdown's SYNC
  EXPECT_TRUE(rig->all_drives_off());
  for (int i = 0; i < 4; ++i) EXPECT_EQ(rig->emu->applied_torque(i), 0.0) << i;
  std::printf(
      "stop 1 over CAN, Ts = %.0f ms: %ld cycles of controller torque, max|qd| %.3f -> %.3f "
      "rad/s, zero torque at cycle %ld, power stage off at cycle %ld after the detection\n",
      kStopTime * 1e3, kStopCycles - 1, speed_at_detection, speed_at_end, kStopCycles,
      kStopCycles + 1);
}

TEST(CanContactReaction, ReflexHoldIsGravityAloneAtTheDrivesUntilReset) {
  auto rig = std::make_unique<Rig>(fw::ReactionKind::kReflexHold);
  const auto r0 = rig->run_to_detection();
  ASSERT_EQ(r0.state, fw::LoopState::kRunning);
  ASSERT_EQ(r0.reaction, fw::ReactionKind::kReflexHold);
  model::Scara<double>::Data data;
  for (int c = 0; c < 100; ++c) {
    // The cycle just run (the detecting one first) wrote N^(q, 0) of its sample; the drives
    // applied it at its SYNC.
    const auto& r = c == 0 ? r0 : rig->cycle();
    ASSERT_EQ(r.state, fw::LoopState::kRunning) << c;
    V4 gravity;
    rig->ctl_model.update_configuration(data, rig->loop->last_sample().q);
    rig->ctl_model.nonlinear_effects(data, V4::Zero(), gravity);
    EXPECT_TRUE((r.torque.array() == gravity.array()).all()) << c;
    for (int i : {0, 1, 3}) EXPECT_EQ(rig->emu->applied_torque(i), 0.0) << c << " " << i;
    EXPECT_LE(std::fabs(rig->emu->applied_torque(2) - gravity(2)),
              rig->half_quantum(2) * (1 + 1e-9))
        << c;
    EXPECT_TRUE(rig->emu->all_operation_enabled());
  }
  EXPECT_EQ(rig->loop->reaction_counters().reflex_cycles, 100u);
  ASSERT_EQ(rig->loop->reset_fault(), fw::LoopError::kNone);
  EXPECT_EQ(rig->loop->state(), fw::LoopState::kWaitingForEnable);
  rig->cycle();  // the SYNC after reset_fault()'s zero torque and shutdown
  EXPECT_TRUE(rig->all_drives_off());
  for (int i = 0; i < 4; ++i) EXPECT_EQ(rig->emu->applied_torque(i), 0.0) << i;
}

}  // namespace
}  // namespace nldo::test
