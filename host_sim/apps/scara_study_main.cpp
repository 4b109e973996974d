// nldo_scara_study: the SCARA pick-and-place study of section 5 (see nldo_sim/scara_study.hpp),
// with the controller and observer in double, float and Q16.16 against the double plant, the
// agreement of float and Q16.16 with double, and the figures 4-7 through gnuplot.
#include <chrono>
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "nldo_sim/scara_study.hpp"
#include "nldo_sim/study_cli.hpp"
#include "nldo_sim/study_figures.hpp"
#include "nldo_sim/study_io.hpp"
#include "nldo_sim/study_output.hpp"

namespace {

using nldo::sim::CliOptions;
using nldo::sim::PaperTables;
using nldo::sim::ScalarKind;
using nldo::sim::StudyCase;
using nldo::sim::StudyResult;

int case_index(StudyCase c) { return static_cast<int>(c); }

// <case>.csv for double (as before), <case>_float.csv, <case>_q16.csv.
std::string csv_name(const StudyResult& r) {
  std::string n = nldo::sim::case_name(r.study_case);
  if (r.scalar != ScalarKind::kDouble) n += std::string("_") + nldo::sim::scalar_name(r.scalar);
  return n + ".csv";
}

bool write_csv(const std::string& path, const StudyResult& r) {
  static constexpr int kJoints[4] = {1, 2, 3, 4};
  return nldo::sim::study::write_log_csv<4>(path, r.log, kJoints);
}

// The shared JSON writer (nldo_sim/study_io.hpp).
void json_vec(std::FILE* f, const double* v, int n) { nldo::sim::json::vector(f, v, n); }

// One case in every scalar that was run, with the agreement of each non-double run.
struct CaseRuns {
  StudyCase study_case = StudyCase::kNldo;
  bool have[3] = {false, false, false};  // indexed by ScalarKind
  StudyResult run[3];
  double seconds[3] = {0, 0, 0};        // wall time of the run
  nldo::sim::Agreement closed_loop[3];
  nldo::sim::ReplayAgreement replay[3];
};

int sk(ScalarKind s) { return static_cast<int>(s); }

void json_run(std::FILE* f, const StudyResult& r, double seconds, const char* indent) {
  const int ci = case_index(r.study_case);
  std::fprintf(f, "%s{\n%s  \"case\": \"%s\",\n%s  \"scalar\": \"%s\",\n", indent, indent,
               nldo::sim::case_name(r.study_case), indent, nldo::sim::scalar_name(r.scalar));
  const std::string inner = std::string(indent) + "  ";
  nldo::sim::study::write_outcome_json(f, r, inner.c_str());
  std::fprintf(f, ",\n%s  \"paper_rms_position_error\": ", indent);
  json_vec(f, PaperTables::kPosition[ci], 4);
  std::fprintf(f, ",\n%s  \"paper_rms_disturbance_error\": ", indent);
  if (r.study_case == StudyCase::kNone) std::fprintf(f, "null");
  else json_vec(f, PaperTables::kDisturbance[ci], 4);
  std::fprintf(f, ",\n%s  \"samples\": %zu,\n", indent, r.samples);
  std::fprintf(f, "%s  \"wall_time_s\": %.4f,\n", indent, seconds);
  std::fprintf(f, "%s  \"digest_fnv1a64\": \"%016" PRIx64 "\",\n", indent, r.digest);
  std::fprintf(f, "%s  \"max_abs_u\": ", indent);
  json_vec(f, r.max_abs_u.data(), 4);
  std::fprintf(f, ",\n%s  \"max_nyquist_ringing\": ", indent);
  json_vec(f, r.max_ringing.data(), 4);
  std::fprintf(f, ",\n%s  \"torque_limited_steps\": %u,\n%s  \"faulted_steps\": %u,\n", indent, r.limited_steps,
               indent, r.faulted_steps);
  std::fprintf(f, "%s  \"fixed_point_events\": {\"saturations\": %u, \"divisions_by_zero\": %u, \"domain_errors\": %u, "
                  "\"saturated_steps\": %u},\n",
               indent, r.saturations, r.divisions_by_zero, r.domain_errors, r.saturated_steps);
  std::fprintf(f, "%s  \"stuck_fraction\": ", indent);
  json_vec(f, r.stuck_fraction, 4);
  std::fprintf(f, ",\n%s  \"stick_releases\": %" PRIu64 ",\n%s  \"zero_crossings\": %" PRIu64
                  ",\n%s  \"stick_slip_fallback_solves\": %" PRIu64 ",\n%s  \"csv\": \"%s\"\n",
               indent, r.releases, indent, r.reversals, indent, r.fallback_solves, indent, csv_name(r).c_str());
  std::fprintf(f, "%s}", indent);
}

void json_rel(std::FILE* f, const nldo::Vec<double, 4>& a, const nldo::Vec<double, 4>& ref) {
  double v[4];
  for (int i = 0; i < 4; ++i) v[i] = ref(i) != 0.0 ? (a(i) - ref(i)) / ref(i) : 0.0;
  json_vec(f, v, 4);
}

bool write_summary(const std::string& path, const CliOptions& cli, const std::vector<CaseRuns>& cases,
                   const std::vector<std::string>& figures) {
  std::FILE* f = std::fopen(path.c_str(), "w");
  if (f == nullptr) return false;
  const auto& s = cli.study;
  std::fprintf(f, "{\n  \"study\": \"SCARA pick-and-place, section 5\",\n");
  std::fprintf(f, "  \"scalars\": [");
  for (std::size_t i = 0; i < cli.scalars.size(); ++i)
    std::fprintf(f, "%s\"%s\"", i ? ", " : "", nldo::sim::scalar_name(cli.scalars[i]));
  std::fprintf(f, "],\n  \"fixed_point_format\": \"Q16.16 (nldo::fixed::Q<16>)\",\n");
  std::fprintf(f, "  \"plant_scalar\": \"double\",\n");
  std::fprintf(f, "  \"sample_period_s\": %.17g,\n  \"plant_substeps\": %d,\n", s.period_s, s.substeps);
  std::fprintf(f, "  \"y\": %.17g,\n  \"duration_s\": %.17g,\n  \"settle_s\": %.17g,\n", s.y, s.duration_s, s.settle_s);
  std::fprintf(f, "  \"quantization_counts\": %.17g,\n  \"noise_std\": %.17g,\n  \"velocity_noise_std\": %.17g,\n",
               s.quantization_counts, s.noise_std, s.velocity_noise_std);
  std::fprintf(f, "  \"ringing_bound\": %.17g,\n", s.ringing_bound);
  std::fprintf(f, "  \"seed\": %" PRIu64 ",\n  \"model_error\": ", s.seed);
  json_vec(f, s.model_error.data(), 5);
  std::fprintf(f, ",\n  \"torque_limit\": [");
  for (int i = 0; i < 4; ++i) {
    if (std::isfinite(s.torque_limit(i))) std::fprintf(f, "%s%.17g", i ? ", " : "", s.torque_limit(i));
    else std::fprintf(f, "%snull", i ? ", " : "");
  }
  std::fprintf(f, "],\n  \"rms_window\": \"0 <= t <= duration_s\",\n  \"cases\": [\n");
  bool first = true;
  for (const CaseRuns& c : cases)
    for (int k = 0; k < 3; ++k) {
      if (!c.have[k]) continue;
      std::fprintf(f, "%s", first ? "" : ",\n");
      first = false;
      json_run(f, c.run[k], c.seconds[k], "    ");
    }
  std::fprintf(f, "\n  ],\n  \"agreement_with_double\": [\n");
  first = true;
  for (const CaseRuns& c : cases)
    for (int k = 1; k < 3; ++k) {
      if (!c.have[k] || !c.have[0]) continue;
      const auto& a = c.closed_loop[k];
      const auto& rp = c.replay[k];
      const StudyResult& r = c.run[k];
      const StudyResult& d = c.run[0];
      std::fprintf(f, "%s    {\n      \"case\": \"%s\",\n      \"scalar\": \"%s\",\n", first ? "" : ",\n",
                   nldo::sim::case_name(c.study_case), nldo::sim::scalar_name(r.scalar));
      first = false;
      std::fprintf(f, "      \"closed_loop\": {\n        \"samples_compared\": %zu,\n        \"complete\": %s,\n",
                   a.samples, a.complete ? "true" : "false");
      std::fprintf(f, "        \"max_abs_tau_hat_diff\": ");
      json_vec(f, a.max_tau_hat_diff.data(), 4);
      std::fprintf(f, ",\n        \"max_abs_u_diff\": ");
      json_vec(f, a.max_u_diff.data(), 4);
      std::fprintf(f, ",\n        \"max_abs_q_diff\": ");
      json_vec(f, a.max_q_diff.data(), 4);
      std::fprintf(f, "\n      },\n      \"replay\": {\n        \"samples\": %zu,\n        \"ok\": %s,\n", rp.samples,
                   rp.ok ? "true" : "false");
      std::fprintf(f, "        \"max_abs_tau_hat_diff\": ");
      json_vec(f, rp.max_tau_hat_diff.data(), 4);
      std::fprintf(f, ",\n        \"max_abs_u_diff\": ");
      json_vec(f, rp.max_u_diff.data(), 4);
      std::fprintf(f, "\n      }");
      if (r.stable && d.stable) {
        std::fprintf(f, ",\n      \"rms_position_error\": {\"double\": ");
        json_vec(f, d.rms_position.data(), 4);
        std::fprintf(f, ", \"%s\": ", nldo::sim::scalar_name(r.scalar));
        json_vec(f, r.rms_position.data(), 4);
        std::fprintf(f, ", \"relative_difference\": ");
        json_rel(f, r.rms_position, d.rms_position);
        std::fprintf(f, "},\n      \"rms_disturbance_error\": {\"double\": ");
        json_vec(f, d.rms_disturbance.data(), 4);
        std::fprintf(f, ", \"%s\": ", nldo::sim::scalar_name(r.scalar));
        json_vec(f, r.rms_disturbance.data(), 4);
        std::fprintf(f, ", \"relative_difference\": ");
        json_rel(f, r.rms_disturbance, d.rms_disturbance);
        std::fprintf(f, "}");
      }
      std::fprintf(f, "\n    }");
    }
  std::fprintf(f, "\n  ],\n  \"figures\": [");
  for (std::size_t i = 0; i < figures.size(); ++i) std::fprintf(f, "%s\"%s\"", i ? ", " : "", figures[i].c_str());
  std::fprintf(f, "]\n}\n");
  return std::fclose(f) == 0;
}

void print_table(const std::vector<CaseRuns>& cases, const CliOptions& cli, bool disturbance) {
  static const char* const kTitle[3] = {"no DOB", "Liu & Peng", "proposed NLDO"};
  if (disturbance)
    std::printf("\nTable 4: RMS disturbance error tau_d - tau_d^ over 0 <= t <= T (N.m; joint 3 in N)\n");
  else
    std::printf("\nTable 3: RMS position error over 0 <= t <= T (joints 1, 2, 4 in rad; joint 3 in m)\n");
  std::printf("%-6s", "");
  for (const CaseRuns& c : cases) {
    const int w = static_cast<int>(11 * (cli.scalars.size() + 1));
    std::printf(" | %-*s", w - 1, kTitle[case_index(c.study_case)]);
  }
  std::printf("\n%-6s", "joint");
  for (std::size_t i = 0; i < cases.size(); ++i) {
    std::printf(" |");
    for (const ScalarKind s : cli.scalars) std::printf(" %10s", nldo::sim::scalar_name(s));
    std::printf(" %10s", "paper");
  }
  std::printf("\n");
  for (int j = 0; j < 4; ++j) {
    std::printf("%-6d", j + 1);
    for (const CaseRuns& c : cases) {
      std::printf(" |");
      for (const ScalarKind s : cli.scalars) {
        const StudyResult& r = c.run[sk(s)];
        if (!c.have[sk(s)]) std::printf(" %10s", "-");
        else if (!r.stable) std::printf(" %10s", "unstable");
        else std::printf(" %10.3e", disturbance ? r.rms_disturbance(j) : r.rms_position(j));
      }
      const int ci = case_index(c.study_case);
      if (disturbance && c.study_case == StudyCase::kNone) std::printf(" %10s", "-");
      else std::printf(" %10.3e", disturbance ? PaperTables::kDisturbance[ci][j] : PaperTables::kPosition[ci][j]);
    }
    std::printf("\n");
  }
  if (disturbance)
    std::printf("(no DOB: tau_d^ = 0, so its Table 4 column is the RMS of tau_d itself; not in the paper)\n");
}

void print_agreement(const std::vector<CaseRuns>& cases) {
  bool any = false;
  for (const CaseRuns& c : cases)
    for (int k = 1; k < 3; ++k) any = any || (c.have[k] && c.have[0]);
  if (!any) return;
  std::printf("\nAgreement with the double run, per joint 1..4 (N.m; joint 3 in N)\n");
  std::printf("closed loop: max over the whole run of |x - x_double| (the plant feeds back);\n");
  std::printf("replay: the controller in the scalar on the double run's inputs (arithmetic only)\n");
  for (const CaseRuns& c : cases)
    for (int k = 1; k < 3; ++k) {
      if (!c.have[k] || !c.have[0]) continue;
      const auto& a = c.closed_loop[k];
      const auto& rp = c.replay[k];
      std::printf("  %-8s %-6s closed loop max|dtau_d^| %9.2e %9.2e %9.2e %9.2e   max|du| %9.2e %9.2e %9.2e %9.2e%s\n",
                  nldo::sim::case_name(c.study_case), nldo::sim::scalar_name(static_cast<ScalarKind>(k)),
                  a.max_tau_hat_diff(0), a.max_tau_hat_diff(1), a.max_tau_hat_diff(2), a.max_tau_hat_diff(3),
                  a.max_u_diff(0), a.max_u_diff(1), a.max_u_diff(2), a.max_u_diff(3),
                  a.complete ? "" : "  (runs of different length)");
      std::printf("  %-8s %-6s replay      max|dtau_d^| %9.2e %9.2e %9.2e %9.2e   max|du| %9.2e %9.2e %9.2e %9.2e%s\n",
                  "", "", rp.max_tau_hat_diff(0), rp.max_tau_hat_diff(1), rp.max_tau_hat_diff(2),
                  rp.max_tau_hat_diff(3), rp.max_u_diff(0), rp.max_u_diff(1), rp.max_u_diff(2), rp.max_u_diff(3),
                  rp.ok ? "" : ("  (" + rp.message + ")").c_str());
    }
}

// Figures 4-7 of section 5 through the shared figure writer (nldo_sim/study_figures.hpp).
std::vector<std::string> make_plots(const std::string& dir, const std::vector<CaseRuns>& cases,
                                    const CliOptions& cli) {
  namespace plot = nldo::sim::plot;
  plot::FigureSpec spec;
  spec.program = "nldo_scara_study";
  spec.script = "scara_figures.gp";
  spec.what = "figures 4-7 of section 5";
  spec.joints = {{1, "rad", "N.m"}, {2, "rad", "N.m"}, {3, "m", "N"}, {4, "rad", "N.m"}};
  spec.cases = {{"none", "no DOB", "no DOB", false, "lc rgb '#d62728' lw 1.5", ""},
                {"liu-peng", "Liu & Peng DOB", "Liu & Peng", true, "lc rgb '#1f77b4' lw 1.5", "lc rgb '#7fb3d5' dt 2 lw 1.2"},
                {"nldo", "proposed NLDO", "NLDO", true, "lc rgb '#2ca02c' lw 1.5", "lc rgb '#333333' dt 3 lw 1.2"}};
  const char* const stems[4] = {"fig4_positions", "fig5_position_errors", "fig6_disturbances", "fig7_disturbance_errors"};
  const char* const titles[4] = {"Figure 4: joint positions", "Figure 5: position tracking errors q_ref - q",
                                 "Figure 6: disturbance tau_d and estimate tau_d^",
                                 "Figure 7: disturbance tracking errors tau_d - tau_d^"};
  plot::name_figures(spec, stems, titles);
  std::vector<plot::FigureSet> sets;
  for (const ScalarKind s : cli.scalars) {
    plot::FigureSet fs = plot::figure_set(spec, s, nldo::sim::scalar_name(s), "Q16.16");
    for (const CaseRuns& c : cases)
      if (c.have[sk(s)]) fs.has[static_cast<std::size_t>(case_index(c.study_case))] = true;
    sets.push_back(fs);
  }
  return plot::make_plots(dir, spec, sets);
}

}  // namespace

