#include "kdl_contact_reference.hpp"

#include <kdl/chainexternalwrenchestimator.hpp>
#include <kdl/chainfksolverpos_recursive.hpp>
#include <kdl/chainjnttojacsolver.hpp>
#include <kdl/frames.hpp>
#include <kdl/jacobian.hpp>
#include <kdl/jntarray.hpp>
#include <stdexcept>

#include "kdl_chain.hpp"

namespace nldo::test {

struct KdlContactReference::Impl {
  KDL::Chain chain;
  KDL::Vector gravity;
  int n = 0;
  std::unique_ptr<KDL::ChainJntToJacSolver> jac;
  std::unique_ptr<KDL::ChainFkSolverPos_recursive> fk;
  std::unique_ptr<KDL::ChainExternalWrenchEstimator> estimator;

  KDL::JntArray joints(const double* v) const {
    KDL::JntArray a(static_cast<unsigned>(n));
    for (int i = 0; i < n; ++i) a(static_cast<unsigned>(i)) = v[i];
    return a;
  }
  KDL::Frame frame(const double* q, int link) const {
    KDL::Frame f;
    if (fk->JntToCart(joints(q), f, link + 1) < 0) throw std::runtime_error("KDL FK failed");
    return f;
  }
};

KdlContactReference::KdlContactReference(const model::LinkDescription* links, int n,
                                         const model::Vector3d& gravity)
    : impl_(std::make_unique<Impl>()) {
  impl_->chain = make_kdl_chain(links, n);
  impl_->gravity = KDL::Vector(gravity.x, gravity.y, gravity.z);
  impl_->n = n;
  impl_->jac = std::make_unique<KDL::ChainJntToJacSolver>(impl_->chain);
  impl_->fk = std::make_unique<KDL::ChainFkSolverPos_recursive>(impl_->chain);
}

KdlContactReference::~KdlContactReference() = default;

void KdlContactReference::jacobian(const double* q, int link, const double* point,
                                   double* j_col_major) const {
  KDL::Jacobian j(static_cast<unsigned>(impl_->n));
  KDL::SetToZero(j);
  if (impl_->jac->JntToJac(impl_->joints(q), j, link + 1) < 0)
    throw std::runtime_error("KDL Jacobian failed");
  const KDL::Frame f = impl_->frame(q, link);
  j.changeRefPoint(f.M * KDL::Vector(point[0], point[1], point[2]));
  for (int c = 0; c < impl_->n; ++c)
    for (int r = 0; r < 6; ++r)
      j_col_major[c * 6 + r] = j(static_cast<unsigned>(r), static_cast<unsigned>(c));
}

void KdlContactReference::position(const double* q, int link, const double* point,
                                   double* xyz) const {
  const KDL::Vector p = impl_->frame(q, link) * KDL::Vector(point[0], point[1], point[2]);
  for (int k = 0; k < 3; ++k) xyz[k] = p(k);
}

void KdlContactReference::start_estimator(double sample_frequency_hz, double gain, const double* q0,
                                          const double* qd0) {
  impl_->estimator = std::make_unique<KDL::ChainExternalWrenchEstimator>(
      impl_->chain, impl_->gravity, sample_frequency_hz, gain, 0.0);
  if (impl_->estimator->setInitialMomentum(impl_->joints(q0), impl_->joints(qd0)) != 0)
    throw std::runtime_error("KDL setInitialMomentum failed");
}

int KdlContactReference::estimator_step(const double* q, const double* qd, const double* tau,
                                        double* tau_ext) {
  KDL::Wrench w;
  const int rc =
      impl_->estimator->JntToExtWrench(impl_->joints(q), impl_->joints(qd), impl_->joints(tau), w);
  KDL::JntArray t(static_cast<unsigned>(impl_->n));
  impl_->estimator->getEstimatedJntTorque(t);
  for (int i = 0; i < impl_->n; ++i) tau_ext[i] = t(static_cast<unsigned>(i));
  return rc;
}

}  // namespace nldo::test
