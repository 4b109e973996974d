// The contact reactions over CAN: ControlLoop with the collision detector -> CanBackend (the
// CiA 402 master) -> LoopbackBus -> DriveEmulator (4 CST drives) -> the SCARA plant, pushed on
// joint 2 (index 1) by an external torque. With sync_after_write timing a cycle's write() is
// applied by the drives at that cycle's SYNC, so "the next cycle" of a drive is the SYNC after
// the loop's decision.
//  - stop 0: the detecting cycle's write() carries zero torque (the loop writes zero before it
//    disables), applied at that cycle's SYNC; the next cycle's write() carries the CiA 402
//    quick stop of CanBackend::disable(), and with the quick stop option code 0 the master
//    wrote at configure() (disable drive function) every drive is in switch on disabled at its
//    SYNC, its power stage off: no ramp of the drive's own.
//  - stop 1: the controller's torque on the stop ramp reaches the drives at every SYNC up to
//    stop_time (each within half a torque quantum of what the loop wrote), then zero torque at
//    the SYNC of the cycle >= stop_time, power stage off one SYNC later.
//  - reflex hold: the model's gravity alone at the detecting cycle's SYNC (zero on the three
//    horizontal joints, exactly: 0 per mille), until reset_fault(), whose disable() has every
//    drive off at the next SYNC.
//  - reflex back-off: the back-off test's geometry (test_contact_back_off.cpp: the bent arm
//    swings joint 1 into a stiff wall) behind the CAN emulator: the controller's torque reaches
//    every drive at every SYNC of the move and the hold after it, the tool ends the configured
//    distance along f^/|f^| from where it was detected (the SimBackend test's tolerance plus
//    the position quantisation of the drives), out of contact, the loop still running the
//    reflex until reset_fault().
#include <gtest/gtest.h>
#include <Eigen/SVD>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>

