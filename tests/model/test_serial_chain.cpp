// SerialChain: closed-form SCARA, analytic small chains, structural properties of M and C,
// power balance along simulated trajectories, float vs double, validation.
#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <string>

#include "nldo/model/puma560.hpp"
#include "nldo/model/scara.hpp"
#include "nldo/model/scara_chain.hpp"
#include "nldo/model/serial_chain.hpp"
#include "test_chains.hpp"

namespace {

using nldo::JointType;
using nldo::Vec;
using nldo::SquareMat;
using nldo::model::ChainDescription;
using nldo::model::ChainError;
using nldo::model::SerialChain;
using nldo::test::max_abs;
using nldo::test::Sampler;

constexpr double kEps = std::numeric_limits<double>::epsilon();

// The decompositions below run on chains of 4, 6 and 7 joints. Eigen's LLT and
// SelfAdjointEigenSolver are the heaviest templates of this file to instantiate, so they take
// one matrix type for every size: dynamic size in fixed storage (no heap, as EIGEN_NO_MALLOC
// demands), the same algorithms as the fixed-size types.
using SmallMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, 8, 8>;
using SmallVector = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, 8, 1>;

std::string sci(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3e", v);
  return buf;
}

// Evaluates M, n = C qd + G and G of a chain at (q, qd).
template <int N>
struct Eval {
  SquareMat<double, N> M;
  Vec<double, N> n, g;
};

template <int N>
Eval<N> evaluate(const SerialChain<N, double>& chain,
                 const typename SerialChain<N, double>::Vector& q,
                 const typename SerialChain<N, double>::Vector& qd) {
  typename SerialChain<N, double>::Data d{};
  Eval<N> e;
  chain.update_configuration(d, q);
  chain.mass_matrix(d, e.M);
  chain.nonlinear_effects(d, qd, e.n);
  chain.gravity(d, e.g);
  return e;
}

// ---------------------------------------------------------------------------------------------
// The SCARA as a general chain reproduces the closed form of (59)-(61).

// Tolerance: both sides evaluate each entry with a few tens of rounded operations on numbers
// no larger than the entry scale (|M| <= 14 kg m^2, |n| <= 80 N m here), so their difference
// is a few hundred eps times the scale; 1e-13 relative (~450 eps) bounds it with margin and is
// ~1e-12 absolute. A wrong parameter or a missing term shows up at >= 1e-3.
TEST(ScaraChain, ReproducesClosedFormMassNonlinearAndGravity) {
  const nldo::model::ScaraPhysical phys{};
  const auto desc = nldo::model::scara_chain_description(phys);
  const SerialChain<4, double> chain(desc);
  const nldo::model::Scara<double> scara(nldo::model::lumped(phys));
  Sampler<4> s(desc, 1);
  for (int trial = 0; trial < 500; ++trial) {
    const Vec<double, 4> q = s.position(), qd = s.velocity();
    const Eval<4> e = evaluate(chain, q, qd);
    nldo::model::Scara<double>::Data sd{};
    nldo::model::Scara<double>::Matrix M_ref;
    nldo::model::Scara<double>::Vector n_ref, g_ref;
    scara.update_configuration(sd, q);
    scara.mass_matrix(sd, M_ref);
    scara.nonlinear_effects(sd, qd, n_ref);
    scara.gravity(g_ref);
    const double tol_m = 1e-13 * max_abs(M_ref);
    const double tol_n = 1e-13 * max_abs(n_ref);
    ASSERT_LE(max_abs(e.M - M_ref), tol_m) << "q = " << q.transpose();
    ASSERT_LE(max_abs(e.n - n_ref), tol_n) << "q = " << q.transpose() << " qd = " << qd.transpose();
    ASSERT_LE(max_abs(e.g - g_ref), 1e-13 * max_abs(g_ref));
  }
}

// The lumped parameters p1..p5 of (60), read back from M at q2 = 0:
//   M11 = p1 + p2, M12 = p3 + p2/2, M22 = p3, M33 = p4, M44 = p5, M14 = M24 = -p5.
TEST(ScaraChain, LumpedParametersComeOutExactly) {
  nldo::model::ScaraPhysical phys{};
  phys.m1 = 11.0;  // not the defaults, so no coincidence hides a swapped parameter
  phys.x1 = 0.21;
  phys.I3 = 0.07;
  phys.a2 = 0.45;
  const SerialChain<4, double> chain(nldo::model::scara_chain_description(phys));
  const nldo::model::ScaraLumped p = nldo::model::lumped(phys);
  const Eval<4> e = evaluate(chain, Vec<double, 4>(0.7, 0.0, 0.1, -0.4), Vec<double, 4>::Zero());
  const double tol = 1e-13 * (p.p1 + p.p2);  // see ReproducesClosedForm...
  const double p2 = 2.0 * (e.M(0, 1) - e.M(1, 1));
  EXPECT_NEAR(p2, p.p2, tol);
  EXPECT_NEAR(e.M(0, 0) - p2, p.p1, tol);
  EXPECT_NEAR(e.M(1, 1), p.p3, tol);
  EXPECT_NEAR(e.M(2, 2), p.p4, tol);
  EXPECT_NEAR(e.M(3, 3), p.p5, tol);
  EXPECT_NEAR(e.M(0, 3), -p.p5, tol);
  EXPECT_NEAR(e.M(1, 3), -p.p5, tol);
  EXPECT_NEAR(e.M(0, 2), 0.0, tol);
  EXPECT_NEAR(e.g(2), -p.p4 * p.g, 1e-13 * p.p4 * p.g);
}

// ---------------------------------------------------------------------------------------------
// Analytic small chains: a 2R arm in a vertical plane (gravity torques) and a 1P lift.

TEST(SerialChainAnalytic, TwoLinkVerticalArm) {
  const double m1 = 2.0, m2 = 1.5, l1 = 0.6, c1 = 0.3, c2 = 0.25, I1 = 0.07, I2 = 0.04, g = 9.81;
  ChainDescription<2> d{};
  d.gravity = nldo::model::Vector3d{0.0, -g, 0.0};  // the arm moves in the x-y plane, y up
  for (int i = 0; i < 2; ++i) {
    d.links[i].mass = i == 0 ? m1 : m2;
    d.links[i].com = nldo::model::Vector3d{i == 0 ? c1 : c2, 0.0, 0.0};
    const double izz = i == 0 ? I1 : I2;
    d.links[i].inertia = nldo::model::InertiaTensor{0.6 * izz, 0.6 * izz, izz};
    d.links[i].position_min = -3.0;
    d.links[i].position_max = 3.0;
    d.links[i].velocity_max = 3.0;
  }
  d.links[1].a = l1;
  ASSERT_EQ(nldo::model::validate(d), ChainError::kNone);
  const SerialChain<2, double> chain(d);
  Sampler<2> s(d, 2);
  for (int trial = 0; trial < 100; ++trial) {
    const Vec<double, 2> q = s.position(), qd = s.velocity();
    const Eval<2> e = evaluate(chain, q, qd);
    // Spong, Hutchinson & Vidyasagar, Robot Modeling and Control, sec. 7.4.
    const double cq2 = std::cos(q(1)), sq2 = std::sin(q(1));
    const double d11 = m1 * c1 * c1 + m2 * (l1 * l1 + c2 * c2 + 2 * l1 * c2 * cq2) + I1 + I2;
    const double d12 = m2 * (c2 * c2 + l1 * c2 * cq2) + I2;
    const double d22 = m2 * c2 * c2 + I2;
    const double hh = -m2 * l1 * c2 * sq2;
    const double g1 = (m1 * c1 + m2 * l1) * g * std::cos(q(0)) + m2 * c2 * g * std::cos(q(0) + q(1));
    const double g2 = m2 * c2 * g * std::cos(q(0) + q(1));
    const double n1 = 2 * hh * qd(0) * qd(1) + hh * qd(1) * qd(1) + g1;
    const double n2 = -hh * qd(0) * qd(0) + g2;
    const double tol = 1e-13 * 40.0;  // |n| <= 40 N m; see the SCARA tolerance argument
    EXPECT_NEAR(e.M(0, 0), d11, tol);
    EXPECT_NEAR(e.M(0, 1), d12, tol);
    EXPECT_NEAR(e.M(1, 1), d22, tol);
    EXPECT_NEAR(e.g(0), g1, tol);
    EXPECT_NEAR(e.g(1), g2, tol);
    EXPECT_NEAR(e.n(0), n1, tol);
    EXPECT_NEAR(e.n(1), n2, tol);
  }
}

TEST(SerialChainAnalytic, PrismaticLiftAgainstGravity) {
  ChainDescription<1> d{};
  d.links[0].type = JointType::kPrismatic;
  d.links[0].mass = 3.0;
  d.links[0].com = nldo::model::Vector3d{0.1, 0.2, 0.3};
  d.links[0].inertia = nldo::model::InertiaTensor{0.01, 0.01, 0.01};
  d.links[0].position_min = -1.0;
  d.links[0].position_max = 1.0;
  d.links[0].velocity_max = 1.0;
  ASSERT_EQ(nldo::model::validate(d), ChainError::kNone);
  const SerialChain<1, double> up(d);
  d.links[0].axis_sign = -1.0;
  const SerialChain<1, double> down(d);
  const Vec<double, 1> q(0.4), qd(0.7);
  const Eval<1> eu = evaluate(up, q, qd), ed = evaluate(down, q, qd);
  EXPECT_NEAR(eu.M(0, 0), 3.0, 4 * kEps);
  EXPECT_NEAR(eu.g(0), 3.0 * 9.81, 64 * kEps);  // lifting along +z needs +m g
  EXPECT_NEAR(ed.g(0), -3.0 * 9.81, 64 * kEps);  // q along -z: gravity helps
  EXPECT_NEAR(eu.n(0), eu.g(0), 64 * kEps);      // a sliding body has no velocity terms
}

// ---------------------------------------------------------------------------------------------
// Structural properties on the PUMA 560, the SCARA chain and the 7-DOF mixed chain.

template <int N>
void expect_spd(const ChainDescription<N>& desc, unsigned seed) {
  const SerialChain<N, double> chain(desc);
  Sampler<N> s(desc, seed);
  double worst = std::numeric_limits<double>::infinity();
  for (int trial = 0; trial < 300; ++trial) {
    const Vec<double, N> q = s.position();
    const Eval<N> e = evaluate(chain, q, Vec<double, N>::Zero());
    ASSERT_EQ(max_abs(e.M - e.M.transpose()), 0.0);  // both triangles receive the same value
    const SmallMatrix m = e.M;
    const Eigen::LLT<SmallMatrix> llt(m);
    ASSERT_EQ(llt.info(), Eigen::Success) << "q = " << q.transpose();
    const Eigen::SelfAdjointEigenSolver<SmallMatrix> eig(m);
    // The eigensolver's error is ~N eps |M|: demand a margin far above it.
    ASSERT_GT(eig.eigenvalues()(0), 1e3 * N * kEps * max_abs(e.M)) << "q = " << q.transpose();
    worst = std::min(worst, eig.eigenvalues()(0));
  }
  ::testing::Test::RecordProperty("min_eigenvalue_N" + std::to_string(N), sci(worst));
}

TEST(SerialChainProperties, MassMatrixSymmetricPositiveDefinite) {
  expect_spd(nldo::model::puma560_description(), 3);
  expect_spd(nldo::model::scara_chain_description(nldo::model::ScaraPhysical{}), 4);
  expect_spd(nldo::test::mixed7_description(), 5);
}

template <int N>
SquareMat<double, N> mass_at(const SerialChain<N, double>& chain,
                             const typename SerialChain<N, double>::Vector& q) {
  typename SerialChain<N, double>::Data d{};
  SquareMat<double, N> M;
  chain.update_configuration(d, q);
  chain.mass_matrix(d, M);
  return M;
}

// Mdot along qd by central differences: Mdot ~ (M(q + h qd) - M(q - h qd)) / 2h, h = 1e-5.
// Error = truncation h^2/6 |d3M/dt3| + rounding. Along q(t) = q + t qd every entry of M is a
// trigonometric polynomial of frequency <= 2 in each joint angle (M is quadratic in the link
// rotations), so d/dt brings at most a factor 2 |qd|_1 per derivative; a safety factor of 10
// covers coefficients whose absolute sum exceeds |M|max (cancellations) and the prismatic
// (polynomial) entries. Rounding: each M entry carries ~100 eps |M| absolute error, divided by
// 2h. The tolerance is that bound: ~(2e-7 .. 1e-9) |M| for the chains here, while a wrong C
// leaves ~|Mdot| ~ |qd| |M|.
double fd_mdot_tolerance(double m_scale, double qd_l1) {
  const double h = 1e-5;
  const double w = 2.0 * qd_l1;
  return 10.0 * ((h * h / 6.0) * w * w * w + 100.0 * kEps / h) * m_scale;
}

template <int N>
SquareMat<double, N> fd_mdot(const SerialChain<N, double>& chain, const Vec<double, N>& q,
                             const Vec<double, N>& qd) {
  const double h = 1e-5;
  return (mass_at(chain, Vec<double, N>(q + h * qd)) - mass_at(chain, Vec<double, N>(q - h * qd))) /
         (2.0 * h);
}

template <int N>
void expect_skew(const ChainDescription<N>& desc, unsigned seed) {
  const SerialChain<N, double> chain(desc);
  Sampler<N> s(desc, seed);
  for (int trial = 0; trial < 100; ++trial) {
    const Vec<double, N> q = s.position(), qd = s.velocity();
    typename SerialChain<N, double>::Data d{};
    SquareMat<double, N> M, C;
    Vec<double, N> n, g;
    chain.update_configuration(d, q);
    chain.mass_matrix(d, M);
    chain.coriolis_matrix(d, qd, C);
    chain.nonlinear_effects(d, qd, n);
    chain.gravity(d, g);
    const SquareMat<double, N> S = fd_mdot(chain, q, qd) - 2.0 * C;
    const double tol = fd_mdot_tolerance(max_abs(M), qd.template lpNorm<1>());
    ASSERT_LE(max_abs(S + S.transpose()), 2.0 * tol) << "q = " << q.transpose();
    // And it is a Coriolis matrix of this model: C qd = n - G (same recursion depth as
    // RNEA, so the rounding argument of the SCARA test applies).
    ASSERT_LE(max_abs(C * qd - (n - g)), 1e-12 * (max_abs(n - g) + max_abs(M))) << "q = " << q.transpose();
  }
}

TEST(SerialChainProperties, MdotMinus2CSkewSymmetric) {
  expect_skew(nldo::model::puma560_description(), 6);
  expect_skew(nldo::model::scara_chain_description(nldo::model::ScaraPhysical{}), 7);
  expect_skew(nldo::test::mixed7_description(), 8);
}

// Negative control for the skew test: the paper's printed SCARA C (scara.hpp documents that
// C + C^T != Mdot for it) must fail the same check, so the check has teeth.
TEST(SerialChainProperties, SkewCheckRejectsThePapersCoriolisMatrix) {
  const nldo::model::ScaraPhysical phys{};
  const SerialChain<4, double> chain(nldo::model::scara_chain_description(phys));
  const nldo::model::Scara<double> scara(nldo::model::lumped(phys));
  const Vec<double, 4> q(0.3, 1.1, 0.1, 0.2), qd(1.0, -0.8, 0.2, 0.5);
  nldo::model::Scara<double>::Data sd{};
  nldo::model::Scara<double>::Matrix C_paper;
  scara.update_configuration(sd, q);
  scara.coriolis_matrix_paper(sd, qd, C_paper);
  const SquareMat<double, 4> S = fd_mdot(chain, q, qd) - 2.0 * C_paper;
  const double tol = fd_mdot_tolerance(max_abs(mass_at(chain, q)), qd.lpNorm<1>());
  EXPECT_GT(max_abs(S + S.transpose()), 1e3 * tol);
}

template <int N>
void expect_inverse_dynamics(const ChainDescription<N>& desc, unsigned seed) {
  const SerialChain<N, double> chain(desc);
  Sampler<N> s(desc, seed);
  for (int trial = 0; trial < 200; ++trial) {
    const Vec<double, N> q = s.position(), qd = s.velocity(), qdd = s.uniform(-5.0, 5.0);
    typename SerialChain<N, double>::Data d{};
    SquareMat<double, N> M;
    Vec<double, N> n, tau;
    chain.update_configuration(d, q);
    chain.mass_matrix(d, M);
    chain.nonlinear_effects(d, qd, n);
    chain.inverse_dynamics(d, qd, qdd, tau);
    const Vec<double, N> ref = M * qdd + n;
    // Rounding only (two recursions of depth N): see the SCARA tolerance argument.
    ASSERT_LE(max_abs(tau - ref), 1e-13 * (max_abs(M) * 5.0 + max_abs(n)))
        << "q = " << q.transpose();
  }
}

TEST(SerialChainProperties, InverseDynamicsEqualsMqddPlusN) {
  expect_inverse_dynamics(nldo::model::puma560_description(), 9);
  expect_inverse_dynamics(nldo::model::scara_chain_description(nldo::model::ScaraPhysical{}), 10);
  expect_inverse_dynamics(nldo::test::mixed7_description(), 11);
}

// ---------------------------------------------------------------------------------------------
// Power balance along a simulated trajectory: with tau = G(q) + u(t) and no friction,
//   d/dt (qd^T M qd / 2) = qd^T (tau - G) = qd^T u,
// so KE(T) - KE(0) = W(T) = integral of qd^T u. The state (q, qd, W) is integrated with RK4;
// the residual KE(T) - KE(0) - W(T) is then the integrator's global error, O(h^4). The test
// asserts it is small AND that halving h divides it by at least 8 (RK4: 16): a modelling
// inconsistency between M and C qd would leave an O(1) residual that does not shrink with h.

template <int N>
struct Simulation {
  const SerialChain<N, double>& chain;
  double nonlinear_scale = 1.0;  // 1: the model; != 1 corrupts C qd (negative control)

