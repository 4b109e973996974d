// A general serial chain of N revolute / prismatic joints (any DOF, any mix, non-planar):
// mass matrix by the composite rigid body algorithm, C(q,qd) qd + G(q) and inverse dynamics by
// recursive Newton-Euler, a Coriolis matrix with Mdot - 2C skew-symmetric by Christoffel symbols.
//
// Kinematic convention: MODIFIED (proximal) Denavit-Hartenberg of Craig, "Introduction to
// Robotics" (1989), the convention of KDL's Frame::DH_Craig1989 and of Corke's 'modified' links:
//     ^{i-1}T_i = Rot_x(alpha_{i-1}) Trans_x(a_{i-1}) Rot_z(theta_i) Trans_z(d_i).
// Frame i is attached to link i and its z axis is the axis of joint i. LinkDescription i
// holds (alpha_{i-1}, a_{i-1}, theta_i, d_i): the twist and length of the previous link and the
// offsets of joint i. Joint variable q_i with axis sign s_i (+1 or -1):
//     revolute:  theta_i = theta + s_i q_i   (link i turns by q_i about s_i z_i)
//     prismatic: d_i     = d     + s_i q_i   (link i slides by q_i along s_i z_i)
// and the generalised force tau_i is the moment / force along s_i z_i.
// Mass, centre of mass and inertia (about the COM) of link i are expressed in frame i.
// Armature (optional, default 0): the reflected rotor inertia G^2 Jm of the drive of joint i
// (kg m^2, or kg for a prismatic joint), added to M_ii and to tau_i = ... + armature qdd_i.
// This is the usual lumped drive model (Corke's toolbox, Armstrong et al. 1986): the rotor's
// gyroscopic coupling with the link motion is neglected (it is O(1/G) of the term kept).
//
// Numerics: everything is in link frames as 3-vectors; rotations are applied as the two planar
// rotations Rot_x(alpha) Rot_z(theta) (8 mul + 4 add per vector; 4 mul + 2 add when alpha is
// 0 or +-pi/2, which is then a signed permutation), no 3x3 or 4x4 products, no 6x6 spatial
// matrices. Per link the inertia is kept about the frame origin with its first moment
// h = m c, so no COM acceleration is formed. The only trigonometry per step is one sin/cos
// pair per revolute joint (update_configuration). Every sum of two or three products is one
// fused operation (core/fused.hpp: the plain expression in double and float, one rounding of
// the exact int64 sum in Q), and terms that are zero by the robot's structure are skipped the
// same way for every scalar (revolute joints with a = d = 0, link 0's w = wd = 0; see
// docs/fixed-point.md). Header-only, no heap, no exceptions, no virtual functions; math
// through ADL so Scalar may be double, float or nldo::fixed::Q<F>.
#pragma once

#include <cstdint>
#include <type_traits>
#include <utility>

#include "nldo/core/fused.hpp"
#include "nldo/core/scalar.hpp"
#include "nldo/core/trig.hpp"
#include "nldo/core/types.hpp"

