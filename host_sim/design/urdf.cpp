// URDF import: the chain of moving joints from link `base` to link `tip`, converted to the
// modified DH of serial_chain.hpp.
//
// Why convert instead of adding "fixed transform + axis" joints to the model: serial_chain.hpp
// is the 1 kHz path on the target, where MDH costs two planar rotations per joint and a general
// fixed transform a full 3x3 product; and every serial chain has an exact MDH description,
// because joint torques do not depend on where the link frames are put: frame k is placed on
// joint k's axis with x_k along the common normal to axis k+1 (the frames are rigid in their
// links), inertias and centres of mass are re-expressed in those frames, and the only base
// quantity, gravity, is rotated into DH frame 0 (= frame 1 at q = 0). The conversion is checked
// by rebuilding the frames from the DH parameters (1e-9) and, in tests, by M(q), N(q, qd)
// against a hand-written MDH description (1e-12).
//
// Fixed joints: links joined by fixed joints form one rigid body (masses, COMs and inertias
// combined); a fixed-only subtree hanging off the chain is merged into its link; a moving joint
// off the base-tip path is a tree, not a chain: error. Everything beyond `tip` and on the base
// side of the first moving joint is not part of the model (it does not move with the joints,
// or is not asked for). Continuous joints are revolute without position limits: NaN here, the
// robot file must then give limits (parse_robot reports it).
#include <cmath>
#include <limits>
#include <sstream>

#include "design.hpp"
#include "failure.hpp"

#ifdef NLDO_DESIGN_HAVE_URDF
#include <urdf_parser/urdf_parser.h>
#endif

namespace nldo_design {

#ifndef NLDO_DESIGN_HAVE_URDF
Result<Robot> robot_from_urdf(const std::string&, const std::string& origin, const std::string&,
                              const std::string&, const Eigen::Vector3d&) {
  return ToolError{origin + ": this nldo_design was built without urdfdom (liburdfdom-dev): no URDF import"};
}
#else

namespace {

using Eigen::Matrix3d;
using Eigen::Vector3d;
constexpr double kEps = 1e-9;

struct Pose {
  Matrix3d r = Matrix3d::Identity();
  Vector3d p = Vector3d::Zero();
  Pose operator*(const Pose& o) const { return Pose{r * o.r, r * o.p + p}; }
};

Pose to_pose(const urdf::Pose& u) {
  Pose out;
  out.r = Eigen::Quaterniond(u.rotation.w, u.rotation.x, u.rotation.y, u.rotation.z).normalized().toRotationMatrix();
  out.p = Vector3d(u.position.x, u.position.y, u.position.z);
  return out;
}

// One rigid body in base-link coordinates: mass, COM, inertia about the COM.
struct Body {
  double m = 0;
  Vector3d c = Vector3d::Zero();
  Matrix3d i = Matrix3d::Zero();
  void add(double m2, const Vector3d& c2, const Matrix3d& i2) {
    if (!(m2 > 0)) return;
    const double mt = m + m2;
    const Vector3d ct = (m * c + m2 * c2) / mt;
    auto shift = [&ct](double mass, const Vector3d& at) {
      const Vector3d d = at - ct;
      return Matrix3d(mass * (d.squaredNorm() * Matrix3d::Identity() - d * d.transpose()));
    };
    i = i + shift(m, c) + i2 + shift(m2, c2);
    m = mt;
    c = ct;
  }
};

const char* type_name(int t) {
  switch (t) {
    case urdf::Joint::REVOLUTE: return "revolute";
    case urdf::Joint::CONTINUOUS: return "continuous";
    case urdf::Joint::PRISMATIC: return "prismatic";
    case urdf::Joint::FLOATING: return "floating";
    case urdf::Joint::PLANAR: return "planar";
    case urdf::Joint::FIXED: return "fixed";
    default: return "unknown";
  }
}

struct Importer {
  std::string origin;
  urdf::ModelInterfaceSharedPtr model;
  // urdfdom links hold their children by shared_ptr: a cycle in a (malformed) file would keep
  // the whole graph alive. The links' own pointers are dropped here, so it is always freed.
  ~Importer() {
    if (!model) return;
    for (auto& entry : model->links_) {
      if (!entry.second) continue;
      entry.second->child_links.clear();
      entry.second->child_joints.clear();
      entry.second->parent_joint.reset();
    }
  }
  [[noreturn]] void fail(const std::string& what) const { detail::fail(origin + ": URDF: " + what); }