  // u_i = 0.5 M_ii(q) sin(w_i t + phi_i): accelerations of ~0.5 rad/s^2 on every joint, so the
  // PUMA's light wrist is not spun up by a torque sized for its shoulder.
  Vec<double, N> drive(double t, const SquareMat<double, N>& M) const {
    Vec<double, N> u;
    for (int i = 0; i < N; ++i) u(i) = 0.5 * M(i, i) * std::sin((1.3 + 0.4 * i) * t + 0.2 * i);
    return u;
  }

  // x = (q, qd, W)
  Vec<double, 2 * N + 1> f(double t, const Vec<double, 2 * N + 1>& x) const {
    const Vec<double, N> q = x.template head<N>(), qd = x.template segment<N>(N);
    typename SerialChain<N, double>::Data d{};
    SquareMat<double, N> M;
    Vec<double, N> n, g;
    chain.update_configuration(d, q);
    chain.mass_matrix(d, M);
    chain.nonlinear_effects(d, qd, n);
    chain.gravity(d, g);
    const Vec<double, N> u = drive(t, M);
    const Vec<double, N> tau = g + u;
    const Vec<double, N> n_used = g + nonlinear_scale * (n - g);
    Vec<double, 2 * N + 1> dx;
    dx.template head<N>() = qd;
    const SmallVector rhs = tau - n_used;
    dx.template segment<N>(N) = Eigen::LLT<SmallMatrix>(SmallMatrix(M)).solve(rhs);
    dx(2 * N) = qd.dot(u);
    return dx;
  }