namespace nldo::model {

// ---------------------------------------------------------------------------------------------
// Description (double precision, SI units): what a robot datasheet / identification provides.

struct Vector3d {
  double x = 0.0, y = 0.0, z = 0.0;
};

// Inertia tensor entries (I_xy = -integral of x y dm: the matrix entries, as KDL's
// RotationalInertia(Ixx, Iyy, Izz, Ixy, Ixz, Iyz) takes them), about the link's COM.
struct InertiaTensor {
  double xx = 0.0, yy = 0.0, zz = 0.0, xy = 0.0, xz = 0.0, yz = 0.0;
};

struct LinkDescription {
  // Modified DH: alpha = alpha_{i-1}, a = a_{i-1}, theta = theta_i, d = d_i (rad, m).
  double alpha = 0.0, a = 0.0, theta = 0.0, d = 0.0;
  JointType type = JointType::kRevolute;
  double axis_sign = 1.0;           // +1 or -1, see above
  double mass = 0.0;                // kg, > 0
  Vector3d com{};                   // m, in frame i
  InertiaTensor inertia{};          // kg m^2, about the COM, in frame i; positive definite
  double position_min = 0.0;        // rad or m, < position_max
  double position_max = 0.0;
  double velocity_max = 0.0;        // |qd| limit, rad/s or m/s, > 0
  double armature = 0.0;            // G^2 Jm, kg m^2 (kg if prismatic), >= 0; last so that
                                    // existing aggregate initialisers keep their meaning
};

template <int N>
struct ChainDescription {
  LinkDescription links[N];
  Vector3d gravity{0.0, 0.0, -9.81};  // gravitational acceleration in the base frame, m/s^2
};

// ---------------------------------------------------------------------------------------------
// Validation: errors are values. Checks run in this order per link, and links in order, so a
// description with several faults reports the first one.

enum class ChainError : std::uint8_t {
  kNone = 0,
  kNonFinite,                   // NaN or Inf in any field (or in the gravity vector)
  kInvalidAxisSign,             // axis_sign is neither +1 nor -1
  kInvalidJointType,            // type is not a JointType enumerator
  kNonPositiveMass,             // mass <= 0
  kInertiaNotPositiveDefinite,  // COM inertia tensor not positive definite
  kInertiaTriangleInequality,   // principal moments violate I_a <= I_b + I_c (not a rigid body)
  kInvertedPositionLimits,      // position_min >= position_max
  kNonPositiveVelocityLimit,    // velocity_max <= 0
  kNegativeArmature,            // armature < 0
};

constexpr const char* to_string(ChainError error) {
  switch (error) {
    case ChainError::kNone: return "none";
    case ChainError::kNonFinite: return "non-finite value";
    case ChainError::kInvalidAxisSign: return "axis sign not +1 or -1";
    case ChainError::kInvalidJointType: return "invalid joint type";
    case ChainError::kNonPositiveMass: return "non-positive link mass";
    case ChainError::kInertiaNotPositiveDefinite: return "inertia tensor not positive definite";
    case ChainError::kInertiaTriangleInequality: return "inertia violates the triangle inequality";
    case ChainError::kInvertedPositionLimits: return "position limits: min >= max";
    case ChainError::kNonPositiveVelocityLimit: return "non-positive velocity limit";
    case ChainError::kNegativeArmature: return "negative armature (reflected rotor inertia)";
  }
  return "unknown";
}

namespace detail {

// constexpr finiteness (std::isfinite is not constexpr in C++17): NaN != NaN, Inf - Inf = NaN.
constexpr bool finite(double v) { return v == v && (v - v) == (v - v); }

constexpr bool all_finite(const LinkDescription& l) {
  const double v[] = {l.alpha,  l.a,     l.theta,   l.d,          l.axis_sign,
                      l.mass,   l.com.x, l.com.y,   l.com.z,      l.inertia.xx,
                      l.inertia.yy, l.inertia.zz, l.inertia.xy, l.inertia.xz, l.inertia.yz,
                      l.position_min, l.position_max, l.velocity_max, l.armature};
  for (double x : v)
    if (!finite(x)) return false;
  return true;
}

// Sylvester: a symmetric 3x3 is positive definite iff its leading minors are positive.
constexpr bool positive_definite(const InertiaTensor& I) {
  const double m1 = I.xx;
  const double m2 = I.xx * I.yy - I.xy * I.xy;
  const double m3 = I.xx * (I.yy * I.zz - I.yz * I.yz) - I.xy * (I.xy * I.zz - I.yz * I.xz) +
                    I.xz * (I.xy * I.yz - I.yy * I.xz);
  return m1 > 0.0 && m2 > 0.0 && m3 > 0.0;
}

// The principal moments satisfy the triangle inequality iff S = tr(I)/2 * 1 - I (the second
// moment of the mass distribution) is positive semi-definite: all principal minors >= 0. A
// relative slack of 1e-12 tr(I) admits exact equality (thin discs, rods) despite rounding.
constexpr bool triangle_inequality(const InertiaTensor& I) {
  const double half_trace = 0.5 * (I.xx + I.yy + I.zz);
  const double tol = 1e-12 * (I.xx + I.yy + I.zz);
  const double sxx = half_trace - I.xx, syy = half_trace - I.yy, szz = half_trace - I.zz;
  const double sxy = -I.xy, sxz = -I.xz, syz = -I.yz;
  const double tol2 = tol * half_trace, tol3 = tol2 * half_trace;
  if (sxx < -tol || syy < -tol || szz < -tol) return false;
  if (sxx * syy - sxy * sxy < -tol2 || sxx * szz - sxz * sxz < -tol2 ||
      syy * szz - syz * syz < -tol2)
    return false;
  const double det = sxx * (syy * szz - syz * syz) - sxy * (sxy * szz - syz * sxz) +
                     sxz * (sxy * syz - syy * sxz);
  return det >= -tol3;
}

}  // namespace detail

// Returns the first fault of the description; *bad_link (if given) receives its link index,
// or -1 for the gravity vector or no fault.
template <int N>
constexpr ChainError validate(const ChainDescription<N>& desc, int* bad_link = nullptr) {
  if (bad_link != nullptr) *bad_link = -1;
  if (!detail::finite(desc.gravity.x) || !detail::finite(desc.gravity.y) ||
      !detail::finite(desc.gravity.z))
    return ChainError::kNonFinite;
  for (int i = 0; i < N; ++i) {
    const LinkDescription& l = desc.links[i];
    ChainError e = ChainError::kNone;
    if (!detail::all_finite(l)) {
      e = ChainError::kNonFinite;
    } else if (l.axis_sign != 1.0 && l.axis_sign != -1.0) {
      e = ChainError::kInvalidAxisSign;
    } else if (l.type != JointType::kRevolute && l.type != JointType::kPrismatic) {
      e = ChainError::kInvalidJointType;
    } else if (!(l.mass > 0.0)) {
      e = ChainError::kNonPositiveMass;
    } else if (!detail::positive_definite(l.inertia)) {
      e = ChainError::kInertiaNotPositiveDefinite;
    } else if (!detail::triangle_inequality(l.inertia)) {
      e = ChainError::kInertiaTriangleInequality;
    } else if (!(l.position_min < l.position_max)) {
      e = ChainError::kInvertedPositionLimits;
    } else if (!(l.velocity_max > 0.0)) {
      e = ChainError::kNonPositiveVelocityLimit;
    } else if (l.armature < 0.0) {
      e = ChainError::kNegativeArmature;
    }
    if (e != ChainError::kNone) {
      if (bad_link != nullptr) *bad_link = i;
      return e;
    }
  }
  return ChainError::kNone;
}

// ---------------------------------------------------------------------------------------------
// Small 3-vector / symmetric 3x3 helpers in the working scalar.

namespace detail {

// sin and cos of a constant DH angle (twist, offset), in double, the same on every target:
// the deterministic kernel of core/trig.hpp with its reduction (the same operations as
// nldo::sin_cos there, accurate for |x| <= 1e5 rad). libm's sin and cos round differently on
// glibc and newlib, which would make the constants of a chain with a general twist differ
// between the host and a Cortex-M build (and they cost the image about 4 KiB of flash).
inline SinCosPair<double> constant_sin_cos(double x) {
  constexpr double kTwoPi = 6.28318530717958647692;
  double r0 = x;
  // Beyond 1e5 rad (no real DH table): whole turns off first, k = trunc(r0 / 2 pi) exact for
  // |k| < 2^52; above that r0 - 2 pi (r0 / 2 pi) is exact and at least 2^40 times smaller, so
  // the loop ends. NaN leaves it (and gives NaN, as libm would).
  while (r0 == r0 && !(r0 >= -1e5 && r0 <= 1e5)) {
    const double turns = r0 / kTwoPi;
    const double k = (turns > -0x1p52 && turns < 0x1p52)
                         ? static_cast<double>(static_cast<long long>(turns))
                         : turns;
    r0 = r0 - kTwoPi * k;
  }
  const double t = r0 * 0.636619772367581343075535053490057448;  // 2 / pi
  const long n = static_cast<long>(t >= 0.0 ? t + 0.5 : t - 0.5);
  const double fn = static_cast<double>(n);
  constexpr double pio2_1 = 1.57079632673412561417e+00, pio2_1t = 6.07710050650619224932e-11;
  const SinCosPair<double> k = nldo::detail::sin_cos_kernel((r0 - fn * pio2_1) - fn * pio2_1t);
  switch (static_cast<unsigned long>(n) & 3u) {
    case 0: return {k.sin, k.cos};
    case 1: return {k.cos, -k.sin};
    case 2: return {-k.sin, -k.cos};
    default: return {-k.cos, k.sin};
  }
}

// sin and cos of a joint angle: nldo::sin_cos, or the scalar's own sincos_fast found by ADL
// where it has one (Q: nldo/fixed/q_math.hpp, bit-identical to its sincos and cheaper).
template <class S, class = void>
struct has_sincos_fast : std::false_type {};
template <class S>
struct has_sincos_fast<S, std::void_t<decltype(sincos_fast(std::declval<S>()))>>
    : std::true_type {};

template <class S>
inline SinCosPair<S> joint_sin_cos(S x) {
  if constexpr (has_sincos_fast<S>::value) {
    const auto sc = sincos_fast(x);
    return {sc.sin, sc.cos};
  } else {
    return sin_cos(x);
  }
}

template <class S>
struct V3 {
  S x{}, y{}, z{};
};

template <class S>
inline V3<S> operator+(const V3<S>& a, const V3<S>& b) {
  return {a.x + b.x, a.y + b.y, a.z + b.z};
}
template <class S>
inline V3<S> operator-(const V3<S>& a, const V3<S>& b) {
  return {a.x - b.x, a.y - b.y, a.z - b.z};
}
template <class S>
inline V3<S> operator*(const S& k, const V3<S>& a) {
  return {k * a.x, k * a.y, k * a.z};
}
template <class S>
inline V3<S>& operator+=(V3<S>& a, const V3<S>& b) {
  a.x = a.x + b.x;
  a.y = a.y + b.y;
  a.z = a.z + b.z;
  return a;
}
template <class S>
inline V3<S> cross(const V3<S>& a, const V3<S>& b) {
  return {mul_sub(a.y, b.z, a.z, b.y), mul_sub(a.z, b.x, a.x, b.z), mul_sub(a.x, b.y, a.y, b.x)};
}
// s + a x b, each component one fused operation.
template <class S>
inline V3<S> add_cross(const V3<S>& s, const V3<S>& a, const V3<S>& b) {
  return {plus_mul_sub(s.x, a.y, b.z, a.z, b.y), plus_mul_sub(s.y, a.z, b.x, a.x, b.z),
          plus_mul_sub(s.z, a.x, b.y, a.y, b.x)};
}
template <class S>
inline S dot(const V3<S>& a, const V3<S>& b) {
  return mul_add3(a.x, b.x, a.y, b.y, a.z, b.z);
}

// Symmetric 3x3 (an inertia tensor).
template <class S>
struct Sym3 {
  S xx{}, yy{}, zz{}, xy{}, xz{}, yz{};
};

template <class S>
inline V3<S> operator*(const Sym3<S>& I, const V3<S>& v) {
  return {mul_add3(I.xx, v.x, I.xy, v.y, I.xz, v.z), mul_add3(I.xy, v.x, I.yy, v.y, I.yz, v.z),
          mul_add3(I.xz, v.x, I.yz, v.y, I.zz, v.z)};
}
template <class S>
inline Sym3<S>& operator+=(Sym3<S>& a, const Sym3<S>& b) {
  a.xx = a.xx + b.xx;
  a.yy = a.yy + b.yy;
  a.zz = a.zz + b.zz;
  a.xy = a.xy + b.xy;
  a.xz = a.xz + b.xz;
  a.yz = a.yz + b.yz;
  return a;
}

// Full 3x3 (row-major), only for the off-line Coriolis matrix.
template <class S>
struct M3 {
  S m[3][3]{};
};

// Spatial motion (w, v = velocity of the point at the origin), spatial force (n about the
// origin, f), spatial inertia about the origin (m, h = m c, I): the 3-vector forms of
// Featherstone's 6D algebra, used only by the off-line Coriolis matrix.
template <class S>
struct Motion {
  V3<S> w, v;
};
template <class S>
struct Force {
  V3<S> n, f;
};
template <class S>
struct Inertia {
  S m{};
  V3<S> h;
  Sym3<S> I;
};

template <class S>
inline Force<S> apply(const Inertia<S>& I, const Motion<S>& a) {
  return {I.I * a.w + cross(I.h, a.v), I.m * a.v - cross(I.h, a.w)};
}
template <class S>
inline Motion<S> crm(const Motion<S>& a, const Motion<S>& b) {  // a x b
  return {cross(a.w, b.w), cross(a.w, b.v) + cross(a.v, b.w)};
}
template <class S>
inline Force<S> crf(const Motion<S>& a, const Force<S>& F) {  // a x* F
  return {cross(a.w, F.n) + cross(a.v, F.f), cross(a.w, F.f)};
}
template <class S>
inline Force<S> operator-(const Force<S>& a, const Force<S>& b) {
  return {a.n - b.n, a.f - b.f};
}
template <class S>
inline S dot(const Motion<S>& a, const Force<S>& F) {
  return dot(a.w, F.n) + dot(a.v, F.f);
}

}  // namespace detail

// ---------------------------------------------------------------------------------------------

template <int N, class Scalar_>
class SerialChain {
  static_assert(N >= 1, "a chain has at least one joint");

