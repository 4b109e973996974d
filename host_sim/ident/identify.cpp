#include "nldo_sim/ident/identify.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include "nldo/model/phantom.hpp"
#include "nldo_sim/ident/filters.hpp"
#include "nldo_sim/ident/least_squares.hpp"
#include "nldo_sim/study_io.hpp"

namespace nldo::sim::ident {

Status validate(const IdentifyOptions& o) {
  if (!(o.omega_rad_s > 0.0) || !std::isfinite(o.omega_rad_s)) return ToolError{"omega must be finite and > 0"};
  if (!(o.lambda > 0.0) || !(o.lambda <= 1.0)) return ToolError{"lambda must be in (0, 1]"};
  if (!(o.initial_covariance > 0.0) || !std::isfinite(o.initial_covariance)) return ToolError{"initial covariance must be > 0"};
  if (!(o.smoothing_cutoff_hz > 0.0) || !std::isfinite(o.smoothing_cutoff_hz)) return ToolError{"smoothing cut-off must be > 0"};
  if (!(o.skip_s >= 0.0) || !(o.min_duration_s > 0.0) || !(o.time_step_tolerance > 0.0) ||
      !(o.max_condition > 1.0) || !(o.confidence > 0.0))
    return ToolError{"skip, minimum duration, time-step tolerance, condition limit and confidence must be positive"};
  return {};
}

namespace {

// Integrated autocorrelation 1 + 2 sum_{j>=1} rho(j), summed while rho(j) > 0.
double integrated_autocorrelation(const std::vector<double>& e) {
  const std::size_t n = e.size();
  if (n < 4) return 1.0;
  double mean = 0;
  for (double v : e) mean += v;
  mean /= static_cast<double>(n);
  double c0 = 0;
  for (double v : e) c0 += (v - mean) * (v - mean);
  if (!(c0 > 0.0)) return 1.0;
  double kappa = 1.0;
  for (std::size_t j = 1; j < n / 2; ++j) {
    double c = 0;
    for (std::size_t k = j; k < n; ++k) c += (e[k] - mean) * (e[k - j] - mean);
    const double rho = c / c0;
    if (!(rho > 0.0)) break;
    kappa += 2.0 * rho;
  }
  return kappa;
}

template <int NP>
Result<IdentResult, IdentFailure> identify_n(const Log& log, const IdentifyOptions& o) {
  IdentResult res;
  auto fail = [&res](IdentError e, const std::string& msg) {
    return IdentFailure{e, msg, res.condition};
  };
  if (const Status valid = validate(o); !valid) return fail(IdentError::kBadOptions, valid.error().message);
  const std::vector<LogRow>& rows = log.rows;
  const std::size_t n = rows.size();
  if (n < 3) return fail(IdentError::kTooShort, "the log has " + std::to_string(n) + " rows");
  const double period = (rows[n - 1].t_s - rows[0].t_s) / static_cast<double>(n - 1);
  if (!(period > 0.0)) return fail(IdentError::kNonUniformTime, "time does not increase");
  for (std::size_t k = 1; k < n; ++k) {
    const double dt = rows[k].t_s - rows[k - 1].t_s;
    if (!(std::fabs(dt - period) <= o.time_step_tolerance * period)) {
      char buf[200];
      std::snprintf(buf, sizeof buf, "step %.9g s between t = %.9g and %.9g s differs from the mean %.9g s by more than %.2g %%",
                    dt, rows[k - 1].t_s, rows[k].t_s, period, 100.0 * o.time_step_tolerance);
      return fail(IdentError::kNonUniformTime, buf);
    }
  }
  res.period_s = period;
  res.duration_s = rows[n - 1].t_s - rows[0].t_s;
  const double usable = res.duration_s - 2.0 * o.skip_s;
  if (!(usable >= o.min_duration_s)) {
    char buf[200];
    std::snprintf(buf, sizeof buf, "%.3f s of data after skipping %.3f s at each end; at least %.3f s needed",
                  usable, o.skip_s, o.min_duration_s);
    return fail(IdentError::kTooShort, buf);
  }
  if (!(o.smoothing_cutoff_hz < 0.5 / period)) return fail(IdentError::kBadOptions, "smoothing cut-off must be below the Nyquist frequency");

  // 2. Smoothed angles and velocities.
  std::vector<double> q1(n), q3(n);
  for (std::size_t k = 0; k < n; ++k) {
    q1[k] = rows[k].q1_rad;
    q3[k] = rows[k].q3_rad;
  }
  std::vector<double> tau1(n), tau3(n);
  for (std::size_t k = 0; k < n; ++k) {
    tau1[k] = rows[k].tau1_nm;
    tau3[k] = rows[k].tau3_nm;
  }
  // The same zero-phase smoothing S on the angles and on the torques: S is linear, so on the
  // linear terms (the alpha1 and alpha6 columns) S[Y] alpha = S[tau] holds exactly, and on the
  // products only S's in-band gain error enters. Without S on tau, tau keeps the content above
  // fc (the controller's reaction to encoder noise) that the smoothed angles cannot explain:
  // no bias, but a large equation error.
  for (std::vector<double>* x : {&q1, &q3, &tau1, &tau3}) zero_phase_lowpass(*x, o.smoothing_cutoff_hz, period);
  const std::vector<double> v1 = central_difference(q1, period), v3 = central_difference(q3, period);
  auto sample = [&](std::size_t k) { return JointSample{q1[k], q3[k], v1[k], v3[k]}; };

  // 3.-4. Filtered rows.
  using Rows = Regressor<NP>;
  using Batch = BatchLeastSquares<NP>;
  FirstOrderFilter<Rows> f_phi(o.omega_rad_s, period, Rows::Zero());
  FirstOrderFilter<Eigen::Vector2d> f_tau(o.omega_rad_s, period, Eigen::Vector2d::Zero());
  std::vector<Rows> phis;
  std::vector<Eigen::Vector2d> ys;
  phis.reserve(n);
  ys.reserve(n);
  const double t_lo = rows[0].t_s + o.skip_s, t_hi = rows[n - 1].t_s - o.skip_s;
  Rows h_prev = momentum_regressor<NP>(sample(0));
  Rows g_prev = static_regressor<NP>(sample(0));
  for (std::size_t k = 0; k + 1 < n; ++k) {
    const JointSample next = sample(k + 1);
    const Rows h_next = momentum_regressor<NP>(next), g_next = static_regressor<NP>(next);
    const Rows r = (h_next - h_prev) / period + 0.5 * (g_prev + g_next);
    const Rows& phi = f_phi.step(r);
    const Eigen::Vector2d& y = f_tau.step(Eigen::Vector2d(tau1[k], tau3[k]));
    h_prev = h_next;
    g_prev = g_next;
    if (rows[k].t_s < t_lo || rows[k].t_s > t_hi) continue;
    phis.push_back(phi);
    ys.push_back(y);
  }
  res.rows_used = static_cast<long>(phis.size());

  // Row weights. The two joints' equation errors differ several-fold (joint 1's inertial
  // torques are mN.m, joint 3 carries gravity), so equal weights waste joint 3's information on
  // a2..a5 (its centrifugal term). Pass 1: unweighted batch -> residual RMS s_j per joint;
  // pass 2 (RLS, batch, uncertainty) on the rows divided by s_j (weighted least squares).
  auto batch_of = [&](const Eigen::Vector2d& w) {
    Batch b;
    for (std::size_t k = 0; k < phis.size(); ++k) b.add(w.asDiagonal() * phis[k], w.cwiseProduct(ys[k]));
    return b;
  };
  auto residual_rms = [&](const typename Batch::Vector& theta, double out[2]) {
    double ss[2] = {0, 0};
    for (std::size_t k = 0; k < phis.size(); ++k) {
      const Eigen::Vector2d e = ys[k] - phis[k] * theta;
      ss[0] += e(0) * e(0);
      ss[1] += e(1) * e(1);
    }
    for (int j = 0; j < 2; ++j) out[j] = std::sqrt(ss[j] / static_cast<double>(phis.size() ? phis.size() : 1));
  };
  const typename Batch::Solution first = batch_of(Eigen::Vector2d::Ones()).solve();
  res.condition = first.condition;
  if (!(first.condition <= o.max_condition)) {
    char buf[200];
    std::snprintf(buf, sizeof buf, "condition number of the (column-equilibrated) filtered regressor %.3g exceeds %.3g: "
                  "the log does not excite all parameters", first.condition, o.max_condition);
    return fail(IdentError::kIllConditioned, buf);
  }
  if (!first.ok) return fail(IdentError::kNumerical, "least squares failed (non-finite rows or solution)");
  double s1[2];
  residual_rms(first.theta, s1);
  if (!(s1[0] > 0.0) || !(s1[1] > 0.0)) s1[0] = s1[1] = 1.0;  // exact data: no reweighting needed
  // Relative weights (the larger-residual joint keeps weight 1): the row scale, and so the
  // meaning of P0, stays that of the torques in N.m.
  const double s_ref = std::max(s1[0], s1[1]);
  const Eigen::Vector2d w(s_ref / s1[0], s_ref / s1[1]);
  res.row_weight[0] = w(0);
  res.row_weight[1] = w(1);

  // 5. RLS (the method) and the batch solution on the weighted rows.
  typename RecursiveLeastSquares<NP>::Config rc;
  rc.lambda = o.lambda;
  rc.initial_covariance = o.initial_covariance;
  RecursiveLeastSquares<NP> rls(rc);
  Batch batch_row[2];
  for (std::size_t k = 0; k < phis.size(); ++k) {
    const Rows pw = w.asDiagonal() * phis[k];
    const Eigen::Vector2d yw = w.cwiseProduct(ys[k]);
    rls.update(pw, yw);
    for (int j = 0; j < 2; ++j) {
      Rows pj = Rows::Zero();
      pj.row(j) = pw.row(j);
      Eigen::Vector2d yj = Eigen::Vector2d::Zero();
      yj(j) = yw(j);
      batch_row[j].add(pj, yj);
    }
  }
  res.rls_rejected_rows = rls.counters().rejected_rows;
  Batch batch = batch_of(w);
  const typename Batch::Solution sol = batch.solve();
  if (!sol.ok || !rls.theta().allFinite() || res.rls_rejected_rows > 0)
    return fail(IdentError::kNumerical, "least squares failed (non-finite rows or solution)");
  batch.add_prior(rc.initial_covariance, rc.initial_theta);
  const typename Batch::Solution sol_prior = batch.solve();

  // 6. Residuals of the batch estimate, per joint (weighted rows).
  std::vector<double> e[2];
  for (auto& v : e) v.reserve(phis.size());
  double ss[2] = {0, 0};
  for (std::size_t k = 0; k < phis.size(); ++k) {
    const Eigen::Vector2d r = w.cwiseProduct(ys[k] - phis[k] * sol.theta);
    for (int j = 0; j < 2; ++j) {
      e[j].push_back(r(j));
      ss[j] += r(j) * r(j);
    }
  }
  residual_rms(sol.theta, res.residual_rms);
  const double dof = static_cast<double>(phis.size()) - static_cast<double>(NP) / 2.0;
  typename Batch::Matrix meat = Batch::Matrix::Zero();
  for (int j = 0; j < 2; ++j) {
    res.kappa[j] = integrated_autocorrelation(e[j]);
    meat += res.kappa[j] * (ss[j] / dof) * batch_row[j].normal_matrix();
  }
  const typename Batch::Matrix cov = sol.inverse_normal * meat * sol.inverse_normal;
  const typename RecursiveLeastSquares<NP>::Vector th = rls.theta();
  for (int i = 0; i < NP; ++i) {
    const double sd = std::sqrt(std::max(0.0, cov(i, i)));
    res.max_rls_vs_batch_prior = std::max(res.max_rls_vs_batch_prior, std::fabs(th(i) - sol_prior.theta(i)) / std::fabs(sol_prior.theta(i)));
    if (i < kAlphaCount) {
      for (int j = 0; j < kAlphaCount; ++j) res.alpha_covariance[i][j] = cov(i, j);
      res.alpha[i] = th(i);
      res.alpha_batch[i] = sol.theta(i);
      res.alpha_std[i] = sd;
      res.alpha_halfwidth[i] = o.confidence * sd;
      if (sd > 0.0) res.max_rls_batch_difference = std::max(res.max_rls_batch_difference, std::fabs(th(i) - sol.theta(i)) / res.alpha_halfwidth[i]);
    } else {
      res.friction[i - kAlphaCount] = th(i);
      res.friction_halfwidth[i - kAlphaCount] = o.confidence * sd;
    }
  }
  res.has_friction = NP > kAlphaCount;
  return res;
}

}  // namespace

Result<IdentResult, IdentFailure> identify(const Log& log, const IdentifyOptions& o) {
  return o.friction_columns ? identify_n<kAlphaCount + kFrictionColumns>(log, o)
                            : identify_n<kAlphaCount>(log, o);
}

Status write_robot_json(const std::string& path, const IdentResult& r, const IdentifyOptions& o, const JointLimits& lim,
                        const std::string& source) {
  std::FILE* f = std::fopen(path.c_str(), "w");
  if (!f) return ToolError{path + ": cannot open for writing"};
  const model::PhantomParams geo = model::phantom_table5_central();
  std::fprintf(f, "{\n  \"name\": \"phantom_identified\",\n  \"model\": \"phantom\",\n  \"angle_unit\": \"rad\",\n");
  std::fprintf(f, "  \"comment\": \"%s\",\n",
               json::escape("Identified by nldo_identify (Appendix B: filtered regressor (B.3), RLS) from " +
                            (source.empty() ? std::string("a log") : source) +
                            ". alpha_halfwidth = confidence x standard deviation (HAC sandwich of the filtered residuals); "
                            "it covers noise, not the bias of unmodelled effects. M11 uses alpha4 s3 + alpha5 c3 (model/phantom.hpp). "
                            "Limits: those of robots/phantom.json.").c_str());
  std::fprintf(f, "  \"alpha\": ");
  json::vector(f, r.alpha, kAlphaCount);
  std::fprintf(f, ",\n  \"alpha_halfwidth\": ");
  json::vector(f, r.alpha_halfwidth, kAlphaCount);
  std::fprintf(f, ",\n  \"l1\": %.17g,\n  \"l2\": %.17g,\n", geo.l1, geo.l2);
  std::fprintf(f, "  \"limits\": {\n    \"position_min\": ");
  json::vector(f, lim.position_min, 2);
  std::fprintf(f, ",\n    \"position_max\": ");
  json::vector(f, lim.position_max, 2);
  std::fprintf(f, ",\n    \"velocity_max\": ");
  json::vector(f, lim.velocity_max, 2);
  std::fprintf(f, ",\n    \"torque_max\": ");
  json::vector(f, lim.torque_max, 2);
  std::fprintf(f, "\n  },\n  \"identification\": {\n");
  std::fprintf(f, "    \"method\": \"recursive least squares on the filtered regressor (B.3)\",\n");
  std::fprintf(f, "    \"omega_rad_s\": %.17g,\n    \"lambda\": %.17g,\n    \"smoothing_cutoff_hz\": %.17g,\n",
               o.omega_rad_s, o.lambda, o.smoothing_cutoff_hz);
  std::fprintf(f, "    \"confidence\": %.17g,\n    \"condition_number\": %.17g,\n    \"period_s\": %.17g,\n",
               o.confidence, r.condition, r.period_s);
  std::fprintf(f, "    \"samples_used\": %ld,\n    \"residual_rms_nm\": ", r.rows_used);
  json::vector(f, r.residual_rms, 2);
  std::fprintf(f, ",\n    \"residual_autocorrelation_kappa\": ");
  json::vector(f, r.kappa, 2);
  std::fprintf(f, ",\n    \"alpha_batch\": ");
  json::vector(f, r.alpha_batch, kAlphaCount);
  if (r.has_friction) {
    std::fprintf(f, ",\n    \"friction_viscous1_coulomb1_viscous3_coulomb3\": ");
    json::vector(f, r.friction, kFrictionColumns);
    std::fprintf(f, ",\n    \"friction_halfwidth\": ");
    json::vector(f, r.friction_halfwidth, kFrictionColumns);
  }
  std::fprintf(f, "\n  }\n}\n");
  if (std::fclose(f) != 0) return ToolError{path + ": write failed"};
  return {};
}

}  // namespace nldo::sim::ident
