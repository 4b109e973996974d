// Builds a KDL::Chain from a modified-DH ChainDescription (serial_chain.hpp conventions).
// Include only from translation units compiled without EIGEN_NO_MALLOC.
#pragma once

#include <kdl/chain.hpp>

#include "nldo/model/serial_chain.hpp"

namespace nldo::test {

// One KDL segment per link. Link i's transform from frame i-1 is
//   Rot_x(alpha) Trans_x(a) Rot_z(theta + s q) Trans_z(d + s q)   (s q only in the joint's own slot).
// A KDL segment built as Segment(joint, F, I) has pose(q) = joint.pose(q) joint.pose(0)^-1 F
// (the constructor stores F relative to the joint at q = 0), so with
//   joint: Joint(origin (a, 0, 0), axis s Rot_x(alpha) z, RotAxis / TransAxis),
//   F:     Frame::DH_Craig1989(a, alpha, d, theta), the q = 0 transform,
// the segment turns F by s q about the line through (a, 0, 0) along Rot_x(alpha) z -- which is
// F's own z axis -- (or slides it along that axis): F Rot_z(s q) or F Trans_z(s q), the
// modified-DH transform. The tip frame is frame i, and KDL expresses the segment inertia in
// the tip frame: RigidBodyInertia(m, com, I_com) with COM and COM inertia in frame i, as ours.
KDL::Chain make_kdl_chain(const model::LinkDescription* links, int n);

}  // namespace nldo::test