 public:
  using Scalar = Scalar_;
  static constexpr int kDof = N;
  using Vector = Vec<Scalar, N>;
  using Matrix = SquareMat<Scalar, N>;
  using V3 = detail::V3<Scalar>;
  using Sym3 = detail::Sym3<Scalar>;

  // Per-step workspace (Pinocchio style: the model is const, the data mutable).
  struct Data {
    Scalar cos_theta[N]{}, sin_theta[N]{};  // of theta_i at the current q
    V3 origin[N]{};                          // origin of frame i in frame i-1 (depends on q_i if prismatic)
    V3 force[N]{}, moment[N]{};              // RNEA: per-link then accumulated spatial force
    Scalar comp_mass[N]{};                   // CRBA: composite inertia of links i..N-1 in frame i
    V3 comp_h[N]{};
    Sym3 comp_inertia[N]{};
  };

  // Precondition: validate(desc) == ChainError::kNone (checked by the caller: no exceptions).
  explicit SerialChain(const ChainDescription<N>& desc) {
    for (int i = 0; i < N; ++i) {
      const LinkDescription& l = desc.links[i];
      Joint& j = joints_[i];
      j.type = l.type;
      j.sign = from_double<Scalar>(l.axis_sign >= 0.0 ? 1.0 : -1.0);
      j.negative = l.axis_sign < 0.0;
      j.origin_zero = l.type == JointType::kRevolute && l.a == 0.0 && l.d == 0.0;
      // The constant trigonometry is evaluated in double, then converted. Twists within
      // 1e-12 rad of 0 or +-pi/2 (the common DH case) are snapped to exact values and their
      // Rot_x is applied as a signed permutation (no multiplications).
      const SinCosPair<double> ta = detail::constant_sin_cos(l.alpha);
      double ca = ta.cos, sa = ta.sin;
      constexpr double kHalfPi = 1.57079632679489661923;
      constexpr double kSnap = 1e-12;
      if (l.alpha > -kSnap && l.alpha < kSnap) {
        j.twist = Twist::kZero;
        ca = 1.0;
        sa = 0.0;
      } else if (l.alpha - kHalfPi > -kSnap && l.alpha - kHalfPi < kSnap) {
        j.twist = Twist::kPlusHalfPi;
        ca = 0.0;
        sa = 1.0;
      } else if (l.alpha + kHalfPi > -kSnap && l.alpha + kHalfPi < kSnap) {
        j.twist = Twist::kMinusHalfPi;
        ca = 0.0;
        sa = -1.0;
      } else {
        j.twist = Twist::kGeneral;
      }
      j.ca = from_double<Scalar>(ca);
      j.sa = from_double<Scalar>(sa);
      j.c2a = from_double<Scalar>(ca * ca - sa * sa);
      j.s2a = from_double<Scalar>(2.0 * ca * sa);
      j.a = from_double<Scalar>(l.a);
      j.theta0 = from_double<Scalar>(l.theta);
      j.d0 = from_double<Scalar>(l.d);
      const SinCosPair<double> tt = detail::constant_sin_cos(l.theta);
      j.ct0 = from_double<Scalar>(tt.cos);
      j.st0 = from_double<Scalar>(tt.sin);
      j.origin0 = V3{from_double<Scalar>(l.a), from_double<Scalar>(-sa * l.d),
                     from_double<Scalar>(ca * l.d)};
      // Inertia about the frame origin: I_o = I_c + m (|c|^2 1 - c c^T), in double.
      const double m = l.mass, cx = l.com.x, cy = l.com.y, cz = l.com.z;
      j.mass = from_double<Scalar>(m);
      j.h = V3{from_double<Scalar>(m * cx), from_double<Scalar>(m * cy),
               from_double<Scalar>(m * cz)};
      j.inertia = Sym3{from_double<Scalar>(l.inertia.xx + m * (cy * cy + cz * cz)),
                       from_double<Scalar>(l.inertia.yy + m * (cx * cx + cz * cz)),
                       from_double<Scalar>(l.inertia.zz + m * (cx * cx + cy * cy)),
                       from_double<Scalar>(l.inertia.xy - m * cx * cy),
                       from_double<Scalar>(l.inertia.xz - m * cx * cz),
                       from_double<Scalar>(l.inertia.yz - m * cy * cz)};
      q_min_(i) = from_double<Scalar>(l.position_min);
      q_max_(i) = from_double<Scalar>(l.position_max);
      qd_max_(i) = from_double<Scalar>(l.velocity_max);
      j.has_armature = l.armature != 0.0;
      j.armature = from_double<Scalar>(l.armature);
    }
    // RNEA trick: the base accelerates upwards at -g instead of applying weights to links.
    base_acc_ = V3{from_double<Scalar>(-desc.gravity.x), from_double<Scalar>(-desc.gravity.y),
                   from_double<Scalar>(-desc.gravity.z)};
  }

