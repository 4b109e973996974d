// Where a contact acts on each link, for the back-off reflex (contact_reaction.hpp): the
// linear rows of the geometric Jacobian at one chosen point per link (the "contact point" of
// the link the detector isolates) and that point's base-frame position.
//
// A GEOMETRY is any type with
//     static constexpr bool kAvailable;   (false: NoContactGeometry, no back-off possible)
//     static constexpr int kRows;         the Cartesian directions the back-off works in
//     int axis(int row) const;            the base-frame axis (0 x, 1 y, 2 z) of each row
//     bool contact_jacobian(const Vector& q, int link, Mat<Scalar, kRows, N>& J) noexcept;
//     bool contact_position(const Vector& q, int link, model::Point3<Scalar>& p) noexcept;
// both false for a link outside 0..N-1 (the output is then unchanged). kRows < 3 is for an arm
// whose links only move in a plane (the SCARA's arm links: x and y), where the third row of J
// would be identically zero and every contact would look singular.
//
// ChainContactGeometry builds it from a ChainDescription (model/chain_jacobian.hpp's
// conventions: the point is given in the link's own frame). The points are a choice of the
// integrator: where on each link a contact is expected (for a SCARA the end of each arm link,
// scara_contact_points()). No heap, no exceptions; Scalar double, float or Q<F>.
#pragma once

#include "nldo/core/scalar.hpp"
#include "nldo/core/types.hpp"
#include "nldo/model/chain_jacobian.hpp"
#include "nldo/model/scara.hpp"
#include "nldo/model/serial_chain.hpp"

namespace nldo::fw {

template <class Scalar, int N>
struct NoContactGeometry {
  static constexpr bool kAvailable = false;
  static constexpr int kRows = 3;
  using Vector = Vec<Scalar, N>;
  int axis(int row) const { return row; }
  bool contact_jacobian(const Vector&, int, Mat<Scalar, kRows, N>&) noexcept { return false; }
  bool contact_position(const Vector&, int, model::Point3<Scalar>&) noexcept { return false; }
};

template <int N, class Scalar, int Rows = 3>
class ChainContactGeometry {
  static_assert(Rows >= 1 && Rows <= 3, "1 to 3 Cartesian directions");

 public:
  static constexpr bool kAvailable = true;
  static constexpr int kDof = N;
  static constexpr int kRows = Rows;
  using Vector = Vec<Scalar, N>;
  using Chain = model::SerialChain<N, Scalar>;

  // points[i]: the contact point of link i in frame i, m. axes: the base-frame axis of each
  // row (nullptr: x, y, z in order); an axis outside 0..2 is taken as row i's own index.
  ChainContactGeometry(const model::ChainDescription<N>& desc,
                       const model::Point3<double> (&points)[N], const int* axes = nullptr)
      : chain_(desc), jacobian_(desc) {
    for (int r = 0; r < Rows; ++r)
      axes_[r] = (axes != nullptr && axes[r] >= 0 && axes[r] <= 2) ? axes[r] : r;
    for (int i = 0; i < N; ++i)
      points_[i] =
          model::Point3<Scalar>{from_double<Scalar>(points[i].x), from_double<Scalar>(points[i].y),
                                from_double<Scalar>(points[i].z)};
  }

  int axis(int row) const { return axes_[row]; }

  bool contact_jacobian(const Vector& q, int link, Mat<Scalar, Rows, N>& J) noexcept {
    if (link < 0 || link >= N) return false;
    chain_.update_configuration(data_, q);
    typename model::ChainJacobian<N, Scalar>::Jacobian full;
    if (jacobian_.jacobian(data_, link, points_[link], full) != model::JacobianError::kNone)
      return false;
    for (int r = 0; r < Rows; ++r) J.row(r) = full.row(axes_[r]);
    return true;
  }

  bool contact_position(const Vector& q, int link, model::Point3<Scalar>& p) noexcept {
    if (link < 0 || link >= N) return false;
    chain_.update_configuration(data_, q);
    return jacobian_.position(data_, link, points_[link], p) == model::JacobianError::kNone;
  }

 private:
  Chain chain_;
  typename Chain::Data data_{};
  model::ChainJacobian<N, Scalar> jacobian_;
  model::Point3<Scalar> points_[N];
  int axes_[Rows]{};
};

// The SCARA of scara_chain.hpp, in the horizontal plane (its arm links move in x and y only;
// kRows = 2): link 1 touched at its end (the elbow, a1 along x of frame 0),
// link 2 at its end (the tool axis, a2 along x of frame 1), links 3 and 4 on the tool axis.
inline void scara_contact_points(const model::ScaraPhysical& s, model::Point3<double> (&p)[4]) {
  p[0] = {s.a1, 0.0, 0.0};
  p[1] = {s.a2, 0.0, 0.0};
  p[2] = {0.0, 0.0, 0.0};
  p[3] = {0.0, 0.0, 0.0};
}

}  // namespace nldo::fw
