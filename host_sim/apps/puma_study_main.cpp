// nldo_puma_study: the PUMA 560 study (see nldo_sim/puma_study.hpp), with the controller and
// observer in double, float and Q<20> against the double plant, the agreement of float and
// Q<20> with double, and the figures through gnuplot.
#include <chrono>
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "nldo_sim/puma_study.hpp"
#include "nldo_sim/study_cli.hpp"
#include "nldo_sim/study_figures.hpp"
#include "nldo_sim/study_io.hpp"
#include "nldo_sim/study_output.hpp"

namespace {

namespace pu = nldo::sim::puma;
using pu::PumaCase;
using pu::PumaResult;
using pu::ScalarKind;

constexpr const char* kProgram = "nldo_puma_study";

int ci(PumaCase c) { return static_cast<int>(c); }
int sk(ScalarKind s) { return static_cast<int>(s); }

const char* title(PumaCase c) {
  switch (c) {
    case PumaCase::kNone: return "no DOB";
    case PumaCase::kLinearDob: return "linear DOB";
    case PumaCase::kNldo: return "NLDO";
  }
  return "?";
}

// <case>.csv for double, <case>_float.csv, <case>_q20.csv (as the SCARA study names them).
std::string csv_name(PumaCase c, ScalarKind s) {
  std::string n = pu::case_name(c);
  if (s != ScalarKind::kDouble) n += std::string("_") + pu::scalar_name(s);
  return n + ".csv";
}

void json_vec(std::FILE* f, const double* v, int n) { nldo::sim::json::vector(f, v, n); }

// One case in every scalar that was run, with the agreement of each non-double run.
struct CaseRuns {
  PumaCase study_case = PumaCase::kNldo;
  bool have[3] = {false, false, false};  // indexed by ScalarKind
  PumaResult run[3];
  double seconds[3] = {0, 0, 0};
  pu::Agreement agreement[3];
};

void json_run(std::FILE* f, const CaseRuns& c, ScalarKind s, const char* indent) {
  const PumaResult& r = c.run[sk(s)];
  std::fprintf(f, "%s{\n%s  \"case\": \"%s\",\n%s  \"scalar\": \"%s\",\n", indent, indent,
               pu::case_name(r.study_case), indent, pu::scalar_name(r.scalar));
  const std::string in = std::string(indent) + "  ";
  const char* i2 = in.c_str();
  nldo::sim::study::write_outcome_json(f, r, i2);
  std::fprintf(f, ",\n%s\"rms_tau_d\": ", i2);
  if (r.stable)
    json_vec(f, r.rms_tau_d.data(), 6);
  else
    std::fprintf(f, "null");
  std::fprintf(f, ",\n%s\"samples\": %zu,\n%s\"wall_time_s\": %.4f,\n", i2, r.samples, i2,
               c.seconds[sk(s)]);
  std::fprintf(f, "%s\"digest_fnv1a64\": \"%016" PRIx64 "\",\n%s\"max_abs_u\": ", i2, r.digest, i2);
  json_vec(f, r.max_abs_u.data(), 6);
  std::fprintf(f, ",\n%s\"dt_lambda_max_y_minv\": %.6g,\n", i2, r.dt_lambda_max);
  std::fprintf(f, "%s\"certified_box_violations\": %zu,\n%s\"max_velocity_over_limit\": %.6g,\n",
               i2, r.box_violations, i2, r.max_velocity_ratio);
  std::fprintf(f, "%s\"torque_limited_steps\": %u,\n%s\"faulted_steps\": %u,\n", i2,
               r.limited_steps, i2, r.faulted_steps);
  std::fprintf(f,
               "%s\"fixed_point_events\": {\"saturations\": %u, \"divisions_by_zero\": %u, "
               "\"domain_errors\": %u, \"saturated_steps\": %u}",
               i2, r.saturations, r.divisions_by_zero, r.domain_errors, r.saturated_steps);
  if (s != ScalarKind::kDouble && c.have[0] && r.stable && c.run[0].stable) {
    const pu::Agreement& a = c.agreement[sk(s)];
    std::fprintf(
        f, ",\n%s\"max_abs_tau_hat_minus_double\": %.6g,\n%s\"max_abs_u_minus_double\": %.6g,\n",
        i2, a.max_tau_hat_diff, i2, a.max_u_diff);
    std::fprintf(f, "%s\"rms_position_rel_diff\": ", i2);
    json_vec(f, a.rms_position_rel.data(), 6);
    std::fprintf(f, ",\n%s\"rms_disturbance_rel_diff\": ", i2);
    json_vec(f, a.rms_disturbance_rel.data(), 6);
  }
  std::fprintf(f, ",\n%s\"csv\": \"%s\"\n%s}", i2, csv_name(r.study_case, s).c_str(), indent);
}

bool write_summary(const std::string& path, const pu::CliOptions& cli,
                   const std::vector<CaseRuns>& cases, const std::vector<std::string>& figures) {
  std::FILE* f = std::fopen(path.c_str(), "w");
  if (f == nullptr) return false;
  const auto& s = cli.study;
  std::fprintf(
      f,
      "{\n  \"study\": \"PUMA 560 with drives, NLDO vs no DOB vs linear DOB\",\n  \"scalars\": [");
  for (std::size_t i = 0; i < cli.scalars.size(); ++i)
    std::fprintf(f, "%s\"%s\"", i ? ", " : "", pu::scalar_name(cli.scalars[i]));
  std::fprintf(f,
               "],\n  \"fixed_point_format\": \"Q%d.%d (nldo::fixed::Q<%d>)\",\n  "
               "\"plant_scalar\": \"double\",\n",
               31 - pu::kFixedFracBits, pu::kFixedFracBits, pu::kFixedFracBits);
  std::fprintf(
      f, "  \"sample_period_s\": %.17g,\n  \"plant_substeps\": %d,\n  \"duration_s\": %.17g,\n",
      s.period_s, s.substeps, s.duration_s);
  std::fprintf(f, "  \"manoeuvre_s\": %.17g,\n  \"target_rad\": ", s.manoeuvre_s);
  const nldo::Vec<double, 6> target = pu::manoeuvre_target();
  json_vec(f, target.data(), 6);
  std::fprintf(f, ",\n  \"rms_window\": \"0 <= t <= duration_s\",\n");
  std::fprintf(f, "  \"kp\": %.17g,\n  \"kv\": %.17g,\n  \"y\": %.17g,\n", s.kp, s.kv, s.y);
  const nldo::Vec<double, 6> m0 = pu::linear_dob_inertia();
  std::fprintf(f, "  \"linear_dob_inertia\": ");
  json_vec(f, m0.data(), 6);
  std::fprintf(
      f, ",\n  \"payload_mass_kg\": %.17g,\n  \"payload_offset_m\": %.17g,\n  \"friction\": %s,\n",
      s.payload.mass_kg, s.payload.offset_m, s.friction ? "true" : "false");
  const pu::JointFriction fr;
  std::fprintf(f, "  \"friction_coulomb\": ");
  json_vec(f, fr.coulomb, 6);
  std::fprintf(f, ",\n  \"friction_viscous\": ");
  json_vec(f, fr.viscous, 6);
  std::fprintf(f, ",\n  \"friction_smoothing_velocity\": %.17g,\n  \"cases\": [\n",
               fr.smoothing_velocity);
  bool first = true;
  for (const CaseRuns& c : cases)
    for (const ScalarKind s2 : cli.scalars) {
      if (!c.have[sk(s2)]) continue;
      std::fprintf(f, "%s", first ? "" : ",\n");
      first = false;
      json_run(f, c, s2, "    ");
    }
  std::fprintf(f, "\n  ],\n  \"figures\": [");
  for (std::size_t i = 0; i < figures.size(); ++i)
    std::fprintf(f, "%s\"%s\"", i ? ", " : "", figures[i].c_str());
  std::fprintf(f, "]\n}\n");
  return std::fclose(f) == 0;
}

// RMS tracking error (rad) and disturbance-estimation error (N.m) per joint, one column per case
// (double), like the SCARA study's Tables 3 and 4 side by side.
void print_tables(const std::vector<CaseRuns>& cases) {
  for (const bool disturbance : {false, true}) {
    if (disturbance)
      std::printf(
          "\nRMS disturbance-estimation error tau_d - tau_d^ over 0 <= t <= T (N.m), double\n");
    else
      std::printf("\nRMS tracking error q_ref - q over 0 <= t <= T (rad), double\n");
    std::printf("%-6s", "joint");
    for (const CaseRuns& c : cases) std::printf(" %12s", title(c.study_case));
    if (disturbance) std::printf(" %12s", "RMS tau_d");
    std::printf("\n");
    for (int j = 0; j < 6; ++j) {
      std::printf("%-6d", j + 1);
      const PumaResult* any = nullptr;
      for (const CaseRuns& c : cases) {
        const PumaResult& r = c.run[0];
        if (!r.stable) {
          std::printf(" %12s", "unstable");
          continue;
        }
        any = &r;
        std::printf(" %12.3e", disturbance ? r.rms_disturbance(j) : r.rms_position(j));
      }
      if (disturbance) {
        if (any != nullptr)
          std::printf(" %12.3e", any->rms_tau_d(j));
        else
          std::printf(" %12s", "-");
      }
      std::printf("\n");
    }
  }
  std::printf("(no DOB: tau_d^ = 0, so its disturbance column is the RMS of tau_d itself)\n");
  std::printf("\nSampled-data limit dt*lambda_max(Y M^-1) < 2 at the configured rate\n");
  for (const CaseRuns& c : cases) {
    const PumaResult& r = c.run[0];
    if (c.study_case == PumaCase::kNone) continue;
    std::printf("  %-11s dt*lambda_max = %.4g; run %s\n", title(c.study_case), r.dt_lambda_max,
                r.stable ? "stable" : ("UNSTABLE: " + r.message).c_str());
  }
}

void print_agreement(const std::vector<CaseRuns>& cases) {
  bool any = false;
  for (const CaseRuns& c : cases) any = any || (c.have[0] && (c.have[1] || c.have[2]));
  if (!any) return;
  std::printf(
      "\nScalar agreement with the double run (closed loop: each scalar drives its own plant)\n");
  std::printf("%-11s %-6s %11s %11s %13s %13s %5s %6s\n", "case", "scalar", "max|dtau^|", "max|du|",
              "dRMS e (max)", "dRMS d (max)", "sat", "box");
  for (const CaseRuns& c : cases)
    for (int k = 1; k < 3; ++k) {
      if (!c.have[k] || !c.have[0]) continue;
      const PumaResult& o = c.run[k];
      if (!o.stable || !c.run[0].stable) {
        std::printf("%-11s %-6s %s\n", title(c.study_case), pu::scalar_name(o.scalar),
                    o.stable ? "(double run unstable)" : ("UNSTABLE: " + o.message).c_str());
        continue;
      }
      const pu::Agreement& a = c.agreement[k];
      std::printf("%-11s %-6s %11.3e %11.3e %12.4f%% %12.4f%% %5u %6zu\n", title(c.study_case),
                  pu::scalar_name(o.scalar), a.max_tau_hat_diff, a.max_u_diff,
                  100 * a.rms_position_rel.maxCoeff(), 100 * a.rms_disturbance_rel.maxCoeff(),
                  o.saturations, o.box_violations);
    }
  std::printf(
      "(dRMS: largest per-joint |RMS - RMS_double| / RMS_double; sat = Q<%d> saturations;\n"
      " box = samples outside the position/velocity box the Q<%d> format is certified on)\n",
      pu::kFixedFracBits, pu::kFixedFracBits);
}

std::vector<std::string> make_plots(const std::string& dir, const std::vector<CaseRuns>& cases,
                                    const pu::CliOptions& cli) {
  namespace plot = nldo::sim::plot;
  plot::FigureSpec spec;
  spec.program = kProgram;
  spec.script = "puma_figures.gp";
  spec.what = "the PUMA 560 study";
  for (int j = 1; j <= 6; ++j) spec.joints.push_back({j, "rad", "N.m"});
  spec.cases = {
      {"none", "no DOB", "no DOB", false, "lc rgb '#d62728' lw 1.5", ""},
      {"linear-dob", "linear DOB", "linear DOB", true, "lc rgb '#1f77b4' lw 1.5",
       "lc rgb '#7fb3d5' dt 2 lw 1.2"},
      {"nldo", "NLDO", "NLDO", true, "lc rgb '#2ca02c' lw 1.5", "lc rgb '#333333' dt 3 lw 1.2"}};
  const char* const stems[4] = {"puma_positions", "puma_position_errors", "puma_disturbances",
                                "puma_disturbance_errors"};
  const char* const titles[4] = {"PUMA 560: joint positions",
                                 "PUMA 560: position tracking errors q_ref - q",
                                 "PUMA 560: disturbance tau_d and estimate tau_d^",
                                 "PUMA 560: disturbance tracking errors tau_d - tau_d^"};
  plot::name_figures(spec, stems, titles);
  std::vector<plot::FigureSet> sets;
  for (const ScalarKind s : cli.scalars) {
    plot::FigureSet fs = plot::figure_set(spec, s, pu::scalar_name(s), "Q11.20");
    for (const CaseRuns& c : cases)
      if (c.have[sk(s)]) fs.has[static_cast<std::size_t>(ci(c.study_case))] = true;
    sets.push_back(fs);
  }
  return plot::make_plots(dir, spec, sets);
}

bool write_csv(const std::string& path, const PumaResult& r) {
  static constexpr int kJoints[6] = {1, 2, 3, 4, 5, 6};
  return nldo::sim::study::write_log_csv<6>(path, r.log, kJoints);
}

}  // namespace

