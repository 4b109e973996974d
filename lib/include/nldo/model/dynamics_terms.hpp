// The two model quantities every step needs, evaluated once per sample and shared by the
// observer and the computed-torque law: M^(q) and N^(q, qd) = C^(q, qd) qd + G^(q).
#pragma once

#include "nldo/core/types.hpp"

namespace nldo::model {

template <class Scalar, int N>
struct DynamicsTerms {
  SquareMat<Scalar, N> mass;  // M^(q)
  Vec<Scalar, N> nonlinear;   // N^(q, qd)
};

// Model concept (see scara.hpp, serial_chain.hpp, constant_inertia.hpp):
//   Scalar, kDof, Vector, Matrix, Data,
//   update_configuration(Data&, q), mass_matrix(Data&, M), nonlinear_effects(Data&, qd, n).
template <class Model>
void compute_terms(const Model& model, typename Model::Data& data,
                   const typename Model::Vector& q, const typename Model::Vector& qd,
                   DynamicsTerms<typename Model::Scalar, Model::kDof>& terms) {
  model.update_configuration(data, q);
  model.mass_matrix(data, terms.mass);
  model.nonlinear_effects(data, qd, terms.nonlinear);
}

}  // namespace nldo::model