  JointType joint_type(int i) const { return joints_[i].type; }
  const Vector& position_min() const { return q_min_; }
  const Vector& position_max() const { return q_max_; }
  const Vector& velocity_max() const { return qd_max_; }

  // Link transforms for q; must precede every other call at a new q.
  void update_configuration(Data& d, const Vector& q) const {
    for (int i = 0; i < N; ++i) {
      const Joint& j = joints_[i];
      if (j.type == JointType::kRevolute) {
        const Scalar theta = j.theta0 + signed_by(j, q(i));
        const SinCosPair<Scalar> t = detail::joint_sin_cos(theta);  // the same on every target
        d.cos_theta[i] = t.cos;
        d.sin_theta[i] = t.sin;
        d.origin[i] = j.origin0;
      } else {
        const Scalar dist = j.d0 + signed_by(j, q(i));
        d.cos_theta[i] = j.ct0;
        d.sin_theta[i] = j.st0;
        d.origin[i] = V3{j.a, -(j.sa * dist), j.ca * dist};
      }
    }
  }

  // Composite rigid body algorithm (Featherstone 2008, ch. 6) in 3-vector form.
  void mass_matrix(Data& d, Matrix& M) const {
    for (int i = 0; i < N; ++i) {
      d.comp_mass[i] = joints_[i].mass;
      d.comp_h[i] = joints_[i].h;
      d.comp_inertia[i] = joints_[i].inertia;
    }
    // Accumulate composites inwards: transform body i (frame i) into frame i-1.
    for (int i = N - 1; i > 0; --i) {
      const Scalar m = d.comp_mass[i];
      const V3& p = d.origin[i];
      const V3 hr = to_parent(d, i, d.comp_h[i]);
      d.comp_mass[i - 1] = d.comp_mass[i - 1] + m;
      Sym3 I = rotate_to_parent(d, i, d.comp_inertia[i]);
      if (joints_[i].origin_zero) {  // p = 0: no parallel-axis terms
        d.comp_h[i - 1] += hr;
        d.comp_inertia[i - 1] += I;
        continue;
      }
      d.comp_h[i - 1] += hr + m * p;
      // Parallel axis with first moment: + 2 (p.g) 1 - (p g^T + g p^T), g = hr + m p / 2.
      const V3 g = hr + (half_ * m) * p;
      const Scalar pg = dot(p, g);
      const Scalar two_pg = pg + pg;
      const Scalar pxgx = p.x * g.x, pygy = p.y * g.y, pzgz = p.z * g.z;
      I.xx = I.xx + (two_pg - (pxgx + pxgx));
      I.yy = I.yy + (two_pg - (pygy + pygy));
      I.zz = I.zz + (two_pg - (pzgz + pzgz));
      I.xy = I.xy - mul_add(p.x, g.y, g.x, p.y);
      I.xz = I.xz - mul_add(p.x, g.z, g.x, p.z);
      I.yz = I.yz - mul_add(p.y, g.z, g.y, p.z);
      d.comp_inertia[i - 1] += I;
    }
    // Column j: the spatial momentum of composite j moving along joint j, carried inwards.
    for (int j = N - 1; j >= 0; --j) {
      const Joint& jj = joints_[j];
      const V3& h = d.comp_h[j];
      const Sym3& I = d.comp_inertia[j];
      V3 f, n;
      if (jj.type == JointType::kRevolute) {  // w = s z: f = w x h, n = I w
        f = V3{-signed_by(jj, h.y), signed_by(jj, h.x), Scalar(0)};
        n = V3{signed_by(jj, I.xz), signed_by(jj, I.yz), signed_by(jj, I.zz)};
      } else {  // v = s z: f = m v, n = h x v
        f = V3{Scalar(0), Scalar(0), signed_by(jj, d.comp_mass[j])};
        n = V3{signed_by(jj, h.y), -signed_by(jj, h.x), Scalar(0)};
      }
      M(j, j) = signed_by(jj, jj.type == JointType::kRevolute ? n.z : f.z);
      // Skipped when zero: results without armature stay bit-identical, no extra add.
      if (jj.has_armature) M(j, j) = M(j, j) + jj.armature;
      for (int i = j - 1; i >= 0; --i) {
        const Joint& ji = joints_[i];
        const V3 fp = to_parent(d, i + 1, f);
        const V3& p = d.origin[i + 1];
        Scalar mij;
        const bool moved = !joints_[i + 1].origin_zero;  // else p = 0: no p x f term
        if (i > 0) {
          n = moved ? add_cross(to_parent(d, i + 1, n), p, fp) : to_parent(d, i + 1, n);
          f = fp;
          mij = signed_by(ji, ji.type == JointType::kRevolute ? n.z : f.z);
        } else if (ji.type == JointType::kRevolute) {  // last step: only the z component
          const Scalar nz = z_to_parent(d, 1, n);
          mij = signed_by(ji, moved ? nz + mul_sub(p.x, fp.y, p.y, fp.x) : nz);
        } else {
          mij = signed_by(ji, fp.z);
        }
        M(i, j) = mij;
        M(j, i) = mij;
      }
    }
  }

