// The simulated PUMA 560 shared by the PUMA study (nldo_sim/puma_study.hpp) and the fixed-point
// closed-loop test (tests/control/test_chain_fixed_loop.cpp): the arm with drives
// (model::puma560_with_drives_description()) carrying a payload the controller does not know,
// with joint friction, integrated by RigidPlant (classical RK4 under a zero-order-hold torque);
// the lumped disturbance the observers estimate; and the manoeuvre.
//
// - Payload: a point mass 0.1 m beyond the flange on link 6's z axis, merged into link 6 (mass,
//   COM and inertia combined by the parallel-axis theorem); 2 kg by default.
// - Friction: viscous plus a smooth Coulomb term (tanh over 0.01 rad/s) of the size reported
//   for the PUMA's joints (a few N.m on the large joints, under 1 N.m on the wrist). Smooth,
//   so no joint sticks: the plant's stick-slip statistics (which the study runner reports) are
//   zero.
// - Lumped disturbance (15): tau_d = M^ qdd + N^ - u with the controller's nominal model (the
//   arm with drives, no payload) and the plant's true acceleration at the sample under u, i.e.
//   payload, friction and nothing else.
// - Manoeuvre: the pick-and-place reference (65) from q = 0 to (1.2, -0.8, 1.0, 1.5, 1.0, 2.0)
//   rad, inside every joint's position limits, with peak speeds (2 theta_d / T: 0.8 rad/s on
//   joint 1, 1.33 rad/s on joint 6 over 3 s) inside the velocity limits.
#pragma once

#include "nldo/core/types.hpp"
#include "nldo/model/dynamics_terms.hpp"
#include "nldo/model/puma560.hpp"
#include "nldo/model/serial_chain.hpp"
#include "nldo_hal/sim/rigid_plant.hpp"

namespace nldo::sim::puma {

using Vec6 = Vec<double, 6>;
using Chain = model::SerialChain<6, double>;

struct Payload {
  double mass_kg = 2.0;
  double offset_m = 0.1;  // beyond the flange, on link 6's z axis
};

// `d` with the payload merged into link 6 (`d` unchanged for a zero mass).
model::ChainDescription<6> with_payload(model::ChainDescription<6> d, const Payload& p);

// The plant's arm: the PUMA 560 with drives and the payload.
model::ChainDescription<6> plant_description(const Payload& p = {});

// Viscous plus smooth Coulomb joint friction: the torque friction exerts on the joints,
// -(F_v qd + F_c tanh(qd / v_c)).
struct JointFriction {
  double coulomb[6] = {4.0, 5.0, 3.0, 0.8, 0.8, 0.8};  // N.m
  double viscous[6] = {2.5, 3.0, 2.0, 0.4, 0.4, 0.4};  // N.m.s/rad
  double smoothing_velocity = 0.01;                    // rad/s
  bool enabled = true;
  Vec6 torque(const Vec6& qd) const;
};

// theta_d of the manoeuvre (rad) and its duration (the reference holds theta_d afterwards).
Vec6 manoeuvre_target();
inline constexpr double kManoeuvreS = 3.0;

// The plant behind the SimBackend plant interface (nldo_hal/sim_backend.hpp). It remembers the
// interval it last advanced (start state and applied torque), from which the study computes the
// true disturbance of that interval. Holds its arm; not copyable (RigidPlant refers to it).
class PumaPlant {
 public:
  static constexpr int kDof = 6;
  using State = RigidPlant<Chain>::State;
  struct Interval {
    Vec6 q = Vec6::Zero(), qd = Vec6::Zero(), u = Vec6::Zero();
  };
  // What the study runner reads of a stick-slip plant; this friction is smooth, nothing sticks.
  struct Stats {
    std::uint64_t substeps = 0;
    std::uint64_t stuck_substeps[6] = {};
    std::uint64_t releases = 0, reversals = 0, fallback_solves = 0;
  };

  PumaPlant(const Payload& payload, const JointFriction& friction, int substeps);
  PumaPlant(const PumaPlant&) = delete;
  PumaPlant& operator=(const PumaPlant&) = delete;

  const State& state() const { return plant_.state(); }
  void advance(const Vec6& tau, double period_s);
  // The plant's acceleration at (q, qd) under the torque u and its friction.
  Vec6 acceleration(const Vec6& q, const Vec6& qd, const Vec6& u);
  Vec6 friction(const Vec6& qd) const { return friction_.torque(qd); }
  const Interval& last_interval() const { return last_; }
  const Stats& stats() const { return stats_; }
  const Chain& arm() const { return arm_; }

 private:
  Chain arm_;
  RigidPlant<Chain> plant_;  // refers to arm_ (declared first)
  JointFriction friction_;
  int substeps_;
  Interval last_{};
  Stats stats_{};
};

// tau_d = M^ qdd + N^ - u of the nominal model (the arm with drives), qdd the plant's true
// acceleration at (q, qd) under u.
class LumpedDisturbance {
 public:
  LumpedDisturbance() : nominal_(model::puma560_with_drives_description()) {}
  Vec6 operator()(PumaPlant& plant, const Vec6& q, const Vec6& qd, const Vec6& u);
  // Of the interval the plant last advanced.
  Vec6 of_last_interval(PumaPlant& plant) {
    const PumaPlant::Interval iv = plant.last_interval();
    return (*this)(plant, iv.q, iv.qd, iv.u);
  }

 private:
  Chain nominal_;
  Chain::Data data_{};
  model::DynamicsTerms<double, 6> terms_{};
};

}  // namespace nldo::sim::puma
