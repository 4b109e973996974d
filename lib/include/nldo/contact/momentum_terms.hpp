// The model quantities of the generalized-momentum observer (contact/momentum_observer.hpp):
// M(q), G(q) and C^T(q, qd) qd, with C a Coriolis matrix for which Mdot - 2C is skew (so
// Mdot = C + C^T and C^T qd = Mdot qd - C qd). Exact, no numerical differentiation:
//   - SerialChain, ChainMomentumModel: C from SerialChain::coriolis_matrix (Christoffel
//     symbols of the analytic dM/dq_k), then C^T qd. O(N^3): the reference.
//   - SerialChain, RecursiveChainMomentumModel: C^T qd = (v_i x S_i) . sum_{j>=i} I_j v_j in
//     O(N) (contact/coriolis_transpose.hpp): the one for a target.
//   - Scara: closed form. M depends on q2 alone, so (C^T qd)_k = qd^T (dM/dq_k) qd / 2 is
//         C^T qd = [0, -(p2 s2 / 2) (qd1^2 + qd1 qd2), 0, 0]      ((59)-(60) of the paper).
// Each evaluator has the Model shape the observers' convenience update() takes:
//   Scalar, kDof, Vector, Data, terms(Data&, q, qd, MomentumTerms&).
#pragma once

#include "nldo/contact/coriolis_transpose.hpp"
#include "nldo/core/scalar.hpp"
#include "nldo/core/types.hpp"
#include "nldo/model/scara.hpp"
#include "nldo/model/serial_chain.hpp"

namespace nldo::contact {

template <class Scalar, int N>
struct MomentumTerms {
  SquareMat<Scalar, N> mass;             // M^(q)
  Vec<Scalar, N> gravity;                // G^(q)
  Vec<Scalar, N> coriolis_transpose_qd;  // C^T(q, qd) qd
};

template <int N, class Scalar_>
class ChainMomentumModel {
 public:
  using Scalar = Scalar_;
  static constexpr int kDof = N;
  using Chain = model::SerialChain<N, Scalar>;
  using Vector = Vec<Scalar, N>;
  using Data = typename Chain::Data;

  explicit ChainMomentumModel(const Chain& chain) : chain_(chain) {}

  void terms(Data& d, const Vector& q, const Vector& qd, MomentumTerms<Scalar, N>& out) const {
    chain_.update_configuration(d, q);
    chain_.mass_matrix(d, out.mass);
    chain_.gravity(d, out.gravity);
    SquareMat<Scalar, N> c;
    chain_.coriolis_matrix(d, qd, c);
    out.coriolis_transpose_qd = c.transpose() * qd;
  }

  const Chain& chain() const { return chain_; }

 private:
  const Chain& chain_;
};

template <int N, class Scalar_>
class RecursiveChainMomentumModel {
 public:
  using Scalar = Scalar_;
  static constexpr int kDof = N;
  using Chain = model::SerialChain<N, Scalar>;
  using Vector = Vec<Scalar, N>;
  using Data = typename Chain::Data;

  // desc: the chain's own description (for the link inertias).
  RecursiveChainMomentumModel(const Chain& chain, const model::ChainDescription<N>& desc)
      : chain_(chain), ct_(desc) {}

  void terms(Data& d, const Vector& q, const Vector& qd, MomentumTerms<Scalar, N>& out) const {
    chain_.update_configuration(d, q);
    chain_.mass_matrix(d, out.mass);
    chain_.gravity(d, out.gravity);
    ct_.compute(d, qd, out.coriolis_transpose_qd);
  }

 private:
  const Chain& chain_;
  ChainCoriolisTranspose<N, Scalar> ct_;
};

template <class Scalar_>
class ScaraMomentumModel {
 public:
  using Scalar = Scalar_;
  static constexpr int kDof = 4;
  using Model = model::Scara<Scalar>;
  using Vector = Vec<Scalar, 4>;
  using Data = typename Model::Data;

  explicit ScaraMomentumModel(const Model& scara)
      : scara_(scara), half_p2_(from_double<Scalar>(0.5 * scara.lumped_parameters().p2)) {}

  void terms(Data& d, const Vector& q, const Vector& qd, MomentumTerms<Scalar, 4>& out) const {
    scara_.update_configuration(d, q);
    scara_.mass_matrix(d, out.mass);
    scara_.gravity(out.gravity);
    const Scalar h = half_p2_ * d.s2;
    out.coriolis_transpose_qd(0) = Scalar(0);
    out.coriolis_transpose_qd(1) = -(h * (qd(0) * (qd(0) + qd(1))));
    out.coriolis_transpose_qd(2) = Scalar(0);
    out.coriolis_transpose_qd(3) = Scalar(0);
  }

 private:
  const Model& scara_;
  Scalar half_p2_;
};

}  // namespace nldo::contact
