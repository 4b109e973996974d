// The back-off reflex of the control loop (ReactionKind::kReflexBackOff, contact_reaction.hpp)
// over SimBackend with the SCARA plant of section 5 (friction, 2 N payload), whose tool runs
// into a stiff wall during the pick and place:
//  - the reflex ends in its stated state: kRunning, reaction kReflexBackOff, the arm at rest
//    at the end of the move, out of contact, until reset_fault() (zero torque, disabled);
//  - the tool's displacement along the estimated force direction f^/|f^| (the force of the
//    wall on the arm, i.e. away from the wall) equals the configured distance within a
//    tolerance derived below from the damping, the linearisation and the tracking residual;
//  - the move's reference profile peaks at the configured Cartesian speed;
//  - a push on the straight arm (a singular contact Jacobian) falls back to the reflex hold,
//    counted with its reason;
//  - bad back-off settings are rejected.
// Thresholds come from a free-motion run of the same rig, as in test_contact_reactions.cpp.
#include <gtest/gtest.h>
#include <Eigen/SVD>

#include <cmath>
#include <cstdio>
#include <memory>
#include <string>
#include <utility>

#include "nldo/model/scara_chain.hpp"
#include "nldo/nldo.hpp"
#include "nldo_fw/contact_geometry.hpp"
#include "nldo_fw/contact_reaction.hpp"
#include "nldo_fw/control_loop.hpp"
#include "nldo_hal/sim/pick_and_place.hpp"
#include "nldo_hal/sim/scara_plant.hpp"
#include "nldo_hal/sim_backend.hpp"
#include "nldo_sim/scara_study.hpp"

namespace nldo::test {
namespace {

using V2 = Vec<double, 2>;
using V3 = Vec<double, 3>;
using V4 = Vec<double, 4>;
using fw::LoopError;
using fw::LoopState;
using fw::ReactionKind;

constexpr double kPeriod = 1e-3;
constexpr double kDuration = 1.5;       // s, the swing
constexpr double kSwing = 0.8;          // rad, joint 1
constexpr std::uint32_t kWallAt = 400;  // the wall crosses the free tool path at this sample

// Tool position in the horizontal plane (the closed-form forward kinematics of the paper's
// SCARA, independent of the chain code the reflex uses).
V2 tool_xy(const model::ScaraPhysical& s, const V4& q) {
  return V2(s.a1 * std::cos(q(0)) + s.a2 * std::cos(q(0) + q(1)),
            s.a1 * std::sin(q(0)) + s.a2 * std::sin(q(0) + q(1)));
}

// The study's SCARA plant (stick-slip friction of Table 2, the payload (64), RK4 with 10
// substeps, as sim::ScaraPlant, here with a settable start), plus an external horizontal force
// at the tool: a wall (the half plane n . (p - p0) >= 0 is free; inside, F = n (k depth -
// c n . v), never pulling) and/or a constant push. The joint torque is J^T F with the
// closed-form Jacobian (61), held over the period like the drive torque.
struct WalledScara {
  static constexpr int kDof = 4;
  using Plant = sim::StickSlipPlant<model::Scara<double>>;
  WalledScara(const model::Scara<double>& m, double payload_n)
      : model(m),
        inner(m, sim::scara_friction_table2()),
        payload(sim::scara_payload_wrench(payload_n)) {}
  const auto& state() const { return inner.state(); }
  void start_at(const V4& q) {
    Plant::State st;
    st.q = q;
    inner.set_state(st);
  }
  V2 force_now() const {
    const V4& q = inner.state().q;
    V2 f = push;
    if (wall_on) {
      Mat<double, 4, 4> j;
      model.jacobian(q, j);
      const V2 v = j.topRows<2>() * inner.state().qd;
      const double depth = -normal.dot(tool_xy(physical, q) - wall_point);
      if (depth > 0.0) f += normal * std::max(0.0, stiffness * depth - damping * normal.dot(v));
    }
    return f;
  }
  void advance(const V4& tau, double period_s) {
    last_force = force_now();
    Mat<double, 4, 4> j;
    model.jacobian(inner.state().q, j);
    const V4 external = j.topRows<2>().transpose() * last_force;
    inner.advance(tau + external, period_s, 10,
                  [&](const V4& q) { return sim::payload_torque(model, q, payload); });
  }
  model::Scara<double> model;
  model::ScaraPhysical physical{};
  Plant inner;
  V4 payload;
  bool wall_on = false;
  V2 wall_point = V2::Zero(), normal = V2::UnitX();
  double stiffness = 5e3, damping = 100.0;  // N/m, N.s/m
  V2 push = V2::Zero();
  V2 last_force = V2::Zero();
};

// The SCARA's arm links move in the horizontal plane: the back-off works in x and y.
using Geometry = fw::ChainContactGeometry<4, double, 2>;

Geometry make_geometry() {
  model::Point3<double> points[4];
  fw::scara_contact_points(model::ScaraPhysical{}, points);
  return Geometry(model::scara_chain_description(model::ScaraPhysical{}), points);
}

struct Rig {
  using Backend = hal::SimBackend<WalledScara>;
  using Ctl = control::JointController<model::Scara<double>>;
  using Sup = fw::DetectorSupervisor<model::Scara<double>, Geometry>;
  using Loop = fw::ControlLoop<Backend, Ctl, 16, Sup>;