  // Adds `link` (pose `at`) and every link below it through fixed joints; a moving joint below
  // it is a branch of a tree.
  void merge_fixed_subtree(const urdf::Link& link, const Pose& at, const std::string& chain_link, Body& body) const {
    if (link.inertial) {
      const urdf::Inertial& in = *link.inertial;
      const Pose f = at * to_pose(in.origin);
      Matrix3d ic;
      ic << in.ixx, in.ixy, in.ixz, in.ixy, in.iyy, in.iyz, in.ixz, in.iyz, in.izz;
      if (!(in.mass >= 0)) fail("link '" + link.name + "': negative mass");
      body.add(in.mass, f.p, f.r * ic * f.r.transpose());
    }
    for (const urdf::JointSharedPtr& j : link.child_joints) {
      if (j->type != urdf::Joint::FIXED)
        fail("not a serial chain: joint '" + j->name + "' (" + type_name(j->type) + ") branches off link '" +
             chain_link + "' away from the base-tip path");
      const urdf::LinkConstSharedPtr child = model->getLink(j->child_link_name);
      if (!child) fail("joint '" + j->name + "': child link '" + j->child_link_name + "' not found");
      merge_fixed_subtree(*child, at * to_pose(j->parent_to_joint_origin_transform), chain_link, body);
    }
  }
};

Vector3d any_perpendicular(const Vector3d& z, const Vector3d& hint) {
  Vector3d v = hint - hint.dot(z) * z;
  if (v.norm() < 1e-6) {
    const Vector3d e = std::abs(z.x()) < 0.9 ? Vector3d::UnitX() : Vector3d::UnitY();
    v = e - e.dot(z) * z;
  }
  return v.normalized();
}

Robot import_chain(const std::string& xml, const std::string& origin, const std::string& base,
                   const std::string& tip, const Eigen::Vector3d& gravity_base) {
  Importer im{origin, urdf::parseURDF(xml)};
  if (!im.model) im.fail("not a valid URDF (urdfdom's messages above say why)");
  const urdf::LinkConstSharedPtr base_link = im.model->getLink(base);
  const urdf::LinkConstSharedPtr tip_link = im.model->getLink(tip);
  if (!base_link) im.fail("base link '" + base + "' not found");
  if (!tip_link) im.fail("tip link '" + tip + "' not found");

  // The path tip -> base through parent joints, then reversed.
  std::vector<urdf::JointSharedPtr> path;
  for (urdf::LinkConstSharedPtr l = tip_link; l->name != base;) {
    const urdf::JointSharedPtr j = l->parent_joint;
    if (!j) im.fail("tip link '" + tip + "' is not below base link '" + base + "'");
    path.insert(path.begin(), j);
    // More joints than links: the parents loop (a cycle off the root) and never reach base.
    if (path.size() > im.model->links_.size())
      im.fail("the links above tip link '" + tip + "' form a cycle (joint '" + j->name + "')");
    l = im.model->getLink(j->parent_link_name);
    if (!l) im.fail("joint '" + j->name + "': parent link '" + j->parent_link_name + "' not found");
  }

  // Poses at q = 0 (base-link coordinates), one rigid body per moving joint.
  struct Moving {
    const urdf::Joint* joint;
    Pose frame;  // joint frame = child link frame at q = 0
    Vector3d axis;
    Body body;
  };
  std::vector<Moving> mv;
  Pose at;
  for (size_t k = 0; k < path.size(); ++k) {
    const urdf::Joint& j = *path[k];
    at = at * to_pose(j.parent_to_joint_origin_transform);
    const urdf::LinkConstSharedPtr child = im.model->getLink(j.child_link_name);
    const bool on_base_side = mv.empty() && j.type == urdf::Joint::FIXED;
    if (j.type != urdf::Joint::FIXED) {
      if (j.type == urdf::Joint::FLOATING || j.type == urdf::Joint::PLANAR || j.type == urdf::Joint::UNKNOWN)
        im.fail("joint '" + j.name + "' is " + type_name(j.type) +
                ": only revolute, continuous, prismatic and fixed joints form a serial chain");
      if (j.mimic) im.fail("joint '" + j.name + "' mimics '" + j.mimic->joint_name + "': coupled joints are not supported");
      const Vector3d a(j.axis.x, j.axis.y, j.axis.z);
      if (a.norm() < kEps) im.fail("joint '" + j.name + "': zero axis");
      mv.push_back(Moving{&j, at, at.r * a.normalized(), Body{}});
    }
    if (on_base_side) continue;
    // The child link (and fixed-only subtrees off the path) belong to the last moving body;
    // the path's next link is merged by the loop itself, the tip's children are beyond the chain.
    Body& body = mv.back().body;
    if (child->inertial) {
      const urdf::Inertial& in = *child->inertial;
      const Pose f = at * to_pose(in.origin);
      Matrix3d ic;
      ic << in.ixx, in.ixy, in.ixz, in.ixy, in.iyy, in.iyz, in.ixz, in.iyz, in.izz;
      body.add(in.mass, f.p, f.r * ic * f.r.transpose());
    }
    if (child->name == tip) continue;
    const std::string next = k + 1 < path.size() ? path[k + 1]->name : std::string();
    for (const urdf::JointSharedPtr& cj : child->child_joints) {
      if (cj->name == next) continue;
      if (cj->type != urdf::Joint::FIXED)
        im.fail("not a serial chain: joint '" + cj->name + "' (" + type_name(cj->type) + ") branches off link '" +
                child->name + "' away from the base-tip path");
      const urdf::LinkConstSharedPtr sub = im.model->getLink(cj->child_link_name);
      if (!sub) im.fail("joint '" + cj->name + "': child link '" + cj->child_link_name + "' not found");
      im.merge_fixed_subtree(*sub, at * to_pose(cj->parent_to_joint_origin_transform), child->name, body);
    }
  }
  const int n = static_cast<int>(mv.size());
  if (n == 0) im.fail("no moving joint between '" + base + "' and '" + tip + "'");
  if (n > 7) im.fail(std::to_string(n) + " moving joints between '" + base + "' and '" + tip + "': at most 7 supported");
  for (const Moving& m : mv)
    if (!(m.body.m > 0))
      im.fail("link '" + m.joint->child_link_name + "' (moved by joint '" + m.joint->name +
              "') has no <inertial> with a positive mass (nor any link fixed to it)");

  // DH frames (base-link coordinates): z_k = axis k; origin o_k and x_k from the common normal
  // between axes k and k+1; foot[k] is where the normal from axis k-1 meets axis k.
  std::vector<Vector3d> z(n), x(n), o(n), foot(n);
  for (int k = 0; k < n; ++k) z[k] = mv[k].axis;
  foot[0] = mv[0].frame.p;
  for (int k = 0; k < n; ++k) {
    const Vector3d& pk = mv[k].frame.p;
    if (k == n - 1) {
      o[k] = k == 0 ? pk : foot[k];
      x[k] = any_perpendicular(z[k], k == 0 ? Vector3d(mv[k].frame.r.col(0)) : x[k - 1]);
      break;
    }
    const Vector3d& pn = mv[k + 1].frame.p;
    const Vector3d c = z[k].cross(z[k + 1]);
    if (c.norm() > kEps) {  // skew or intersecting: the unique common normal
      const Vector3d w0 = pk - pn;
      const double b = z[k].dot(z[k + 1]), d1 = z[k].dot(w0), e = z[k + 1].dot(w0);
      const double den = 1.0 - b * b;
      const double s = (b * e - d1) / den, t = (e - b * d1) / den;
      o[k] = pk + s * z[k];
      foot[k + 1] = pn + t * z[k + 1];
      const Vector3d v = foot[k + 1] - o[k];
      x[k] = v.norm() > kEps ? Vector3d(v.normalized()) : Vector3d(c.normalized());
    } else {  // parallel: the normal through the previous foot (d_k = 0)
      o[k] = k == 0 ? pk : foot[k];
      const Vector3d r = pn - o[k];
      const Vector3d v = r - r.dot(z[k]) * z[k];
      if (v.norm() > kEps) {
        x[k] = v.normalized();
        foot[k + 1] = o[k] + v;
      } else {  // coincident axes
        x[k] = any_perpendicular(z[k], k == 0 ? Vector3d(mv[k].frame.r.col(0)) : x[k - 1]);
        foot[k + 1] = o[k] + r.dot(z[k]) * z[k];
      }
    }
  }
  std::vector<Matrix3d> R(n);
  for (int k = 0; k < n; ++k) {
    R[k].col(0) = x[k];
    R[k].col(1) = z[k].cross(x[k]);
    R[k].col(2) = z[k];
  }

  Robot r;
  r.kind = RobotKind::kChain;
  r.n = n;
  r.q_min.resize(n);
  r.q_max.resize(n);
  r.qd_max.resize(n);
  r.tau_max.resize(n);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const Vector3d g0 = R[0].transpose() * gravity_base;
  for (int i = 0; i < 3; ++i) r.gravity[i] = g0(i);
  for (int k = 0; k < n; ++k) {
    const urdf::Joint& j = *mv[k].joint;
    ChainLinkJson l;
    l.prismatic = j.type == urdf::Joint::PRISMATIC;
    r.joint_types.push_back(l.prismatic ? "prismatic" : "revolute");
    r.joint_names.push_back(j.name);
    if (k > 0) {
      l.alpha = std::atan2(z[k - 1].cross(z[k]).dot(x[k - 1]), z[k - 1].dot(z[k]));
      l.a = (foot[k] - o[k - 1]).dot(x[k - 1]);
      l.theta = std::atan2(x[k - 1].cross(x[k]).dot(z[k]), x[k - 1].dot(x[k]));
      l.d = (o[k] - foot[k]).dot(z[k]);
    }
    l.axis_sign = 1.0;
    const Body& b = mv[k].body;
    l.mass = b.m;
    const Vector3d com = R[k].transpose() * (b.c - o[k]);
    const Matrix3d in = R[k].transpose() * b.i * R[k];
    for (int i = 0; i < 3; ++i) l.com[i] = com(i);
    const double entries[6] = {in(0, 0), in(1, 1), in(2, 2), in(0, 1), in(0, 2), in(1, 2)};
    for (int i = 0; i < 6; ++i) l.inertia[i] = entries[i];
    r.links.push_back(l);
    const bool has_position = j.type != urdf::Joint::CONTINUOUS && j.limits;
    r.q_min(k) = has_position ? j.limits->lower : nan;
    r.q_max(k) = has_position ? j.limits->upper : nan;
    r.qd_max(k) = j.limits && j.limits->velocity > 0 ? j.limits->velocity : nan;
    r.tau_max(k) = j.limits && j.limits->effort > 0 ? j.limits->effort : nan;
  }

  // Rebuild the frames from the DH parameters: ^{k-1}T_k = Rot_x(alpha) Trans_x(a) Rot_z(theta) Trans_z(d).
  Matrix3d rk = R[0];
  Vector3d ok = o[0];
  for (int k = 1; k < n; ++k) {
    const ChainLinkJson& l = r.links[static_cast<size_t>(k)];
    const Matrix3d rxa = Eigen::AngleAxisd(l.alpha, Vector3d::UnitX()).toRotationMatrix();
    const Matrix3d rzt = Eigen::AngleAxisd(l.theta, Vector3d::UnitZ()).toRotationMatrix();
    ok = ok + rk * Vector3d(l.a, 0, 0);
    rk = rk * rxa;
    ok = ok + rk * Vector3d(0, 0, l.d);
    rk = rk * rzt;
    if ((rk - R[k]).norm() > kEps || (ok - o[k]).norm() > kEps)
      im.fail("internal error: the DH frames do not reproduce joint '" + mv[k].joint->name + "'");
  }
  return r;
}

}  // namespace

// The importer's checks throw detail::Failure from deep inside the walk; guarded() returns it.
Result<Robot> robot_from_urdf(const std::string& xml, const std::string& origin, const std::string& base,
                              const std::string& tip, const Eigen::Vector3d& gravity_base) {
  return detail::guarded(origin, [&] { return import_chain(xml, origin, base, tip, gravity_base); });
}

#endif  // NLDO_DESIGN_HAVE_URDF

}  // namespace nldo_design
