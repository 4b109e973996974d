// A constant diagonal inertia estimate M^ = diag{m_i}: the model of the conventional linear
// disturbance observers (Remark of section 3.1; Liu & Peng 2000; Katsura et al. 2003).
// N^ is either zero (NonlinearModel = void, the conventional DOB) or taken from another model
// (e.g. the CTC's own N^), a configuration the Liu & Peng comparison of section 5 uses.
#pragma once

#include "nldo/core/scalar.hpp"
#include "nldo/core/types.hpp"

namespace nldo::model {

template <class Scalar_, int N, class NonlinearModel = void>
class ConstantInertia {
 public:
  using Scalar = Scalar_;
  static constexpr int kDof = N;
  using Vector = Vec<Scalar, N>;
  using Matrix = SquareMat<Scalar, N>;
  struct Data {
    typename NonlinearModel::Data nonlinear;
  };

  ConstantInertia(const Vec<double, N>& inertia_diag, const NonlinearModel& nonlinear_model)
      : diag_(inertia_diag.template cast<Scalar>()), nonlinear_model_(nonlinear_model) {}

  const Vector& inertia_diagonal() const { return diag_; }

  void update_configuration(Data& d, const Vector& q) const {
    nonlinear_model_.update_configuration(d.nonlinear, q);
  }
  void mass_matrix(const Data&, Matrix& m) const { m = diag_.asDiagonal(); }
  void nonlinear_effects(Data& d, const Vector& qd, Vector& n) const {
    nonlinear_model_.nonlinear_effects(d.nonlinear, qd, n);
  }

 private:
  Vector diag_;
  NonlinearModel nonlinear_model_;
};

template <class Scalar_, int N>
class ConstantInertia<Scalar_, N, void> {
 public:
  using Scalar = Scalar_;
  static constexpr int kDof = N;
  using Vector = Vec<Scalar, N>;
  using Matrix = SquareMat<Scalar, N>;
  struct Data {};

  explicit ConstantInertia(const Vec<double, N>& inertia_diag)
      : diag_(inertia_diag.template cast<Scalar>()) {}

  const Vector& inertia_diagonal() const { return diag_; }

  void update_configuration(Data&, const Vector&) const {}
  void mass_matrix(const Data&, Matrix& m) const { m = diag_.asDiagonal(); }
  void nonlinear_effects(Data&, const Vector&, Vector& n) const { n.setZero(); }

 private:
  Vector diag_;
};

}  // namespace nldo::model
