#include "kdl_reference.hpp"

#include <cmath>
#include <kdl/chaindynparam.hpp>
#include <kdl/chainfksolverpos_recursive.hpp>
#include <kdl/chainidsolver_recursive_newton_euler.hpp>
#include <kdl/frames.hpp>
#include <kdl/jntarray.hpp>
#include <kdl/jntspaceinertiamatrix.hpp>
#include <stdexcept>

#include "kdl_chain.hpp"

namespace nldo::test {

KDL::Chain make_kdl_chain(const model::LinkDescription* links, int n) {
  KDL::Chain chain;
  for (int i = 0; i < n; ++i) {
    const model::LinkDescription& l = links[i];
    const double ca = std::cos(l.alpha), sa = std::sin(l.alpha);
    const KDL::Vector origin(l.a, 0.0, 0.0);
    const KDL::Vector axis(0.0, -sa * l.axis_sign, ca * l.axis_sign);  // s Rot_x(alpha) z
    const KDL::Joint joint(origin, axis,
                           l.type == JointType::kRevolute ? KDL::Joint::RotAxis
                                                          : KDL::Joint::TransAxis);
    const KDL::Frame tip = KDL::Frame::DH_Craig1989(l.a, l.alpha, l.d, l.theta);
    const KDL::RigidBodyInertia inertia(
        l.mass, KDL::Vector(l.com.x, l.com.y, l.com.z),
        KDL::RotationalInertia(l.inertia.xx, l.inertia.yy, l.inertia.zz, l.inertia.xy,
                               l.inertia.xz, l.inertia.yz));
    chain.addSegment(KDL::Segment(joint, tip, inertia));
  }
  return chain;
}

struct KdlReference::Impl {
  KDL::Chain chain;
  KDL::Vector gravity;
  mutable KDL::ChainDynParam dyn;
  mutable KDL::ChainIdSolver_RNE rne;
  mutable KDL::ChainFkSolverPos_recursive fk;
  mutable KDL::JntArray q, qd, qdd, out;
  mutable KDL::JntSpaceInertiaMatrix m;
  mutable KDL::Wrenches wrenches;

  Impl(const model::LinkDescription* links, int n, const model::Vector3d& g)
      : chain(make_kdl_chain(links, n)),
        gravity(g.x, g.y, g.z),
        dyn(chain, gravity),
        rne(chain, gravity),
        fk(chain),
        q(chain.getNrOfJoints()),
        qd(chain.getNrOfJoints()),
        qdd(chain.getNrOfJoints()),
        out(chain.getNrOfJoints()),
        m(chain.getNrOfJoints()),
        wrenches(chain.getNrOfSegments(), KDL::Wrench::Zero()) {}

  void load(KDL::JntArray& dst, const double* src) const {
    for (unsigned i = 0; i < dst.rows(); ++i) dst(i) = src[i];
  }
  void store(double* dst) const {
    for (unsigned i = 0; i < out.rows(); ++i) dst[i] = out(i);
  }
};

static void check(int rc, const char* what) {
  if (rc < 0) throw std::runtime_error(what);
}

KdlReference::KdlReference(const model::LinkDescription* links, int n,
                           const model::Vector3d& gravity)
    : impl_(std::make_unique<Impl>(links, n, gravity)) {}

KdlReference::~KdlReference() = default;

int KdlReference::dof() const { return static_cast<int>(impl_->chain.getNrOfJoints()); }

void KdlReference::mass(const double* q, double* m_col_major) const {
  impl_->load(impl_->q, q);
  check(impl_->dyn.JntToMass(impl_->q, impl_->m), "JntToMass");
  const int n = dof();
  for (int c = 0; c < n; ++c)
    for (int r = 0; r < n; ++r) m_col_major[c * n + r] = impl_->m(r, c);
}

void KdlReference::coriolis(const double* q, const double* qd, double* c_qd) const {
  impl_->load(impl_->q, q);
  impl_->load(impl_->qd, qd);
  check(impl_->dyn.JntToCoriolis(impl_->q, impl_->qd, impl_->out), "JntToCoriolis");
  impl_->store(c_qd);
}

void KdlReference::gravity(const double* q, double* g) const {
  impl_->load(impl_->q, q);
  check(impl_->dyn.JntToGravity(impl_->q, impl_->out), "JntToGravity");
  impl_->store(g);
}

void KdlReference::inverse_dynamics(const double* q, const double* qd, const double* qdd,
                                    double* tau) const {
  impl_->load(impl_->q, q);
  impl_->load(impl_->qd, qd);
  impl_->load(impl_->qdd, qdd);
  check(impl_->rne.CartToJnt(impl_->q, impl_->qd, impl_->qdd, impl_->wrenches, impl_->out),
        "CartToJnt");
  impl_->store(tau);
}

void KdlReference::tip_position(const double* q, double* xyz) const {
  impl_->load(impl_->q, q);
  KDL::Frame f;
  check(impl_->fk.JntToCart(impl_->q, f), "JntToCart");
  for (int i = 0; i < 3; ++i) xyz[i] = f.p(i);
}

}  // namespace nldo::test