  // n = C(q, qd) qd + G(q): recursive Newton-Euler with qdd = 0.
  void nonlinear_effects(Data& d, const Vector& qd, Vector& n) const {
    rnea<true, false>(d, &qd, nullptr, n);
  }

  // G(q): recursive Newton-Euler with qd = qdd = 0.
  void gravity(Data& d, Vector& g) const { rnea<false, false>(d, nullptr, nullptr, g); }

  // tau = M(q) qdd + C(q, qd) qd + G(q): full recursive Newton-Euler.
  void inverse_dynamics(Data& d, const Vector& qd, const Vector& qdd, Vector& tau) const {
    rnea<true, true>(d, &qd, &qdd, tau);
  }

  // A Coriolis matrix with Mdot - 2C skew-symmetric: C_ij = sum_k Gamma_ijk qd_k with the
  // Christoffel symbols of M. With D(:,k) = (dM/dq_k) qd this is C = (Mdot + D - D^T) / 2.
  // dM/dq_k comes analytically from the world-frame CRBA form M_ij = S_i^T I^c_max(i,j) S_j:
  //   dS_i/dq_k = [k < i] S_k x S_i,  dI^c_l/dq_k = S_k x* I^c_L - I^c_L S_k x,  L = max(l, k).
  // O(N^3); for tests and the design tool, not the 1 kHz path.
  void coriolis_matrix(const Data& d, const Vector& qd, Matrix& C) const {
    using Motion = detail::Motion<Scalar>;
    using Force = detail::Force<Scalar>;
    using Inertia = detail::Inertia<Scalar>;
    using M3 = detail::M3<Scalar>;
    Motion S[N];
    Inertia Ic[N];
    M3 R;  // world rotation of the current frame
    for (int r = 0; r < 3; ++r) R.m[r][r] = Scalar(1);
    V3 o{};  // world origin of the current frame
    for (int i = 0; i < N; ++i) {
      const Joint& j = joints_[i];
      o += rotate(R, d.origin[i]);
      R = multiply_dh(R, j, d.cos_theta[i], d.sin_theta[i]);
      const V3 z = j.sign * V3{R.m[0][2], R.m[1][2], R.m[2][2]};
      if (j.type == JointType::kRevolute) {
        S[i] = Motion{z, cross(o, z)};
      } else {
        S[i] = Motion{V3{}, z};
      }
      Ic[i] = to_world(R, o, j);
    }
    for (int i = N - 2; i >= 0; --i) {
      Ic[i].m = Ic[i].m + Ic[i + 1].m;
      Ic[i].h += Ic[i + 1].h;
      Ic[i].I += Ic[i + 1].I;
    }
    Matrix mdot = Matrix::Zero();
    Matrix dmq;  // column k: (dM/dq_k) qd
    Matrix dm;
    for (int k = 0; k < N; ++k) {
      for (int j = 0; j < N; ++j) {
        const int big = j > k ? j : k;
        const Motion skj = detail::crm(S[k], S[j]);
        const Force ij = detail::apply(Ic[j], S[j]);
        const Force iskj_l = detail::apply(Ic[j], skj);
        const Force dil = detail::crf(S[k], detail::apply(Ic[big], S[j])) -
                          detail::apply(Ic[big], skj);
        for (int i = 0; i <= j; ++i) {
          Scalar v = detail::dot(S[i], dil);
          if (k < i) v = v + detail::dot(detail::crm(S[k], S[i]), ij);
          if (k < j) v = v + detail::dot(S[i], iskj_l);
          dm(i, j) = v;
          dm(j, i) = v;
        }
      }
      for (int c = 0; c < N; ++c)
        for (int r = 0; r < N; ++r) mdot(r, c) = mdot(r, c) + dm(r, c) * qd(k);
      for (int r = 0; r < N; ++r) {
        Scalar acc(0);
        for (int c = 0; c < N; ++c) acc = acc + dm(r, c) * qd(c);
        dmq(r, k) = acc;
      }
    }
    for (int c = 0; c < N; ++c)
      for (int r = 0; r < N; ++r) C(r, c) = half_ * (mdot(r, c) + dmq(r, c) - dmq(c, r));
  }

