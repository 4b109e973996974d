// Robot descriptions (JSON) and their dynamic-size models.
//
// Equation numbers are those of Mohammadi et al. (2013); the reference is in docs/observer.md.
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "chain_description.hpp"
#include "design.hpp"
#include "failure.hpp"
#include "nldo/core/constants.hpp"
#include "nldo/model/phantom.hpp"
#include "nldo/model/scara.hpp"
#include "nldo/model/serial_chain.hpp"

namespace nldo_design {
namespace {

using json = nlohmann::json;
using detail::fail;
using nldo::kPi;

// --- models ----------------------------------------------------------------------------------

class ScaraModel final : public DynModel {
 public:
  explicit ScaraModel(const nldo::model::ScaraLumped& p) : m_(p), p2_(p.p2) {}
  int dof() const override { return 4; }
  void mass(const VectorXd& q, MatrixXd& m) const override {
    nldo::model::Scara<double>::Data d;
    nldo::model::Scara<double>::Matrix mm;
    m_.update_configuration(d, q);
    m_.mass_matrix(d, mm);
    m = mm;
  }
  void dmass(const VectorXd& q, int k, MatrixXd& dm) const override {
    dm = MatrixXd::Zero(4, 4);
    if (k != 1) return;  // M depends on q2 only (59)
    const double s = -p2_ * std::sin(q(1));
    dm(0, 0) = s;
    dm(0, 1) = dm(1, 0) = 0.5 * s;
  }
  void nonlinear(const VectorXd& q, const VectorXd& qd, VectorXd& n) const override {
    nldo::model::Scara<double>::Data d;
    nldo::model::Scara<double>::Vector nn;
    m_.update_configuration(d, q);
    m_.nonlinear_effects(d, qd, nn);
    n = nn;
  }

 private:
  nldo::model::Scara<double> m_;
  double p2_;
};

class PhantomModel final : public DynModel {
 public:
  explicit PhantomModel(const nldo::model::PhantomParams& p) : m_(p) {}
  int dof() const override { return 2; }
  void mass(const VectorXd& q, MatrixXd& m) const override {
    nldo::model::Phantom<double>::Data d;
    nldo::model::Phantom<double>::Matrix mm;
    m_.update_configuration(d, q);
    m_.mass_matrix(d, mm);
    m = mm;
  }
  void dmass(const VectorXd& q, int k, MatrixXd& dm) const override {
    dm = MatrixXd::Zero(2, 2);
    if (k != 1) return;  // M depends on q3 only
    nldo::model::Phantom<double>::Data d;
    m_.update_configuration(d, q);
    dm(0, 0) = m_.mass11_derivative(d);
  }
  void nonlinear(const VectorXd& q, const VectorXd& qd, VectorXd& n) const override {
    nldo::model::Phantom<double>::Data d;
    nldo::model::Phantom<double>::Vector nn;
    m_.update_configuration(d, q);
    m_.nonlinear_effects(d, qd, nn);
    n = nn;
  }

 private:
  nldo::model::Phantom<double> m_;
};

template <int N>
class ChainModel final : public DynModel {
  using Chain = nldo::model::SerialChain<N, double>;

 public:
  explicit ChainModel(const nldo::model::ChainDescription<N>& d) : c_(d) {}
  int dof() const override { return N; }
  void mass(const VectorXd& q, MatrixXd& m) const override {
    typename Chain::Matrix mm;
    c_.update_configuration(d_, q);
    c_.mass_matrix(d_, mm);
    m = mm;
  }
  // dM/dq_k = C(q, e_k) + C(q, e_k)^T: the Christoffel C has Mdot - 2C skew-symmetric, so
  // Mdot = C + C^T, and Mdot at qd = e_k is dM/dq_k (analytical, no finite differences).
  void dmass(const VectorXd& q, int k, MatrixXd& dm) const override {
    typename Chain::Matrix c;
    typename Chain::Vector e = Chain::Vector::Zero();
    e(k) = 1.0;
    c_.update_configuration(d_, q);
    c_.coriolis_matrix(d_, e, c);
    dm = c + c.transpose();
  }
  void nonlinear(const VectorXd& q, const VectorXd& qd, VectorXd& n) const override {
    typename Chain::Vector nn;
    c_.update_configuration(d_, q);
    c_.nonlinear_effects(d_, typename Chain::Vector(qd), nn);
    n = nn;
  }