int main(int argc, char** argv) {
  namespace study = nldo::sim::study;
  const nldo::sim::Result<pu::CliOptions> parsed = pu::parse_cli(argc, argv);
  if (!parsed) {
    std::fprintf(stderr, "%s: %s\n\n%s", kProgram, parsed.error().message.c_str(),
                 pu::cli_usage().c_str());
    return study::kExitBadOption;
  }
  const pu::CliOptions& cli = parsed.value();
  if (cli.help) {
    std::printf("%s", pu::cli_usage().c_str());
    return study::kExitOk;
  }
  if (const nldo::sim::Status valid = pu::validate(cli.study); !valid) {
    std::fprintf(stderr, "%s: %s\n", kProgram, valid.error().message.c_str());
    return study::kExitBadOption;
  }
  if (!study::make_output_dir(kProgram, cli.out_dir)) return study::kExitOutputFailed;

  std::vector<CaseRuns> cases;
  bool all_stable = true;
  std::size_t csv_files = 0;
  for (const PumaCase c : cli.cases) {
    CaseRuns cr;
    cr.study_case = c;
    for (const ScalarKind s : cli.scalars) {  // double first (parse_cli guarantees it)
      pu::PumaOptions o = cli.study;
      o.study_case = c;
      o.scalar = s;
      const std::string label = std::string(pu::case_name(c)) + "/" + pu::scalar_name(s);
      if (cli.progress) o.progress = study::progress_printer(label);
      const auto t0 = std::chrono::steady_clock::now();
      PumaResult r = pu::run_puma_study(o);
      cr.seconds[sk(s)] =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      if (!r.stable) {
        std::fprintf(stderr, "\n[%s] UNSTABLE: %s (simulation stopped; %zu samples logged)\n",
                     label.c_str(), r.message.c_str(), r.samples);
        all_stable = false;
      }
      if (r.saturations + r.divisions_by_zero + r.domain_errors != 0)
        std::fprintf(
            stderr,
            "[%s] fixed-point events: %u saturations, %u divisions by zero, %u domain errors\n",
            label.c_str(), r.saturations, r.divisions_by_zero, r.domain_errors);
      const std::string csv = cli.out_dir + "/" + csv_name(c, s);
      if (!write_csv(csv, r)) {
        std::fprintf(stderr, "%s: cannot write %s\n", kProgram, csv.c_str());
        return study::kExitOutputFailed;
      }
      ++csv_files;
      if (s != ScalarKind::kDouble && cr.have[0]) {
        cr.agreement[sk(s)] = pu::agreement(r, cr.run[0]);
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
  print_tables(cases);
  print_agreement(cases);
  std::printf("\nWall time per run (s; %.3g s simulated, plant RK4 at %.3g kHz):\n",
              cli.study.duration_s, 1e-3 * cli.study.substeps / cli.study.period_s);
  for (const CaseRuns& c : cases) {
    std::printf("  %-11s", pu::case_name(c.study_case));
    for (const ScalarKind s : cli.scalars)
      if (c.have[sk(s)]) std::printf("  %s %.3f", pu::scalar_name(s), c.seconds[sk(s)]);
    std::printf("\n");
  }
  for (const CaseRuns& c : cases)
    if (c.have[sk(ScalarKind::kFixed)]) {
      const PumaResult& r = c.run[sk(ScalarKind::kFixed)];
      std::printf(
          "Q<%d> %-11s: %u saturations, %u divisions by zero, %u domain errors; digest %016" PRIx64
          "\n",
          pu::kFixedFracBits, pu::case_name(c.study_case), r.saturations, r.divisions_by_zero,
          r.domain_errors, r.digest);
    }

  std::vector<std::string> figures;
  if (cli.plots) figures = make_plots(cli.out_dir, cases, cli);
  const std::string summary = cli.out_dir + "/summary.json";
  if (!write_summary(summary, cli, cases, figures)) {
    std::fprintf(stderr, "%s: cannot write %s\n", kProgram, summary.c_str());
    return study::kExitOutputFailed;
  }
  std::printf("\nwrote %s, %zu CSV file(s)", summary.c_str(), csv_files);
  if (!figures.empty()) std::printf(", %zu PNG figure(s) (script puma_figures.gp)", figures.size());
  std::printf(" in %s\n", cli.out_dir.c_str());
  if (!all_stable) {
    std::fprintf(stderr, "%s: at least one case was unstable (see above and %s)\n", kProgram,
                 summary.c_str());
    return study::kExitUnstable;
  }
  return study::kExitOk;
}