 private:
  enum class Twist : std::uint8_t { kZero, kPlusHalfPi, kMinusHalfPi, kGeneral };

  struct Joint {
    JointType type = JointType::kRevolute;
    Twist twist = Twist::kGeneral;
    Scalar sign{};            // +1 / -1
    Scalar ca{}, sa{};        // cos, sin alpha_{i-1}
    Scalar c2a{}, s2a{};      // cos, sin 2 alpha_{i-1} (inertia rotation)
    Scalar a{}, theta0{}, d0{};
    Scalar ct0{}, st0{};      // cos, sin theta (prismatic joints)
    V3 origin0{};             // constant origin of a revolute joint's frame in its parent
    Scalar mass{};
    V3 h{};                   // first moment m c, frame i
    Sym3 inertia{};           // about the frame origin, frame i
    bool has_armature = false;
    Scalar armature{};        // G^2 Jm, added to M_ii
    bool negative = false;    // sign == -1
    bool origin_zero = false;  // revolute with a = d = 0: the frame origin is the parent's
  };

  // s x for the axis sign s = +-1: x or -x, exact in every scalar (as s * x is).
  __attribute__((always_inline)) static Scalar signed_by(const Joint& j, const Scalar& x) {
    return j.negative ? -x : x;
  }

  // Rot_x(alpha) u and Rot_x(alpha)^T u.
  static V3 rot_x(const Joint& j, const V3& u) {
    switch (j.twist) {
      case Twist::kZero: return u;
      case Twist::kPlusHalfPi: return V3{u.x, -u.z, u.y};
      case Twist::kMinusHalfPi: return V3{u.x, u.z, -u.y};
      case Twist::kGeneral: break;
    }
    return V3{u.x, mul_sub(j.ca, u.y, j.sa, u.z), mul_add(j.sa, u.y, j.ca, u.z)};
  }
  static V3 rot_x_transposed(const Joint& j, const V3& u) {
    switch (j.twist) {
      case Twist::kZero: return u;
      case Twist::kPlusHalfPi: return V3{u.x, u.z, -u.y};
      case Twist::kMinusHalfPi: return V3{u.x, -u.z, u.y};
      case Twist::kGeneral: break;
    }
    return V3{u.x, mul_add(j.ca, u.y, j.sa, u.z), mul_sub(j.ca, u.z, j.sa, u.y)};
  }