  explicit Rig(bool with_supervisor = true)
      : plant(model, 2.0),
        backend(plant, {}),
        ctl(model),
        geometry(make_geometry()),
        sup(model, &geometry),
        loop(backend, ctl, with_supervisor ? &sup : nullptr) {
    plant.start_at(start());
  }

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
                      double distance_m = 0.02, double speed_mps = 0.1) {
    if (!sup.configure(dc).ok()) return LoopError::kConfigRejected;
    Loop::Config lc;
    lc.reaction.kind = kind;
    lc.reaction.back_off_distance_m = distance_m;
    lc.reaction.back_off_speed_mps = speed_mps;
    return loop.configure(lc, controller_config());
  }
  // From the bent arm kStart, joint 1 swings by kSwing over kDuration (quintic, rest to rest):
  // the tool sweeps a circle at up to 1.875 kSwing / kDuration rad/s, with the contact
  // Jacobian far from singular (q2 = pi/2). hold_at_start: q = 0 held, the arm straight.
  control::Reference<double, 4> reference() const {
    control::Reference<double, 4> r;
    if (hold_at_start) return r;
    const double u = std::min(1.0, static_cast<double>(k) * kPeriod / kDuration);
    const double moving = u < 1.0 ? 1.0 : 0.0;
    r.q = start();
    r.q(0) += kSwing * (10 * std::pow(u, 3) - 15 * std::pow(u, 4) + 6 * std::pow(u, 5));
    r.qd(0) =
        moving * kSwing * (30 * u * u - 60 * std::pow(u, 3) + 30 * std::pow(u, 4)) / kDuration;
    r.qdd(0) =
        moving * kSwing * (60 * u - 180 * u * u + 120 * std::pow(u, 3)) / (kDuration * kDuration);
    return r;
  }
  static V4 start() { return V4(0.0, kPi / 2, 0.05, 0.0); }
  Loop::Result cycle() {
    const auto r = loop.cycle(reference());
    ++k;
    Loop::Record rec;
    while (loop.telemetry().pop(rec)) {}
    return r;
  }