 private:
  Chain c_;
  mutable typename Chain::Data d_{};
};

template <int N>
std::unique_ptr<DynModel> make_chain(const Robot& r) {
  return std::make_unique<ChainModel<N>>(chain_description<N>(r));
}

template <int N>
void validate_chain(const Robot& r, const std::string& origin) {
  int bad = -1;
  const nldo::model::ChainError e = nldo::model::validate(chain_description<N>(r), &bad);
  if (e == nldo::model::ChainError::kNone) return;
  std::string field = bad < 0 ? std::string("gravity") : "links[" + std::to_string(bad) + "]";
  switch (e) {
    case nldo::model::ChainError::kNonPositiveMass: field += ".mass"; break;
    case nldo::model::ChainError::kInertiaNotPositiveDefinite:
    case nldo::model::ChainError::kInertiaTriangleInequality: field += ".inertia"; break;
    case nldo::model::ChainError::kInvertedPositionLimits: field += ".position_min/position_max"; break;
    case nldo::model::ChainError::kNonPositiveVelocityLimit: field += ".velocity_max"; break;
    case nldo::model::ChainError::kInvalidAxisSign: field += ".axis_sign"; break;
    case nldo::model::ChainError::kNegativeArmature: field += ".armature"; break;
    default: break;
  }
  fail(origin + ": field '" + field + "': " + nldo::model::to_string(e) + " (validate)");
}

// --- JSON helpers: every error names the field ---------------------------------------------

struct Reader {
  std::string origin;
  [[noreturn]] void fail(const std::string& field, const std::string& what) const {
    detail::fail(origin + ": field '" + field + "': " + what);
  }
  const json& at(const json& j, const std::string& key, const std::string& path) const {
    if (!j.is_object()) fail(path, "expected an object");
    auto it = j.find(key);
    if (it == j.end()) fail(path.empty() ? key : path + "." + key, "missing");
    return *it;
  }
  double number(const json& j, const std::string& path) const {
    if (!j.is_number()) fail(path, "expected a number");
    const double v = j.get<double>();
    if (!std::isfinite(v)) fail(path, "not finite");
    return v;
  }
  double num(const json& j, const std::string& key, const std::string& path) const {
    return number(at(j, key, path), path.empty() ? key : path + "." + key);
  }
  VectorXd vec(const json& j, const std::string& path, int n) const {
    if (!j.is_array()) fail(path, "expected an array of " + std::to_string(n) + " numbers");
    if (static_cast<int>(j.size()) != n)
      fail(path, "expected " + std::to_string(n) + " entries, got " + std::to_string(j.size()));
    VectorXd v(n);
    for (int i = 0; i < n; ++i) v(i) = number(j[static_cast<size_t>(i)], path + "[" + std::to_string(i) + "]");
    return v;
  }
  std::string str(const json& j, const std::string& key, const std::string& path) const {
    const json& v = at(j, key, path);
    if (!v.is_string()) fail(path.empty() ? key : path + "." + key, "expected a string");
    return v.get<std::string>();
  }
  void positive(double v, const std::string& path) const {
    if (!(v > 0.0)) fail(path, "must be > 0 (got " + std::to_string(v) + ")");
  }
};

json parse_text(const std::string& text, const std::string& origin) {
  try {
    return json::parse(text);
  } catch (const json::parse_error& e) {
    fail(origin + ": not valid JSON: " + e.what());
  }
}

std::string read_file(const std::string& path) {
  std::ifstream f(path);
  if (!f) fail(path + ": cannot open");
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

std::string directory_of(const std::string& path) {
  const size_t slash = path.rfind('/');
  return slash == std::string::npos ? std::string() : path.substr(0, slash + 1);
}

// {"model": "urdf", "urdf": FILE, "base": LINK, "tip": LINK, ["gravity"], ["armature"]}.
Robot urdf_robot(const Reader& rd, const json& j, const std::string& origin) {
  std::string file = rd.str(j, "urdf", "");
  if (!file.empty() && file[0] != '/') file = directory_of(origin) + file;
  Eigen::Vector3d g(0.0, 0.0, -9.81);
  if (j.contains("gravity")) g = rd.vec(j.at("gravity"), "gravity", 3);
  if (g.norm() > 100.0) rd.fail("gravity", "|g| > 100 m/s^2: wrong units?");
  Result<Robot> imported = robot_from_urdf(read_file(file), file, rd.str(j, "base", ""), rd.str(j, "tip", ""), g);
  if (!imported) fail(imported.error().message);
  Robot r = std::move(imported).value();
  if (j.contains("armature")) {
    const VectorXd a = rd.vec(j.at("armature"), "armature", r.n);
    for (int i = 0; i < r.n; ++i) {
      if (a(i) < 0.0) rd.fail("armature[" + std::to_string(i) + "]", "must be >= 0 (reflected rotor inertia G^2 Jm)");
      r.links[static_cast<size_t>(i)].armature = a(i);
    }
  }
  return r;
}

double angle_scale(const Reader& rd, const json& j) {
  if (!j.contains("angle_unit")) return 1.0;
  const std::string u = rd.str(j, "angle_unit", "");
  if (u == "rad") return 1.0;
  if (u == "deg") return kPi / 180.0;
  rd.fail("angle_unit", "must be \"rad\" or \"deg\" (got \"" + u + "\")");
}

// Optional drive inertia of a link: either "armature" (G^2 Jm, already reflected to the joint)
// or "motor_inertia" (Jm, kg m^2) with "gear_ratio" (G, joint/motor speed ratio; its sign is
// the drive direction and does not matter here). Absent: 0.
double parse_armature(const Reader& rd, const json& l, const std::string& p) {
  const bool direct = l.contains("armature");
  const bool motor = l.contains("motor_inertia") || l.contains("gear_ratio");
  if (direct && motor) rd.fail(p + ".armature", "give either armature or motor_inertia + gear_ratio, not both");
  double a = 0.0;
  if (direct) {
    a = rd.num(l, "armature", p);
  } else if (motor) {
    const double jm = rd.num(l, "motor_inertia", p);
    const double g = rd.num(l, "gear_ratio", p);
    if (jm < 0.0) rd.fail(p + ".motor_inertia", "must be >= 0");
    if (jm > 1.0) rd.fail(p + ".motor_inertia", "> 1 kg m^2 for a rotor: wrong units (kg m^2)?");
    if (std::abs(g) > 1e4) rd.fail(p + ".gear_ratio", "|G| > 1e4: not a gear ratio?");
    a = g * g * jm;
  }
  const std::string field = p + (direct || !motor ? ".armature" : ".motor_inertia");
  if (a < 0.0) rd.fail(field, "must be >= 0 (reflected rotor inertia)");
  if (a > 1e4) rd.fail(field, "> 1e4 kg m^2: wrong units?");
  return a;
}

}  // namespace

const char* kind_name(RobotKind k) {
  switch (k) {
    case RobotKind::kScara: return "scara";
    case RobotKind::kPhantom: return "phantom";
    case RobotKind::kChain: return "chain";
  }
  return "?";
}

namespace {

Robot read_robot(const std::string& text, const std::string& origin) {
  const Reader rd{origin};
  const json j = parse_text(text, origin);
  Robot r;
  r.name = rd.str(j, "name", "");
  if (r.name.empty()) rd.fail("name", "empty");
  const std::string model = rd.str(j, "model", "");
  const double deg = angle_scale(rd, j);
  if (model == "scara") {
    r.kind = RobotKind::kScara;
    r.n = 4;
    r.joint_types = {"revolute", "revolute", "prismatic", "revolute"};
    const json& p = rd.at(j, "parameters", "");
    for (const char* k : {"m1", "m2", "m3", "m4", "I1", "I2", "I3", "I4", "a1", "a2", "x1", "x2", "g"}) {
      const double v = rd.num(p, k, "parameters");
      if (std::string(k) != "g") rd.positive(v, std::string("parameters.") + k);
      r.scara.push_back(v);
    }
  } else if (model == "phantom") {
    r.kind = RobotKind::kPhantom;
    r.n = 2;
    r.joint_types = {"revolute", "revolute"};
    const VectorXd a = rd.vec(rd.at(j, "alpha", ""), "alpha", 8);
    const VectorXd h = rd.vec(rd.at(j, "alpha_halfwidth", ""), "alpha_halfwidth", 8);
    for (int i = 0; i < 8; ++i) {
      if (h(i) < 0.0) rd.fail("alpha_halfwidth[" + std::to_string(i) + "]", "must be >= 0");
      r.alpha.push_back(a(i));
      r.alpha_halfwidth.push_back(h(i));
    }
    if (!(a(5) > 0.0)) rd.fail("alpha[5]", "alpha6 = M22 must be > 0");
    r.l1 = rd.num(j, "l1", "");
    r.l2 = rd.num(j, "l2", "");
    rd.positive(r.l1, "l1");
    rd.positive(r.l2, "l2");
  } else if (model == "chain") {
    r.kind = RobotKind::kChain;
    const json& links = rd.at(j, "links", "");
    if (!links.is_array() || links.empty() || links.size() > 7)
      rd.fail("links", "expected an array of 1..7 links");
    r.n = static_cast<int>(links.size());
    const VectorXd g = rd.vec(rd.at(j, "gravity", ""), "gravity", 3);
    if (g.norm() > 100.0) rd.fail("gravity", "|g| > 100 m/s^2: wrong units?");
    for (int i = 0; i < 3; ++i) r.gravity[i] = g(i);
    for (size_t i = 0; i < links.size(); ++i) {
      const std::string p = "links[" + std::to_string(i) + "]";
      const json& l = links[i];
      ChainLinkJson o;
      const std::string type = rd.str(l, "type", p);
      if (type != "revolute" && type != "prismatic")
        rd.fail(p + ".type", "must be \"revolute\" or \"prismatic\" (got \"" + type + "\")");
      o.prismatic = type == "prismatic";
      r.joint_types.push_back(type);
      o.alpha = deg * rd.num(l, "alpha", p);
      o.a = rd.num(l, "a", p);
      o.theta = deg * rd.num(l, "theta", p);
      o.d = rd.num(l, "d", p);
      o.axis_sign = rd.num(l, "axis_sign", p);
      if (o.axis_sign != 1.0 && o.axis_sign != -1.0) rd.fail(p + ".axis_sign", "must be +1 or -1");
      o.mass = rd.num(l, "mass", p);
      rd.positive(o.mass, p + ".mass");
      if (o.mass > 1e4) rd.fail(p + ".mass", "> 10 t: wrong units (kg)?");
      const VectorXd c = rd.vec(rd.at(l, "com", p), p + ".com", 3);
      if (c.norm() > 10.0) rd.fail(p + ".com", "|com| > 10 m: wrong units (m)?");
      for (int k = 0; k < 3; ++k) o.com[k] = c(k);
      const json& in = rd.at(l, "inertia", p);
      const char* keys[6] = {"xx", "yy", "zz", "xy", "xz", "yz"};
      for (int k = 0; k < 6; ++k) o.inertia[k] = rd.num(in, keys[k], p + ".inertia");
      o.armature = parse_armature(rd, l, p);
      if (std::abs(o.a) > 10.0) rd.fail(p + ".a", "|a| > 10 m: wrong units (m)?");
      if (std::abs(o.d) > 10.0) rd.fail(p + ".d", "|d| > 10 m: wrong units (m)?");
      r.links.push_back(o);
    }
  } else if (model == "urdf") {
    const std::string name = r.name;
    r = urdf_robot(rd, j, origin);
    r.name = name;
  } else {
    rd.fail("model", "must be \"scara\", \"phantom\", \"chain\" or \"urdf\" (got \"" + model + "\")");
  }
  // Joint limits (all kinds; a URDF robot has them from the URDF, the file may override each).
  const bool from_urdf = model == "urdf";
  const char* keys[4] = {"position_min", "position_max", "velocity_max", "torque_max"};
  VectorXd* dest[4] = {&r.q_min, &r.q_max, &r.qd_max, &r.tau_max};
  const json* lim = from_urdf ? (j.contains("limits") ? &j.at("limits") : nullptr) : &rd.at(j, "limits", "");
  for (int k = 0; k < 4; ++k) {
    if (lim == nullptr || (from_urdf && !lim->contains(keys[k]))) continue;
    *dest[k] = rd.vec(rd.at(*lim, keys[k], "limits"), std::string("limits.") + keys[k], r.n);
    if (k < 2)  // velocities are always rad/s (m/s): angle_unit is for angles only
      for (int i = 0; i < r.n; ++i)
        if (r.joint_types[static_cast<size_t>(i)] == "revolute") (*dest[k])(i) *= deg;
  }
  for (int k = 0; k < 4 && from_urdf; ++k)
    for (int i = 0; i < r.n; ++i)
      if (std::isnan((*dest[k])(i)))
        rd.fail(std::string("limits.") + keys[k] + "[" + std::to_string(i) + "]",
                "joint '" + r.joint_names[static_cast<size_t>(i)] + "' has no " +
                    (k < 2 ? "position limits in the URDF (continuous joint?)" : k == 2 ? "velocity limit in the URDF" : "effort limit in the URDF") +
                    ": give limits." + keys[k] + " in the robot file");
  for (int i = 0; i < r.n; ++i) {
    const std::string idx = "[" + std::to_string(i) + "]";
    const bool rev = r.joint_types[static_cast<size_t>(i)] == "revolute";
    if (!(r.q_min(i) < r.q_max(i)))
      rd.fail("limits.position_min" + idx, "empty workspace: position_min >= position_max");
    if (rev && (r.q_max(i) - r.q_min(i) > 4.0 * kPi + 1e-9))
      rd.fail("limits.position_max" + idx, "revolute range > 4 pi rad: degrees given as rad? (set angle_unit)");
    if (!rev && (std::abs(r.q_min(i)) > 10.0 || std::abs(r.q_max(i)) > 10.0))
      rd.fail("limits.position_max" + idx, "prismatic limit beyond 10 m: wrong units (m)?");
    rd.positive(r.qd_max(i), "limits.velocity_max" + idx);
    rd.positive(r.tau_max(i), "limits.torque_max" + idx);
  }
  if (r.kind == RobotKind::kChain) {
    switch (r.n) {
      case 1: validate_chain<1>(r, rd.origin); break;
      case 2: validate_chain<2>(r, rd.origin); break;
      case 3: validate_chain<3>(r, rd.origin); break;
      case 4: validate_chain<4>(r, rd.origin); break;
      case 5: validate_chain<5>(r, rd.origin); break;
      case 6: validate_chain<6>(r, rd.origin); break;
      default: validate_chain<7>(r, rd.origin); break;
    }
  }
  return r;
}

}  // namespace

// The readers above throw detail::Failure from deep inside the parse; guarded() returns it.
Result<Robot> parse_robot(const std::string& text, const std::string& origin) {
  return detail::guarded(origin, [&] { return read_robot(text, origin); });
}

Result<Robot> load_robot(const std::string& path) {
  return detail::guarded(path, [&] { return read_robot(read_file(path), path); });
}

namespace {
std::unique_ptr<DynModel> make_phantom(const Robot& r, const std::vector<double>& alpha) {
  nldo::model::PhantomParams p;
  for (int i = 0; i < 8; ++i) p.alpha[i] = alpha[static_cast<size_t>(i)];
  p.l1 = r.l1;
  p.l2 = r.l2;
  return std::make_unique<PhantomModel>(p);
}
}  // namespace

std::unique_ptr<DynModel> make_model(const Robot& r) {
  switch (r.kind) {
    case RobotKind::kScara: {
      nldo::model::ScaraPhysical s;
      const std::vector<double>& v = r.scara;
      s.m1 = v[0]; s.m2 = v[1]; s.m3 = v[2]; s.m4 = v[3];
      s.I1 = v[4]; s.I2 = v[5]; s.I3 = v[6]; s.I4 = v[7];
      s.a1 = v[8]; s.a2 = v[9]; s.x1 = v[10]; s.x2 = v[11]; s.g = v[12];
      return std::make_unique<ScaraModel>(nldo::model::lumped(s));
    }
    case RobotKind::kPhantom: return make_phantom(r, r.alpha);
    case RobotKind::kChain:
      switch (r.n) {
        case 1: return make_chain<1>(r);
        case 2: return make_chain<2>(r);
        case 3: return make_chain<3>(r);
        case 4: return make_chain<4>(r);
        case 5: return make_chain<5>(r);
        case 6: return make_chain<6>(r);
        default: return make_chain<7>(r);
      }
  }
  return nullptr;  // not reached: every RobotKind returns above
}

std::vector<std::unique_ptr<DynModel>> make_models(const Robot& r, bool parameter_box) {
  std::vector<std::unique_ptr<DynModel>> out;
  if (!parameter_box || r.kind != RobotKind::kPhantom) {
    out.push_back(make_model(r));
    return out;
  }
  // alpha1..alpha6 enter M^ (alpha7, alpha8 only gravity): M^ is affine in them, so the
  // extrema of lambda(M^) and ||dM^/dt|| over the box are at its 2^6 vertices for every q.
  for (int v = 0; v < 64; ++v) {
    std::vector<double> a = r.alpha;
    for (int i = 0; i < 6; ++i)
      a[static_cast<size_t>(i)] += ((v >> i) & 1 ? 1.0 : -1.0) * r.alpha_halfwidth[static_cast<size_t>(i)];
    out.push_back(make_phantom(r, a));
  }
  return out;
}

}  // namespace nldo_design