int main(int argc, char** argv) {
  const nldo::sim::Result<CliOptions> parsed = nldo::sim::parse_cli(argc, argv);
  if (!parsed) {
    std::fprintf(stderr, "nldo_scara_study: %s\n\n%s", parsed.error().message.c_str(),
                 nldo::sim::cli_usage().c_str());
    return 2;
  }
  const CliOptions& cli = parsed.value();
  if (cli.help) {
    std::printf("%s", nldo::sim::cli_usage().c_str());
    return 0;
  }
  if (const nldo::sim::Status valid = nldo::sim::validate(cli.study); !valid) {
    std::fprintf(stderr, "nldo_scara_study: %s\n", valid.error().message.c_str());
    return 2;
  }
  if (!nldo::sim::study::make_output_dir("nldo_scara_study", cli.out_dir)) return 4;

  std::vector<CaseRuns> cases;
  bool all_stable = true;
  std::size_t csv_files = 0;
  for (const StudyCase c : cli.cases) {
    CaseRuns cr;
    cr.study_case = c;
    for (const ScalarKind s : cli.scalars) {  // double first (parse_cli guarantees it)
      nldo::sim::StudyOptions o = cli.study;
      o.study_case = c;
      const std::string label = std::string(nldo::sim::case_name(c)) + "/" + nldo::sim::scalar_name(s);
      if (cli.progress) o.progress = nldo::sim::study::progress_printer(label);
      const auto t0 = std::chrono::steady_clock::now();
      StudyResult r = nldo::sim::run_scara_study(s, o);
      cr.seconds[sk(s)] = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      if (!r.stable) {
        std::fprintf(stderr, "\n[%s] UNSTABLE: %s (simulation stopped; %zu samples logged)\n", label.c_str(),
                     r.message.c_str(), r.samples);
        all_stable = false;
      }
      if (r.saturations + r.divisions_by_zero + r.domain_errors != 0)
        std::fprintf(stderr, "[%s] fixed-point events: %u saturations, %u divisions by zero, %u domain errors\n",
                     label.c_str(), r.saturations, r.divisions_by_zero, r.domain_errors);
      const std::string csv = cli.out_dir + "/" + csv_name(r);
      if (!write_csv(csv, r)) {
        std::fprintf(stderr, "nldo_scara_study: cannot write %s\n", csv.c_str());
        return 4;
      }
      ++csv_files;
      if (s != ScalarKind::kDouble && cr.have[0]) {
        cr.closed_loop[sk(s)] = nldo::sim::compare_runs(cr.run[0], r);
        cr.replay[sk(s)] = s == ScalarKind::kFloat
                               ? nldo::sim::replay_against_log<float>(o, cr.run[0].log)
                               : nldo::sim::replay_against_log<nldo::sim::StudyFixed>(o, cr.run[0].log);
        r.log.clear();
        r.log.shrink_to_fit();
      }
      cr.run[sk(s)] = std::move(r);
      cr.have[sk(s)] = true;
    }
    cr.run[0].log.clear();
    cr.run[0].log.shrink_to_fit();
    cases.push_back(std::move(cr));
  }
  print_table(cases, cli, false);
  print_table(cases, cli, true);
  print_agreement(cases);
  std::printf("\nWall time per run (s; %.3g s simulated, plant RK4 at %.3g kHz):\n",
              cli.study.duration_s + cli.study.settle_s, 1e-3 * cli.study.substeps / cli.study.period_s);
  for (const CaseRuns& c : cases) {
    std::printf("  %-8s", nldo::sim::case_name(c.study_case));
    for (const ScalarKind s : cli.scalars)
      if (c.have[sk(s)]) std::printf("  %s %.3f", nldo::sim::scalar_name(s), c.seconds[sk(s)]);
    std::printf("\n");
  }
  for (const CaseRuns& c : cases)
    if (c.have[sk(ScalarKind::kFixed)]) {
      const StudyResult& r = c.run[sk(ScalarKind::kFixed)];
      std::printf("Q16.16 %-8s: %u saturations, %u divisions by zero, %u domain errors; digest %016" PRIx64 "\n",
                  nldo::sim::case_name(c.study_case), r.saturations, r.divisions_by_zero, r.domain_errors, r.digest);
    }

  std::vector<std::string> figures;
  if (cli.plots) figures = make_plots(cli.out_dir, cases, cli);
  const std::string summary = cli.out_dir + "/summary.json";
  if (!write_summary(summary, cli, cases, figures)) {
    std::fprintf(stderr, "nldo_scara_study: cannot write %s\n", summary.c_str());
    return 4;
  }
  std::printf("\nwrote %s, %zu CSV file(s)", summary.c_str(), csv_files);
  if (!figures.empty()) std::printf(", %zu PNG figure(s) (script scara_figures.gp)", figures.size());
  std::printf(" in %s\n", cli.out_dir.c_str());
  if (!all_stable) {
    std::fprintf(stderr, "nldo_scara_study: at least one case was unstable (see above and %s)\n", summary.c_str());
    return 3;
  }
  return 0;
}
