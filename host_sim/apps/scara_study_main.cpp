// nldo_scara_study: the SCARA pick-and-place study of section 5 (see nldo_sim/scara_study.hpp).
#include <cinttypes>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "nldo_sim/scara_study.hpp"

namespace {

using nldo::sim::CliOptions;
using nldo::sim::PaperTables;
using nldo::sim::StudyCase;
using nldo::sim::StudyResult;

int case_index(StudyCase c) { return static_cast<int>(c); }

bool write_csv(const std::string& path, const StudyResult& r) {
  std::FILE* f = std::fopen(path.c_str(), "w");
  if (f == nullptr) return false;
  std::fprintf(f, "t");
  for (const char* name : {"q", "q_ref", "tau_d", "tau_hat", "u"})
    for (int i = 1; i <= 4; ++i) std::fprintf(f, ",%s%d", name, i);
  std::fprintf(f, "\n");
  for (const auto& row : r.log) {
    std::fprintf(f, "%.17g", row.t);
    for (const double* a : {row.q, row.q_ref, row.tau_d, row.tau_hat, row.u})
      for (int i = 0; i < 4; ++i) std::fprintf(f, ",%.17g", a[i]);
    std::fprintf(f, "\n");
  }
  return std::fclose(f) == 0;
}

void json_vec(std::FILE* f, const double* v, int n) {
  std::fprintf(f, "[");
  for (int i = 0; i < n; ++i) std::fprintf(f, "%s%.17g", i ? ", " : "", v[i]);
  std::fprintf(f, "]");
}

std::string json_escape(const std::string& s) {
  std::string o;
  for (const char c : s) {
    if (c == '"' || c == '\\') {
      o += '\\';
      o += c;
    } else if (static_cast<unsigned char>(c) < 0x20) {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\u%04x", static_cast<unsigned>(static_cast<unsigned char>(c)));
      o += buf;
    } else {
      o += c;
    }
  }
  return o;
}

bool write_summary(const std::string& path, const CliOptions& cli, const std::vector<StudyResult>& results) {
  std::FILE* f = std::fopen(path.c_str(), "w");
  if (f == nullptr) return false;
  const auto& s = cli.study;
  std::fprintf(f, "{\n  \"study\": \"SCARA pick-and-place, section 5\",\n");
  std::fprintf(f, "  \"scalar\": \"double\",\n");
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
  for (std::size_t c = 0; c < results.size(); ++c) {
    const StudyResult& r = results[c];
    const int ci = case_index(r.study_case);
    std::fprintf(f, "    {\n      \"case\": \"%s\",\n", nldo::sim::case_name(r.study_case));
    std::fprintf(f, "      \"stable\": %s,\n", r.stable ? "true" : "false");
    if (r.stable) {
      std::fprintf(f, "      \"diverged_at_s\": null,\n      \"message\": null,\n");
      std::fprintf(f, "      \"rms_position_error\": ");
      json_vec(f, r.rms_position.data(), 4);
      std::fprintf(f, ",\n      \"rms_disturbance_error\": ");
      json_vec(f, r.rms_disturbance.data(), 4);
    } else {
      std::fprintf(f, "      \"diverged_at_s\": %.17g,\n      \"message\": \"%s\",\n", r.diverged_at_s,
                   json_escape(r.message).c_str());
      std::fprintf(f, "      \"rms_position_error\": null,\n      \"rms_disturbance_error\": null");
    }
    std::fprintf(f, ",\n      \"paper_rms_position_error\": ");
    json_vec(f, PaperTables::kPosition[ci], 4);
    std::fprintf(f, ",\n      \"paper_rms_disturbance_error\": ");
    if (r.study_case == StudyCase::kNone) std::fprintf(f, "null");
    else json_vec(f, PaperTables::kDisturbance[ci], 4);
    std::fprintf(f, ",\n      \"samples\": %zu,\n", r.samples);
    std::fprintf(f, "      \"digest_fnv1a64\": \"%016" PRIx64 "\",\n", r.digest);
    std::fprintf(f, "      \"max_abs_u\": ");
    json_vec(f, r.max_abs_u.data(), 4);
    std::fprintf(f, ",\n      \"max_nyquist_ringing\": ");
    json_vec(f, r.max_ringing.data(), 4);
    std::fprintf(f, ",\n      \"torque_limited_steps\": %u,\n      \"faulted_steps\": %u,\n", r.limited_steps,
                 r.faulted_steps);
    std::fprintf(f, "      \"stuck_fraction\": ");
    json_vec(f, r.stuck_fraction, 4);
    std::fprintf(f, ",\n      \"stick_releases\": %" PRIu64 ",\n      \"zero_crossings\": %" PRIu64
                    ",\n      \"stick_slip_fallback_solves\": %" PRIu64 ",\n      \"csv\": \"%s.csv\"\n",
                 r.releases, r.reversals, r.fallback_solves, nldo::sim::case_name(r.study_case));
    std::fprintf(f, "    }%s\n", c + 1 < results.size() ? "," : "");
  }
  std::fprintf(f, "  ]\n}\n");
  return std::fclose(f) == 0;
}

void print_tables(const std::vector<StudyResult>& results) {
  static const char* const kTitle[3] = {"no DOB", "Liu & Peng", "proposed NLDO"};
  std::printf("\nTable 3: RMS position error over 0 <= t <= T (joints 1, 2, 4 in rad; joint 3 in m)\n");
  std::printf("%-6s", "joint");
  for (const auto& r : results) std::printf(" | %-14s %10s %10s", kTitle[case_index(r.study_case)], "sim", "paper");
  std::printf("\n");
  for (int j = 0; j < 4; ++j) {
    std::printf("%-6d", j + 1);
    for (const auto& r : results) {
      if (r.stable) std::printf(" | %-14s %10.3e %10.3e", "", r.rms_position(j), PaperTables::kPosition[case_index(r.study_case)][j]);
      else std::printf(" | %-14s %10s %10.3e", "", "unstable", PaperTables::kPosition[case_index(r.study_case)][j]);
    }
    std::printf("\n");
  }
  std::printf("\nTable 4: RMS disturbance error tau_d - tau_d^ over 0 <= t <= T (N.m; joint 3 in N)\n");
  std::printf("%-6s", "joint");
  for (const auto& r : results) std::printf(" | %-14s %10s %10s", kTitle[case_index(r.study_case)], "sim", "paper");
  std::printf("\n");
  for (int j = 0; j < 4; ++j) {
    std::printf("%-6d", j + 1);
    for (const auto& r : results) {
      const int ci = case_index(r.study_case);
      char paper[16];
      if (r.study_case == StudyCase::kNone) std::snprintf(paper, sizeof paper, "%10s", "-");
      else std::snprintf(paper, sizeof paper, "%10.3e", PaperTables::kDisturbance[ci][j]);
      if (r.stable) std::printf(" | %-14s %10.3e %s", "", r.rms_disturbance(j), paper);
      else std::printf(" | %-14s %10s %s", "", "unstable", paper);
    }
    std::printf("\n");
  }
  std::printf("(no DOB: tau_d^ = 0, so its Table 4 column is the RMS of tau_d itself; not in the paper)\n");
}

}  // namespace