#include "nldo/model/scara_chain.hpp"
#include "nldo_fw/contact_geometry.hpp"
#include "nldo_fw/contact_reaction.hpp"
#include "nldo_fw/control_loop.hpp"
#include "nldo_hal/can/can_backend.hpp"
#include "nldo_hal/can/drive_scaling.hpp"
#include "nldo_hal/can/loopback_bus.hpp"
#include "nldo_sim/can/drive_config.hpp"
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
  // The master wrote 0x605A = 0 to every drive at configure(); none has had a quick stop yet.
  for (int i = 0; i < 4; ++i) {
    EXPECT_EQ(rig->emu->quick_stop_option(i), hal::can::cia402::kQuickStopDisableDrive) << i;
    EXPECT_EQ(rig->emu->quick_stops(i), 0u) << i;
  }
  // The next cycle's write carries the quick stop: at its SYNC every drive acted on it once and
  // is in switch on disabled (power stage off, no quick stop active: no ramp).
  const auto next = rig->cycle();
  EXPECT_EQ(next.state, fw::LoopState::kFault);
  std::printf("stop 0 over CAN: detected %ld cycles after the push; drive states one cycle later:",
              detected - rig->push_k);
  for (int i = 0; i < 4; ++i) {
    std::printf(" %s;", to_string(rig->emu->drive_state(i)));
    EXPECT_EQ(rig->emu->controlword(i), hal::can::cia402::kCwQuickStop) << i;
    EXPECT_EQ(rig->emu->quick_stops(i), 1u) << i;
    EXPECT_EQ(rig->emu->drive_state(i), hal::can::cia402::DriveState::kSwitchOnDisabled) << i;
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

// ---- The back-off reflex over CAN ---------------------------------------------------------------
// The geometry of test_contact_back_off.cpp: from the bent arm (q2 = pi/2) joint 1 swings by
// kSwing over kSwingS (quintic, rest to rest) and the tool runs into a wall put where a free
// run's tool is at sample kWallAt, its normal against the tool's velocity there.
using V2 = Vec<double, 2>;
using V3 = Vec<double, 3>;
constexpr double kSwingS = 1.5;  // s
constexpr double kSwing = 0.8;   // rad, joint 1
constexpr long kWallAt = 400;    // samples

// Tool position in the horizontal plane (closed-form forward kinematics of the paper's SCARA,
// independent of the chain code the reflex uses).
V2 tool_xy(const model::ScaraPhysical& s, const V4& q) {
  return V2(s.a1 * std::cos(q(0)) + s.a2 * std::cos(q(0) + q(1)),
            s.a1 * std::sin(q(0)) + s.a2 * std::sin(q(0) + q(1)));
}

// The study plant behind the drives plus the wall's force at the tool (the half plane
// n . (p - p0) >= 0 is free; inside, F = n (k depth - c n . v), never pulling), applied as
// J^T F and held over the period like the drives' torque, as in the SimBackend test.
struct WalledPlant {
  static constexpr int kDof = 4;
  explicit WalledPlant(const model::Scara<double>& m)
      : model(m), inner(m, sim::scara_friction_table2(), 2.0, 10) {}
  const auto& state() const { return inner.state(); }
  void start_at(const V4& q) {
    Plant::Plant::State st;
    st.q = q;
    inner.plant.set_state(st);
  }
  V2 force_now() const {
    if (!wall_on) return V2::Zero();
    const V4& q = inner.state().q;
    Mat<double, 4, 4> j;
    model.jacobian(q, j);
    const V2 v = j.topRows<2>() * inner.state().qd;
    const double depth = -normal.dot(tool_xy(physical, q) - wall_point);
    if (depth <= 0.0) return V2::Zero();
    return normal * std::max(0.0, stiffness * depth - damping * normal.dot(v));
  }
  void advance(const V4& tau, double period_s) {
    last_force = force_now();
    Mat<double, 4, 4> j;
    model.jacobian(inner.state().q, j);
    inner.advance(tau + j.topRows<2>().transpose() * last_force, period_s);
  }
  void hold() {
    inner.hold();
    last_force = force_now();
  }
  const model::Scara<double>& model;
  model::ScaraPhysical physical{};
  Plant inner;
  bool wall_on = false;
  V2 wall_point = V2::Zero(), normal = V2::UnitX();
  double stiffness = 5e3, damping = 100.0;  // N/m, N.s/m
  V2 last_force = V2::Zero();
};

using WalledCoupling = sim::can::PlantCoupling<WalledPlant>;
using WalledPump = sim::can::EmulatorPump<Emu, WalledCoupling>;
using WalledTransport = sim::can::PumpedTransport<Endpoint, WalledPump>;
using WalledBackend = hal::can::CanBackend<4, double, WalledTransport, sim::can::SimClock>;
using Geometry = fw::ChainContactGeometry<4, double, 2>;  // the arm moves in x and y
using GeoSup = fw::DetectorSupervisor<model::Scara<double>, Geometry>;
using BackOffLoop = fw::ControlLoop<WalledBackend, Ctl, 16, GeoSup>;

Geometry make_geometry() {
  model::Point3<double> points[4];
  fw::scara_contact_points(model::ScaraPhysical{}, points);
  return Geometry(model::scara_chain_description(model::ScaraPhysical{}), points);
}

struct BackOffRig {
  explicit BackOffRig(bool with_supervisor)
      : machine(scara_fd_machine()),
        plant(plant_model),
        coupling{plant, kPeriodS, sim::can::PlantClock::kSync},
        bus(std::make_unique<Bus>()),
        emu(std::make_unique<Emu>()),
        geometry(make_geometry()),
        sup(ctl_model, &geometry),
        ctl(ctl_model) {
    plant.start_at(start());
    EXPECT_TRUE(bus->attach(master_ep) && bus->attach(drive_ep));
    Emu::Config ec;
    EXPECT_TRUE(sim::can::emulator_config_from(machine, ec));
    Endpoint* drive_buses[] = {&drive_ep};
    EXPECT_TRUE(emu->configure(ec, drive_buses, 1).ok());
    coupling.publish(*emu);
    emu->power_on();
    transport =
        std::make_unique<WalledTransport>(master_ep, WalledPump{&time, emu.get(), &coupling});
    WalledTransport* transports[] = {transport.get()};
    backend = std::make_unique<WalledBackend>(machine, transports, 1, sim::can::SimClock{&time});
    loop = std::make_unique<BackOffLoop>(*backend, ctl, with_supervisor ? &sup : nullptr);
    for (int i = 0; i < 4; ++i) {
      scaling[i] = hal::can::make_scaling(machine.drives[i]);
      position_lsb(i) =
          sim::can::DriveScaling(sim::can::drive_config_from(machine.drives[i])).position_lsb();
    }
  }
  // Twice the back-off test's bandwidth (kp = 400, kv = 40: 20 rad/s, critically damped): over
  // CAN the torque quantum (0.13 N.m on joint 1) leaves a static deadband of about half a
  // quantum / (kp M), 2.7 mm of tracking residual at the tool at kp = 100, 0.2 mm here. y = 40
  // because the CST delay of sync_after_write halves the observer's sampled-data limit (y < 57
  // for the SCARA at 1 kHz, can_backend.hpp).
  static Ctl::Config controller_config() {
    Ctl::Config c;
    c.gains.kp = V4::Constant(400.0);
    c.gains.kv = V4::Constant(40.0);
    c.observer.y = observer::scalar_gain<4>(40.0);
    c.observer.period_s = kPeriodS;
    c.compensation = control::Compensation::kSharedModel;
    return c;
  }
  fw::LoopError configure_and_enable(fw::ReactionKind kind, const contact::DetectorConfig<4>& dc,
                                     double distance_m, double speed_mps) {
    if (!sup.configure(dc).ok()) return fw::LoopError::kConfigRejected;
    BackOffLoop::Config lc;
    lc.reaction.kind = kind;
    lc.reaction.back_off_distance_m = distance_m;
    lc.reaction.back_off_speed_mps = speed_mps;
    const fw::LoopError e = loop->configure(lc, controller_config());
    if (e != fw::LoopError::kNone) return e;
    emu->poll(time.now_us, coupling);
    return loop->request_enable();
  }
  static V4 start() { return V4(0.0, kPi / 2, 0.05, 0.0); }
  control::Reference<double, 4> reference() const {
    control::Reference<double, 4> r;
    const double u = std::min(1.0, static_cast<double>(k) * kPeriodS / kSwingS);
    const double moving = u < 1.0 ? 1.0 : 0.0;
    r.q = start();
    r.q(0) += kSwing * (10 * std::pow(u, 3) - 15 * std::pow(u, 4) + 6 * std::pow(u, 5));
    r.qd(0) = moving * kSwing * (30 * u * u - 60 * std::pow(u, 3) + 30 * std::pow(u, 4)) / kSwingS;
    r.qdd(0) =
        moving * kSwing * (60 * u - 180 * u * u + 120 * std::pow(u, 3)) / (kSwingS * kSwingS);
    return r;
  }
  // One cycle, as Rig::cycle(). q_true_sampled: the plant's joints at the last SYNC, which the
  // drives' TPDOs reported and this cycle's read() returns.
  BackOffLoop::Result cycle() {
    q_true_sampled = plant.state().q;
    const auto r = loop->cycle(reference());
    BackOffLoop::Record rec;
    while (loop->telemetry().pop(rec)) {}
    emu->poll(time.now_us, coupling);
    time.now_us += 1000;
    ++k;
    return r;
  }
  double half_quantum(int i) const { return 0.5 / std::fabs(scaling[i].permille_per_joint_unit); }
  double expected_at_drive(int i, double t) const {
    const double limit = machine.drives[i].torque_limit;
    return limit > 0.0 && std::fabs(t) > limit ? std::copysign(limit, t) : t;
  }

  const hal::can::CanMasterConfig machine;
  const model::Scara<double> plant_model, ctl_model;
  WalledPlant plant;
  WalledCoupling coupling;
  sim::can::SimTime time;
  std::unique_ptr<Bus> bus;
  Endpoint master_ep, drive_ep;
  std::unique_ptr<Emu> emu;
  std::unique_ptr<WalledTransport> transport;
  std::unique_ptr<WalledBackend> backend;
  Geometry geometry;
  GeoSup sup;
  Ctl ctl;
  std::unique_ptr<BackOffLoop> loop;
  hal::can::DriveScaling scaling[4];
  V4 position_lsb = V4::Zero();
  V4 q_true_sampled = V4::Zero();
  long k = 0;
};

struct FreeRunOverCan {
  contact::DetectorConfig<4> config;
  V2 tool_at_wall = V2::Zero(), velocity_at_wall = V2::Zero();
  V4 peak = V4::Zero();
};

// A free-motion run of the same CAN rig: the thresholds (contact = 2 max|tau_d^| + 1 N.m,
// collision = 1.5 x contact, as in the SimBackend test) and the tool at kWallAt.
FreeRunOverCan free_run_over_can() {
  auto rig = std::make_unique<BackOffRig>(false);
  FreeRunOverCan out;
  EXPECT_EQ(
      rig->configure_and_enable(fw::ReactionKind::kNone, contact::DetectorConfig<4>{}, 0.02, 0.1),
      fw::LoopError::kNone);
  for (long i = 0; i < std::lround(kSwingS / kPeriodS); ++i) {
    if (i == kWallAt) {
      const auto& st = rig->plant.state();
      out.tool_at_wall = tool_xy(rig->plant.physical, st.q);
      Mat<double, 4, 4> j;
      rig->plant_model.jacobian(st.q, j);
      out.velocity_at_wall = j.topRows<2>() * st.qd;
    }
    const auto r = rig->cycle();
    EXPECT_EQ(r.state, fw::LoopState::kRunning) << i;
    out.peak = out.peak.cwiseMax(r.tau_hat.cwiseAbs());
  }
  out.config.level[0].static_part = 2.0 * out.peak + V4::Constant(1.0);
  out.config.level[1].static_part = 1.5 * out.config.level[0].static_part;
  return out;
}

TEST(CanContactReaction, ReflexBackOffMovesTheToolBackByTheDistanceOverCan) {
  constexpr double kDistance = 0.02, kSpeed = 0.1;  // m, m/s (the SimBackend test's)
  constexpr long kHoldCycles = 1000;
  const FreeRunOverCan free = free_run_over_can();
  auto rig = std::make_unique<BackOffRig>(true);
  ASSERT_EQ(
      rig->configure_and_enable(fw::ReactionKind::kReflexBackOff, free.config, kDistance, kSpeed),
      fw::LoopError::kNone)
      << rig->backend->last_error().detail.c_str();
  ASSERT_GT(free.velocity_at_wall.norm(), 0.1);
  rig->plant.wall_on = true;
  rig->plant.normal = -free.velocity_at_wall.normalized();
  rig->plant.wall_point = free.tool_at_wall;

  V4 q0 = V4::Zero(), q0_true = V4::Zero(), tau_at_detection = V4::Zero();
  bool detected = false;
  for (long i = 0; i < std::lround(kSwingS / kPeriodS) && !detected; ++i) {
    const auto r = rig->cycle();
    ASSERT_EQ(r.state, fw::LoopState::kRunning) << i;
    if (rig->loop->reaction_counters().collision_onsets > 0) {
      detected = true;
      q0 = rig->loop->last_sample().q;
      q0_true = rig->q_true_sampled;
      tau_at_detection = r.tau_hat;
      EXPECT_EQ(r.reaction, fw::ReactionKind::kReflexBackOff);
      EXPECT_GE(i, kWallAt - 5);  // not before the wall (5 cycles: the free run's rounding)
    }
  }
  ASSERT_TRUE(detected);
  // The sample is the plant at the last SYNC, quantised to the drives' position increment.
  for (int i = 0; i < 4; ++i)
    EXPECT_LE(std::abs(q0(i) - q0_true(i)), 0.5 * rig->position_lsb(i) * (1 + 1e-9)) << i;
  const auto& plan = rig->loop->back_off_plan();
  ASSERT_EQ(plan.outcome, fw::BackOffOutcome::kPlanned)
      << fw::to_string(plan.outcome) << " sigma_min " << plan.sigma_min;
  EXPECT_EQ(plan.link, 1);
  const V3 dir = plan.direction;
  // The direction of f^: within asin(kappa |dt| / |tau|) of the wall normal, |dt| bounded by
  // the free run's peak |tau_d^| (the argument of the SimBackend test; over CAN the peak
  // includes the torque and position quantisation, which act the same way in contact).
  {
    Mat<double, 4, 4> j;
    rig->ctl_model.jacobian(q0, j);
    const Eigen::JacobiSVD<Mat<double, 2, 2>> svd(j.topLeftCorner<2, 2>());
    const double kappa = svd.singularValues()(0) / svd.singularValues()(1);
    const double ratio = kappa * free.peak.head<2>().norm() / tau_at_detection.head<2>().norm();
    ASSERT_LT(ratio, 1.0);
    const double angle = std::acos(std::min(1.0, dir.head<2>().dot(rig->plant.normal)));
    std::printf("over CAN: direction of f^ %.1f deg from the wall normal (bound %.1f deg)\n",
                angle * 180.0 / kPi, std::asin(ratio) * 180.0 / kPi);
    EXPECT_LE(angle, std::asin(ratio));
  }
  const double duration = rig->loop->back_off_duration_s();
  EXPECT_DOUBLE_EQ(duration, 15.0 / 8.0 * kDistance / kSpeed);

  // The tool's true displacement along f^/|f^| from the plant at the detecting sample (q0_true)
  // to the plant at a later sample q. Tolerance: the SimBackend test's three parts (damping of
  // the pseudo-inverse, linearisation, tracking of the plan's end q0 + dq, here measured on the
  // true joints), plus the offset of the plan's base q0 (a quantised sample) from the true
  // start, through the same Jacobian-column bounds (R per revolute joint, 1 for the prismatic).
  const model::ScaraPhysical s;
  const double reach = s.a1 + s.a2;
  const auto rev_norm = [&](const V4& e) {
    return reach * (std::abs(e(0)) + std::abs(e(1)) + std::abs(e(3))) + std::abs(e(2));
  };
  const double l2 = plan.damping * plan.damping, s2 = plan.sigma_min * plan.sigma_min;
  const double damping_part = l2 / (s2 + l2) * kDistance;
  const double dq_rev = std::abs(plan.dq(0)) + std::abs(plan.dq(1)) + std::abs(plan.dq(3));
  const double linear_part = 0.5 * reach * dq_rev * dq_rev;
  const double base_part = rev_norm(q0 - q0_true);
  const V2 side = V2(-dir(1), dir(0)).normalized();
  struct Check {
    double along, sideways, tracking, tolerance;
  };
  const auto check = [&](const V4& q) {
    const V2 moved = tool_xy(rig->plant.physical, q) - tool_xy(rig->plant.physical, q0_true);
    Check c;
    c.along = moved.dot(dir.head<2>());  // the tool's z does not enter x, y
    c.sideways = moved.dot(side);
    c.tracking = rev_norm(q - (q0 + plan.dq));
    c.tolerance = damping_part + linear_part + c.tracking + base_part;
    return c;
  };

  // The move, then 1 s of hold at its end: every cycle's torque reaches every drive at that
  // cycle's SYNC (within half a torque quantum, after the drive's limit). At rest at the end:
  // over the second half of the hold the tool stays the distance along f^ within the
  // tolerance at every sample.
  const auto move_cycles = static_cast<long>(std::ceil(duration / kPeriodS));
  double peak_force_after = 0.0, worst_torque_error = 0.0, worst_margin = HUGE_VAL;
  for (long c = 0; c < move_cycles + kHoldCycles; ++c) {
    const auto r = rig->cycle();
    ASSERT_EQ(r.state, fw::LoopState::kRunning) << c;
    ASSERT_EQ(r.reaction, fw::ReactionKind::kReflexBackOff) << c;
    for (int i = 0; i < 4; ++i) {
      const double err =
          std::fabs(rig->emu->applied_torque(i) - rig->expected_at_drive(i, r.torque(i)));
      worst_torque_error = std::max(worst_torque_error, err / rig->half_quantum(i));
      EXPECT_LE(err, rig->half_quantum(i) * (1 + 1e-9)) << "cycle " << c << " joint " << i;
    }
    EXPECT_TRUE(rig->emu->all_operation_enabled()) << c;
    if (c > move_cycles + kHoldCycles / 2) {
      peak_force_after = std::max(peak_force_after, rig->plant.last_force.norm());
      const Check k = check(rig->q_true_sampled);
      EXPECT_LE(std::abs(k.along - kDistance), k.tolerance) << c;
      EXPECT_LE(std::abs(k.sideways), k.tolerance) << c;
      worst_margin = std::min(worst_margin, k.tolerance - std::abs(k.along - kDistance));
    }
  }
  EXPECT_EQ(peak_force_after, 0.0) << "the tool is still in contact after the back-off";
  EXPECT_EQ(rig->loop->reaction_counters().back_off_cycles,
            static_cast<EventCount>(move_cycles + kHoldCycles));
  EXPECT_EQ(rig->loop->reaction_counters().back_off_fallbacks, 0u);

  const Check end = check(rig->q_true_sampled);  // the sample the last cycle read
  std::printf(
      "back-off over CAN: %.4f m along f^ (configured %.4f m): |error| %.2e <= %.2e (damping "
      "%.2e, linearisation %.2e, tracking %.2e, quantised base %.2e), sideways %.2e; smallest "
      "margin over the last 0.5 s %.2e; move %.0f ms; torque at the drives within %.3f half "
      "quanta; max|qd| at the end %.2e rad/s\n",
      end.along, kDistance, std::abs(end.along - kDistance), end.tolerance, damping_part,
      linear_part, end.tracking, base_part, end.sideways, worst_margin, duration * 1e3,
      worst_torque_error, rig->plant.state().qd.cwiseAbs().maxCoeff());
  EXPECT_LE(std::abs(end.along - kDistance), end.tolerance);
  // The tolerance must not hide a wrong move. What the CAN path adds to it (tracking under the
  // torque quantum, the quantised base) stays below 0.1 d; the linearisation part is the
  // plan's own (1.85 mm of the SimBackend test's 1.94 mm at this distance). In total below
  // d / 2: no move, the reverse direction or twice the distance all fail the check above.
  EXPECT_LT(end.tracking + base_part, 0.1 * kDistance);
  EXPECT_LT(end.tolerance, 0.5 * kDistance);
  EXPECT_LE(std::abs(end.sideways), end.tolerance);

  // reset_fault() ends the reflex: zero torque and the drives off at the next SYNC.
  ASSERT_EQ(rig->loop->reset_fault(), fw::LoopError::kNone);
  EXPECT_EQ(rig->loop->state(), fw::LoopState::kWaitingForEnable);
  EXPECT_EQ(rig->loop->reaction(), fw::ReactionKind::kNone);
  rig->cycle();
  for (int i = 0; i < 4; ++i) {
    EXPECT_FALSE(rig->emu->operation_enabled(i)) << i;
    EXPECT_EQ(rig->emu->applied_torque(i), 0.0) << i;
  }
}

}  // namespace
}  // namespace nldo::test
