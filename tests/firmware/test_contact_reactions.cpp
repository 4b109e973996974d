// Contact reactions of the control loop (nldo_fw/contact_reaction.hpp) over SimBackend with the
// SCARA plant of section 5, pushed by an external joint torque to cause a detection:
//  - a supervisor with no reaction configured leaves the torque sequence bit-identical to a
//    loop without one, and records the events;
//  - stop category 0 writes zero torque and disables in the detecting cycle;
//  - stop category 1 writes the controller's torque on the stop reference for exactly
//    ceil(stop_time / T) - 1 cycles after the detection, then zero torque, disabled, latched;
//  - the reflex hold writes the model's gravity alone (zero on the joints without gravity, so
//    the pushed joint yields) until reset_fault();
//  - 1,000 cycles with detections, reactions and resets allocate nothing.
// Thresholds come from a free-motion run of the same rig (twice the largest |tau_d^| seen, plus
// 1 N.m), and the push is three times the collision threshold, as issue 13's impact class.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <memory>

#include "nldo/nldo.hpp"
#include "nldo_fw/contact_reaction.hpp"
#include "nldo_fw/control_loop.hpp"
#include "nldo_hal/sim/pick_and_place.hpp"
#include "nldo_hal/sim/scara_plant.hpp"
#include "nldo_hal/sim_backend.hpp"
#include "nldo_sim/scara_study.hpp"

#include "support/counting_operator_new.hpp"  // this executable's operator new counts

namespace nldo::test {
namespace {

using V4 = Vec<double, 4>;
using fw::LoopError;
using fw::LoopState;
using fw::ReactionKind;

// The study's SCARA plant with an external joint torque added to the drive torque.
struct PushedScara {
  static constexpr int kDof = 4;
  PushedScara(const model::Scara<double>& m, double payload_n)
      : inner(m, sim::scara_friction_table2(), payload_n, 10) {}
  const auto& state() const { return inner.state(); }
  void advance(const V4& tau, double period_s) { inner.advance(tau + external, period_s); }
  sim::ScaraPlant inner;
  V4 external = V4::Zero();
};

constexpr double kPeriod = 1e-3;
constexpr double kDuration = 2.0;
constexpr int kPushedJoint = 1;
constexpr std::uint32_t kPushStart = 800;  // near the fastest part of the move

struct Rig {
  using Backend = hal::SimBackend<PushedScara>;
  using Ctl = control::JointController<model::Scara<double>>;
  using Sup = fw::DetectorSupervisor<model::Scara<double>>;
  using Loop = fw::ControlLoop<Backend, Ctl, 16, Sup>;

  explicit Rig(bool with_supervisor = true)
      : plant(model, 2.0),
        backend(plant, {}),
        ctl(model),
        sup(model),
        loop(backend, ctl, with_supervisor ? &sup : nullptr) {}

  static Ctl::Config controller_config() {
    Ctl::Config c;
    c.gains.kp = V4::Constant(100.0);
    c.gains.kv = V4::Constant(20.0);
    c.observer.y = observer::scalar_gain<4>(sim::StudyOptions{}.y);
    c.observer.period_s = kPeriod;
    c.compensation = control::Compensation::kSharedModel;
    return c;
  }
  LoopError configure(ReactionKind kind, const contact::DetectorConfig<4>& dc,
                      double stop_time_s = 0.05) {
    if (!sup.configure(dc).ok()) return LoopError::kConfigRejected;
    Loop::Config lc;
    lc.reaction.kind = kind;
    lc.reaction.stop_time_s = stop_time_s;
    return loop.configure(lc, controller_config());
  }
  control::Reference<double, 4> reference() const {
    return sim::pick_and_place<4>(sim::scara_pick_and_place_target(), kDuration,
                                  static_cast<double>(k) * kPeriod);
  }
  Loop::Result cycle() {
    plant.external.setZero();
    if (push && k >= push_start) plant.external(kPushedJoint) = push_torque;
    const auto r = loop.cycle(reference());
    ++k;
    Loop::Record rec;
    while (loop.telemetry().pop(rec)) last_record = rec;
    return r;
  }

