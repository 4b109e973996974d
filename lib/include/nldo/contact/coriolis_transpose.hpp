// C^T(q, qd) qd of a SerialChain in O(N), for the momentum observer on a target
// (contact/momentum_observer.hpp), with C the Christoffel Coriolis matrix (Mdot = C + C^T).
//
// In world-frame spatial vectors (Featherstone's notation: joint motion S_i, link velocity
// v_i = sum_{k<=i} S_k qd_k, link spatial inertia I_j about the world origin) the generalised
// momentum is p_i = S_i . sum_{j>=i} I_j v_j, so
//     (Mdot qd)_i = Sdot_i . H_i + S_i . sum_{j>=i} (I_j a_j + v_j x* I_j v_j),  H_i = sum_{j>=i} I_j v_j,
// with Sdot_i = v_i x S_i and a_j = sum_{k<=j} Sdot_k qd_k, while the RNEA gives
//     (C qd)_i = S_i . sum_{j>=i} (I_j a_j + v_j x* I_j v_j).
// Their difference is the whole computation:
//     (C^T qd)_i = (v_i x S_i) . H_i,
// one outward pass (poses, S_i, v_i, h_i = I_j v_j) and one inward sum. It equals
// qd^T (dM/dq_i) qd / 2 = dT/dq_i exactly (the test compares it with the chain's Christoffel C).
//
// The link inertias are taken from the description (SerialChain keeps its own private); the
// kinematics from ChainJacobian over the chain's Data. Scalar double, float or Q<F>;
// header-only, allocation-free.
#pragma once

#include "nldo/core/scalar.hpp"
#include "nldo/core/types.hpp"
#include "nldo/model/chain_jacobian.hpp"
#include "nldo/model/serial_chain.hpp"

namespace nldo::contact {

template <int N, class Scalar>
class ChainCoriolisTranspose {
 public:
  using Vector = Vec<Scalar, N>;
  using Data = typename model::SerialChain<N, Scalar>::Data;

  // Precondition: validate(desc) == ChainError::kNone, and desc is the chain's description.
  explicit ChainCoriolisTranspose(const model::ChainDescription<N>& desc) : jac_(desc) {
    for (int i = 0; i < N; ++i) {
      const model::LinkDescription& l = desc.links[i];
      Link& k = links_[i];
      k.prismatic = l.type == JointType::kPrismatic;
      k.sign = from_double<Scalar>(l.axis_sign >= 0.0 ? 1.0 : -1.0);
      const double m = l.mass, cx = l.com.x, cy = l.com.y, cz = l.com.z;
      k.mass = from_double<Scalar>(m);
      k.h =
          P{from_double<Scalar>(m * cx), from_double<Scalar>(m * cy), from_double<Scalar>(m * cz)};
      // About the frame origin: I_o = I_c + m (|c|^2 1 - c c^T).
      const double I[3][3] = {{l.inertia.xx + m * (cy * cy + cz * cz), l.inertia.xy - m * cx * cy,
                               l.inertia.xz - m * cx * cz},
                              {l.inertia.xy - m * cx * cy, l.inertia.yy + m * (cx * cx + cz * cz),
                               l.inertia.yz - m * cy * cz},
                              {l.inertia.xz - m * cx * cz, l.inertia.yz - m * cy * cz,
                               l.inertia.zz + m * (cx * cx + cy * cy)}};
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) k.inertia[r][c] = from_double<Scalar>(I[r][c]);
    }
  }

  // data after chain.update_configuration(data, q).
  void compute(const Data& data, const Vector& qd, Vector& out) const {
    model::LinkPose<Scalar> pose[N];
    jac_.poses(data, pose);
    Motion sdot[N];
    Force h[N];
    Motion v{};
    for (int i = 0; i < N; ++i) {
      const Link& k = links_[i];
      const auto& R = pose[i].rotation;
      const P o = pose[i].origin;
      const P z{k.sign * R[0][2], k.sign * R[1][2], k.sign * R[2][2]};
      const Motion S = k.prismatic ? Motion{P{}, z} : Motion{z, cross(o, z)};
      v = Motion{add(v.w, scale(qd(i), S.w)), add(v.v, scale(qd(i), S.v))};
      sdot[i] = Motion{cross(v.w, S.w), add(cross(v.w, S.v), cross(v.v, S.w))};
      // The link's momentum about the world origin: h = I_world v, with the first moment
      // m c_w = R h_frame + m o and I_o,w = R I_o R^T + 2 (o.g) 1 - (o g^T + g o^T),
      // g = R h_frame + m o / 2 (the parallel-axis step with the first moment).
      const P hr = rotate(R, k.h);
      const P first = add(hr, scale(k.mass, o));
      const P g = add(hr, scale(half_ * k.mass, o));
      const P iw = rotate(R, rotate(k.inertia, rotate_transposed(R, v.w)));
      const Scalar og = dot(o, g);
      const P pa = sub(scale(og + og, v.w), add(scale(dot(g, v.w), o), scale(dot(o, v.w), g)));
      h[i] = Force{add(add(iw, pa), cross(first, v.v)), sub(scale(k.mass, v.v), cross(first, v.w))};
    }
    Force H{};
    for (int i = N - 1; i >= 0; --i) {
      H = Force{add(H.n, h[i].n), add(H.f, h[i].f)};
      out(i) = dot(sdot[i].w, H.n) + dot(sdot[i].v, H.f);
    }
  }

 private:
  using P = model::Point3<Scalar>;
  struct Motion {
    P w, v;
  };
  struct Force {
    P n, f;
  };
  struct Link {
    bool prismatic = false;
    Scalar sign{}, mass{};
    P h{};
    Scalar inertia[3][3]{};
  };

  static P add(const P& a, const P& b) { return P{a.x + b.x, a.y + b.y, a.z + b.z}; }
  static P sub(const P& a, const P& b) { return P{a.x - b.x, a.y - b.y, a.z - b.z}; }
  static P scale(const Scalar& s, const P& a) { return P{s * a.x, s * a.y, s * a.z}; }
  static P cross(const P& a, const P& b) {
    return P{a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
  }
  static Scalar dot(const P& a, const P& b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
  static P rotate(const Scalar (&R)[3][3], const P& v) {
    return P{R[0][0] * v.x + R[0][1] * v.y + R[0][2] * v.z,
             R[1][0] * v.x + R[1][1] * v.y + R[1][2] * v.z,
             R[2][0] * v.x + R[2][1] * v.y + R[2][2] * v.z};
  }
  static P rotate_transposed(const Scalar (&R)[3][3], const P& v) {
    return P{R[0][0] * v.x + R[1][0] * v.y + R[2][0] * v.z,
             R[0][1] * v.x + R[1][1] * v.y + R[2][1] * v.z,
             R[0][2] * v.x + R[1][2] * v.y + R[2][2] * v.z};
  }

  model::ChainJacobian<N, Scalar> jac_;
  Link links_[N]{};
  Scalar half_ = from_double<Scalar>(0.5);
};

}  // namespace nldo::contact
