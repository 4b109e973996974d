// The 4-DOF SCARA of the paper, (59)-(61): joints R, R, P (down), R. Closed-form dynamics.
//   M(q) = [p1+p2 c2, p3+p2 c2/2, 0, -p5; p3+p2 c2/2, p3, 0, -p5; 0, 0, p4, 0; -p5, -p5, 0, p5]
//   C(q,qd) qd = [-p2 s2 qd2 qd1 - p2 s2 qd2^2/2;  p2 s2 qd1^2/2;  0;  0],  G = [0, 0, -p4 g, 0]
// q3 points down (G3 = -p4 g: gravity pushes along +q3). Units: rad, m, N.m, N.
//
// Equation numbers are those of Mohammadi et al. (2013); the reference is in docs/observer.md.
#pragma once

#include "nldo/core/scalar.hpp"
#include "nldo/core/trig.hpp"
#include "nldo/core/types.hpp"
#include "nldo/model/scara_inertia_solver.hpp"

namespace nldo::model {

// Physical parameters of Table 2 (SI units).
struct ScaraPhysical {
  double m1 = 15.0, m2 = 12.0, m3 = 3.0, m4 = 3.0;             // kg
  double I1 = 0.02087 * 15.0, I2 = 0.08 * 12.0, I3 = 0.05, I4 = 0.02 * 3.0;  // kg.m^2
  double a1 = 0.5, a2 = 0.4;                                   // link lengths, m
  double x1 = 0.25, x2 = 0.2;                                  // centres of mass, m
  double g = 9.8;                                              // m/s^2
};

// The lumped parameters of (60).
struct ScaraLumped {
  double p1, p2, p3, p4, p5, g, a1, a2;
};

constexpr ScaraLumped lumped(const ScaraPhysical& s) {
  const double m34 = s.m3 + s.m4;
  return ScaraLumped{
      s.I1 + s.I2 + s.I3 + s.I4 + s.m1 * s.x1 * s.x1 + s.m2 * (s.x2 * s.x2 + s.a1 * s.a1) +
          m34 * (s.a1 * s.a1 + s.a2 * s.a2),
      2.0 * s.a1 * (s.x2 * s.m2 + s.a2 * m34),
      s.I2 + s.I3 + s.I4 + s.m2 * s.x2 * s.x2 + s.a2 * s.a2 * m34,
      m34,
      s.I4,
      s.g,
      s.a1,
      s.a2};
}

template <class Scalar_>
class Scara {
 public:
  using Scalar = Scalar_;
  static constexpr int kDof = 4;
  using Vector = Vec<Scalar, kDof>;
  using Matrix = SquareMat<Scalar, kDof>;
  static constexpr JointType kJointTypes[kDof] = {JointType::kRevolute, JointType::kRevolute,
                                                  JointType::kPrismatic, JointType::kRevolute};

  // M^-1 b in closed form for this M's structure (core/inertia_solver.hpp).
  using InertiaSolver = ScaraInertiaSolver<Scalar>;

  // Per-step workspace (Pinocchio style): the trigonometry of the current q.
  struct Data {
    Scalar c2{}, s2{};
  };

  explicit Scara(const ScaraLumped& p = lumped(ScaraPhysical{}))
      : p1_(from_double<Scalar>(p.p1)),
        p2_(from_double<Scalar>(p.p2)),
        half_p2_(from_double<Scalar>(0.5 * p.p2)),
        p3_(from_double<Scalar>(p.p3)),
        p4_(from_double<Scalar>(p.p4)),
        p5_(from_double<Scalar>(p.p5)),
        p4_g_(from_double<Scalar>(p.p4 * p.g)),
        a1_(from_double<Scalar>(p.a1)),
        a2_(from_double<Scalar>(p.a2)),
        lumped_(p) {}

  const ScaraLumped& lumped_parameters() const { return lumped_; }

  // Fills data with sin/cos of q2; must precede mass_matrix / nonlinear_effects at a new q.
  void update_configuration(Data& data, const Vector& q) const {
    const SinCosPair<Scalar> t2 = sin_cos(q(1));
    data.c2 = t2.cos;
    data.s2 = t2.sin;
  }

  void mass_matrix(const Data& d, Matrix& m) const {
    const Scalar off = p3_ + half_p2_ * d.c2;
    const Scalar zero(0);
    m << p1_ + p2_ * d.c2, off, zero, -p5_,
         off, p3_, zero, -p5_,
         zero, zero, p4_, zero,
         -p5_, -p5_, zero, p5_;
  }

  // n = C(q, qd) qd + G(q).
  void nonlinear_effects(const Data& d, const Vector& qd, Vector& n) const {
    const Scalar h = half_p2_ * d.s2;  // p2 s2 / 2
    n(0) = -(h * qd(1)) * (qd(0) + qd(0) + qd(1));
    n(1) = (h * qd(0)) * qd(0);
    n(2) = -p4_g_;
    n(3) = Scalar(0);
  }

  void gravity(Vector& g) const {
    g << Scalar(0), Scalar(0), -p4_g_, Scalar(0);
  }

  // The paper's C matrix of (59) (gives the right C qd, but C + C^T != Mdot: see errata).
  void coriolis_matrix_paper(const Data& d, const Vector& qd, Matrix& c) const {
    const Scalar ps = p2_ * d.s2;
    const Scalar h = half_p2_ * d.s2;
    c.setZero();
    c(0, 0) = -ps * qd(1);
    c(0, 1) = -h * qd(1);
    c(1, 0) = h * qd(0);
  }

  // Geometric Jacobian (61) in [vx, vy, vz, wz] with respect to the base frame, with the
  // errata's sign of J(wz, q4): -1, as the paper's own (59) implies (docs/paper-errata.md).
  void jacobian(const Vector& q, Matrix& j) const {
    const SinCosPair<Scalar> t1 = sin_cos(q(0)), t12 = sin_cos(Scalar(q(0) + q(1)));
    const Scalar s1 = t1.sin, c1 = t1.cos, s12 = t12.sin, c12 = t12.cos;
    const Scalar zero(0), one(1);
    j << -a1_ * s1 - a2_ * s12, -a2_ * s12, zero, zero,
         a1_ * c1 + a2_ * c12, a2_ * c12, zero, zero,
         zero, zero, -one, zero,
         one, one, zero, -one;
  }

 private:
  Scalar p1_, p2_, half_p2_, p3_, p4_, p5_, p4_g_, a1_, a2_;
  ScaraLumped lumped_;
};

}  // namespace nldo::model