  double kinetic(const Vec<double, 2 * N + 1>& x) const {
    const Vec<double, N> q = x.template head<N>(), qd = x.template segment<N>(N);
    return 0.5 * qd.dot(mass_at(chain, q) * qd);
  }

  // |KE(T) - KE(0) - W(T)| after integrating to T with step h.
  double residual(const Vec<double, N>& q0, const Vec<double, N>& qd0, double T, double h) const {
    Vec<double, 2 * N + 1> x;
    x << q0, qd0, 0.0;
    const double ke0 = kinetic(x);
    const int steps = static_cast<int>(std::lround(T / h));
    double t = 0.0;
    for (int k = 0; k < steps; ++k) {
      const auto k1 = f(t, x);
      const auto k2 = f(t + h / 2, Vec<double, 2 * N + 1>(x + (h / 2) * k1));
      const auto k3 = f(t + h / 2, Vec<double, 2 * N + 1>(x + (h / 2) * k2));
      const auto k4 = f(t + h, Vec<double, 2 * N + 1>(x + h * k3));
      x += (h / 6) * (k1 + 2 * k2 + 2 * k3 + k4);
      t += h;
    }
    return std::abs(kinetic(x) - ke0 - x(2 * N));
  }
};

template <int N>
void expect_power_balance(const ChainDescription<N>& desc, const Vec<double, N>& q0,
                          const Vec<double, N>& qd0) {
  const SerialChain<N, double> chain(desc);
  const Simulation<N> sim{chain};
  const double T = 1.0;
  const double coarse = sim.residual(q0, qd0, T, 4e-3);
  const double fine = sim.residual(q0, qd0, T, 2e-3);
  Simulation<N> broken{chain, 0.9};
  const double corrupted = broken.residual(q0, qd0, T, 2e-3);
  ::testing::Test::RecordProperty("residual_h4e-3_N" + std::to_string(N), sci(coarse));
  ::testing::Test::RecordProperty("residual_h2e-3_N" + std::to_string(N), sci(fine));
  ::testing::Test::RecordProperty("residual_corrupted_N" + std::to_string(N), sci(corrupted));
  // Energy scale: KE(0) plus the work done, of order 1 J here.
  EXPECT_LT(fine, 1e-8) << "coarse " << coarse;
  // Order check, unless both are already near the rounding floor (~1e-13 over 500 steps).
  if (coarse > 1e-12) {
    EXPECT_LT(fine, coarse / 8.0) << "coarse " << coarse << " fine " << fine;
  }
  EXPECT_GT(corrupted, 1e3 * std::max(fine, 1e-12)) << "negative control did not fail";
}

TEST(SerialChainProperties, PowerBalanceAlongRk4Trajectories) {
  {
    Vec<double, 6> q0, qd0;
    q0 << 0.2, -0.8, 1.1, 0.3, -0.6, 0.4;
    qd0 << 0.8, -0.6, 0.9, 1.5, -1.2, 2.0;
    expect_power_balance(nldo::model::puma560_description(), q0, qd0);
  }
  {
    const Vec<double, 4> q0(0.1, 0.9, 0.1, 0.0), qd0(1.2, -1.5, 0.3, 2.0);
    expect_power_balance(nldo::model::scara_chain_description(nldo::model::ScaraPhysical{}), q0, qd0);
  }
  {
    Vec<double, 7> q0, qd0;
    q0 << 0.3, 0.05, -0.4, 0.8, 0.1, -1.0, 0.5;
    qd0 << 1.0, 0.2, -1.2, 0.9, -0.3, 1.5, -1.1;
    expect_power_balance(nldo::test::mixed7_description(), q0, qd0);
  }
}

// ---------------------------------------------------------------------------------------------
// float vs double. The float chain sees float-rounded parameters and q (relative error
// u = 2^-24 = 6e-8 each) and rounds each of the ~10 operations per recursion level, over
// N = 6 levels outwards and inwards: ~150 roundings on an entry, each bounded by u times the
// magnitude of the partial sums. Partial sums are bounded by the scale
// |M|max (for M) and |G|max + |C qd|max (for n), with lever arms < 1 m and cos/sin <= 1.
// Sensitivity to the rounding of q (|q| <= 4.7 rad -> 2.8e-7 rad) adds |dM/dq| dq <= |M| 3e-7.
// Bound: 150 u + 3e-7 ~ 1.2e-5 of the scale; the assertion uses 2e-5.
TEST(SerialChainFloat, AgreesWithDoubleWithinRoundingBound) {
  const auto desc = nldo::model::puma560_description();
  const SerialChain<6, double> cd(desc);
  const SerialChain<6, float> cf(desc);
  Sampler<6> s(desc, 12);
  double worst_m = 0.0, worst_n = 0.0;
  for (int trial = 0; trial < 300; ++trial) {
    const Vec<double, 6> q = s.position(), qd = s.velocity();
    const Eval<6> e = evaluate(cd, q, qd);
    SerialChain<6, float>::Data d{};
    SquareMat<float, 6> Mf;
    Vec<float, 6> nf;
    cf.update_configuration(d, q.cast<float>());
    cf.mass_matrix(d, Mf);
    cf.nonlinear_effects(d, qd.cast<float>(), nf);
    const double m_scale = max_abs(e.M);
    const double n_scale = max_abs(e.g) + max_abs(Vec<double, 6>(e.n - e.g));
    const double em = max_abs(SquareMat<double, 6>(Mf.cast<double>() - e.M)) / m_scale;
    const double en = max_abs(Vec<double, 6>(nf.cast<double>() - e.n)) / n_scale;
    worst_m = std::max(worst_m, em);
    worst_n = std::max(worst_n, en);
    ASSERT_LE(em, 2e-5) << "q = " << q.transpose();
    ASSERT_LE(en, 2e-5) << "q = " << q.transpose();
  }
  ::testing::Test::RecordProperty("worst_relative_M", sci(worst_m));
  ::testing::Test::RecordProperty("worst_relative_n", sci(worst_n));
}

// ---------------------------------------------------------------------------------------------
// The PUMA chain is really spatial.

TEST(Puma560Chain, IsNotPlanar) {
  const auto desc = nldo::model::puma560_description();
  const SerialChain<6, double> chain(desc);
  Vec<double, 6> q;
  q << 0.4, -0.7, 1.2, 0.5, -0.8, 0.3;
  const Eval<6> e = evaluate(chain, q, Vec<double, 6>::Zero());
  // Axis 1 is vertical: no gravity torque on it; shoulder and elbow carry the arm's weight.
  EXPECT_NEAR(e.g(0), 0.0, 1e-13 * max_abs(e.g));
  EXPECT_GT(std::abs(e.g(1)), 5.0);
  EXPECT_GT(std::abs(e.g(2)), 1.0);
  EXPECT_GT(std::abs(e.g(4)), 1e-3);  // the wrist pitch carries links 5-6 off its axis
  // Rotating about the vertical axis 1 leaves G and M unchanged...
  Vec<double, 6> q_turned = q;
  q_turned(0) += 1.9;
  const Eval<6> et = evaluate(chain, q_turned, Vec<double, 6>::Zero());
  EXPECT_LE(max_abs(et.g - e.g), 1e-12 * max_abs(e.g));
  EXPECT_LE(max_abs(et.M - e.M), 1e-12 * max_abs(e.M));
  // ...but turning the waist flings the arm outwards: q1dot^2 loads the shoulder (a planar
  // model of joints 2-3 would not couple them), and M couples joint 1 with joints 2..6.
  Vec<double, 6> qd = Vec<double, 6>::Zero();
  qd(0) = 1.5;
  const Eval<6> ev = evaluate(chain, q, qd);
  EXPECT_GT(std::abs(ev.n(1) - ev.g(1)), 1e-2);
  EXPECT_GT(std::abs(e.M(0, 1)), 1e-2);
  EXPECT_GT(std::abs(e.M(0, 3)), 1e-5);
}

// Link 1's m, Ixx, Iyy are placeholders (see puma560.hpp): they must not change M, C or G.
TEST(Puma560Chain, Link1PlaceholdersAreDynamicallyInvisible) {
  auto desc = nldo::model::puma560_description();
  const SerialChain<6, double> ref(desc);
  desc.links[0].mass = 7.5;
  desc.links[0].inertia.xx = 0.9;
  desc.links[0].inertia.yy = 0.6;
  ASSERT_EQ(nldo::model::validate(desc), ChainError::kNone);
  const SerialChain<6, double> other(desc);
  Sampler<6> s(desc, 13);
  for (int trial = 0; trial < 50; ++trial) {
    const Vec<double, 6> q = s.position(), qd = s.velocity();
    const Eval<6> a = evaluate(ref, q, qd), b = evaluate(other, q, qd);
    // Exactly: the placeholders only ever meet exact zeros (COM on axis 1, w1 || z1).
    ASSERT_EQ(max_abs(a.M - b.M), 0.0);
    ASSERT_EQ(max_abs(a.n - b.n), 0.0);
  }
}

// Flipping every axis sign is the change of variables q' = -q, tau' = -tau:
//   M'(q) = M(-q),  n'(q, qd) = -n(-q, -qd).
TEST(SerialChainProperties, AxisSignIsAChangeOfVariables) {
  auto desc = nldo::test::mixed7_description();
  const SerialChain<7, double> chain(desc);
  for (auto& l : desc.links) l.axis_sign = -l.axis_sign;
  const SerialChain<7, double> flipped(desc);
  Sampler<7> s(desc, 14);
  for (int trial = 0; trial < 50; ++trial) {
    const Vec<double, 7> q = s.uniform(-0.2, 0.2), qd = s.uniform(-1.0, 1.0);
    const Eval<7> a = evaluate(chain, q, qd);
    const Eval<7> b = evaluate(flipped, Vec<double, 7>(-q), Vec<double, 7>(-qd));
    // sign * (-q) == -(sign * q) exactly, so the same rounded operations happen.
    ASSERT_LE(max_abs(a.M - b.M), 4 * kEps * max_abs(a.M));
    ASSERT_LE(max_abs(Vec<double, 7>(a.n + b.n)), 4 * kEps * max_abs(a.n));
  }
}

TEST(SerialChain, AccessorsReflectTheDescription) {
  const auto desc = nldo::test::mixed7_description();
  const SerialChain<7, double> chain(desc);
  for (int i = 0; i < 7; ++i) {
    EXPECT_EQ(chain.joint_type(i), desc.links[i].type);
    EXPECT_EQ(chain.position_min()(i), desc.links[i].position_min);
    EXPECT_EQ(chain.position_max()(i), desc.links[i].position_max);
    EXPECT_EQ(chain.velocity_max()(i), desc.links[i].velocity_max);
  }
  EXPECT_EQ(chain.joint_type(1), JointType::kPrismatic);
  static_assert(SerialChain<7, double>::kDof == 7);
}

// ---------------------------------------------------------------------------------------------
// Validation: every bad field has its own code and names its link.

struct Corruption {
  const char* name;
  void (*apply)(nldo::model::LinkDescription&);
  ChainError expected;
};

TEST(ChainValidation, EachBadFieldHasItsOwnCode) {
  const Corruption cases[] = {
      {"nan alpha", [](auto& l) { l.alpha = std::numeric_limits<double>::quiet_NaN(); }, ChainError::kNonFinite},
      {"inf d", [](auto& l) { l.d = std::numeric_limits<double>::infinity(); }, ChainError::kNonFinite},
      {"nan com", [](auto& l) { l.com.y = std::numeric_limits<double>::quiet_NaN(); }, ChainError::kNonFinite},
      {"inf inertia", [](auto& l) { l.inertia.xz = -std::numeric_limits<double>::infinity(); }, ChainError::kNonFinite},
      {"nan limit", [](auto& l) { l.position_max = std::numeric_limits<double>::quiet_NaN(); }, ChainError::kNonFinite},
      {"sign 0.5", [](auto& l) { l.axis_sign = 0.5; }, ChainError::kInvalidAxisSign},
      {"sign 0", [](auto& l) { l.axis_sign = 0.0; }, ChainError::kInvalidAxisSign},
      {"bad type", [](auto& l) { l.type = static_cast<JointType>(7); }, ChainError::kInvalidJointType},
      {"zero mass", [](auto& l) { l.mass = 0.0; }, ChainError::kNonPositiveMass},
      {"negative mass", [](auto& l) { l.mass = -1.0; }, ChainError::kNonPositiveMass},
      {"zero Ixx", [](auto& l) { l.inertia.xx = 0.0; }, ChainError::kInertiaNotPositiveDefinite},
      {"indefinite", [](auto& l) { l.inertia.xy = l.inertia.xx + l.inertia.yy; }, ChainError::kInertiaNotPositiveDefinite},
      {"triangle", [](auto& l) { l.inertia.zz = 2.5 * (l.inertia.xx + l.inertia.yy); }, ChainError::kInertiaTriangleInequality},
      {"min == max", [](auto& l) { l.position_min = l.position_max; }, ChainError::kInvertedPositionLimits},
      {"min > max", [](auto& l) { l.position_min = l.position_max + 1.0; }, ChainError::kInvertedPositionLimits},
      {"zero velocity limit", [](auto& l) { l.velocity_max = 0.0; }, ChainError::kNonPositiveVelocityLimit},
      {"negative velocity limit", [](auto& l) { l.velocity_max = -2.0; }, ChainError::kNonPositiveVelocityLimit},
  };
  for (const Corruption& c : cases) {
    for (int link = 0; link < 6; ++link) {
      auto desc = nldo::model::puma560_description();
      c.apply(desc.links[link]);
      int bad = -2;
      EXPECT_EQ(nldo::model::validate(desc, &bad), c.expected) << c.name << " on link " << link;
      EXPECT_EQ(bad, link) << c.name;
    }
  }
  auto desc = nldo::model::puma560_description();
  int bad = -2;
  EXPECT_EQ(nldo::model::validate(desc, &bad), ChainError::kNone);
  EXPECT_EQ(bad, -1);
  desc.gravity.z = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(nldo::model::validate(desc, &bad), ChainError::kNonFinite);
  EXPECT_EQ(bad, -1);
  // The first faulty link is reported.
  desc = nldo::model::puma560_description();
  desc.links[4].mass = 0.0;
  desc.links[2].velocity_max = 0.0;
  EXPECT_EQ(nldo::model::validate(desc, &bad), ChainError::kNonPositiveVelocityLimit);
  EXPECT_EQ(bad, 2);
}

TEST(ChainValidation, ToStringIsDistinctPerCode) {
  const ChainError all[] = {ChainError::kNone,
                            ChainError::kNonFinite,
                            ChainError::kInvalidAxisSign,
                            ChainError::kInvalidJointType,
                            ChainError::kNonPositiveMass,
                            ChainError::kInertiaNotPositiveDefinite,
                            ChainError::kInertiaTriangleInequality,
                            ChainError::kInvertedPositionLimits,
                            ChainError::kNonPositiveVelocityLimit};
  for (ChainError a : all) {
    EXPECT_STRNE(nldo::model::to_string(a), "unknown");
    for (ChainError b : all)
      if (a != b) {
        EXPECT_STRNE(nldo::model::to_string(a), nldo::model::to_string(b));
      }
  }
  EXPECT_STREQ(nldo::model::to_string(static_cast<ChainError>(200)), "unknown");
}

TEST(ChainValidation, ThinDiscOnTheTriangleBoundaryIsAccepted) {
  auto desc = nldo::model::puma560_description();
  desc.links[3].inertia = nldo::model::InertiaTensor{0.05, 0.05, 0.1};  // Izz = Ixx + Iyy
  EXPECT_EQ(nldo::model::validate(desc), ChainError::kNone);
  desc.links[3].inertia.zz = 0.1 * (1.0 + 1e-9);
  EXPECT_EQ(nldo::model::validate(desc), ChainError::kInertiaTriangleInequality);
}

// ---------------------------------------------------------------------------------------------
// The constant DH trigonometry (detail::constant_sin_cos, libm-free): a twist or offset moved by
// whole turns gives the same arm. Tolerance: the shifted angle alpha + 2 pi K is itself rounded
// (<= 1/2 ulp of 1.9e5 rad = 1.5e-11), and the reduction subtracts 2 pi k with the double 2 pi
// (its error 2.5e-16 times k <= 3e4 turns, 7.3e-12) and one more rounding (<= 2.9e-11): under
// 1e-10 rad per angle. An entry of M or n moves by at most its scale (|M| <= 10 kg m^2,
// |n| <= 100 N m here) times the angle error times the 12 angles: 1.2e-7 covers it; a wrong
// quadrant or a lost turn shows up at >= 1e-2.
TEST(SerialChainConstants, WholeTurnsOnTwistsAndOffsetsGiveTheSameArm) {
  constexpr double kTwoPi = 6.28318530717958647692;
  const ChainDescription<6> base = nldo::model::puma560_description();
  const SerialChain<6, double> reference(base);
  Sampler<6> sampler(base, 11U);
  // 1 turn (the kernel's own reduction), 1e4 turns (6.3e4 rad) and 3e4 turns (1.9e5 rad: whole
  // turns taken off first).
  for (const double turns : {1.0, 1e4, 3e4}) {
    ChainDescription<6> shifted = base;
    for (auto& l : shifted.links) {
      l.alpha += kTwoPi * turns;
      l.theta -= kTwoPi * turns;
    }
    ASSERT_EQ(nldo::model::validate(shifted), ChainError::kNone);
    const SerialChain<6, double> chain(shifted);
    for (int s = 0; s < 20; ++s) {
      const auto q = sampler.position(), qd = sampler.velocity();
      const Eval<6> a = evaluate(reference, q, qd), b = evaluate(chain, q, qd);
      EXPECT_LT(max_abs(a.M - b.M), 1.2e-7) << "turns " << turns;
      EXPECT_LT(max_abs(a.n - b.n), 1.2e-7) << "turns " << turns;
    }
  }
  // An absurd 1e15 rad twist still gives finite constants (the reduction ends).
  ChainDescription<6> huge = base;
  huge.links[2].alpha = 1e15;
  const SerialChain<6, double> chain(huge);
  const Eval<6> e = evaluate(chain, sampler.position(), sampler.velocity());
  EXPECT_TRUE(e.M.allFinite() && e.n.allFinite());
}

}  // namespace
