// The discrete-time Lyapunov certificate of the sampled observer and the design that maximises
// it (Design::rate_sampled_lmi says what is certified and why two vertices suffice).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <sstream>

#include "design.hpp"
#include "linalg.hpp"

namespace nldo_design {
namespace {

// The vertex matrices A2(mu) of the reduced error recursion at mu: 1 x 1 [1 - dt mu] without
// delay, [[1, -dt mu], [1, 0]] with one period of actuation delay.
MatrixXd vertex(double mu, double dt, bool delayed) {
  if (!delayed) return MatrixXd::Constant(1, 1, 1.0 - dt * mu);
  MatrixXd a(2, 2);
  a << 1.0, -dt * mu, 1.0, 0.0;
  return a;
}

double spectral_radius(const MatrixXd& a) {
  const Eigen::VectorXcd e = linalg::eigenvalues(a);
  double r = 0;
  for (int i = 0; i < e.size(); ++i) r = std::max(r, std::abs(e(i)));
  return r;
}

// Upper Cholesky factor R (P = R' R) of a small symmetric positive definite P; empty if not.
MatrixXd cholesky_upper(const MatrixXd& p) {
  const int m = static_cast<int>(p.rows());
  MatrixXd r = MatrixXd::Zero(m, m);
  for (int j = 0; j < m; ++j) {
    double d = p(j, j);
    for (int k = 0; k < j; ++k) d -= r(k, j) * r(k, j);
    if (!(d > 0.0)) return MatrixXd();
    r(j, j) = std::sqrt(d);
    for (int i = j + 1; i < m; ++i) {
      double s = p(j, i);
      for (int k = 0; k < j; ++k) s -= r(k, j) * r(k, i);
      r(j, i) = s / r(j, j);
    }
  }
  return r;
}

// max_i ||A_i||_P = max_i ||R A_i R^-1||: the contraction P certifies at the vertices.
double p_norm(const MatrixXd& p, const std::vector<MatrixXd>& a) {
  const MatrixXd r = cholesky_upper(p);
  if (r.size() == 0) return 1e300;
  const MatrixXd ri = linalg::inverse(r);
  double worst = 0;
  for (const MatrixXd& ai : a) worst = std::max(worst, linalg::spectral_norm(r * ai * ri));
  return worst;
}

// The two CSDP problems for P over the vertices A_i, on the Schur complement of
// rho^2 P - A_i' P A_i >= 0 ([[rho^2 P, A_i' P], [P A_i, P]]) and P >= I. Variables: the upper
// triangle of P, then one scalar.
//   kMargin:    max t s.t. each vertex block - t I >= 0, P <= 1e6 I, t <= 1. Strictly feasible
//               for every rho (t very negative) and bounded, which keeps CSDP's interior point
//               well posed near the boundary (a pure feasibility problem there can stall it).
//   kCondition: min s s.t. each vertex block >= 0, P <= s I: the best-conditioned P that
//               certifies rho (strictly feasible for rho above the least one).
// The caller judges the returned P by what it certifies (p_norm).
enum class PObjective { kMargin, kCondition };

bool solve_for_p(const std::vector<MatrixXd>& a, double rho, PObjective objective, MatrixXd& p_out) {
  const bool margin = objective == PObjective::kMargin;
  const int m = static_cast<int>(a.front().rows());
  std::vector<std::pair<int, int>> var;  // (row, col), row <= col
  for (int j = 0; j < m; ++j)
    for (int i = 0; i <= j; ++i) var.push_back({i, j});
  Lmi lmi;
  lmi.nvars = static_cast<int>(var.size()) + 1;
  const int scalar_var = lmi.nvars;  // 1-based: t or s
  lmi.c = VectorXd::Zero(lmi.nvars);
  lmi.c(scalar_var - 1) = margin ? -1.0 : 1.0;
  auto add_dense = [&lmi](int block, int v, const MatrixXd& f) {
    for (int j = 0; j < f.cols(); ++j)
      for (int i = 0; i <= j; ++i)
        if (f(i, j) != 0.0) lmi.add(block, v, i, j, f(i, j));
  };
  std::vector<int> blocks;
  for (size_t k = 0; k < a.size(); ++k) {
    blocks.push_back(lmi.add_block(2 * m));
    if (margin)
      for (int i = 0; i < 2 * m; ++i) lmi.add(blocks.back(), scalar_var, i, i, -1.0);
  }
  const int lower = lmi.add_block(m);  // P - I
  const int upper = lmi.add_block(m);  // 1e6 I - P, or s I - P
  for (int i = 0; i < m; ++i) {
    lmi.add(lower, 0, i, i, -1.0);
    if (margin)
      lmi.add(upper, 0, i, i, 1e6);
    else
      lmi.add(upper, scalar_var, i, i, 1.0);
  }
  if (margin) {
    const int t_cap = lmi.add_block(1);  // 1 - t
    lmi.add(t_cap, 0, 0, 0, 1.0);
    lmi.add(t_cap, scalar_var, 0, 0, -1.0);
  }
  for (size_t v = 0; v < var.size(); ++v) {
    MatrixXd e = MatrixXd::Zero(m, m);
    e(var[v].first, var[v].second) = 1.0;
    e(var[v].second, var[v].first) = 1.0;
    const int id = static_cast<int>(v) + 1;
    for (size_t k = 0; k < a.size(); ++k) {
      MatrixXd f = MatrixXd::Zero(2 * m, 2 * m);
      f.topLeftCorner(m, m) = rho * rho * e;
      f.topRightCorner(m, m) = a[k].transpose() * e;
      f.bottomLeftCorner(m, m) = e * a[k];
      f.bottomRightCorner(m, m) = e;
      add_dense(blocks[k], id, f);
    }
    add_dense(lower, id, e);
    add_dense(upper, id, -e);
  }
  const Result<LmiSolution> solved = solve_lmi(lmi);
  if (!solved) return false;
  p_out.resize(m, m);
  for (size_t v = 0; v < var.size(); ++v) {
    p_out(var[v].first, var[v].second) = solved.value().x(static_cast<int>(v));
    p_out(var[v].second, var[v].first) = solved.value().x(static_cast<int>(v));
  }
  return true;
}

bool p_for_rho(const std::vector<MatrixXd>& a, double rho, MatrixXd& p_out) {
  return solve_for_p(a, rho, PObjective::kMargin, p_out);
}

struct Contraction {
  double rho = 0;             // certified by the returned P (>= 1: no certificate)
  double spectral_lower = 0;  // no P gives less
  MatrixXd p;
  int solves = 0;
};

// Bisection on rho between the vertices' spectral radius (a lower bound for every P) and 1,
// until the bracket is below `tol`; the result is the contraction the best P found actually
// gives (p_norm), not the bisection's bracket, so a solver tolerance cannot make it optimistic.
Contraction least_rho(const std::vector<MatrixXd>& a, double tol) {
  Contraction c;
  for (const MatrixXd& ai : a) c.spectral_lower = std::max(c.spectral_lower, spectral_radius(ai));
  c.rho = 1e300;
  if (!(c.spectral_lower < 1.0)) return c;
  const int m = static_cast<int>(a.front().rows());
  const MatrixXd identity = MatrixXd::Identity(m, m);
  c.p = identity;
  c.rho = p_norm(identity, a);  // P = I: the bracket's top if it already contracts
  double lo = c.spectral_lower, hi = std::min(1.0, c.rho);
  for (int it = 0; it < 60 && hi - lo > tol; ++it) {
    const double mid = 0.5 * (lo + hi);
    MatrixXd p;
    ++c.solves;
    if (std::getenv("NLDO_DESIGN_DEBUG") != nullptr)
      std::fprintf(stderr, "rho bisection: a0 [%.9g %.9g; %.9g %.9g] rho %.12g\n", a[0](0, 0),
                   a[0].size() > 1 ? a[0](0, 1) : 0.0, a.back()(0, 0),
                   a.back().size() > 1 ? a.back()(0, 1) : 0.0, mid);
    // The bracket moves down only on a P that certifies mid itself.
    const double r = p_for_rho(a, mid, p) ? p_norm(p, a) : 1e300;
    if (r < c.rho) {
      c.rho = r;
      c.p = p;
    }
    if (r <= mid)
      hi = std::min(mid, c.rho);
    else
      lo = mid;
  }
  return c;
}

// tol: rho to 1e-12 (the rate to 1e-9 / dt) for the reported certificate; coarser inside the
// gain search, whose result is then certified at full precision.
Contraction contraction_for(double mu_min, double mu_max, double dt, bool delayed,
                            double tol = 1e-12) {
  return least_rho({vertex(mu_min, dt, delayed), vertex(mu_max, dt, delayed)}, tol);
}

bool p_min_condition(const std::vector<MatrixXd>& a, double rho, MatrixXd& p_out) {
  return solve_for_p(a, rho, PObjective::kCondition, p_out);
}

double condition_coupling(const MatrixXd& p) {
  const VectorXd e = linalg::symmetric_eigenvalues(p);
  return e(0) > 0.0 ? std::sqrt(e(e.size() - 1) / e(0)) : 1e300;
}

}  // namespace

void sampled_rate_certificate(const Spec& spec, const Bounds& b, Design& d) {
  const int n = static_cast<int>(d.y.rows());
  const double sigma1 = spec.use_margin ? b.sigma1.bound : b.sigma1.sampled;
  const double sigma2 = spec.use_margin ? b.sigma2.bound : b.sigma2.sampled;
  const bool symmetric = (d.y - d.y.transpose()).norm() <= 1e-12 * d.y.norm();
  d.sl_valid = false;
  d.rate_sampled_lmi = 0;
  if (!symmetric || !(sigma1 > 0.0) || n == 0) return;
  const VectorXd ey = linalg::symmetric_eigenvalues(d.y);
  if (!(ey(0) > 0.0)) return;
  d.sl_valid = true;
  d.sl_mu_min = ey(0) / sigma2;
  d.sl_mu_max = ey(n - 1) / sigma1;
  const Contraction c =
      contraction_for(d.sl_mu_min, d.sl_mu_max, spec.period_s, spec.actuation_delay_periods == 1);
  d.sl_rho = c.rho;
  d.sl_spectral_lower = c.spectral_lower;
  d.sl_p2 = c.p;
  d.sl_lmi_solves = c.solves;
  // rho >= 1 (including "none found"): the recursion is not certified to contract.
  const double rho = c.rho < 1.0 ? c.rho : std::max(c.spectral_lower, 1.0);
  d.rate_sampled_lmi = rho == 1.0 ? 0.0 : -std::log(rho) / spec.period_s;  // no "-0" at rho = 1
}

Result<double> sampled_max_rate_gain(const Spec& spec, const Bounds& b, int n, int* lmi_solves) {
  const double sigma1 = spec.use_margin ? b.sigma1.bound : b.sigma1.sampled;
  const double sigma2 = spec.use_margin ? b.sigma2.bound : b.sigma2.sampled;
  if (!(sigma1 > 0.0) || n < 1)
    return ToolError{"sampled_max_rate: M^ is not positive definite on the workspace"};
  const double dt = spec.period_s;
  const bool delayed = spec.actuation_delay_periods == 1;
  // Stability of the fast vertex needs dt y / sigma1 < 2 (1 with the delay): search below it.
  double y_hi = (delayed ? 1.0 : 2.0) * sigma1 / dt;
  if (spec.nu > 0.0) y_hi = std::min(y_hi, spec.nu);
  int solves = 0;
  auto rho_of = [&](double y) {
    const Contraction c = contraction_for(y / sigma2, y / sigma1, dt, delayed, 1e-7);
    solves += c.solves;
    return c.rho;
  };
  // Golden-section search on y in (0, y_hi) to 1e-6 y_hi: rho(y) is the larger of a decreasing
  // (slow vertex) and an increasing (fast vertex) function, so it has one minimum.
  const double g = 0.5 * (std::sqrt(5.0) - 1.0);
  double a = 1e-6 * y_hi, z = y_hi * (1.0 - 1e-9);
  double c = z - g * (z - a), e = a + g * (z - a);
  double fc = rho_of(c), fe = rho_of(e);
  for (int i = 0; i < 60 && z - a > 1e-6 * y_hi; ++i) {
    if (fc < fe) {
      z = e;
      e = c;
      fe = fc;
      c = z - g * (z - a);
      fc = rho_of(c);
    } else {
      a = c;
      c = e;
      fc = fe;
      e = a + g * (z - a);
      fe = rho_of(e);
    }
  }
  if (lmi_solves) *lmi_solves += solves;
  const double y = fc < fe ? c : e;
  const Contraction best = contraction_for(y / sigma2, y / sigma1, dt, delayed);
  solves += best.solves;
  const double rho = best.rho;
  const double rate = rho < 1.0 ? -std::log(rho) / dt : 0.0;
  if (!(rate >= spec.beta)) {
    std::ostringstream os;
    os << "sampled_max_rate: the fastest certified sampled rate with Y = y I is " << rate
       << " /s (y = " << y << (spec.nu > 0.0 ? ", under the cap nu" : "")
       << "), below beta = " << spec.beta << " /s";
    return ToolError{os.str()};
  }
  return y;
}


VectorXd generalized_eigenvalues(const MatrixXd& a, const MatrixXd& m) {
  const MatrixXd r = cholesky_upper(m);
  if (r.size() == 0) return VectorXd();
  const MatrixXd ri = linalg::inverse(r);
  const MatrixXd s = ri.transpose() * a * ri;
  return linalg::symmetric_eigenvalues(0.5 * (s + s.transpose()));
}

MatrixCertificate sampled_matrix_certificate(const std::vector<MatrixXd>& vertices, const std::vector<MatrixXd>& all,
                                             double tol, int cut_rounds) {
  MatrixCertificate out;
  std::vector<MatrixXd> v = vertices;
  for (int round = 0;; ++round) {
    const Contraction least = least_rho(v, tol);
    out.solves += least.solves;
    out.rho_least = least.rho;
    out.spectral_lower = least.spectral_lower;
    out.vertices = static_cast<int>(v.size());
    out.cut_rounds = round;
    if (!(least.rho < 1.0)) {
      out.rho = least.rho;
      out.p = least.p;
      out.coupling = condition_coupling(least.p);
      return out;
    }
    // Candidates: the least rho's P, and the best-conditioned P at rho relaxed towards 1; kept:
    // the least c / (1 - rho), the factor of the thresholds' tracking part.
    out.rho = least.rho;
    out.p = least.p;
    out.coupling = condition_coupling(least.p);
    out.relax = 0;
    double score = out.coupling / (1.0 - out.rho);
    for (double f : {0.02, 0.05, 0.1, 0.2, 0.35, 0.5}) {
      MatrixXd p;
      ++out.solves;
      if (!p_min_condition(v, least.rho + f * (1.0 - least.rho), p)) continue;
      const double r = p_norm(p, v), cc = condition_coupling(p);
      if (r < 1.0 && cc / (1.0 - r) < score) {
        score = cc / (1.0 - r);
        out.rho = r;
        out.p = p;
        out.coupling = cc;
        out.relax = f;
      }
    }
    out.p /= linalg::symmetric_eigenvalues(out.p)(0);  // lambda_min(P) = 1
    // The contraction P gives over every sample, not only the LMI's vertices; the worst
    // samples join the vertices for another round while they exceed it.
    std::vector<std::pair<double, int>> worst;
    const MatrixXd r = cholesky_upper(out.p), ri = linalg::inverse(r);
    double over_all = out.rho;
    for (int k = 0; k < static_cast<int>(all.size()); ++k) {
      const double nk = linalg::spectral_norm(r * all[k] * ri);
      over_all = std::max(over_all, nk);
      if (nk > out.rho * (1.0 + 1e-9)) worst.push_back({nk, k});
    }
    out.rho_all = over_all;
    if (worst.empty() || round >= cut_rounds) {
      out.rho = over_all;
      return out;
    }
    std::sort(worst.begin(), worst.end(), [](const auto& x, const auto& y) { return x.first > y.first; });
    for (size_t k = 0; k < std::min<size_t>(8, worst.size()); ++k) v.push_back(all[worst[k].second]);
  }
}

}  // namespace nldo_design