  // R_i v with R_i = Rot_x(alpha) Rot_z(theta): frame-i coordinates to frame i-1.
  V3 to_parent(const Data& d, int i, const V3& v) const {
    const Scalar c = d.cos_theta[i], s = d.sin_theta[i];
    return rot_x(joints_[i], V3{mul_sub(c, v.x, s, v.y), mul_add(s, v.x, c, v.y), v.z});
  }

  // (R_i v).z
  Scalar z_to_parent(const Data& d, int i, const V3& v) const {
    const Joint& j = joints_[i];
    switch (j.twist) {
      case Twist::kZero: return v.z;
      case Twist::kPlusHalfPi: return mul_add(d.sin_theta[i], v.x, d.cos_theta[i], v.y);
      case Twist::kMinusHalfPi: return -mul_add(d.sin_theta[i], v.x, d.cos_theta[i], v.y);
      case Twist::kGeneral: break;
    }
    return mul_add(j.sa, mul_add(d.sin_theta[i], v.x, d.cos_theta[i], v.y), j.ca, v.z);
  }

  // R_i^T v: frame i-1 coordinates to frame i.
  V3 to_child(const Data& d, int i, const V3& v) const {
    const V3 u = rot_x_transposed(joints_[i], v);
    const Scalar c = d.cos_theta[i], s = d.sin_theta[i];
    return V3{mul_add(c, u.x, s, u.y), mul_sub(c, u.y, s, u.x), u.z};
  }

  // R_i I R_i^T, as two planar rotations of a symmetric tensor (double-angle form).
  Sym3 rotate_to_parent(const Data& d, int i, const Sym3& I) const {
    const Joint& j = joints_[i];
    const Scalar c = d.cos_theta[i], s = d.sin_theta[i];
    const Scalar c2 = mul_sub(c, c, s, s);
    const Scalar cs = c * s;
    const Scalar s2 = cs + cs;
    // Rot_z(theta): the xy block and the (xz, yz) column.
    const Scalar sum = half_ * (I.xx + I.yy), dif = half_ * (I.xx - I.yy);
    Sym3 r;
    r.xx = add_mul_sub(sum, dif, c2, I.xy, s2);
    r.yy = sub_mul_add(sum, dif, c2, I.xy, s2);
    r.zz = I.zz;
    r.xy = mul_add(dif, s2, I.xy, c2);
    r.xz = mul_sub(c, I.xz, s, I.yz);
    r.yz = mul_add(s, I.xz, c, I.yz);
    // Rot_x(alpha): the yz block and the (xy, xz) row.
    switch (j.twist) {
      case Twist::kZero: return r;
      case Twist::kPlusHalfPi: return Sym3{r.xx, r.zz, r.yy, -r.xz, r.xy, -r.yz};
      case Twist::kMinusHalfPi: return Sym3{r.xx, r.zz, r.yy, r.xz, -r.xy, -r.yz};
      case Twist::kGeneral: break;
    }
    const Scalar sum2 = half_ * (r.yy + r.zz), dif2 = half_ * (r.yy - r.zz);
    return Sym3{r.xx,
                add_mul_sub(sum2, dif2, j.c2a, r.yz, j.s2a),
                sub_mul_add(sum2, dif2, j.c2a, r.yz, j.s2a),
                mul_sub(j.ca, r.xy, j.sa, r.xz),
                mul_add(j.sa, r.xy, j.ca, r.xz),
                mul_add(dif2, j.s2a, r.yz, j.c2a)};
  }