int main(int argc, char** argv) {
  const nldo::sim::CliParse parsed = nldo::sim::parse_cli(argc, argv);
  if (!parsed.ok) {
    std::fprintf(stderr, "nldo_scara_study: %s\n\n%s", parsed.error.c_str(), nldo::sim::cli_usage());
    return 2;
  }
  const CliOptions& cli = parsed.options;
  if (cli.help) {
    std::printf("%s", nldo::sim::cli_usage());
    return 0;
  }
  const std::string invalid = nldo::sim::validate(cli.study);
  if (!invalid.empty()) {
    std::fprintf(stderr, "nldo_scara_study: %s\n", invalid.c_str());
    return 2;
  }
  std::error_code ec;
  std::filesystem::create_directories(cli.out_dir, ec);
  if (ec) {
    std::fprintf(stderr, "nldo_scara_study: cannot create %s: %s\n", cli.out_dir.c_str(), ec.message().c_str());
    return 4;
  }

  std::vector<StudyResult> results;
  bool all_stable = true;
  for (const StudyCase c : cli.cases) {
    nldo::sim::StudyOptions o = cli.study;
    o.study_case = c;
    const char* name = nldo::sim::case_name(c);
    o.progress = [name](double frac) {
      std::fprintf(stderr, "\r[%s] %3.0f %%", name, 100.0 * frac);
      if (frac >= 1.0) std::fprintf(stderr, "\n");
    };
    StudyResult r = nldo::sim::run_scara_study(o);
    if (!r.stable) {
      std::fprintf(stderr, "\n[%s] UNSTABLE: %s (simulation stopped; %zu samples logged)\n", name, r.message.c_str(),
                   r.samples);
      all_stable = false;
    }
    const std::string csv = cli.out_dir + "/" + name + ".csv";
    if (!write_csv(csv, r)) {
      std::fprintf(stderr, "nldo_scara_study: cannot write %s\n", csv.c_str());
      return 4;
    }
    r.log.clear();
    r.log.shrink_to_fit();
    results.push_back(std::move(r));
  }
  print_tables(results);
  const std::string summary = cli.out_dir + "/summary.json";
  if (!write_summary(summary, cli, results)) {
    std::fprintf(stderr, "nldo_scara_study: cannot write %s\n", summary.c_str());
    return 4;
  }
  std::printf("\nwrote %s and %zu CSV file(s) in %s\n", summary.c_str(), results.size(), cli.out_dir.c_str());
  if (!all_stable) {
    std::fprintf(stderr, "nldo_scara_study: at least one case was unstable (see above and %s)\n", summary.c_str());
    return 3;
  }
  return 0;
}
