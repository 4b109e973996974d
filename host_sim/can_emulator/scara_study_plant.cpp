#include "nldo_sim/can/scara_coupling.hpp"

namespace nldo::sim::can {

ScaraStudyPlant::ScaraStudyPlant(const model::Scara<double>& m, const FrictionModel<4>& f, double payload_n,
                                 int substeps_per_period)
    : model(m), plant(m, f), wrench(scara_payload_wrench(payload_n)), substeps(substeps_per_period) {}

void ScaraStudyPlant::advance(const Vector& tau, double period_s) {
  plant.advance(tau, period_s, substeps, [&](const Vector& q) { return payload_torque(model, q, wrench); });
}

void ScaraStudyPlant::hold() {
  Plant::State s = plant.state();
  s.qd.setZero();
  plant.set_state(s);
}

}  // namespace nldo::sim::can
