// Geometric Jacobian of a SerialChain at a point fixed to one of its links, in the base frame:
//     [v_p; w] = J(q) qd,   J = [J_v; J_w] (6 x N, linear rows first, as KDL's Jacobian),
// column j (joints j <= link; later columns are zero):
//     revolute:  [z_j x (p - o_j); z_j]      prismatic: [z_j; 0]
// with z_j = s_j R_j e_z the signed joint axis and o_j the origin of frame j (serial_chain.hpp
// conventions: modified DH, frame j on link j, its z axis the axis of joint j).
//
// Pinocchio style: the kinematic constants are const (built once from the same
// ChainDescription as the chain), the per-step trigonometry is the chain's: the Jacobian reads
// the chain's Data after SerialChain::update_configuration (cos_theta, sin_theta and origin per
// link), so no sin/cos is evaluated twice. The twist Rot_x(alpha) is applied as in the chain
// (exact signed permutation for alpha = 0, +-pi/2).
//
// Header-only, no heap, no exceptions; Scalar double, float or nldo::fixed::Q<F> (Q16.16 holds
// every entry of an arm of up to a few metres' reach).
#pragma once

#include <cstdint>

#include "nldo/core/scalar.hpp"
#include "nldo/core/types.hpp"
#include "nldo/model/serial_chain.hpp"

namespace nldo::model {

enum class JacobianError : std::uint8_t {
  kNone = 0,
  kLinkOutOfRange,  // link index not in 0..N-1
  kCount,
};

constexpr const char* to_string(JacobianError e) {
  switch (e) {
    case JacobianError::kNone: return "none";
    case JacobianError::kLinkOutOfRange: return "link index out of range";
    case JacobianError::kCount: break;
  }
  return "unknown";
}

template <class S>
struct Point3 {
  S x{}, y{}, z{};
};

// Pose of a link frame in the base frame: rotation (row-major) and origin.
template <class S>
struct LinkPose {
  S rotation[3][3]{};
  Point3<S> origin{};
};

template <int N, class Scalar_>
class ChainJacobian {
 public:
  using Scalar = Scalar_;
  static constexpr int kDof = N;
  using Jacobian = Mat<Scalar, 6, N>;
  using Chain = SerialChain<N, Scalar>;
  using Data = typename Chain::Data;

  // Precondition: validate(desc) == ChainError::kNone, and desc is the chain's description.
  explicit ChainJacobian(const ChainDescription<N>& desc) {
    using std::cos;
    using std::sin;
    constexpr double kHalfPi = 1.57079632679489661923;
    constexpr double kSnap = 1e-12;  // as SerialChain: near 0, +-pi/2 the twist is exact
    for (int i = 0; i < N; ++i) {
      const LinkDescription& l = desc.links[i];
      Axis& a = axes_[i];
      a.prismatic = l.type == JointType::kPrismatic;
      a.sign = from_double<Scalar>(l.axis_sign >= 0.0 ? 1.0 : -1.0);
      double ca = cos(l.alpha), sa = sin(l.alpha);
      if (l.alpha > -kSnap && l.alpha < kSnap) {
        ca = 1.0;
        sa = 0.0;
      } else if (l.alpha - kHalfPi > -kSnap && l.alpha - kHalfPi < kSnap) {
        ca = 0.0;
        sa = 1.0;
      } else if (l.alpha + kHalfPi > -kSnap && l.alpha + kHalfPi < kSnap) {
        ca = 0.0;
        sa = -1.0;
      }
      a.ca = from_double<Scalar>(ca);
      a.sa = from_double<Scalar>(sa);
    }
  }

  // Pose of frame `link` for the configuration in data (after chain.update_configuration).
  JacobianError pose(const Data& data, int link, LinkPose<Scalar>& out) const {
    if (link < 0 || link >= N) return JacobianError::kLinkOutOfRange;
    LinkPose<Scalar> p = identity();
    for (int i = 0; i <= link; ++i) advance(data, i, p);
    out = p;
    return JacobianError::kNone;
  }

  // Poses of every link frame in one pass.
  void poses(const Data& data, LinkPose<Scalar> (&out)[N]) const {
    LinkPose<Scalar> p = identity();
    for (int i = 0; i < N; ++i) {
      advance(data, i, p);
      out[i] = p;
    }
  }

