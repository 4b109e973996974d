// KDL's kinematics, joint-space inertia and momentum-observer wrench estimator
// (ChainExternalWrenchEstimator) for a ChainDescription, behind plain double arrays so that
// translation units compiled with EIGEN_NO_MALLOC never instantiate KDL's dynamic Eigen code.
//
// The chain: one KDL segment per link (modified DH as serial_chain.hpp), the link's rigid-body
// inertia as the segment inertia, and the link's armature (reflected rotor inertia) as the
// KDL::Joint's inertia argument, which KDL's ChainDynParam adds on the diagonal of M (checked
// against SerialChain's M by the contact-study tests).
#pragma once

#include <memory>

#include "nldo/model/serial_chain.hpp"

namespace nldo::sim {

class KdlContact {
 public:
  template <int N>
  explicit KdlContact(const model::ChainDescription<N>& d) : KdlContact(d.links, N, d.gravity) {}
  KdlContact(const model::LinkDescription* links, int n, const model::Vector3d& gravity);
  ~KdlContact();
  KdlContact(const KdlContact&) = delete;
  KdlContact& operator=(const KdlContact&) = delete;

  int dof() const;
  // ChainDynParam::JntToMass, n x n column-major (armature included).
  void mass(const double* q, double* m_col_major) const;
  // ChainJntToJacSolver at the tip of segment `link` (frame link), reference point moved to
  // `point` (coordinates in frame link); 6 x n column-major, [v; w] in the base frame.
  void jacobian(const double* q, int link, const double* point, double* j_col_major) const;
  // ChainFkSolverPos_recursive: base-frame position of `point` of frame `link`.
  void position(const double* q, int link, const double* point, double* xyz) const;

  // ChainExternalWrenchEstimator (filter off): construct at the sample rate with one gain for
  // every joint, set the initial momentum, then one call per sample. Returns false if KDL
  // refuses the initial state.
  bool start_estimator(double sample_frequency_hz, double gain, const double* q0, const double* qd0);
  // Returns KDL's error code (0 = success); tau_ext is getEstimatedJntTorque().
  int estimator_step(const double* q, const double* qd, const double* tau, double* tau_ext);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace nldo::sim
