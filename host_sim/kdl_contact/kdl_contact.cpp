#include "nldo_sim/kdl_contact.hpp"

#include <cmath>
#include <kdl/chain.hpp>
#include <kdl/chaindynparam.hpp>
#include <kdl/chainexternalwrenchestimator.hpp>
#include <kdl/chainfksolverpos_recursive.hpp>
#include <kdl/chainjnttojacsolver.hpp>
#include <kdl/frames.hpp>
#include <kdl/jacobian.hpp>
#include <kdl/jntarray.hpp>
#include <kdl/jntspaceinertiamatrix.hpp>
#include <stdexcept>

namespace nldo::sim {

namespace {

// Link i's transform from frame i-1 is Rot_x(alpha) Trans_x(a) Rot_z(theta + s q)
// Trans_z(d + s q) (s q only in the joint's own slot). KDL's Segment(joint, F, I) has
// pose(q) = joint.pose(q) joint.pose(0)^-1 F, so with the joint at origin (a, 0, 0) on the axis
// s Rot_x(alpha) z and F = DH_Craig1989(a, alpha, d, theta) it turns (slides) F about its own z:
// the modified-DH transform (the same construction as tests/model/kdl_reference.cpp, plus the
// armature as the joint's inertia). The segment inertia is in the tip frame, as ours.
KDL::Chain make_chain(const model::LinkDescription* links, int n) {
  KDL::Chain chain;
  for (int i = 0; i < n; ++i) {
    const model::LinkDescription& l = links[i];
    const double ca = std::cos(l.alpha), sa = std::sin(l.alpha);
    const KDL::Joint joint(KDL::Vector(l.a, 0.0, 0.0), KDL::Vector(0.0, -sa * l.axis_sign, ca * l.axis_sign),
                           l.type == JointType::kRevolute ? KDL::Joint::RotAxis : KDL::Joint::TransAxis, 1.0, 0.0,
                           l.armature);
    const KDL::Frame tip = KDL::Frame::DH_Craig1989(l.a, l.alpha, l.d, l.theta);
    const KDL::RigidBodyInertia inertia(
        l.mass, KDL::Vector(l.com.x, l.com.y, l.com.z),
        KDL::RotationalInertia(l.inertia.xx, l.inertia.yy, l.inertia.zz, l.inertia.xy, l.inertia.xz, l.inertia.yz));
    chain.addSegment(KDL::Segment(joint, tip, inertia));
  }
  return chain;
}

}  // namespace

struct KdlContact::Impl {
  KDL::Chain chain;  // the solvers keep references to it: it lives as long as they do
  KDL::Vector gravity;
  int n = 0;
  std::unique_ptr<KDL::ChainJntToJacSolver> jac;
  std::unique_ptr<KDL::ChainFkSolverPos_recursive> fk;
  std::unique_ptr<KDL::ChainDynParam> dyn;
  std::unique_ptr<KDL::ChainExternalWrenchEstimator> estimator;
  KDL::JntArray a, b, c;

  void load(KDL::JntArray& dst, const double* v) const {
    for (int i = 0; i < n; ++i) dst(static_cast<unsigned>(i)) = v[i];
  }
  KDL::Frame frame(const double* q, int link) {
    load(a, q);
    KDL::Frame f;
    if (fk->JntToCart(a, f, link + 1) < 0) throw std::runtime_error("KDL FK failed");
    return f;
  }
};

KdlContact::KdlContact(const model::LinkDescription* links, int n, const model::Vector3d& gravity)
    : impl_(std::make_unique<Impl>()) {
  impl_->chain = make_chain(links, n);
  impl_->gravity = KDL::Vector(gravity.x, gravity.y, gravity.z);
  impl_->n = n;
  impl_->jac = std::make_unique<KDL::ChainJntToJacSolver>(impl_->chain);
  impl_->fk = std::make_unique<KDL::ChainFkSolverPos_recursive>(impl_->chain);
  impl_->dyn = std::make_unique<KDL::ChainDynParam>(impl_->chain, impl_->gravity);
  impl_->a.resize(static_cast<unsigned>(n));
  impl_->b.resize(static_cast<unsigned>(n));
  impl_->c.resize(static_cast<unsigned>(n));
}

KdlContact::~KdlContact() = default;

int KdlContact::dof() const { return impl_->n; }

void KdlContact::mass(const double* q, double* m_col_major) const {
  impl_->load(impl_->a, q);
  KDL::JntSpaceInertiaMatrix m(static_cast<unsigned>(impl_->n));
  if (impl_->dyn->JntToMass(impl_->a, m) < 0) throw std::runtime_error("KDL JntToMass failed");
  for (int c = 0; c < impl_->n; ++c)
    for (int r = 0; r < impl_->n; ++r) m_col_major[c * impl_->n + r] = m(static_cast<unsigned>(r), static_cast<unsigned>(c));
}

void KdlContact::jacobian(const double* q, int link, const double* point, double* j_col_major) const {
  KDL::Jacobian j(static_cast<unsigned>(impl_->n));
  KDL::SetToZero(j);
  impl_->load(impl_->a, q);
  if (impl_->jac->JntToJac(impl_->a, j, link + 1) < 0) throw std::runtime_error("KDL Jacobian failed");
  const KDL::Frame f = impl_->frame(q, link);
  j.changeRefPoint(f.M * KDL::Vector(point[0], point[1], point[2]));
  for (int c = 0; c < impl_->n; ++c)
    for (int r = 0; r < 6; ++r) j_col_major[c * 6 + r] = j(static_cast<unsigned>(r), static_cast<unsigned>(c));
}

void KdlContact::position(const double* q, int link, const double* point, double* xyz) const {
  const KDL::Vector p = impl_->frame(q, link) * KDL::Vector(point[0], point[1], point[2]);
  for (int k = 0; k < 3; ++k) xyz[k] = p(k);
}

bool KdlContact::start_estimator(double sample_frequency_hz, double gain, const double* q0, const double* qd0) {
  impl_->estimator = std::make_unique<KDL::ChainExternalWrenchEstimator>(impl_->chain, impl_->gravity,
                                                                         sample_frequency_hz, gain, 0.0);
  impl_->load(impl_->a, q0);
  impl_->load(impl_->b, qd0);
  return impl_->estimator->setInitialMomentum(impl_->a, impl_->b) == 0;
}

int KdlContact::estimator_step(const double* q, const double* qd, const double* tau, double* tau_ext) {
  if (!impl_->estimator) throw std::logic_error("KdlContact::estimator_step before start_estimator");
  impl_->load(impl_->a, q);
  impl_->load(impl_->b, qd);
  impl_->load(impl_->c, tau);
  KDL::Wrench w;
  const int rc = impl_->estimator->JntToExtWrench(impl_->a, impl_->b, impl_->c, w);
  KDL::JntArray t(static_cast<unsigned>(impl_->n));
  impl_->estimator->getEstimatedJntTorque(t);
  for (int i = 0; i < impl_->n; ++i) tau_ext[i] = t(static_cast<unsigned>(i));
  return rc;
}

}  // namespace nldo::sim