  model::Scara<double> model;
  PushedScara plant;
  Backend backend;
  Ctl ctl;
  Sup sup;
  Loop loop;
  Loop::Record last_record{};
  bool push = false;
  double push_torque = 0.0;
  std::uint32_t push_start = kPushStart;
  std::uint32_t k = 0;
};

// Thresholds from a free-motion run: per joint, contact = 2 max|tau_d^| + 1 N.m and
// collision = 1.5 x contact, so free motion stays below contact with a margin of 2.
struct Thresholds {
  contact::DetectorConfig<4> config;
  double collision_static_pushed = 0.0;
};

const Thresholds& thresholds() {
  static const Thresholds t = [] {
    auto rig = std::make_unique<Rig>(false);
    contact::DetectorConfig<4> dc;
    EXPECT_EQ(rig->configure(ReactionKind::kNone, dc), LoopError::kNone);
    EXPECT_EQ(rig->loop.request_enable(), LoopError::kNone);
    V4 peak = V4::Zero();
    const auto steps = static_cast<std::uint32_t>(kDuration / kPeriod);
    for (std::uint32_t i = 0; i < steps; ++i) {
      const auto r = rig->cycle();
      EXPECT_EQ(r.state, LoopState::kRunning);
      peak = peak.cwiseMax(r.tau_hat.cwiseAbs());
    }
    Thresholds out;
    out.config.level[0].static_part = 2.0 * peak + V4::Constant(1.0);
    out.config.level[1].static_part = 1.5 * out.config.level[0].static_part;
    out.collision_static_pushed = out.config.level[1].static_part(kPushedJoint);
    return out;
  }();
  return t;
}

// Runs to the detection of the push; returns the detecting cycle's result and its index.
Rig::Loop::Result run_to_detection(Rig& rig, std::uint32_t& detected_at) {
  rig.push = true;
  rig.push_torque = 3.0 * thresholds().collision_static_pushed;
  Rig::Loop::Result r;
  const auto steps = static_cast<std::uint32_t>(kDuration / kPeriod);
  while (rig.k < steps) {
    detected_at = rig.k;
    r = rig.cycle();
    if (rig.loop.reaction_counters().collision_onsets > 0) return r;
    EXPECT_EQ(r.state, LoopState::kRunning) << "k = " << detected_at;
  }
  ADD_FAILURE() << "the push was not detected";
  return r;
}

void start(Rig& rig, ReactionKind kind, double stop_time_s = 0.05) {
  ASSERT_EQ(rig.configure(kind, thresholds().config, stop_time_s), LoopError::kNone);
  ASSERT_EQ(rig.loop.request_enable(), LoopError::kNone);
}

TEST(ContactReactions, FreeMotionRaisesNoEvent) {
  auto rig = std::make_unique<Rig>();
  start(*rig, ReactionKind::kStop0);
  for (std::uint32_t i = 0; i < 2000; ++i) ASSERT_EQ(rig->cycle().state, LoopState::kRunning);
  EXPECT_EQ(rig->loop.reaction_counters().events, 0u);
  EXPECT_EQ(rig->sup.detector().counters().onsets[0], 0u);
}

TEST(ContactReactions, SupervisorWithoutReactionLeavesTheTorqueUnchanged) {
  auto plain = std::make_unique<Rig>(false);
  auto watched = std::make_unique<Rig>(true);
  ASSERT_EQ(plain->configure(ReactionKind::kNone, thresholds().config), LoopError::kNone);
  start(*watched, ReactionKind::kNone);
  ASSERT_EQ(plain->loop.request_enable(), LoopError::kNone);
  for (Rig* r : {plain.get(), watched.get()}) {
    r->push = true;
    r->push_torque = 3.0 * thresholds().collision_static_pushed;
  }
  std::size_t mismatches = 0;
  bool saw_collision_event = false;
  for (std::uint32_t i = 0; i < 2000; ++i) {
    const auto a = plain->cycle();
    const auto b = watched->cycle();
    ASSERT_EQ(b.state, LoopState::kRunning);
    if (!(a.torque.array() == b.torque.array()).all()) ++mismatches;
    if (b.event.present && b.event.level == contact::ContactLevel::kCollision) {
      saw_collision_event = true;
      EXPECT_EQ(watched->last_record.event.joint, b.event.joint);
      EXPECT_GT(b.event.value, b.event.threshold);
    }
  }
  EXPECT_EQ(mismatches, 0u);
  EXPECT_TRUE(saw_collision_event);
  EXPECT_GT(watched->loop.reaction_counters().collision_onsets, 0u);
  EXPECT_EQ(watched->loop.reaction(), ReactionKind::kNone);
}

TEST(ContactReactions, StopCategory0IsTorqueOffInTheDetectingCycle) {
  auto rig = std::make_unique<Rig>();
  start(*rig, ReactionKind::kStop0);
  std::uint32_t at = 0;
  const auto r = run_to_detection(*rig, at);
  EXPECT_GE(at, kPushStart);
  std::printf(
      "push %.2f N.m on joint %d (3 x collision threshold %.2f): detected %u cycles after its "
      "start\n",
      rig->push_torque, kPushedJoint, thresholds().collision_static_pushed, at - kPushStart);
  EXPECT_EQ(r.state, LoopState::kFault);
  EXPECT_EQ(r.error, LoopError::kCollisionStop0);
  EXPECT_EQ(r.reaction, ReactionKind::kStop0);
  EXPECT_TRUE(r.torque.isZero(0.0));
  EXPECT_TRUE(rig->backend.applied_torque().isZero(0.0));
  EXPECT_FALSE(rig->backend.enabled());
  EXPECT_EQ(rig->loop.counters().fault_count(LoopError::kCollisionStop0), 1u);
  EXPECT_EQ(rig->loop.reaction_counters().reactions(ReactionKind::kStop0), 1u);
  // The event is in the telemetry record of that cycle.
  const auto& e = rig->last_record.event;
  ASSERT_TRUE(e.present);
  EXPECT_EQ(rig->last_record.cycle, at);
  EXPECT_EQ(e.level, contact::ContactLevel::kCollision);
  EXPECT_EQ(e.source, contact::EventSource::kJoint);
  EXPECT_EQ(e.estimator, contact::EstimatorId::kNldo);
  EXPECT_EQ(e.joint, kPushedJoint);
  EXPECT_EQ(e.isolated_link, kPushedJoint);
  EXPECT_GT(e.value, e.threshold);
  // Stays off; reset and a new enable run again.
  for (int i = 0; i < 5; ++i) {
    EXPECT_EQ(rig->cycle().state, LoopState::kFault);
    EXPECT_TRUE(rig->backend.applied_torque().isZero(0.0));
  }
  rig->push = false;
  ASSERT_EQ(rig->loop.reset_fault(), LoopError::kNone);
  EXPECT_EQ(rig->loop.state(), LoopState::kWaitingForEnable);
}

TEST(ContactReactions, StopCategory1IsAControlledStopThenTorqueOff) {
  // Torque off at the first cycle >= stop_time after the detection: ceil(50000 us / 1000 us).
  constexpr double kStopTime = 0.05;
  constexpr std::uint32_t kStopUs = 50000, kPeriodUs = 1000;
  constexpr std::uint32_t stop_cycles = (kStopUs + kPeriodUs - 1) / kPeriodUs;
  auto rig = std::make_unique<Rig>();
  start(*rig, ReactionKind::kStop1, kStopTime);
  std::uint32_t at = 0;
  const auto r0 = run_to_detection(*rig, at);
  EXPECT_EQ(r0.state, LoopState::kRunning);
  EXPECT_EQ(r0.reaction, ReactionKind::kStop1);
  const double speed_at_detection = rig->loop.last_sample().qd.cwiseAbs().maxCoeff();
  ASSERT_GT(speed_at_detection, 0.0);
  // The controlled part: the controller's torque (not zero) on the stop reference.
  for (std::uint32_t i = 1; i < stop_cycles; ++i) {
    const auto r = rig->cycle();
    ASSERT_EQ(r.state, LoopState::kRunning) << i;
    EXPECT_EQ(r.reaction, ReactionKind::kStop1);
    EXPECT_FALSE(r.torque.isZero(0.0)) << i;
    EXPECT_TRUE(rig->backend.enabled());
  }
  EXPECT_EQ(rig->loop.reaction_counters().stop1_cycles, stop_cycles - 1u);
  // The velocity reference has been ramped down: the arm is slower than at the detection.
  EXPECT_LT(rig->loop.last_sample().qd.cwiseAbs().maxCoeff(), speed_at_detection);
  std::printf("stop 1 over %u cycles: max|qd| %.3f at the detection, %.3f at torque off\n",
              stop_cycles, speed_at_detection, rig->loop.last_sample().qd.cwiseAbs().maxCoeff());
  const auto r = rig->cycle();  // stop_time after the detection
  EXPECT_EQ(r.state, LoopState::kFault);
  EXPECT_EQ(r.error, LoopError::kCollisionStop1);
  EXPECT_TRUE(r.torque.isZero(0.0));
  EXPECT_TRUE(rig->backend.applied_torque().isZero(0.0));
  EXPECT_FALSE(rig->backend.enabled());
  EXPECT_EQ(rig->loop.counters().fault_count(LoopError::kCollisionStop1), 1u);
  EXPECT_EQ(rig->loop.reaction_counters().reactions(ReactionKind::kStop1), 1u);
}

TEST(ContactReactions, StopRampEndsAtRestHalfwayAlongTheInitialVelocity) {
  fw::StopRamp<double, 4> ramp;
  const V4 q0(0.1, -0.2, 0.05, 0.3), qd0(1.0, -2.0, 0.5, 0.0);
  ramp.start(q0, qd0, 0.25);
  const auto end = ramp.at(0.25), later = ramp.at(1.0), mid = ramp.at(0.125);
  EXPECT_TRUE(end.qd.isZero(0.0));
  EXPECT_TRUE(later.qd.isZero(0.0) && later.qdd.isZero(0.0));
  EXPECT_TRUE(((later.q - (q0 + 0.125 * qd0)).array() == 0.0).all());
  EXPECT_TRUE(((mid.qd - 0.5 * qd0).array() == 0.0).all());
  EXPECT_TRUE(((mid.qdd + 4.0 * qd0).array() == 0.0).all());
}

TEST(ContactReactions, ReflexHoldsGravityAloneUntilReset) {
  auto rig = std::make_unique<Rig>();
  start(*rig, ReactionKind::kReflexHold);
  std::uint32_t at = 0;
  const auto r0 = run_to_detection(*rig, at);
  EXPECT_EQ(r0.state, LoopState::kRunning);
  EXPECT_EQ(r0.reaction, ReactionKind::kReflexHold);
  const double q_pushed_at_detection = rig->loop.last_sample().q(kPushedJoint);
  model::Scara<double>::Data data;
  for (int i = 0; i < 100; ++i) {
    const auto r = rig->cycle();
    ASSERT_EQ(r.state, LoopState::kRunning);
    EXPECT_EQ(r.reaction, ReactionKind::kReflexHold);
    V4 gravity;
    rig->model.update_configuration(data, rig->loop.last_sample().q);
    rig->model.nonlinear_effects(data, V4::Zero(), gravity);
    EXPECT_TRUE((r.torque.array() == gravity.array()).all()) << i;
    // Only the vertical axis (joint 2) carries gravity: the others get no torque at all.
    EXPECT_EQ(r.torque(0), 0.0);
    EXPECT_EQ(r.torque(1), 0.0);
    EXPECT_EQ(r.torque(3), 0.0);
    EXPECT_NE(r.torque(2), 0.0);
  }
  // Zero stiffness: the pushed joint has yielded in the direction of the push.
  EXPECT_GT((rig->loop.last_sample().q(kPushedJoint) - q_pushed_at_detection) * rig->push_torque,
            0.0);
  EXPECT_EQ(rig->loop.reaction_counters().reflex_cycles, 101u);
  rig->push = false;
  ASSERT_EQ(rig->loop.reset_fault(), LoopError::kNone);
  EXPECT_EQ(rig->loop.state(), LoopState::kWaitingForEnable);
  EXPECT_TRUE(rig->backend.applied_torque().isZero(0.0));
  EXPECT_FALSE(rig->backend.enabled());
  EXPECT_EQ(rig->loop.reaction(), ReactionKind::kNone);
  const auto r = rig->cycle();
  EXPECT_EQ(r.state, LoopState::kWaitingForEnable);
  EXPECT_TRUE(r.torque.isZero(0.0));
  EXPECT_EQ(rig->loop.reaction_counters().reflex_resets, 1u);
}

TEST(ContactReactions, AReactionWithoutASupervisorOrAStopTimeIsRejected) {
  auto bare = std::make_unique<Rig>(false);
  EXPECT_EQ(bare->configure(ReactionKind::kStop0, thresholds().config), LoopError::kConfigRejected);
  auto rig = std::make_unique<Rig>();
  EXPECT_EQ(rig->configure(ReactionKind::kStop1, thresholds().config, 0.0),
            LoopError::kConfigRejected);
  EXPECT_EQ(rig->configure(ReactionKind::kStop1, thresholds().config, std::nan("")),
            LoopError::kConfigRejected);
  EXPECT_EQ(rig->loop.counters().config_rejected, 2u);
  EXPECT_EQ(rig->loop.state(), LoopState::kBoot);
}

// 1,000 cycles: pushes every 250 cycles, each detected and reacted to (reflex and stop 0
// alternately), each followed by a reset and a new enable.
TEST(ContactReactions, ThousandCyclesWithDetectionsAndResetsAllocateNothing) {
  for (ReactionKind kind : {ReactionKind::kReflexHold, ReactionKind::kStop0}) {
    auto rig = std::make_unique<Rig>();
    start(*rig, kind);
    rig->push_torque = 3.0 * thresholds().collision_static_pushed;
    rig->push_start = 0;
    g_allocations = 0;
    g_counting = true;
    for (int i = 0; i < 1000; ++i) {
      rig->push = (i % 250) >= 100 && rig->loop.state() == LoopState::kRunning;
      rig->cycle();
      if ((i % 250) == 240) {
        rig->loop.reset_fault();
        rig->loop.request_enable();
      }
    }
    g_counting = false;
    EXPECT_EQ(g_allocations.load(), 0) << fw::to_string(kind);
    EXPECT_GE(rig->loop.reaction_counters().reactions(kind), 3u) << fw::to_string(kind);
  }
}

}  // namespace
}  // namespace nldo::test
