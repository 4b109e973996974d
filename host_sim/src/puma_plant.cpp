#include "nldo_sim/puma_plant.hpp"

#include <cmath>

namespace nldo::sim::puma {

model::ChainDescription<6> with_payload(model::ChainDescription<6> d, const Payload& p) {
  if (p.mass_kg == 0.0) return d;
  model::LinkDescription& l = d.links[5];
  const double mp = p.mass_kg, zp = p.offset_m;
  const double m = l.mass + mp;
  const double zc = (l.mass * l.com.z + mp * zp) / m;  // combined COM on the z axis
  const double d_link = l.com.z - zc, d_pay = zp - zc;
  l.inertia.xx += l.mass * d_link * d_link + mp * d_pay * d_pay;
  l.inertia.yy += l.mass * d_link * d_link + mp * d_pay * d_pay;
  l.com.z = zc;
  l.mass = m;
  return d;
}

model::ChainDescription<6> plant_description(const Payload& p) {
  return with_payload(model::puma560_with_drives_description(), p);
}

Vec6 JointFriction::torque(const Vec6& qd) const {
  Vec6 f = Vec6::Zero();
  if (!enabled) return f;
  for (int i = 0; i < 6; ++i)
    f(i) = -(viscous[i] * qd(i) + coulomb[i] * std::tanh(qd(i) / smoothing_velocity));
  return f;
}

Vec6 manoeuvre_target() { return (Vec6() << 1.2, -0.8, 1.0, 1.5, 1.0, 2.0).finished(); }

PumaPlant::PumaPlant(const Payload& payload, const JointFriction& friction, int substeps)
    : arm_(plant_description(payload)), plant_(arm_), friction_(friction), substeps_(substeps) {}

void PumaPlant::advance(const Vec6& tau, double period_s) {
  last_.q = plant_.state().q;
  last_.qd = plant_.state().qd;
  last_.u = tau;
  plant_.advance(tau, period_s, substeps_,
                 [this](double, const Vec6&, const Vec6& qd) { return friction_.torque(qd); });
  stats_.substeps += static_cast<std::uint64_t>(substeps_);
}

Vec6 PumaPlant::acceleration(const Vec6& q, const Vec6& qd, const Vec6& u) {
  return plant_.acceleration(q, qd, u + friction_.torque(qd));
}

Vec6 LumpedDisturbance::operator()(PumaPlant& plant, const Vec6& q, const Vec6& qd, const Vec6& u) {
  const Vec6 qdd = plant.acceleration(q, qd, u);
  model::compute_terms(nominal_, data_, q, qd, terms_);
  return terms_.mass * qdd + terms_.nonlinear - u;
}

}  // namespace nldo::sim::puma
