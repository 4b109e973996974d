// nldo_phantom_study: the PHANToM Omni study of section 6 (see nldo_sim/phantom_study.hpp).
#include "nldo_sim/phantom_study.hpp"
#include "nldo_sim/study_cli.hpp"
#include "nldo_sim/study_figures.hpp"
#include "nldo_sim/study_io.hpp"
#include "nldo_sim/study_output.hpp"

#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

namespace {

namespace ph = nldo::sim::phantom;
using ph::PaperTables;
using ph::PhantomCase;
using ph::PhantomResult;
using ph::ScalarKind;

constexpr const char* kProgram = "nldo_phantom_study";

int ci(PhantomCase c) { return static_cast<int>(c); }

const char* title(PhantomCase c) {
  switch (c) {
    case PhantomCase::kNone: return "no DOB";
    case PhantomCase::kLiuPeng: return "Liu & Peng";
    case PhantomCase::kKatsura: return "Katsura";
    case PhantomCase::kNldo: return "proposed";
  }
  return "?";
}

bool write_csv(const std::string& path, const PhantomResult& r) {
  static constexpr int kJoints[2] = {1, 3};
  return nldo::sim::study::write_log_csv<2>(path, r.log, kJoints);
}

// The shared JSON writer (nldo_sim/study_io.hpp).
void json_vec(std::FILE* f, const double* v, int n) { nldo::sim::json::vector(f, v, n); }

struct CaseRuns {
  PhantomResult dbl;
  std::vector<PhantomResult> others;  // float / fixed (logs cleared after the agreement)
  std::vector<ph::Agreement> agreements;
};

void write_result(std::FILE* f, const PhantomResult& r, const char* indent) {
  nldo::sim::study::write_outcome_json(f, r, indent);
  std::fprintf(f, ",\n%s\"rms_tau_d\": ", indent);
  if (r.stable) json_vec(f, r.rms_tau_d.data(), 2);
  else std::fprintf(f, "null");
  std::fprintf(f, ",\n%s\"samples\": %zu,\n%s\"digest_fnv1a64\": \"%016" PRIx64 "\",\n", indent, r.samples, indent,
               r.digest);
  std::fprintf(f, "%s\"max_abs_u\": ", indent);
  json_vec(f, r.max_abs_u.data(), 2);
  std::fprintf(f, ",\n%s\"dt_lambda_max_y_minv\": %.6g,\n", indent, r.dt_lambda_max);
  std::fprintf(f, "%s\"faulted_steps\": %u,\n%s\"fixed_saturations\": %u,\n%s\"fixed_divisions_by_zero\": %u,\n", indent,
               r.faulted_steps, indent, r.saturations, indent, r.divisions_by_zero);
  std::fprintf(f, "%s\"stuck_fraction\": ", indent);
  json_vec(f, r.stuck_fraction, 2);
  std::fprintf(f, ",\n%s\"stick_releases\": %" PRIu64 ",\n%s\"stick_slip_fallback_solves\": %" PRIu64, indent,
               r.releases, indent, r.fallback_solves);
}

bool write_summary(const std::string& path, const ph::CliOptions& cli, const std::vector<CaseRuns>& runs,
                   const std::vector<std::string>& figures) {
  std::FILE* f = std::fopen(path.c_str(), "w");
  if (f == nullptr) return false;
  const auto& s = cli.study;
  const nldo::model::PhantomParams plant = s.perturb_parameters ? ph::perturbed_parameters(s.seed)
                                                                 : nldo::model::phantom_table5_central();
  std::fprintf(f, "{\n  \"study\": \"PHANToM Omni, section 6 (simulation)\",\n");
  std::fprintf(f, "  \"sample_period_s\": %.17g,\n  \"plant_substeps\": %d,\n  \"duration_s\": %.17g,\n", s.period_s,
               s.substeps, s.duration_s);
  std::fprintf(f, "  \"rms_window\": \"0 <= t <= duration_s\",\n");
  std::fprintf(f, "  \"kp\": %.17g,\n  \"kd\": %.17g,\n  \"y\": %.17g,\n  \"liu_peng_k\": %.17g,\n", s.kp, s.kd, s.y,
               s.liu_peng_k);
  std::fprintf(f, "  \"katsura_g_reac\": %.17g,\n  \"katsura_k_tn\": 1,\n  \"katsura_nhat\": \"%s\",\n", s.katsura_g,
               s.katsura_nhat_zero ? "zero" : "model");
  const auto mn = ph::nominal_diagonal_inertia();
  std::fprintf(f, "  \"constant_inertia_estimate\": ");
  json_vec(f, mn.data(), 2);
  std::fprintf(f, ",\n  \"payload_mass_kg\": %.17g,\n  \"payload_torque_joint3\": \"%s m g l1 sin(q3)\",\n  \"friction\": %s,\n",
               s.payload_mass_kg, s.payload_sign_printed ? "+" : "-", s.friction ? "true" : "false");
  const auto fr = ph::omni_friction();
  std::fprintf(f, "  \"friction_per_joint\": {\"coulomb\": %.17g, \"stiction\": %.17g, \"viscous\": %.17g, "
                  "\"stribeck_velocity\": %.17g},\n",
               fr.joint[0].coulomb, fr.joint[0].stiction, fr.joint[0].viscous, fr.joint[0].stribeck_velocity);
  std::fprintf(f, "  \"perturb_parameters\": %s,\n  \"seed\": %" PRIu64 ",\n  \"plant_alpha\": ",
               s.perturb_parameters ? "true" : "false", s.seed);
  json_vec(f, plant.alpha, 8);
  std::fprintf(f, ",\n  \"reference\": {\"amplitude_rad\": ");
  json_vec(f, s.reference.amplitude, 2);
  std::fprintf(f, ", \"frequency_hz\": ");
  json_vec(f, s.reference.frequency, 2);
  std::fprintf(f, ", \"offset_rad\": ");
  json_vec(f, s.reference.offset, 2);
  std::fprintf(f, "},\n  \"fixed_point_format\": \"Q%d.%d\",\n  \"cases\": [\n", 31 - ph::kFixedFracBits,
               ph::kFixedFracBits);
  for (std::size_t c = 0; c < runs.size(); ++c) {
    const PhantomResult& r = runs[c].dbl;
    std::fprintf(f, "    {\n      \"case\": \"%s\",\n      \"scalar\": \"double\",\n", ph::case_name(r.study_case));
    write_result(f, r, "      ");
    std::fprintf(f, ",\n      \"paper_rms_position_error\": ");
    json_vec(f, PaperTables::kPosition[ci(r.study_case)], 2);
    std::fprintf(f, ",\n      \"paper_rms_disturbance_error\": ");
    json_vec(f, PaperTables::kDisturbance[ci(r.study_case)], 2);
    std::fprintf(f, ",\n      \"csv\": \"%s.csv\",\n      \"other_scalars\": [", ph::case_name(r.study_case));
    for (std::size_t k = 0; k < runs[c].others.size(); ++k) {
      const PhantomResult& o = runs[c].others[k];
      const ph::Agreement& a = runs[c].agreements[k];
      std::fprintf(f, "%s\n        {\n          \"scalar\": \"%s\",\n", k ? "," : "", ph::scalar_name(o.scalar));
      write_result(f, o, "          ");
      if (o.stable && r.stable) {
        std::fprintf(f, ",\n          \"max_abs_tau_hat_minus_double\": %.6g,\n          \"max_abs_u_minus_double\": %.6g,\n",
                     a.max_tau_hat_diff, a.max_u_diff);
        std::fprintf(f, "          \"rms_position_rel_diff\": ");
        json_vec(f, a.rms_position_rel.data(), 2);
        std::fprintf(f, ",\n          \"rms_disturbance_rel_diff\": ");
        json_vec(f, a.rms_disturbance_rel.data(), 2);
      }
      std::fprintf(f, ",\n          \"csv\": \"%s-%s.csv\"\n        }", ph::case_name(o.study_case), ph::scalar_name(o.scalar));
    }
    std::fprintf(f, "%s]\n    }%s\n", runs[c].others.empty() ? "" : "\n      ", c + 1 < runs.size() ? "," : "");
  }
  std::fprintf(f, "  ],\n  \"figures\": [");
  for (std::size_t i = 0; i < figures.size(); ++i) std::fprintf(f, "%s\"%s\"", i ? ", " : "", figures[i].c_str());
  std::fprintf(f, "]\n}\n");
  return std::fclose(f) == 0;
}

std::string paper(double v) {
  char buf[32];
  if (std::isnan(v)) std::snprintf(buf, sizeof buf, "%11s", "-");
  else std::snprintf(buf, sizeof buf, "%11.3e", v);
  return buf;
}

void print_tables(const std::vector<CaseRuns>& runs) {
  std::printf("\nTable 6: RMS position error q_ref - q over 0 <= t <= T (rad)\n");
  std::printf("%-14s %11s %11s   %11s %11s\n", "case", "joint1 sim", "paper", "joint3 sim", "paper");
  for (const auto& cr : runs) {
    const PhantomResult& r = cr.dbl;
    const double* p = PaperTables::kPosition[ci(r.study_case)];
    if (!r.stable) {
      std::printf("%-14s %11s %s   %11s %s   (%s)\n", title(r.study_case), "unstable", paper(p[0]).c_str(), "unstable",
                  paper(p[1]).c_str(), r.message.c_str());
      continue;
    }
    std::printf("%-14s %11.3e %s   %11.3e %s\n", title(r.study_case), r.rms_position(0), paper(p[0]).c_str(),
                r.rms_position(1), paper(p[1]).c_str());
  }
  std::printf("(Katsura: not in the paper's Table 6)\n");
  std::printf("\nTable 7: RMS disturbance error tau_d - tau_d^ over 0 <= t <= T (N.m); tau_d = M^ qdd + N^ - u\n");
  std::printf("%-14s %11s %11s   %11s %11s   %21s\n", "case", "joint1 sim", "paper", "joint3 sim", "paper", "RMS tau_d (j1, j3)");
  for (const auto& cr : runs) {
    const PhantomResult& r = cr.dbl;
    const double* p = PaperTables::kDisturbance[ci(r.study_case)];
    const std::string p0 = paper(p[0]), p1 = paper(p[1]);
    if (!r.stable) {
      std::printf("%-14s %11s %s   %11s %s\n", title(r.study_case), "unstable", p0.c_str(), "unstable", p1.c_str());
      continue;
    }
    std::printf("%-14s %11.3e %s   %11.3e %s   %10.3e %10.3e\n", title(r.study_case), r.rms_disturbance(0), p0.c_str(),
                r.rms_disturbance(1), p1.c_str(), r.rms_tau_d(0), r.rms_tau_d(1));
  }
  std::printf("(no DOB: tau_d^ = 0, so its row is the RMS of tau_d itself; not in the paper)\n");

  std::printf("\nStability: sampled-data limit dt*lambda_max(Y M^-1) < 2 at the configured rate\n");
  for (const auto& cr : runs) {
    const PhantomResult& r = cr.dbl;
    if (r.study_case == PhantomCase::kNone) {
      std::printf("  %-12s no observer; %s\n", title(r.study_case), r.stable ? "stable" : "UNSTABLE");
      continue;
    }
    std::printf("  %-12s dt*lambda_max = %.4g (%s); run %s\n", title(r.study_case), r.dt_lambda_max,
                r.dt_lambda_max < 2.0 ? "< 2: inside the limit" : ">= 2: OUTSIDE the limit",
                r.stable ? "stable" : ("UNSTABLE: " + r.message).c_str());
  }

  bool any = false;
  for (const auto& cr : runs) any = any || !cr.others.empty();
  if (!any) return;
  std::printf("\nScalar agreement with the double run (closed loop, each scalar drives its own plant)\n");
  std::printf("%-12s %-7s %13s %13s %15s %15s %6s\n", "case", "scalar", "max|dtau^|", "max|du|", "dRMS pos j1,j3",
              "dRMS dist j1,j3", "sat");
  for (const auto& cr : runs)
    for (std::size_t k = 0; k < cr.others.size(); ++k) {
      const PhantomResult& o = cr.others[k];
      if (!o.stable || !cr.dbl.stable) {
        std::printf("%-12s %-7s %s\n", title(o.study_case), ph::scalar_name(o.scalar),
                    o.stable ? "(double run unstable)" : ("UNSTABLE: " + o.message).c_str());
        continue;
      }
      const ph::Agreement& a = cr.agreements[k];
      std::printf("%-12s %-7s %13.3e %13.3e %6.2f%% %6.2f%% %6.2f%% %6.2f%% %6u\n", title(o.study_case),
                  ph::scalar_name(o.scalar), a.max_tau_hat_diff, a.max_u_diff, 100 * a.rms_position_rel(0),
                  100 * a.rms_position_rel(1), 100 * a.rms_disturbance_rel(0), 100 * a.rms_disturbance_rel(1),
                  o.saturations);
    }
  std::printf("(fixed = Q%d.%d; sat = fixed-point saturations over the run)\n", 31 - ph::kFixedFracBits,
              ph::kFixedFracBits);
}

// The four figures of the study (joints 1 and 3) through the shared figure writer
// (nldo_sim/study_figures.hpp), one set per scalar.
std::vector<std::string> make_plots(const std::string& dir, const std::vector<CaseRuns>& runs, const ph::CliOptions& cli) {
  namespace plot = nldo::sim::plot;
  plot::FigureSpec spec;
  spec.program = kProgram;
  spec.script = "phantom_figures.gp";
  spec.what = "the section 6 study in simulation";
  spec.joints = {{1, "rad", "N.m"}, {3, "rad", "N.m"}};
  spec.cases = {{"none", "no DOB", "no DOB", false, "lc rgb '#d62728' lw 1.5", ""},
                {"liu-peng", "Liu & Peng DOB", "Liu & Peng", true, "lc rgb '#1f77b4' lw 1.5", "lc rgb '#7fb3d5' dt 2 lw 1.2"},
                {"katsura", "Katsura DOB", "Katsura", true, "lc rgb '#ff7f0e' lw 1.5", "lc rgb '#f5b878' dt 2 lw 1.2"},
                {"nldo", "proposed NLDO", "NLDO", true, "lc rgb '#2ca02c' lw 1.5", "lc rgb '#333333' dt 3 lw 1.2"}};
  const char* const stems[4] = {"phantom_positions", "phantom_position_errors", "phantom_disturbances",
                                "phantom_disturbance_errors"};
  const char* const titles[4] = {"PHANToM: joint positions", "PHANToM: position tracking errors q_ref - q",
                                 "PHANToM: disturbance tau_d and estimate tau_d^",
                                 "PHANToM: disturbance tracking errors tau_d - tau_d^"};
  plot::name_figures(spec, stems, titles);
  std::vector<plot::FigureSet> sets;
  for (const ScalarKind s : cli.scalars) {
    plot::FigureSet fs = plot::figure_set(
        spec, s, ph::scalar_name(s),
        "Q" + std::to_string(31 - ph::kFixedFracBits) + "." + std::to_string(ph::kFixedFracBits), "-");
    for (const CaseRuns& cr : runs) {
      const std::size_t c = static_cast<std::size_t>(ci(cr.dbl.study_case));
      if (s == ScalarKind::kDouble) fs.has[c] = true;
      for (const PhantomResult& o : cr.others)
        if (o.scalar == s) fs.has[c] = true;
    }
    sets.push_back(fs);
  }
  return plot::make_plots(dir, spec, sets);
}

}  // namespace