  model::Scara<double> model;
  WalledScara plant;
  Backend backend;
  Ctl ctl;
  Geometry geometry;
  Sup sup;
  Loop loop;
  bool hold_at_start = false;
  std::uint32_t k = 0;
};

struct FreeRun {
  contact::DetectorConfig<4> config;
  V2 tool_at_wall = V2::Zero(), velocity_at_wall = V2::Zero();
};

// A free-motion run: thresholds (contact = 2 max|tau_d^| + 1 N.m, collision = 1.5 x contact)
// and the tool's position and velocity at kWallAt, where the wall is put.
const FreeRun& free_run() {
  static const FreeRun f = [] {
    auto rig = std::make_unique<Rig>(false);
    EXPECT_EQ(rig->configure(ReactionKind::kNone, contact::DetectorConfig<4>{}), LoopError::kNone);
    EXPECT_EQ(rig->loop.request_enable(), LoopError::kNone);
    V4 peak = V4::Zero();
    FreeRun out;
    for (std::uint32_t i = 0; i < static_cast<std::uint32_t>(kDuration / kPeriod); ++i) {
      if (i == kWallAt) {
        const auto& st = rig->plant.state();
        out.tool_at_wall = tool_xy(rig->plant.physical, st.q);
        Mat<double, 4, 4> j;
        rig->model.jacobian(st.q, j);
        out.velocity_at_wall = j.topRows<2>() * st.qd;
      }
      const auto r = rig->cycle();
      EXPECT_EQ(r.state, LoopState::kRunning);
      peak = peak.cwiseMax(r.tau_hat.cwiseAbs());
    }
    out.config.level[0].static_part = 2.0 * peak + V4::Constant(1.0);
    out.config.level[1].static_part = 1.5 * out.config.level[0].static_part;
    return out;
  }();
  return f;
}

TEST(ContactBackOff, MovesTheContactPointBackAlongTheEstimatedForceByTheDistance) {
  constexpr double kDistance = 0.02, kSpeed = 0.1;  // m, m/s
  constexpr std::uint32_t kHoldCycles = 1000;
  auto rig = std::make_unique<Rig>();
  ASSERT_EQ(rig->configure(ReactionKind::kReflexBackOff, free_run().config, kDistance, kSpeed),
            LoopError::kNone);
  ASSERT_EQ(rig->loop.request_enable(), LoopError::kNone);
  // The wall faces the incoming tool: normal against its velocity at kWallAt.
  const V2 u = free_run().velocity_at_wall.normalized();
  ASSERT_GT(free_run().velocity_at_wall.norm(), 0.1);
  rig->plant.wall_on = true;
  rig->plant.normal = -u;
  rig->plant.wall_point = free_run().tool_at_wall;

  V4 q0 = V4::Zero(), tau_at_detection = V4::Zero();
  bool detected = false;
  for (std::uint32_t i = 0; i < static_cast<std::uint32_t>(kDuration / kPeriod) && !detected; ++i) {
    const auto r = rig->cycle();
    ASSERT_EQ(r.state, LoopState::kRunning) << i;
    if (rig->loop.reaction_counters().collision_onsets > 0) {
      detected = true;
      q0 = rig->loop.last_sample().q;
      tau_at_detection = r.tau_hat;
      EXPECT_EQ(r.reaction, ReactionKind::kReflexBackOff);
      EXPECT_GE(i, kWallAt - 5u);
    }
  }
  ASSERT_TRUE(detected);
  const auto& plan = rig->loop.back_off_plan();
  ASSERT_EQ(plan.outcome, fw::BackOffOutcome::kPlanned)
      << fw::to_string(plan.outcome) << " sigma_min " << plan.sigma_min << " q0 " << q0.transpose();
  EXPECT_EQ(plan.link, 1);  // a horizontal force at the tool: joints 1 and 2 only
  const V3 dir = plan.direction;
  // The estimate points away from the wall (the wall's force on the arm is along its normal).
  // Its error comes from the rest of tau_d^ (friction of the moving joint, the payload), at
  // most the free run's peak |tau_d^| per joint; through the 2 x 2 contact Jacobian a torque
  // error dt turns into a force error <= |dt| / sigma_min, against |f| >= |tau| / sigma_max,
  // so the angle is at most asin(kappa |dt| / |tau|).
  {
    Mat<double, 4, 4> j;
    rig->model.jacobian(q0, j);
    const Eigen::JacobiSVD<Mat<double, 2, 2>> svd(j.topLeftCorner<2, 2>());
    const double kappa = svd.singularValues()(0) / svd.singularValues()(1);
    const V4 peak = (free_run().config.level[0].static_part - V4::Constant(1.0)) / 2.0;
    const double ratio = kappa * peak.head<2>().norm() / tau_at_detection.head<2>().norm();
    ASSERT_LT(ratio, 1.0);
    const double angle = std::acos(std::min(1.0, dir.head<2>().dot(rig->plant.normal)));
    std::printf("direction of f^: %.1f deg from the wall normal (bound %.1f deg)\n",
                angle * 180.0 / kPi, std::asin(ratio) * 180.0 / kPi);
    EXPECT_LE(angle, std::asin(ratio));
  }
  const double duration = rig->loop.back_off_duration_s();
  EXPECT_DOUBLE_EQ(duration, 15.0 / 8.0 * kDistance / kSpeed);

  // The move, then 0.5 s of hold at its end.
  const auto move_cycles = static_cast<std::uint32_t>(std::ceil(duration / kPeriod));
  double peak_force_after = 0.0;
  for (std::uint32_t i = 0; i < move_cycles + kHoldCycles; ++i) {
    const auto r = rig->cycle();
    ASSERT_EQ(r.state, LoopState::kRunning) << i;
    ASSERT_EQ(r.reaction, ReactionKind::kReflexBackOff) << i;
    if (i > move_cycles + kHoldCycles / 2)
      peak_force_after = std::max(peak_force_after, rig->plant.last_force.norm());
  }
  EXPECT_TRUE(rig->backend.enabled());
  EXPECT_EQ(peak_force_after, 0.0) << "the tool is still in contact after the back-off";
  EXPECT_EQ(rig->loop.reaction_counters().back_off_cycles, move_cycles + kHoldCycles);
  EXPECT_EQ(rig->loop.reaction_counters().back_off_fallbacks, 0u);

  // Displacement of the contact point (the tool) along f^/|f^|, from the detecting sample.
  const V4 q_end = rig->loop.last_sample().q;
  const V2 moved = tool_xy(rig->plant.physical, q_end) - tool_xy(rig->plant.physical, q0);
  const double along = moved.dot(dir.head<2>());  // the tool's z does not enter x, y
  // Tolerance, three parts, each bounded from this run's numbers:
  //  damping: J dq = J J^T (J J^T + l^2 I)^-1 dx misses dx by at most l^2 / (s^2 + l^2) d;
  //  linearisation: |p(q0 + dq) - p(q0) - J dq| <= 1/2 R |dq_rev|_1^2, R = a1 + a2 bounding
  //    every second derivative of the tool position in the revolute joints (the prismatic joint
  //    moves it linearly, and only along z);
  //  tracking: |p(q_end) - p(q0 + dq)| <= R |e_rev|_1 + |e_3|, e = q_end - (q0 + dq), since
  //    every revolute column of J has a norm <= R and the prismatic one 1.
  const model::ScaraPhysical s;
  const double reach = s.a1 + s.a2;
  const double l2 = plan.damping * plan.damping, s2 = plan.sigma_min * plan.sigma_min;
  const double damping_part = l2 / (s2 + l2) * kDistance;
  const double dq_rev = std::abs(plan.dq(0)) + std::abs(plan.dq(1)) + std::abs(plan.dq(3));
  const double linear_part = 0.5 * reach * dq_rev * dq_rev;
  const V4 e = q_end - (q0 + plan.dq);
  const double tracking_part =
      reach * (std::abs(e(0)) + std::abs(e(1)) + std::abs(e(3))) + std::abs(e(2));
  const double tolerance = damping_part + linear_part + tracking_part;
  std::printf(
      "back-off %.4f m along f^ (configured %.4f m): |error| %.2e <= %.2e (damping %.2e, "
      "linearisation %.2e, tracking %.2e); sigma_min %.3f m, lambda %.3f m, move %.0f ms\n",
      along, kDistance, std::abs(along - kDistance), tolerance, damping_part, linear_part,
      tracking_part, plan.sigma_min, plan.damping, duration * 1e3);
  EXPECT_LE(std::abs(along - kDistance), tolerance);
  // The tolerance itself must be small against the distance (a loose tracking would hide a
  // wrong move inside it).
  EXPECT_LT(tolerance, 0.1 * kDistance);
  // Sideways the tool stays put: the perpendicular part is within the same tolerance.
  const V2 side(-dir(1), dir(0));
  EXPECT_LE(std::abs(moved.dot(side.normalized())), tolerance);

  // reset_fault() ends the reflex: zero torque, disabled, waiting for enable.
  ASSERT_EQ(rig->loop.reset_fault(), LoopError::kNone);
  EXPECT_EQ(rig->loop.state(), LoopState::kWaitingForEnable);
  EXPECT_TRUE(rig->backend.applied_torque().isZero(0.0));
  EXPECT_FALSE(rig->backend.enabled());
  EXPECT_EQ(rig->loop.reaction(), ReactionKind::kNone);
  EXPECT_EQ(rig->loop.reaction_counters().reflex_resets, 1u);
}

TEST(ContactBackOff, TheMoveProfileEndsAtRestAndPeaksAtTheConfiguredSpeed) {
  constexpr double kDistance = 0.03, kSpeed = 0.2;
  const double T = fw::BackOffMotion<double, 4>::duration_for(kDistance, kSpeed);
  fw::BackOffMotion<double, 4> m;
  const V4 q0(0.1, -0.2, 0.05, 0.3), dq(0.02, -0.01, 0.0, 0.005);
  m.start(q0, dq, T);
  const auto end = m.at(T), later = m.at(2 * T), mid = m.at(0.5 * T), first = m.at(0.0);
  EXPECT_TRUE(((end.q - (q0 + dq)).array().abs() <= 1e-15).all());
  EXPECT_TRUE(end.qd.isZero(0.0) && later.qd.isZero(0.0) && later.qdd.isZero(0.0));
  EXPECT_TRUE(((first.q - q0).array() == 0.0).all() && first.qd.isZero(0.0));
  // Peak rate at the middle: qd = dq (15/8) / T = dq v / d, so a move whose |J dq| = d has
  // Cartesian speed v there (to the rounding of the polynomial, a few ulp).
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(mid.qd(i), dq(i) * kSpeed / kDistance, 1e-15) << i;
  // And nowhere higher, on a 1 us grid.
  double worst = 0.0;
  for (double t = 0.0; t < T; t += 1e-6)
    worst = std::max(worst, std::abs(m.at(t).qd(0)) / std::abs(dq(0)));
  EXPECT_LE(worst, kSpeed / kDistance * (1.0 + 1e-12));
}

// The straight arm (q2 = 0) has a singular horizontal Jacobian at the tool: a push across it
// is detected, the force is not estimable, and the reflex holds instead, counted.
TEST(ContactBackOff, ANearSingularContactFallsBackToTheHoldCounted) {
  auto rig = std::make_unique<Rig>();
  rig->hold_at_start = true;  // reference q = 0: the arm straight along x
  rig->plant.start_at(V4::Zero());
  ASSERT_EQ(rig->configure(ReactionKind::kReflexBackOff, free_run().config), LoopError::kNone);
  ASSERT_EQ(rig->loop.request_enable(), LoopError::kNone);
  for (int i = 0; i < 100; ++i) ASSERT_EQ(rig->cycle().state, LoopState::kRunning);
  // A push across the arm at the tool: tau_2 = a2 F = 3 x joint 2's collision threshold.
  const double th = free_run().config.level[1].static_part(1);
  rig->plant.push = V2(0.0, 3.0 * th / model::ScaraPhysical{}.a2);
  bool detected = false;
  // The straight arm's observer modes are slow (y / lambda_max(M) with M at its largest): 2 s.
  for (int i = 0; i < 2000 && !detected; ++i) {
    const auto r = rig->cycle();
    ASSERT_EQ(r.state, LoopState::kRunning) << i;
    detected = rig->loop.reaction_counters().collision_onsets > 0;
    if (detected) {
      EXPECT_EQ(r.reaction, ReactionKind::kReflexHold);
    }
  }
  ASSERT_TRUE(detected);
  const auto& plan = rig->loop.back_off_plan();
  EXPECT_EQ(plan.outcome, fw::BackOffOutcome::kNearSingular) << fw::to_string(plan.outcome);
  EXPECT_LT(plan.sigma_min, fw::BackOffConfig{}.min_sigma);
  EXPECT_EQ(rig->loop.reaction(), ReactionKind::kReflexHold);
  const auto& c = rig->loop.reaction_counters();
  EXPECT_EQ(c.reactions(ReactionKind::kReflexBackOff), 1u);
  EXPECT_EQ(c.back_off_fallbacks, 1u);
  EXPECT_EQ(c.back_off_fallbacks_by_outcome[static_cast<int>(fw::BackOffOutcome::kNearSingular)],
            1u);
  // The hold is the reflex hold's: gravity alone.
  const auto r = rig->cycle();
  model::Scara<double>::Data data;
  V4 gravity;
  rig->model.update_configuration(data, rig->loop.last_sample().q);
  rig->model.nonlinear_effects(data, V4::Zero(), gravity);
  EXPECT_TRUE((r.torque.array() == gravity.array()).all());
  EXPECT_EQ(c.back_off_cycles, 0u);
}

TEST(ContactBackOff, BadSettingsAreRejected) {
  const auto& dc = free_run().config;
  for (const auto& [d, v] : {std::pair{0.0, 0.1}, std::pair{-0.01, 0.1}, std::pair{0.01, 0.0},
                             std::pair{std::nan(""), 0.1}, std::pair{0.01, HUGE_VAL}}) {
    auto rig = std::make_unique<Rig>();
    EXPECT_EQ(rig->configure(ReactionKind::kReflexBackOff, dc, d, v), LoopError::kConfigRejected)
        << d << " " << v;
    EXPECT_EQ(rig->loop.counters().config_rejected, 1u);
  }
  // A supervisor without a contact geometry cannot back off.
  model::Scara<double> model;
  WalledScara plant(model, 2.0);
  hal::SimBackend<WalledScara> backend(plant, {});
  control::JointController<model::Scara<double>> ctl(model);
  fw::DetectorSupervisor<model::Scara<double>> sup(model);
  ASSERT_TRUE(sup.configure(dc).ok());
  auto loop = std::make_unique<
      fw::ControlLoop<hal::SimBackend<WalledScara>, control::JointController<model::Scara<double>>,
                      16, fw::DetectorSupervisor<model::Scara<double>>>>(backend, ctl, &sup);
  decltype(loop)::element_type::Config lc;
  lc.reaction.kind = ReactionKind::kReflexBackOff;
  EXPECT_EQ(loop->configure(lc, Rig::controller_config()), LoopError::kConfigRejected);
  // The supervisor's own back-off settings.
  Rig rig;
  fw::BackOffConfig bc;
  bc.min_sigma = 0.0;
  EXPECT_EQ(rig.sup.configure_back_off(bc).code, fw::BackOffConfigError::kBadMinSigma);
  bc = fw::BackOffConfig{};
  bc.wrench.damping_max = -1.0;
  const auto e = rig.sup.configure_back_off(bc);
  EXPECT_EQ(e.code, fw::BackOffConfigError::kBadWrench);
  EXPECT_NE(std::string(e.detail.c_str()).find("damping_max"), std::string::npos);
}

}  // namespace
}  // namespace nldo::test
