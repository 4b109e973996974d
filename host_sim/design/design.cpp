// The design itself: (58), the LMIs (50)/(54)/(51) on CSDP, checks of (29) and of the
// sampled-data condition, fixed-point ranges.
//
// Equation numbers are those of Mohammadi et al. (2013); the reference is in docs/observer.md.
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cmath>
#include <sstream>

#include "design.hpp"
#include "failure.hpp"
#include "linalg.hpp"

namespace nldo_design {
namespace {

double sym_min_eig(const MatrixXd& m) {
  const MatrixXd s = 0.5 * (m + m.transpose());
  return linalg::symmetric_eigenvalues(s)(0);
}
using linalg::spectral_norm;

}  // namespace

double min_29(const MatrixXd& x, const std::vector<MatrixXd>& samples) {
  double g = 1e300;
  const MatrixXd base = x + x.transpose();
  for (const MatrixXd& s : samples) g = std::min(g, sym_min_eig(base - x.transpose() * s * x));
  return g;
}

namespace {

// Variables: the upper triangle of the symmetric Y (column-major pairs i <= j), then one scalar.
struct YVars {
  int n;
  int index(int i, int j) const {  // 1-based CSDP variable of Y_ij
    if (i > j) std::swap(i, j);
    return 1 + j * (j + 1) / 2 + i;
  }
  int count() const { return n * (n + 1) / 2; }
};

enum class Mode { kMinCap, kMinP };

// For fixed s (scaled by u):
//  kMinCap: min t  s.t. [[2Y - S_k, Y], [Y, c I]] >= 0 for every k, Y - sI >= 0, tI - Y >= 0,
//           c = s^2 / (2 beta sigma2) (i.e. Gamma = (2 beta sigma2 / s^2) I).
//  kMinP:   min p  s.t. [[2Y - S_k, Y], [Y, p I]] >= 0 for every k, Y - sI >= 0, nu I - Y >= 0.
struct FixedS {
  bool ok = false;
  MatrixXd y;
  double obj = 0;
};

FixedS solve_fixed_s(Mode mode, int n, double s, double c_or_nu, const std::vector<const MatrixXd*>& S) {
  const YVars v{n};
  Lmi lmi;
  lmi.nvars = v.count() + 1;
  const int extra = v.count() + 1;
  lmi.c = VectorXd::Zero(lmi.nvars);
  lmi.c(extra - 1) = 1.0;
  for (const MatrixXd* sk : S) {
    const int b = lmi.add_block(2 * n);
    for (int i = 0; i < n; ++i)
      for (int j = i; j < n; ++j) {
        if ((*sk)(i, j) != 0.0) lmi.add(b, 0, i, j, -(*sk)(i, j));
        lmi.add(b, v.index(i, j), i, j, 2.0);                    // 2Y
        lmi.add(b, v.index(i, j), i, n + j, 1.0);                // Y (upper right)
        if (i != j) lmi.add(b, v.index(i, j), j, n + i, 1.0);
      }
    for (int i = 0; i < n; ++i) {
      if (mode == Mode::kMinCap) lmi.add(b, 0, n + i, n + i, c_or_nu);
      else lmi.add(b, extra, n + i, n + i, 1.0);
    }
  }
  const int lo = lmi.add_block(n);  // Y - s I
  const int hi = lmi.add_block(n);  // t I - Y  or  nu I - Y
  for (int i = 0; i < n; ++i) {
    lmi.add(lo, 0, i, i, -s);
    if (mode == Mode::kMinCap) lmi.add(hi, extra, i, i, 1.0);
    else lmi.add(hi, 0, i, i, c_or_nu);
    for (int j = i; j < n; ++j) {
      lmi.add(lo, v.index(i, j), i, j, 1.0);
      lmi.add(hi, v.index(i, j), i, j, -1.0);
    }
  }
  const Result<LmiSolution> solved = solve_lmi(lmi);
  FixedS out;
  if (!solved) return out;  // infeasible for this s: the searches treat it as +inf
  const LmiSolution& r = solved.value();
  out.y.resize(n, n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) out.y(i, j) = r.x(v.index(i, j) - 1);
  out.obj = r.x(extra - 1);
  // Accept only if the returned point satisfies the constraints to a small tolerance.
  const double tol = 1e-6;
  if (sym_min_eig(out.y) < s - tol) return out;
  for (const MatrixXd* sk : S) {
    MatrixXd blk(2 * n, 2 * n);
    blk << 2.0 * out.y - *sk, out.y, out.y,
        (mode == Mode::kMinCap ? c_or_nu : out.obj) * MatrixXd::Identity(n, n);
    if (sym_min_eig(blk) < -tol) return out;
  }
  out.ok = true;
  return out;
}

// Golden-section search over s in [lo, hi] for the smallest objective f(s) (+inf if infeasible).
template <class F>
double golden(double lo, double hi, int iters, F&& f) {
  const double r = 0.5 * (std::sqrt(5.0) - 1.0);
  double a = lo, b = hi;
  double c = b - r * (b - a), d = a + r * (b - a);
  double fc = f(c), fd = f(d);
  for (int i = 0; i < iters; ++i) {
    if (fc < fd) {
      b = d; d = c; fd = fc; c = b - r * (b - a); fc = f(c);
    } else {
      a = c; c = d; fc = fd; d = a + r * (b - a); fd = f(d);
    }
  }
  return fc < fd ? c : d;
}

}  // namespace

Result<Design> design_observer(const std::vector<std::unique_ptr<DynModel>>& models, const Robot& robot,
                               const Spec& spec, const Bounds& b) {
  const int n = robot.n;
  const double sigma1 = spec.use_margin ? b.sigma1.bound : b.sigma1.sampled;
  const double sigma2 = spec.use_margin ? b.sigma2.bound : b.sigma2.sampled;
  const double zeta = spec.use_margin ? b.zeta.bound : b.zeta.sampled;
  if (!(sigma1 > 0.0)) {
    std::ostringstream os;
    os << "M^ is not positive definite on the workspace: min lambda(M^) = " << b.sigma1.sampled << " (bound "
       << b.sigma1.bound << ") at q = [" << b.sigma1.arg.transpose()
       << "]: restrict the workspace (spec field 'workspace')";
    return ToolError{os.str()};
  }
  Design d;
  d.method = spec.method;
  d.analytical_y = 0.5 * (zeta + 2.0 * spec.beta * sigma2);
  const double u = d.analytical_y;  // scale: the LMIs are solved in units of (58)'s y
  const std::vector<MatrixXd> uniform = {zeta * MatrixXd::Identity(n, n)};
  SampleSet design_set;
  const std::vector<MatrixXd>* S = &uniform;
  if (spec.method == Method::kLmiSampled) {
    design_set = sample_mdot(models, b, spec.q_min, spec.q_max, spec.qd_max, spec.lmi_grid_points);
    S = &design_set.mats;
  }
  std::vector<MatrixXd> Ss;  // scaled
  for (const MatrixXd& m : *S) Ss.push_back(m / u);

  if (spec.method == Method::kAnalytical) {
    if (spec.nu > 0.0 && d.analytical_y > spec.nu) {
      std::ostringstream os;
      os << "(58) gives y = " << d.analytical_y << " > cap nu = " << spec.nu << ": rate beta = " << spec.beta
         << " is not reachable with Y = y I under the cap";
      return ToolError{os.str()};
    }
    d.y = d.analytical_y * MatrixXd::Identity(n, n);
    d.s = d.analytical_y;
    d.gamma_scalar = 2.0 * spec.beta * sigma2 / (d.s * d.s);  // (55)
  } else if (spec.method == Method::kGiven) {
    d.y = spec.y_given;
    if (std::abs(linalg::determinant(d.y)) < 1e-300) return ToolError{"given Y is singular"};
    d.s = 0;
  } else if (spec.method == Method::kSampledMaxRate) {
    // Y = y I with the largest discrete-time certified rate (sampled_rate.cpp); (29) is then
    // checked below as for a given Y.
    const Result<double> y = sampled_max_rate_gain(spec, b, n, &d.lmi_solves);
    if (!y) return y.error();
    d.y = y.value() * MatrixXd::Identity(n, n);
    d.s = 0;
  } else if (spec.method == Method::kLmiMinGain || spec.method == Method::kLmiSampled) {
    // Active-set (cutting-plane) loop for the sampled LMI: solve with a few samples, check all.
    std::vector<size_t> active;
    if (spec.method == Method::kLmiSampled) {
      std::vector<std::pair<double, size_t>> order;
      for (size_t k = 0; k < Ss.size(); ++k) {
        order.push_back({-linalg::symmetric_eigenvalues(Ss[k])(n - 1), k});
      }
      std::sort(order.begin(), order.end());
      for (size_t k = 0; k < std::min<size_t>(16, order.size()); ++k) active.push_back(order[k].second);
    } else {
      active.push_back(0);
    }
    const double bs2 = 2.0 * spec.beta * sigma2 / u;  // scaled 2 beta sigma2
    for (int round = 0; round < 30; ++round) {
      std::vector<const MatrixXd*> A;
      for (size_t k : active) A.push_back(&Ss[k]);
      auto t_of = [&](double s) {
        ++d.lmi_solves;
        const FixedS r = solve_fixed_s(Mode::kMinCap, n, s, s * s / bs2, A);
        return r.ok ? r.obj : 1e300;
      };
      // s >= beta sigma2 is necessary (docs/design-tool.md); (58)'s y is feasible (S_k <= zeta I).
      const double s_best = golden(bs2 / 2.0, 1.02, 32, t_of);
      FixedS best = solve_fixed_s(Mode::kMinCap, n, s_best, s_best * s_best / bs2, A);
      ++d.lmi_solves;
      if (!best.ok) {
        best = solve_fixed_s(Mode::kMinCap, n, 1.02, 1.02 * 1.02 / bs2, A);
        if (!best.ok) return ToolError{"LMI (50) with the rate condition is infeasible or CSDP failed"};
        d.s = 1.02 * u;
      } else {
        d.s = s_best * u;
      }
      d.y = best.y * u;
      d.gamma_scalar = 2.0 * spec.beta * sigma2 / (d.s * d.s);
      d.cut_rounds = round + 1;
      if (spec.method != Method::kLmiSampled) break;
      // Check (51) at every design sample; add the most violated.
      std::vector<std::pair<double, size_t>> viol;
      const MatrixXd yy = d.y.transpose() * d.y;
      for (size_t k = 0; k < S->size(); ++k) {
        const double e = sym_min_eig(2.0 * d.y - (*S)[k] - d.gamma_scalar * yy) / u;
        // same tolerance as the acceptance check of solve_fixed_s; active samples are skipped
        if (e < -1e-6 && std::find(active.begin(), active.end(), k) == active.end()) viol.push_back({e, k});
      }
      if (std::getenv("NLDO_DESIGN_DEBUG") != nullptr)
        std::fprintf(stderr, "round %d: active %zu, violated %zu (worst %g), s %g\n", round, active.size(),
                     viol.size(), viol.empty() ? 0.0 : viol.front().first, d.s);
      if (viol.empty()) break;
      std::sort(viol.begin(), viol.end());
      for (size_t k = 0; k < std::min<size_t>(16, viol.size()); ++k) active.push_back(viol[k].second);
      if (round == 29) return ToolError{"sampled LMI: cutting-plane loop did not converge"};
    }
    d.lmi_samples = static_cast<long>(S->size());
  } else {  // kLmiMaxRate
    const double nu = spec.nu / u;
    std::vector<const MatrixXd*> A = {&Ss[0]};
    auto neg_rate = [&](double s) {
      ++d.lmi_solves;
      const FixedS r = solve_fixed_s(Mode::kMinP, n, s, nu, A);
      return r.ok && r.obj > 0 ? -(s * s / r.obj) : 1e300;
    };
    const double s_best = golden(0.01 * nu, 0.9999 * nu, 40, neg_rate);
    const FixedS best = solve_fixed_s(Mode::kMinP, n, s_best, nu, A);
    ++d.lmi_solves;
    if (!best.ok || !(best.obj > 0))
      return ToolError{"LMI (54) infeasible under the cap nu (need nu > zeta/2 at least)"};
    d.s = s_best * u;
    d.y = best.y * u;
    d.gamma_scalar = 1.0 / (best.obj * u);
  }
  d.x = linalg::inverse(d.y);
  d.y_norm = spectral_norm(d.y);
  d.x_norm = spectral_norm(d.x);
  const double xn2 = d.x_norm * d.x_norm;
  if (d.s > 0) d.rate_designed = d.gamma_scalar / (2.0 * sigma2) * d.s * d.s;  // with ||X|| <= 1/s
  // Verification of (29): (i) uniformly with zeta (covers the continuum: ||dM/dt|| <= zeta);
  // (ii) at samples denser than the design set, minus the sampling margin.
  const double g_uniform = min_29(d.x, uniform);
  const SampleSet ver = sample_mdot(models, b, spec.q_min, spec.q_max, spec.qd_max,
                                    std::max<long>(4 * spec.lmi_grid_points, 256));
  const double g_sampled = min_29(d.x, ver.mats);
  d.verified_samples = static_cast<long>(ver.mats.size());
  d.rate_verified = g_sampled / (2.0 * sigma2 * xn2);
  const double g_cert = std::max(g_uniform, g_sampled - ver.margin * xn2);
  d.rate_certified = g_cert / (2.0 * sigma2 * xn2);
  if (spec.method == Method::kGiven || spec.method == Method::kSampledMaxRate) {
    d.gamma_scalar = g_cert;
    d.rate_designed = d.rate_certified;
  }
  d.min_29_eig = g_sampled - d.gamma_scalar;
  d.gamma = d.gamma_scalar * MatrixXd::Identity(n, n);
  if (!(g_cert > 0.0) && !(g_sampled > 0.0)) {
    std::ostringstream os;
    os << "(29) fails: min lambda_min(X + X^T - X^T dM/dt X) = " << g_sampled
       << " <= 0 at a sampled (q, qd): Theorem 1 gives no convergence guarantee for this Y";
    return ToolError{os.str()};
  }
  d.noise_gain = d.y_norm / sigma1;
  const double g_use = std::max(d.gamma_scalar, 1e-300);
  d.ball_radius = 2.0 * spec.kappa * sigma2 * xn2 / (spec.theta * g_use);
  d.rate_theorem2 = (1.0 - spec.theta) * d.rate_certified;
  return d;
}

void sampled_data_check(const std::vector<std::unique_ptr<DynModel>>& models, const Spec& spec,
                        const Bounds& b, Design& d) {
  const int n = static_cast<int>(d.y.rows());
  const double dt = spec.period_s;
  const bool delayed = spec.actuation_delay_periods == 1;
  d.sd_dt_lambda_limit = delayed ? 1.0 : 2.0;
  d.sd_limit = d.sd_dt_lambda_limit / dt;
  // Frozen-q check on the bounds grid (the same dense grid), per eigenvalue l of Y M^-1(q):
  // no delay, e+ = (1 - dt l) e: |1 - dt l| < 1. One period of delay, e+ = e - dt l e-: the
  // roots z of z^2 - z + dt l = 0 inside the unit circle (for real l: 0 < dt l < 1).
  const long per = b.points_per_axis.empty() ? 1 : b.points_per_axis[0];
  (void)per;
  double lam = 0, rho = 0, mult = 1;
  MatrixXd m;
  long total = 1;
  for (long c : b.points_per_axis) total *= c;
  const VectorXd base = 0.5 * (spec.q_min + spec.q_max);
  for (long idx = 0; idx < total; ++idx) {
    VectorXd q = base;
    long rest = idx;
    for (size_t a = 0; a < b.active.size(); ++a) {
      const long c = rest % b.points_per_axis[a];
      rest /= b.points_per_axis[a];
      q(b.active[a]) = spec.q_min(b.active[a]) + static_cast<double>(c) * b.spacing[a];
    }
    for (const auto& model : models) {
      model->mass(q, m);
      const MatrixXd a = d.y * linalg::inverse(m);
      const Eigen::VectorXcd eig = linalg::eigenvalues(a);
      for (int i = 0; i < n; ++i) {
        const std::complex<double> l = eig(i);
        if (std::abs(l) > lam) {  // the fastest mode: its multiplier rings (negative) first
          lam = std::abs(l);
          mult = (1.0 - dt * l).real();
        }
        if (delayed) {
          const std::complex<double> root = std::sqrt(1.0 - 4.0 * dt * l);
          rho = std::max({rho, std::abs(0.5 * (1.0 + root)), std::abs(0.5 * (1.0 - root))});
        } else {
          rho = std::max(rho, std::abs(1.0 - dt * l));
        }
      }
    }
  }
  d.sd_lambda_max = lam;
  d.sd_spectral_radius = rho;
  d.sd_multiplier = mult;
  const bool symmetric = (d.y - d.y.transpose()).norm() <= 1e-12 * d.y.norm();
  const double sigma1 = spec.use_margin ? b.sigma1.bound : b.sigma1.sampled;
  d.sd_bound = symmetric && sym_min_eig(d.y) > 0
                   ? linalg::symmetric_eigenvalues(d.y, true)(n - 1) / sigma1
                   : d.y_norm / sigma1;
  // Symmetric Y > 0: eig(Y M^-1) are real in (0, lambda_max(Y)/sigma1]: the certified test is
  // dt * lambda_max(Y) / sigma1 < 2; otherwise only the sampled spectral radius.
  d.sd_ok = rho < 1.0 && (!symmetric || dt * d.sd_bound < d.sd_dt_lambda_limit);
  const double sigma2 = spec.use_margin ? b.sigma2.bound : b.sigma2.sampled;
  const double zeta = spec.use_margin ? b.zeta.bound : b.zeta.sampled;
  const double xn2 = d.x_norm * d.x_norm;
  const double g = d.y_norm / sigma1;
  const double c = 1.0 / sigma1 + 2.0 * g * zeta * xn2 + dt * g * g * zeta * xn2;
  d.rate_sampled_data = d.rate_certified - dt * c / (2.0 * sigma2 * xn2);
  sampled_rate_certificate(spec, b, d);
}

Result<FixedPoint> fixed_point_analysis(const Robot& robot, const Spec& s, const Bounds& b, const Design& d) {
  FixedPoint f;
  const int n = robot.n;
  const double sigma1 = s.use_margin ? b.sigma1.bound : b.sigma1.sampled;
  const double sigma2 = s.use_margin ? b.sigma2.bound : b.sigma2.sampled;
  const VectorXd yqd = d.y.cwiseAbs() * s.qd_max;
  const VectorXd r = b.n_abs_max + robot.tau_max + s.disturbance_max;
  const double minv_r = r.norm() / sigma1;
  auto add = [&f](const std::string& name, double v) { f.items.push_back({name, v}); f.max_bound = std::max(f.max_bound, v); };
  add("qd (velocity)", s.qd_max.maxCoeff());
  add("Y qd", yqd.maxCoeff());
  add("M^ entries (<= sigma2)", sigma2);
  add("LDL^T: |L_ij| <= sqrt(sigma2/sigma1)", std::sqrt(sigma2 / sigma1));
  add("N^ = C qd + G", b.n_abs_max.maxCoeff());
  add("tau (applied, |tau| <= torque_max)", robot.tau_max.maxCoeff());
  add("tau_d^ (|tau_d| <= disturbance_max)", s.disturbance_max.maxCoeff());
  add("r = N^ - tau - tau_d^", r.maxCoeff());
  add("M^-1 r (<= ||r|| / sigma1)", minv_r);
  add("dt Y M^-1 r (<= dt ||Y|| ||r|| / sigma1)", s.period_s * d.y_norm * minv_r);
  add("z = tau_d^ - Y qd", (s.disturbance_max + yqd).maxCoeff());
  add("dt Y entries", s.period_s * d.y.cwiseAbs().maxCoeff());
  const VectorXd v = s.qdd_max + s.kd.cwiseProduct(s.ed_max) + s.kp.cwiseProduct(s.e_max);
  add("CTC v = qdd_d + Kd e' + Kp e", v.maxCoeff());
  add("CTC M^ v", sigma2 * v.norm());
  add("CTC tau = M^ v + N^", (sigma2 * v.norm() * VectorXd::Ones(n) + b.n_abs_max).maxCoeff());
  // Q<F>: int32 raw, range +-2^(31-F). Largest F with margin * max_bound < 2^(31-F). These norm
  // bounds decide the format only for a model without the step certificate (the PHANToM); for
  // a chain or the SCARA they are a comparison.
  const double need = s.fixed_point_margin * f.max_bound;
  int F = static_cast<int>(std::floor(31.0 - std::log2(need)));
  if (std::ldexp(1.0, 31 - F) <= need) --F;
  F = std::min(F, 30);
  f.observer_frac_bits = F;
  // A refusal names every quantity whose bound alone leaves no fractional bit: margin x bound
  // >= 2^30.
  std::ostringstream margin_os;
  margin_os << s.fixed_point_margin;
  const std::string margin_text = margin_os.str();
  auto too_large = [&](const std::string& what, double bound, std::string& list) {
    if (s.fixed_point_margin * bound >= std::ldexp(1.0, 30)) {
      std::ostringstream os;
      os << (list.empty() ? "" : ", ") << what << " <= " << bound;
      list += os.str();
    }
  };
  if (robot.kind == RobotKind::kChain) {
    // A serial chain: first the certificate of every CRBA / RNEA intermediate over the boxes
    // (its refusal names the chain's quantity).
    f.chain = certify_chain_ranges(robot, s, 30);
    if (f.chain.frac_bits < 1) {
      std::string list;
      for (const auto& it : f.chain.items) too_large(it.name, it.bound, list);
      if (list.empty()) {
        std::ostringstream os;
        os << "an intermediate of CRBA / RNEA <= " << f.chain.max_magnitude;
        list = os.str();
      }
      return ToolError{"fixed point: the chain's ranges over the workspace x velocity box cannot be met in int32 "
                       "(margin " + margin_text + "x, range 2^30 at Q<1>): " + list +
                       "; reduce the link masses, inertias or lengths, or the velocity box, or change the units"};
    }
  }
  // The whole step (model, CTC, observer) on intervals (a chain or the SCARA): its F.
  f.step = certify_step_ranges(robot, s, b, d);
  if (f.step.present) {
    if (f.step.frac_bits < 1) {
      std::string list;
      if (f.step.unfactored > 0) {
        std::ostringstream os;
        os << "the M^ solver's factor is not certified positive definite on " << f.step.unfactored << " of "
           << f.step.leaves << " sub-boxes";
        list = os.str();
      }
      for (const auto& it : f.step.items) too_large(it.name, it.bound, list);
      if (list.empty()) {
        std::ostringstream os;
        os << "an intermediate of the step <= " << f.step.max_magnitude;
        list = os.str();
      }
      return ToolError{"fixed point: the control step's ranges over the boxes cannot be met in int32 (margin " +
                       margin_text + "x, range 2^30 at Q<1>): " + list};
    }
    F = f.step.frac_bits;
    if (f.chain.present) {
      // The chain's own listing at the chosen format (its boxes are coarser: its F is at most F).
      if (f.chain.frac_bits > F) f.chain = certify_chain_ranges(robot, s, F);
      F = std::min(F, f.chain.frac_bits);
    }
  } else if (F < 1) {
    std::string list;
    for (const auto& it : f.items) too_large(it.name, it.bound, list);
    return ToolError{"fixed point: the observer / CTC ranges need more than 30 integer bits (margin " +
                     margin_text + "x): no Q<F> fits int32: " + list};
  }
  f.frac_bits = F;
  f.range = std::ldexp(1.0, 31 - F);
  f.resolution = std::ldexp(1.0, -F);
  return f;
}

}  // namespace nldo_design
