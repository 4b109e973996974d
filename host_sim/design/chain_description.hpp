// The core's ChainDescription<N> of a chain Robot (robot.cpp, chain_fixed_point.cpp): links in
// modified DH, gravity, and the robot's limits.
#pragma once

#include "design.hpp"
#include "nldo/model/serial_chain.hpp"

namespace nldo_design {

template <int N>
nldo::model::ChainDescription<N> chain_description(const Robot& r) {
  nldo::model::ChainDescription<N> d{};
  d.gravity = nldo::model::Vector3d{r.gravity[0], r.gravity[1], r.gravity[2]};
  for (int i = 0; i < N; ++i) {
    const ChainLinkJson& l = r.links[static_cast<size_t>(i)];
    nldo::model::LinkDescription& o = d.links[i];
    o.alpha = l.alpha;
    o.a = l.a;
    o.theta = l.theta;
    o.d = l.d;
    o.type = l.prismatic ? nldo::JointType::kPrismatic : nldo::JointType::kRevolute;
    o.axis_sign = l.axis_sign;
    o.mass = l.mass;
    o.com = nldo::model::Vector3d{l.com[0], l.com[1], l.com[2]};
    o.inertia = nldo::model::InertiaTensor{l.inertia[0], l.inertia[1], l.inertia[2],
                                           l.inertia[3], l.inertia[4], l.inertia[5]};
    o.position_min = r.q_min(i);
    o.position_max = r.q_max(i);
    o.velocity_max = r.qd_max(i);
    o.armature = l.armature;
  }
  return d;
}

}  // namespace nldo_design
