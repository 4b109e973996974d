// The SCARA of section 5 behind SimBackend's plant interface (nldo_hal/sim_backend.hpp):
// host_sim's StickSlipPlant (RK4, Table 2 stick-slip friction) with the study's substeps and the
// payload torque (64), as tests/hal/test_control_loop.cpp adapts it. Host only.
#pragma once

#include "nldo/nldo.hpp"
#include "nldo_sim/friction.hpp"
#include "nldo_sim/payload.hpp"
#include "nldo_sim/scara_study.hpp"

namespace nldo::fw::linux_app {

struct ScaraSimPlant {
  static constexpr int kDof = 4;
  using V4 = Vec<double, 4>;
  using Plant = sim::StickSlipPlant<model::Scara<double>>;

  ScaraSimPlant(const model::Scara<double>& m, const sim::FrictionModel<4>& f, double payload_n, int n_substeps)
      : model(m), plant(m, f), wrench(sim::scara_payload_wrench(payload_n)), substeps(n_substeps) {}

  const Plant::State& state() const { return plant.state(); }
  void advance(const V4& tau, double period_s) {
    plant.advance(tau, period_s, substeps, [&](const V4& q) { return sim::payload_torque(model, q, wrench); });
  }

  const model::Scara<double>& model;
  Plant plant;
  V4 wrench;
  int substeps;
};

}  // namespace nldo::fw::linux_app
