// The command line and the outputs of nldo_contact_study (nldo_sim/contact_study.hpp).
#include <cmath>
#include <cstdio>
#include <string>
#include <type_traits>

#include "nldo_sim/contact_study.hpp"
#include "nldo_sim/study_cli.hpp"
#include "nldo_sim/study_io.hpp"

namespace nldo::sim::contact_study {

namespace {
double duration_unused = 0.0;  // --duration: each run's length follows its motion
}

std::string cli_usage() {
  return std::string(
             "usage: nldo_contact_study [options]\n"
             "Collision detection and sensorless force estimation on the SCARA of section 5\n"
             "and the PUMA 560 with drives: the NLDO at the design tool's detection gain\n"
             "Y = y Mbar and the generalized-momentum observer, both at the least gain whose\n"
             "latency bound for 3x the threshold is within 10 ms, each with\n"
             "the thresholds the design tool derives for it (contact_thresholds.hpp), on the\n"
             "same samples. Free-motion Monte Carlo (payload 0..max, friction 0.5..1 of its\n"
             "bound, +-model error, encoder quantisation, bounded noise, full speed: false\n"
             "alarms at 0.5x, 1x, 2x the thresholds), then contact runs alternating impacts on\n"
             "a spring-damper plane at speed (reflex hold at the NLDO's collision onset) and\n"
             "slow pushes at the tool (the quasi-static force estimate). On the PUMA, KDL's\n"
             "ChainExternalWrenchEstimator runs as a third column on the same samples (the\n"
             "momentum observer's gain and thresholds) when built with orocos_kdl. Writes\n"
             "DIR/<arm>_free.csv, <arm>_contact.csv, <arm>_roc.csv, summary.json and\n"
             "(gnuplot) roc.png.\n"
             "\n"
             "  --arm scara|puma|all            which arm(s) (default all)\n"
             "  --runs N                        free-motion runs and contact runs, each (default 200)\n"
             "  --free-runs N, --contact-runs N the two counts apart\n"
             "  --seed S                        seed of the first run (default 1)\n"
             "  --model-error E                 plant = (1 + d) model, |d| <= E (default 0.1)\n"
             "  --payload-max KG                payload maximum (default SCARA 2 N, PUMA 2 kg)\n"
             "  --encoder-bits B                joint encoder counts per turn 2^B (default 20)\n"
             "  --noise A                       bounded position noise amplitude, rad (default 2e-6)\n"
             "  --grid-points G                 design-tool grid for the bounds (default: the spec's)\n"
             "  --lmi-grid-points L             the detection design's starting LMI vertices\n"
             "                                  (default: the spec's)\n"
             "  --m-samples S                   q samples of the box for the detection design\n"
             "                                  (default 4096)\n"
             "  --design-dir DIR                the design tool's robots/ and specs/ folder\n"
             "  --y-compensation Y              the compensation NLDO's Y = Y*I (default SCARA 30,\n"
             "                                  PUMA 23.2: the design tool's designs)\n"
             "\n") +
         study::common_usage("out/contact", 0.0) + "(--duration is ignored: each run lasts its motion.)\n";
}

Result<CliOptions> parse_cli(int argc, const char* const* argv) {
  CliOptions options;
  StudyOptions& s = options.study;
  const Status parsed = study::parse_study_arguments(
      argc, argv, options, {s.period_s, s.substeps, duration_unused}, {},
      {"--arm", "--runs", "--free-runs", "--contact-runs", "--seed", "--model-error", "--payload-max",
       "--encoder-bits", "--noise", "--grid-points", "--lmi-grid-points", "--m-samples", "--design-dir",
       "--y-compensation"},
      [&](const std::string& name, const std::string& value) -> Status {
        double d = 0.0;
        const bool number = cli::parse_double(value, d);
        // A whole number in [lo, hi] into out (an int or a long), or the option's error.
        auto whole = [&](auto& out, double lo, double hi, const char* range) -> Status {
          if (!number || !(d >= lo && d <= hi) || d != std::floor(d))
            return ToolError{name + " must be a whole number in " + range};
          out = static_cast<std::remove_reference_t<decltype(out)>>(d);
          return {};
        };
        auto count = [&](int& out) { return whole(out, 0.0, 1e6, "[0, 1000000]"); };
        if (name == "--arm") {
          if (value == "all") options.arms = {Arm::kScara, Arm::kPuma};
          else if (value == "scara") options.arms = {Arm::kScara};
          else if (value == "puma") options.arms = {Arm::kPuma};
          else return ToolError{"--arm must be scara, puma or all (got '" + value + "')"};
        } else if (name == "--runs") {
          const Status st = count(s.free_runs);
          if (!st) return st;
          s.contact_runs = s.free_runs;
        } else if (name == "--free-runs") {
          return count(s.free_runs);
        } else if (name == "--contact-runs") {
          return count(s.contact_runs);
        } else if (name == "--seed") {
          if (!number || !(d >= 0.0 && d < 9e15) || d != std::floor(d)) return ToolError{"--seed must be a whole number >= 0"};
          s.seed = static_cast<std::uint64_t>(d);
        } else if (name == "--model-error") {
          if (!number || !(d >= 0.0 && d < 0.5)) return ToolError{"--model-error must be in [0, 0.5)"};
          s.model_error = d;
        } else if (name == "--payload-max") {
          if (!number || !(d >= 0.0 && d <= 20.0)) return ToolError{"--payload-max must be in [0, 20] kg"};
          s.payload_max = d;
        } else if (name == "--encoder-bits") {
          if (!number || !(d >= 8.0 && d <= 32.0)) return ToolError{"--encoder-bits must be in [8, 32]"};
          s.encoder_bits = d;
        } else if (name == "--noise") {
          if (!number || !(d >= 0.0 && d <= 1e-2)) return ToolError{"--noise must be in [0, 0.01] rad"};
          s.noise_amplitude = d;
        } else if (name == "--grid-points") {
          return whole(s.grid_points, 16.0, 1e7, "[16, 1e7]");
        } else if (name == "--lmi-grid-points") {
          return whole(s.lmi_grid_points, 2.0, 1e5, "[2, 1e5]");
        } else if (name == "--m-samples") {
          return whole(s.m_samples, 256.0, 1e6, "[256, 1e6]");
        } else if (name == "--y-compensation") {
          if (!number || !(d > 0.0 && d <= 1e4)) return ToolError{"--y-compensation must be in (0, 10000]"};
          s.y_compensation = d;
        } else if (name == "--design-dir") {
          s.design_dir = value;
        }
        return {};
      });
  if (!parsed) return parsed.error();
  return options;
}

namespace {

void vec(std::FILE* f, const std::vector<double>& v) { json::vector(f, v.data(), static_cast<int>(v.size())); }

struct Stats {
  std::vector<double> latency[kEstimators];  // impacts with k >= 3 (each estimator's own k)
  int target_impacts[kEstimators] = {0, 0}, target_detected[kEstimators] = {0, 0};
  int within_bound[kEstimators] = {0, 0}, bound_checked[kEstimators] = {0, 0};
  int isolated_ok[kEstimators] = {0, 0}, detected[kEstimators] = {0, 0};
  int impacts = 0, pushes = 0, free = 0;
  int false_alarm_runs[kEstimators][3] = {{0, 0, 0}, {0, 0, 0}};
  int onsets_free[kEstimators] = {0, 0};
  double max_free_ratio[kEstimators] = {0, 0};
  std::vector<double> force_err[kEstimators];  // pushes, sigma_min >= 0.1
  double peak_before = 0, peak_after = 0;
  std::vector<double> peak_before_list, peak_after_list, force_200_list;
  int unstable = 0;
};

Stats stats(const StudyResult& r) {
  Stats s;
  for (const RunRecord& run : r.runs) {
    if (!run.stable) ++s.unstable;
    if (!run.contact) {
      ++s.free;
      for (int e = 0; e < r.estimators; ++e) {
        for (int k = 0; k < 3; ++k) s.false_alarm_runs[e][k] += run.est[e].alarms[k];
        s.onsets_free[e] += run.est[e].onsets[0];
        s.max_free_ratio[e] = std::max(s.max_free_ratio[e], run.est[e].peak_ratio);
      }
      continue;
    }
    if (run.impact) {
      ++s.impacts;
      s.peak_before_list.push_back(run.peak_force_before);
      s.peak_after_list.push_back(run.peak_force_after);
      if (run.reaction_time_s >= 0) s.force_200_list.push_back(run.force_200ms_after);
    } else {
      ++s.pushes;
      for (int e = 0; e < r.estimators; ++e) {
        const double err = e == 0 ? run.force_error_rel : e == 1 ? run.force_error_rel_mo : run.force_error_rel_kdl;
        if (run.sigma_min >= 0.1 && err >= 0) s.force_err[e].push_back(err);
      }
    }
    for (int e = 0; e < r.estimators; ++e) {
      const EstimatorRun& er = run.est[e];
      if (er.detected) {
        ++s.detected[e];
        s.isolated_ok[e] += er.isolated_link == er.expected_link;
      }
      const double k = e == 0 ? run.k_excess : run.k_excess_mo;  // KDL: the momentum observer's thresholds
      if (run.impact && k >= 3.0) {
        ++s.target_impacts[e];
        if (er.detected) {
          ++s.target_detected[e];
          s.latency[e].push_back(er.latency_s);
          if (er.latency_bound_s >= 0) {
            ++s.bound_checked[e];
            // the bound is for a step of k th; the impact's torque reaches k at excess_peak_s
            s.within_bound[e] += er.latency_s <= er.excess_peak_s + er.latency_bound_s + 1e-12;
          }
        }
      }
    }
  }
  return s;
}

bool write_text(const std::string& path, const std::string& text) {
  std::FILE* f = std::fopen(path.c_str(), "w");
  if (!f) return false;
  const bool ok = std::fwrite(text.data(), 1, text.size(), f) == text.size();
  return std::fclose(f) == 0 && ok;
}

std::vector<double> roc_scales() {
  std::vector<double> s;
  for (double x = 0.05; x < 4.0001; x *= 1.1) s.push_back(x);
  return s;
}

}  // namespace

bool write_outputs(const CliOptions& c, const std::vector<StudyResult>& results) {
  const std::string& dir = c.out_dir;
  std::string gp = "set terminal pngcairo size 1000,480\nset output 'roc.png'\nset multiplot layout 1," +
                   std::to_string(results.size()) + "\n";
  for (const StudyResult& r : results) {
    const std::string arm = arm_name(r.arm);
    std::string free = "run,payload_kg,friction_scale,model_error,max_velocity_ratio,stable";
    std::string con = "run,kind,link,k_nldo,k_momentum,contact_time_s,reaction_time_s,peak_force_before,"
                      "peak_force_after,force_200ms_after,push_force,sigma_min,force_error_nldo,force_error_momentum,max_velocity_ratio,stable";
    for (int e = 0; e < r.estimators; ++e) {
      const std::string n = estimator_name(e);
      free += ",peak_ratio_" + n + ",alarm05_" + n + ",alarm1_" + n + ",alarm2_" + n + ",onsets_" + n;
      con += ",peak_ratio_" + n + ",detected_" + n + ",latency_s_" + n + ",bound_s_" + n + ",excess_peak_s_" + n +
             ",isolated_" + n + ",expected_" + n;
    }
    free += "\n";
    if (r.estimators > kKdl) con += ",force_error_kdl,kdl_errors";
    con += "\n";
    char b[512];
    for (const RunRecord& run : r.runs) {
      if (!run.contact) {
        std::snprintf(b, sizeof b, "%d,%.6g,%.6g,%.6g,%.6g,%d", run.index, run.payload_kg, run.friction_scale,
                      run.model_error, run.max_velocity_ratio, run.stable ? 1 : 0);
        free += b;
        for (int e = 0; e < r.estimators; ++e) {
          std::snprintf(b, sizeof b, ",%.6g,%d,%d,%d,%d", run.est[e].peak_ratio, run.est[e].alarms[0],
                        run.est[e].alarms[1], run.est[e].alarms[2], run.est[e].onsets[0]);
          free += b;
        }
        free += "\n";
      } else {
        std::snprintf(b, sizeof b, "%d,%s,%d,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%d", run.index,
                      run.impact ? "impact" : "push", run.link + 1, run.k_excess, run.k_excess_mo, run.contact_time_s,
                      run.reaction_time_s, run.peak_force_before, run.peak_force_after, run.force_200ms_after,
                      run.force_true, run.sigma_min,
                      run.force_error_rel, run.force_error_rel_mo, run.max_velocity_ratio, run.stable ? 1 : 0);
        con += b;
        for (int e = 0; e < r.estimators; ++e) {
          std::snprintf(b, sizeof b, ",%.6g,%d,%.6g,%.6g,%.6g,%d,%d", run.est[e].peak_ratio,
                        run.est[e].detected ? 1 : 0, run.est[e].latency_s, run.est[e].latency_bound_s,
                        run.est[e].excess_peak_s, run.est[e].isolated_link + 1, run.est[e].expected_link + 1);
          con += b;
        }
        if (r.estimators > kKdl) {
          std::snprintf(b, sizeof b, ",%.6g,%d", run.force_error_rel_kdl, run.kdl_errors);
          con += b;
        }
        con += "\n";
      }
    }
    std::string rocs = "estimator,scale,false_alarm_rate,detection_rate\n";
    for (int e = 0; e < r.estimators; ++e)
      for (const RocPoint& p : roc(r, e, roc_scales())) {
        std::snprintf(b, sizeof b, "%s,%.6g,%.6g,%.6g\n", estimator_name(e), p.scale, p.false_alarm_rate,
                      p.detection_rate);
        rocs += b;
      }
    if (!write_text(dir + "/" + arm + "_free.csv", free) || !write_text(dir + "/" + arm + "_contact.csv", con) ||
        !write_text(dir + "/" + arm + "_roc.csv", rocs)) {
      std::fprintf(stderr, "nldo_contact_study: cannot write the CSV files in %s\n", dir.c_str());
      return false;
    }
    gp += "set title '" + arm + ": ROC over the threshold scale (0.05..4)'\nset xlabel 'false-alarm rate (free runs)'\n"
          "set ylabel 'detection rate (contact runs)'\nset key bottom right\nset xrange [-0.02:1.02]\n"
          "set yrange [-0.02:1.02]\nset datafile separator ','\n"
          "plot '" + arm + "_roc.csv' every ::1 using ($1 eq 'nldo' ? $3 : 1/0):4 with linespoints title 'NLDO', \\\n"
          "     '' every ::1 using (strcol(1) eq 'momentum' ? $3 : 1/0):4 with linespoints title 'momentum observer'" +
          std::string(r.estimators > kKdl ? ", \\\n     '' every ::1 using (strcol(1) eq 'kdl' ? $3 : 1/0):4 with "
                                            "linespoints title 'KDL ChainExternalWrenchEstimator'"
                                          : "") +
          "\n";
  }
  // gnuplot's 'eq' needs strings on both sides: use strcol for both estimators.
  for (std::size_t p = gp.find("($1 eq"); p != std::string::npos; p = gp.find("($1 eq")) gp.replace(p, 6, "(strcol(1) eq");
  gp += "unset multiplot\n";

  // summary.json
  const std::string sp = dir + "/summary.json";
  std::FILE* f = std::fopen(sp.c_str(), "w");
  if (!f) {
    std::fprintf(stderr, "nldo_contact_study: cannot write %s\n", sp.c_str());
    return false;
  }
  std::fprintf(f, "{\n  \"program\": \"nldo_contact_study\",\n  \"seed\": %llu,\n  \"arms\": [\n",
               static_cast<unsigned long long>(c.study.seed));
  for (std::size_t a = 0; a < results.size(); ++a) {
    const StudyResult& r = results[a];
    const Stats s = stats(r);
    std::fprintf(f, "    {\n      \"arm\": \"%s\",\n      \"y_compensation\": %.6g,\n      \"y_detection\": %.6g,\n",
                 arm_name(r.arm), r.y_compensation, r.y_detection);
    std::fprintf(f, "      \"detection\": {\"rate\": %.6g, \"rate_least\": %.6g, \"spread\": %.6g, "
                 "\"spread_scalar\": %.6g, \"coupling\": %.6g, \"q_bar_is_centre\": %s, \"q_bar\": ",
                 r.detection_rate, r.detection_rate_least, r.detection_spread, r.detection_spread_scalar,
                 r.detection_coupling, r.detection_q_bar_is_centre ? "true" : "false");
    vec(f, r.detection_q_bar);
    std::fprintf(f, ", \"y_matrix\": ");
    vec(f, r.detection_y_matrix);
    std::fprintf(f, "},\n");
    std::fprintf(f, "      \"free_runs\": %d, \"impacts\": %d, \"pushes\": %d, \"unstable_runs\": %d,\n", s.free,
                 s.impacts, s.pushes, s.unstable);
    std::fprintf(f, "      \"disturbance_rate\": ");
    vec(f, r.disturbance_rate);
    std::fprintf(f, ",\n      \"payload_torque\": ");
    vec(f, r.payload_torque);
    auto p50_max = [f](const char* name, const std::vector<double>& v) {
      std::fprintf(f, "      \"%s\": [", name);
      json::number(f, percentile(v, 50));
      std::fprintf(f, ", ");
      json::number(f, percentile(v, 100));
      std::fprintf(f, "],\n");
    };
    std::fprintf(f, ",\n");
    p50_max("peak_force_impact_before_reaction_p50_max", s.peak_before_list);
    p50_max("peak_force_impact_after_reaction_p50_max", s.peak_after_list);
    p50_max("force_200ms_after_reaction_p50_max", s.force_200_list);
    std::fprintf(f, "      \"estimators\": {\n");
    for (int e = 0; e < r.estimators; ++e) {
      const ThresholdsSummary& t = r.thresholds[e];
      std::fprintf(f, "        \"%s\": {\n          \"gain\": %.6g, \"rate\": %.6g, \"rho\": %.9g, \"arming_time_s\": %.6g,\n",
                   estimator_name(e), t.gain, t.rate, t.rho, t.arming_time_s);
      std::fprintf(f, "          \"latency_bound_3x_s\": %.6g,\n          \"static_part\": ", t.latency_bound_3x_s);
      vec(f, t.static_part);
      std::fprintf(f, ",\n          \"velocity_gain\": ");
      vec(f, t.velocity_gain);
      std::fprintf(f, ",\n          \"model_gain\": ");
      vec(f, t.model_gain);
      std::fprintf(f, ",\n          \"collision_static\": ");
      vec(f, t.collision_static);
      std::fprintf(f, ",\n          \"false_alarm_runs\": {\"0.5x\": %d, \"1x\": %d, \"2x\": %d},\n",
                   s.false_alarm_runs[e][0], s.false_alarm_runs[e][1], s.false_alarm_runs[e][2]);
      std::fprintf(f, "          \"free_onsets_1x\": %d, \"max_free_peak_ratio\": %.6g,\n", s.onsets_free[e],
                   s.max_free_ratio[e]);
      std::fprintf(f, "          \"contact_runs_detected\": %d, \"isolation_correct\": %d,\n", s.detected[e],
                   s.isolated_ok[e]);
      std::fprintf(f, "          \"impacts_3x\": %d, \"impacts_3x_detected\": %d,\n", s.target_impacts[e],
                   s.target_detected[e]);
      std::fprintf(f, "          \"latency_3x_s\": {\"p50\": ");
      json::number(f, percentile(s.latency[e], 50));
      std::fprintf(f, ", \"p95\": ");
      json::number(f, percentile(s.latency[e], 95));
      std::fprintf(f, ", \"max\": ");
      json::number(f, percentile(s.latency[e], 100));
      std::fprintf(f, "},\n          \"latency_within_bound\": %d, \"latency_bound_checked\": %d,\n", s.within_bound[e],
                   s.bound_checked[e]);
      std::fprintf(f, "          \"push_force_error_rel\": {\"n\": %zu, \"p50\": ", s.force_err[e].size());
      json::number(f, percentile(s.force_err[e], 50));
      std::fprintf(f, ", \"p95\": ");
      json::number(f, percentile(s.force_err[e], 95));
      std::fprintf(f, ", \"max\": ");
      json::number(f, percentile(s.force_err[e], 100));
      std::fprintf(f, "},\n          \"roc\": [");
      const std::vector<RocPoint> pts = roc(r, e, {0.25, 0.5, 1.0, 1.5, 2.0, 3.0});
      for (std::size_t i = 0; i < pts.size(); ++i)
        std::fprintf(f, "%s[%.6g, %.6g, %.6g]", i ? ", " : "", pts[i].scale, pts[i].false_alarm_rate,
                     pts[i].detection_rate);
      std::fprintf(f, "]\n        }%s\n", e + 1 < r.estimators ? "," : "");
    }
    std::fprintf(f, "      },\n      \"kdl\": \"%s\"\n", r.kdl.c_str());
    std::fprintf(f, "    }%s\n", a + 1 < results.size() ? "," : "");
  }
  std::fprintf(f, "  ]\n}\n");
  if (std::fclose(f) != 0) return false;

  if (c.plots) {
    if (!write_text(dir + "/contact_roc.gp", gp)) return false;
    if (std::system("command -v gnuplot >/dev/null 2>&1") != 0) {
      std::fprintf(stderr, "nldo_contact_study: gnuplot not found: no roc.png (cd %s && gnuplot contact_roc.gp)\n",
                   dir.c_str());
    } else if (std::system(("cd '" + dir + "' && gnuplot contact_roc.gp").c_str()) != 0) {
      std::fprintf(stderr, "nldo_contact_study: gnuplot failed on contact_roc.gp\n");
    }
  }
  return true;
}

}  // namespace nldo::sim::contact_study
