// The SCARA of section 5 behind the SimBackend plant interface (nldo_hal/sim_backend.hpp):
// StickSlipPlant (RK4, stick-slip friction (63)) with `substeps` per period and the payload
// (64). The plant of the SCARA study, of the Linux application's simulation build and of the
// loop tests. It remembers, for the interval it last advanced, the true disturbance
// tau_d = friction + J^T F at the interval's start (what the study's log and Table 4 compare
// tau_d^ with).
// The constructor and advance() are compiled once, in hal/src/sim/scara_plant.cpp (nldo::plant):
// the stick-slip integrator is the heaviest template a loop test would otherwise instantiate.
#pragma once

#include "nldo/core/types.hpp"
#include "nldo/model/scara.hpp"
#include "nldo_hal/sim/friction.hpp"
#include "nldo_hal/sim/payload.hpp"

namespace nldo::sim {

class ScaraPlant {
 public:
  static constexpr int kDof = 4;
  using V4 = Vec<double, 4>;
  using Plant = StickSlipPlant<model::Scara<double>>;

  ScaraPlant(const model::Scara<double>& m, const FrictionModel<4>& f, double payload_n, int substeps);

  const Plant::State& state() const { return plant_.state(); }
  void advance(const V4& tau, double period_s);
  const V4& last_interval_disturbance() const { return last_disturbance_; }
  const Plant::Stats& stats() const { return plant_.stats(); }

 private:
  const model::Scara<double>& model_;
  Plant plant_;
  V4 wrench_;
  int substeps_;
  V4 last_disturbance_ = V4::Zero();
};

}  // namespace nldo::sim