  // Base-frame position of a point given in frame `link`.
  JacobianError position(const Data& data, int link, const Point3<Scalar>& point,
                         Point3<Scalar>& out) const {
    LinkPose<Scalar> p;
    const JacobianError e = pose(data, link, p);
    if (e != JacobianError::kNone) return e;
    out = transform(p, point);
    return JacobianError::kNone;
  }

  // J at the point `point` (coordinates in frame `link`) of link `link`. J is left unchanged on
  // an error.
  JacobianError jacobian(const Data& data, int link, const Point3<Scalar>& point,
                         Jacobian& J) const {
    if (link < 0 || link >= N) return JacobianError::kLinkOutOfRange;
    // Forward pass to the link: axes and origins of every joint up to it.
    Point3<Scalar> z[N], o[N];
    LinkPose<Scalar> p = identity();
    for (int i = 0; i <= link; ++i) {
      advance(data, i, p);
      const Scalar s = axes_[i].sign;
      z[i] = Point3<Scalar>{s * p.rotation[0][2], s * p.rotation[1][2], s * p.rotation[2][2]};
      o[i] = p.origin;
    }
    const Point3<Scalar> pw = transform(p, point);
    const Scalar zero(0);
    for (int j = 0; j < N; ++j) {
      if (j > link) {
        for (int r = 0; r < 6; ++r) J(r, j) = zero;
        continue;
      }
      if (axes_[j].prismatic) {
        J(0, j) = z[j].x;
        J(1, j) = z[j].y;
        J(2, j) = z[j].z;
        J(3, j) = zero;
        J(4, j) = zero;
        J(5, j) = zero;
      } else {
        const Scalar rx = pw.x - o[j].x, ry = pw.y - o[j].y, rz = pw.z - o[j].z;
        J(0, j) = z[j].y * rz - z[j].z * ry;
        J(1, j) = z[j].z * rx - z[j].x * rz;
        J(2, j) = z[j].x * ry - z[j].y * rx;
        J(3, j) = z[j].x;
        J(4, j) = z[j].y;
        J(5, j) = z[j].z;
      }
    }
    return JacobianError::kNone;
  }

 private:
  struct Axis {
    bool prismatic = false;
    Scalar sign{};
    Scalar ca{}, sa{};  // cos, sin alpha_{i-1}
  };

  static LinkPose<Scalar> identity() {
    LinkPose<Scalar> p;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) p.rotation[r][c] = Scalar(r == c ? 1 : 0);
    return p;
  }

  static Point3<Scalar> transform(const LinkPose<Scalar>& p, const Point3<Scalar>& v) {
    const auto& R = p.rotation;
    return Point3<Scalar>{p.origin.x + (R[0][0] * v.x + R[0][1] * v.y + R[0][2] * v.z),
                          p.origin.y + (R[1][0] * v.x + R[1][1] * v.y + R[1][2] * v.z),
                          p.origin.z + (R[2][0] * v.x + R[2][1] * v.y + R[2][2] * v.z)};
  }

  // p <- p * [Rot_x(alpha_{i-1}) Rot_z(theta_i), origin_i]: frame i from frame i-1.
  void advance(const Data& d, int i, LinkPose<Scalar>& p) const {
    const Axis& a = axes_[i];
    p.origin = transform(p, Point3<Scalar>{d.origin[i].x, d.origin[i].y, d.origin[i].z});
    const Scalar c = d.cos_theta[i], s = d.sin_theta[i];
    const Scalar zero(0);
    const Scalar T[3][3] = {{c, -s, zero}, {a.ca * s, a.ca * c, -a.sa}, {a.sa * s, a.sa * c, a.ca}};
    Scalar out[3][3];
    for (int r = 0; r < 3; ++r)
      for (int col = 0; col < 3; ++col)
        out[r][col] = p.rotation[r][0] * T[0][col] + p.rotation[r][1] * T[1][col] +
                      p.rotation[r][2] * T[2][col];
    for (int r = 0; r < 3; ++r)
      for (int col = 0; col < 3; ++col) p.rotation[r][col] = out[r][col];
  }

  Axis axes_[N]{};
};

}  // namespace nldo::model