int main(int argc, char** argv) {
  const nldo::sim::Result<ph::CliOptions> parsed = ph::parse_cli(argc, argv);
  if (!parsed) {
    std::fprintf(stderr, "%s: %s\n\n%s", kProgram, parsed.error().message.c_str(),
                 ph::cli_usage().c_str());
    return 2;
  }
  const ph::CliOptions& cli = parsed.value();
  if (cli.help) {
    std::printf("%s", ph::cli_usage().c_str());
    return 0;
  }
  if (const nldo::sim::Status valid = ph::validate(cli.study); !valid) {
    std::fprintf(stderr, "%s: %s\n", kProgram, valid.error().message.c_str());
    return 2;
  }
  if (!nldo::sim::study::make_output_dir(kProgram, cli.out_dir)) return 4;

  std::vector<CaseRuns> runs;
  bool all_stable = true;
  for (const PhantomCase c : cli.cases) {
    CaseRuns cr;
    for (const ScalarKind sk : cli.scalars) {
      ph::PhantomOptions o = cli.study;
      o.study_case = c;
      o.scalar = sk;
      const std::string label = std::string(ph::case_name(c)) + "/" + ph::scalar_name(sk);
      if (cli.progress) o.progress = nldo::sim::study::progress_printer(label);
      PhantomResult r = ph::run_phantom_study(o);
      if (!r.stable) {
        std::fprintf(stderr, "\n[%s] UNSTABLE: %s (simulation stopped; %zu samples logged)\n", label.c_str(),
                     r.message.c_str(), r.samples);
        all_stable = false;
      }
      const std::string csv = cli.out_dir + "/" + ph::case_name(c) +
                              (sk == ScalarKind::kDouble ? std::string() : std::string("-") + ph::scalar_name(sk)) + ".csv";
      if (!write_csv(csv, r)) {
        std::fprintf(stderr, "%s: cannot write %s\n", kProgram, csv.c_str());
        return 4;
      }
      if (sk == ScalarKind::kDouble) {
        cr.dbl = std::move(r);
      } else {
        cr.agreements.push_back(ph::agreement(r, cr.dbl));
        r.log.clear();
        r.log.shrink_to_fit();
        cr.others.push_back(std::move(r));
      }
    }
    cr.dbl.log.clear();
    cr.dbl.log.shrink_to_fit();
    runs.push_back(std::move(cr));
  }
  print_tables(runs);
  std::vector<std::string> figures;
  if (cli.plots) figures = make_plots(cli.out_dir, runs, cli);
  const std::string summary = cli.out_dir + "/summary.json";
  if (!write_summary(summary, cli, runs, figures)) {
    std::fprintf(stderr, "%s: cannot write %s\n", kProgram, summary.c_str());
    return 4;
  }
  std::printf("\nwrote %s, the CSV files", summary.c_str());
  if (!figures.empty()) std::printf(", %zu PNG figure(s) (script phantom_figures.gp)", figures.size());
  std::printf(" in %s\n", cli.out_dir.c_str());
  if (!all_stable) {
    std::fprintf(stderr, "%s: at least one case was unstable (see above and %s)\n", kProgram, summary.c_str());
    return 3;
  }
  return 0;
}
