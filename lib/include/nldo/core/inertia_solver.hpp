// Which M^-1 b solver a model's observer uses: Model::InertiaSolver when the model provides
// one (a closed form that exploits its structure, e.g. model/scara_inertia_solver.hpp), else
// the generic Ldlt<Scalar, N>. A solver has the Ldlt interface:
//   bool factor(const SquareMat<Scalar, N>& m);   false iff m is not positive definite
//   void solve(const Vec<Scalar, N>& b, Vec<Scalar, N>& x) const;   x may alias b
#pragma once

#include <type_traits>

#include "nldo/core/ldlt.hpp"

namespace nldo {

template <class Model, class = void>
struct inertia_solver {
  using type = Ldlt<typename Model::Scalar, Model::kDof>;
};
template <class Model>
struct inertia_solver<Model, std::void_t<typename Model::InertiaSolver>> {
  using type = typename Model::InertiaSolver;
};
template <class Model>
using inertia_solver_t = typename inertia_solver<Model>::type;

}  // namespace nldo
