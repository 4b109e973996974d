#include "nldo_hal/sim/scara_plant.hpp"

namespace nldo::sim {

ScaraPlant::ScaraPlant(const model::Scara<double>& m, const FrictionModel<4>& f, double payload_n, int substeps)
    : model_(m), plant_(m, f), wrench_(scara_payload_wrench(payload_n)), substeps_(substeps) {}

void ScaraPlant::advance(const V4& tau, double period_s) {
  const V4 payload = payload_torque(model_, plant_.state().q, wrench_);
  plant_.advance(tau, period_s, substeps_, [&](const V4& q) { return payload_torque(model_, q, wrench_); });
  last_disturbance_ = plant_.interval_start_friction() + payload;
}

}  // namespace nldo::sim