  template <bool kVelocity, bool kAcceleration>
  void rnea(Data& d, const Vector* qd, const Vector* qdd, Vector& tau) const {
    // Outward: velocities and accelerations of each frame, in its own coordinates; then the
    // force and moment (about the frame origin) each link needs: with h = m c, I about origin,
    //   f = m a + wd x h + w x (w x h),   n = I wd + w x (I w) + h x a.
    V3 w{}, wd{}, acc = base_acc_;
    for (int i = 0; i < N; ++i) {
      const Joint& j = joints_[i];
      V3 ap = acc;
      V3 wi{}, wdi{};
      if constexpr (kVelocity) {
        if (i > 0) {  // below link 0 the base does not move: w = wd = 0
          const V3& p = d.origin[i];
          if (!j.origin_zero) ap += add_cross(cross(wd, p), w, cross(w, p));
          wi = to_child(d, i, w);
          wdi = to_child(d, i, wd);
        }
      }
      V3 ai = to_child(d, i, ap);
      if constexpr (kVelocity) {
        const Scalar rate = signed_by(j, (*qd)(i));
        if (j.type == JointType::kRevolute) {
          // wd += w x (rate z) (+ rate_dot z below); w += rate z.
          wdi.x = wdi.x + wi.y * rate;
          wdi.y = wdi.y - wi.x * rate;
          wi.z = wi.z + rate;
        } else {
          // Coriolis acceleration of the sliding frame: 2 w x (rate z).
          const Scalar two_rate = rate + rate;
          ai.x = ai.x + wi.y * two_rate;
          ai.y = ai.y - wi.x * two_rate;
        }
      }
      if constexpr (kAcceleration) {
        const Scalar rate_dot = signed_by(j, (*qdd)(i));
        if (j.type == JointType::kRevolute) {
          wdi.z = wdi.z + rate_dot;
        } else {
          ai.z = ai.z + rate_dot;
        }
      }
      if constexpr (kVelocity) {
        if (i == 0 && !kAcceleration && j.type == JointType::kRevolute) {
          // Link 0 without qdd: w = (0, 0, r) and wd = 0, so the general terms below reduce to
          // these (the same values: only products with an exact zero factor are left out).
          const Scalar r = wi.z;
          const V3 t{-(r * j.h.y), r * j.h.x, Scalar(0)};  // w x h
          d.force[i] = V3{mul_sub(j.mass, ai.x, r, t.y), mul_add(j.mass, ai.y, r, t.x),
                          j.mass * ai.z};
          const Scalar iw_x = j.inertia.xz * r, iw_y = j.inertia.yz * r;  // I w
          d.moment[i] = add_cross(V3{-(r * iw_y), r * iw_x, Scalar(0)}, j.h, ai);
        } else {
          d.force[i] = add_cross(add_cross(j.mass * ai, wdi, j.h), wi, cross(wi, j.h));
          d.moment[i] = add_cross(add_cross(j.inertia * wdi, wi, j.inertia * wi), j.h, ai);
        }
      } else {
        d.force[i] = j.mass * ai;
        d.moment[i] = cross(j.h, ai);
      }
      w = wi;
      wd = wdi;
      acc = ai;
    }
    // Inward: accumulate the forces of the outer links and project on the joint axes.
    V3 f = d.force[N - 1], n = d.moment[N - 1];
    for (int i = N - 1;; --i) {
      const Joint& j = joints_[i];
      tau(i) = signed_by(j, j.type == JointType::kRevolute ? n.z : f.z);
      if constexpr (kAcceleration) {
        if (j.has_armature) tau(i) = tau(i) + j.armature * (*qdd)(i);
      }
      if (i == 0) break;
      const V3 fp = to_parent(d, i, f);
      n = j.origin_zero ? d.moment[i - 1] + to_parent(d, i, n)
                        : add_cross(d.moment[i - 1] + to_parent(d, i, n), d.origin[i], fp);
      f = d.force[i - 1] + fp;
    }
  }

  // --- helpers of the off-line Coriolis matrix ---
  static V3 rotate(const detail::M3<Scalar>& R, const V3& v) {
    return V3{R.m[0][0] * v.x + R.m[0][1] * v.y + R.m[0][2] * v.z,
              R.m[1][0] * v.x + R.m[1][1] * v.y + R.m[1][2] * v.z,
              R.m[2][0] * v.x + R.m[2][1] * v.y + R.m[2][2] * v.z};
  }

  // R * Rot_x(alpha) Rot_z(theta).
  static detail::M3<Scalar> multiply_dh(const detail::M3<Scalar>& R, const Joint& j, Scalar c,
                                        Scalar s) {
    const Scalar zero(0);
    const Scalar T[3][3] = {{c, -s, zero}, {j.ca * s, j.ca * c, -j.sa}, {j.sa * s, j.sa * c, j.ca}};
    detail::M3<Scalar> out;
    for (int r = 0; r < 3; ++r)
      for (int col = 0; col < 3; ++col)
        out.m[r][col] = R.m[r][0] * T[0][col] + R.m[r][1] * T[1][col] + R.m[r][2] * T[2][col];
    return out;
  }

  // Spatial inertia of link j (frame at R, o) about the world origin, world coordinates.
  static detail::Inertia<Scalar> to_world(const detail::M3<Scalar>& R, const V3& o,
                                          const Joint& j) {
    detail::Inertia<Scalar> out;
    out.m = j.mass;
    const V3 hr = rotate(R, j.h);
    out.h = hr + j.mass * o;
    // R I R^T
    Scalar RI[3][3];
    const Scalar Ib[3][3] = {{j.inertia.xx, j.inertia.xy, j.inertia.xz},
                             {j.inertia.xy, j.inertia.yy, j.inertia.yz},
                             {j.inertia.xz, j.inertia.yz, j.inertia.zz}};
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c)
        RI[r][c] = R.m[r][0] * Ib[0][c] + R.m[r][1] * Ib[1][c] + R.m[r][2] * Ib[2][c];
    Scalar W[3][3];
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c)
        W[r][c] = RI[r][0] * R.m[c][0] + RI[r][1] * R.m[c][1] + RI[r][2] * R.m[c][2];
    // + 2 (o.g) 1 - (o g^T + g o^T), g = hr + m o / 2
    const V3 g = hr + (from_double<Scalar>(0.5) * j.mass) * o;
    const Scalar og = dot(o, g);
    const Scalar ov[3] = {o.x, o.y, o.z}, gv[3] = {g.x, g.y, g.z};
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) {
        W[r][c] = W[r][c] - (ov[r] * gv[c] + gv[r] * ov[c]);
        if (r == c) W[r][c] = W[r][c] + og + og;
      }
    out.I = detail::Sym3<Scalar>{W[0][0], W[1][1], W[2][2], W[0][1], W[0][2], W[1][2]};
    return out;
  }

  Joint joints_[N]{};
  Vector q_min_ = Vector::Zero(), q_max_ = Vector::Zero(), qd_max_ = Vector::Zero();
  V3 base_acc_{};
  Scalar half_ = from_double<Scalar>(0.5);
};

}  // namespace nldo::model
