// KDL reference dynamics for a ChainDescription, behind a plain-array interface so that test
// translation units (compiled with EIGEN_NO_MALLOC) never instantiate KDL's dynamic Eigen code.
// The implementation (kdl_reference.cpp) is compiled without EIGEN_NO_MALLOC.
#pragma once

#include <memory>

#include "nldo/model/serial_chain.hpp"

namespace nldo::test {

class KdlReference {
 public:
  template <int N>
  explicit KdlReference(const model::ChainDescription<N>& d)
      : KdlReference(d.links, N, d.gravity) {}
  KdlReference(const model::LinkDescription* links, int n, const model::Vector3d& gravity);
  ~KdlReference();
  KdlReference(const KdlReference&) = delete;
  KdlReference& operator=(const KdlReference&) = delete;

  int dof() const;
  // Column-major n x n (Eigen's default layout): pass Matrix::data().
  void mass(const double* q, double* m_col_major) const;
  void coriolis(const double* q, const double* qd, double* c_qd) const;  // C(q, qd) qd
  void gravity(const double* q, double* g) const;
  void inverse_dynamics(const double* q, const double* qd, const double* qdd, double* tau) const;
  // Position of the tip frame (frame N origin) in the base frame.
  void tip_position(const double* q, double* xyz) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace nldo::test
