// Simulated identification log: the PHANToM plant of the section 6 study (StickSlipPlant of
// friction.hpp with model::Phantom, RK4 under a zero-order-hold torque, optional Omni joint
// friction; no payload: Appendix B identifies without one) tracking the excitation under
// computed torque at 1 kHz, from MEASURED angles (optional Gaussian noise, then encoder
// quantisation), like the device would.
//
// Controller per sample k: q^ = quantise(q + n); v^ = first-order low-pass (50 Hz, ZOH pole) of
// the backward difference of q^; tau = M^(q^) (qdd_r + Kd (qd_r - v^) + Kp (q_r - q^)) + N^(q^, v^)
// with M^, N^ of the Table 5 central values (Kp = 100, Kd = 20: a critically damped 10 rad/s
// error loop, stiff enough to follow the 1 Hz excitation; the paper's Kp = 1.4 is not). A
// torque beyond the robot file's limit is clipped AND counted (the result reports it; the
// tests require zero). The log row k holds t_k, q^_k and the torque applied over [t_k, t_k+T).
// The plant starts on the reference (q_r(0), qd_r(0)). Defined in host_sim/ident/simulate.cpp.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "nldo/model/phantom.hpp"
#include "nldo_hal/sim/friction.hpp"
#include "nldo_sim/ident/excitation.hpp"
#include "nldo_sim/ident/log.hpp"

namespace nldo::sim::ident {

// The friction of the section 6 study (phantom_study.hpp, omni_friction()): Coulomb 2e-3,
// break-away 2.5e-3 N.m, Stribeck 0.05 rad/s, viscous 5e-4 N.m.s/rad per joint.
inline FrictionModel<2> study_friction() {
  FrictionModel<2> f;
  f.joint[0] = {2e-3, 2.5e-3, 5e-4, 0.05};
  f.joint[1] = {2e-3, 2.5e-3, 5e-4, 0.05};
  return f;
}

struct SimulationOptions {
  model::PhantomParams plant = model::phantom_table5_central();
  model::PhantomParams controller = model::phantom_table5_central();
  Excitation excitation = default_excitation();
  JointLimits limits{};
  double duration_s = 60.0;
  double period_s = 1e-3;
  int substeps = 10;
  bool friction = false;
  double noise_rad = 0.0;           // std of Gaussian angle noise (before quantisation)
  double counts_per_rev = 0.0;      // encoder resolution, 0 = none (Omni: 15000)
  std::uint64_t seed = 1;
  double kp = 100.0, kd = 20.0;     // 1/s^2, 1/s
  double velocity_filter_hz = 50.0; // controller's velocity estimate
};

struct Simulation {
  Log log;
  std::vector<double> q_true[2], qd_true[2];  // plant state at t_k (tests)
  std::uint64_t torque_clipped = 0;           // samples where a limit was applied
  double max_abs_tau[2] = {0, 0};
  double max_abs_qd[2] = {0, 0};
  double q_min[2] = {1e300, 1e300}, q_max[2] = {-1e300, -1e300};
};

Status validate(const SimulationOptions& o);

// The simulated log, or an error for bad options or a plant state that diverged.
Result<Simulation> simulate_log(const SimulationOptions& o);

}  // namespace nldo::sim::ident
