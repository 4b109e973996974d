// KDL's kinematics and its momentum-observer wrench estimator for a ChainDescription, behind
// plain double arrays so the test translation units (EIGEN_NO_MALLOC) never instantiate KDL's
// dynamic Eigen code (the same arrangement as tests/model/kdl_reference.hpp).
#pragma once

#include <memory>

#include "nldo/model/serial_chain.hpp"

namespace nldo::test {

class KdlContactReference {
 public:
  template <int N>
  explicit KdlContactReference(const model::ChainDescription<N>& d)
      : KdlContactReference(d.links, N, d.gravity) {}
  KdlContactReference(const model::LinkDescription* links, int n, const model::Vector3d& gravity);
  ~KdlContactReference();
  KdlContactReference(const KdlContactReference&) = delete;
  KdlContactReference& operator=(const KdlContactReference&) = delete;

  // ChainJntToJacSolver at the tip of segment `link` (frame link), reference point moved to
  // `point` (coordinates in frame link); 6 x n column-major, [v; w] in the base frame.
  void jacobian(const double* q, int link, const double* point, double* j_col_major) const;
  // ChainFkSolverPos_recursive: base-frame position of `point` of frame `link`.
  void position(const double* q, int link, const double* point, double* xyz) const;

  // ChainExternalWrenchEstimator (filter off): construct at the sample rate with one gain for
  // every joint, set the initial momentum, then one call per sample.
  void start_estimator(double sample_frequency_hz, double gain, const double* q0,
                       const double* qd0);
  // Returns KDL's error code (0 = success); tau_ext is getEstimatedJntTorque().
  int estimator_step(const double* q, const double* qd, const double* tau, double* tau_ext);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace nldo::test
