// The command line of nldo_scara_study (nldo_sim/scara_study.hpp).
#include <cmath>
#include <string>

#include "nldo_sim/scara_study.hpp"
#include "nldo_sim/study_cli.hpp"
#include "nldo_sim/study_io.hpp"

namespace nldo::sim {

std::string cli_usage() {
  return std::string("usage: nldo_scara_study [options]\n"
         "The SCARA pick-and-place study of section 5 (computed torque Kp = 2I, Kv = 1.5I,\n"
         "friction (63) with stick-slip, 2 N payload (64), T = 10 s). Prints Tables 3 and 4 next to\n"
         "the paper's values for each scalar, and the agreement of float and Q16.16 with double;\n"
         "writes DIR/<case>[_<scalar>].csv, DIR/summary.json and, through gnuplot, DIR/fig4..7*.png.\n"
         "\n"
         "  --case none|liu-peng|nldo|all   which case(s) to run (default all)\n"
         "  --scalar double|float|q16|all   controller/observer scalar(s) (default all; the plant\n"
         "                                  is double; double is always run as the reference)\n"
         "  --y Y                           observer gain Y = Y*I (default 95.8)\n"
         "  --settle S                      extra simulated time after T in s (default 0)\n"
         "  --quantization-counts C         encoder counts per revolution (default 0 = off;\n"
         "                                  the prismatic joint: a 10 mm/rev screw)\n"
         "  --noise-std S                   position noise std, rad or m (default 0)\n"
         "  --velocity-noise-std S          velocity noise std, rad/s or m/s (default 0)\n"
         "  --seed N                        noise seed (default 12345)\n"
         "  --model-error F[,F2,F3,F4,F5]   plant p1..p5 = controller's x F (default 1)\n"
         "  --torque-limit L[,L2,L3,L4]     |u_i| limits in N.m / N (default none)\n"
         "  --ringing-bound B               Nyquist-rate RMS of tau_d^ (N.m) over 0.1 s that counts as\n"
         "                                  sampled-data instability (default 0.5; 0 = off)\n"
         "\n") +
         study::common_usage("out/scara", 10.0);
}

Result<CliOptions> parse_cli(int argc, const char* const* argv) {
  CliOptions options;
  StudyOptions& s = options.study;
  const Status parsed = study::parse_study_arguments(
      argc, argv, options, {s.period_s, s.substeps, s.duration_s}, {},
      {"--case", "--scalar", "--y", "--settle", "--quantization-counts", "--noise-std",
       "--velocity-noise-std", "--seed", "--model-error", "--torque-limit", "--ringing-bound"},
      [&](const std::string& name, const std::string& value) -> Status {
        double d = 0.0;
        if (name == "--case") {
          Result<std::vector<StudyCase>> parsed_cases =
              study::parse_case_option<StudyCase>(value, {
                  {"none", StudyCase::kNone},
                  {"liu-peng", StudyCase::kLiuPeng},
                  {"nldo", StudyCase::kNldo},
              });
          if (!parsed_cases) return parsed_cases.error();
          options.cases = std::move(parsed_cases).value();
        } else if (name == "--scalar") {
          Result<std::vector<ScalarKind>> scalars = study::parse_scalar_option(value, "q16");
          if (!scalars) return scalars.error();
          options.scalars = std::move(scalars).value();
        } else if (name == "--y") {
          if (!cli::parse_double(value, d) || !(d > 0.0))
            return ToolError{"--y must be a number > 0"};
          s.y = d;
        } else if (name == "--settle") {
          if (!cli::parse_double(value, d) || !(d >= 0.0) || d > 1e4)
            return ToolError{"--settle must be in [0, 10000] s"};
          s.settle_s = d;
        } else if (name == "--quantization-counts") {
          if (!cli::parse_double(value, d) || !(d >= 0.0) || d != std::floor(d) || d > 1e12)
            return ToolError{"--quantization-counts must be a non-negative integer"};
          s.quantization_counts = d;
        } else if (name == "--noise-std") {
          if (!cli::parse_double(value, d) || !(d >= 0.0))
            return ToolError{"--noise-std must be a number >= 0"};
          s.noise_std = d;
        } else if (name == "--velocity-noise-std") {
          if (!cli::parse_double(value, d) || !(d >= 0.0))
            return ToolError{"--velocity-noise-std must be a number >= 0"};
          s.velocity_noise_std = d;
        } else if (name == "--seed") {
          if (!cli::parse_double(value, d) || d < 0 || d != std::floor(d) || d > 9.0e15)
            return ToolError{"--seed must be a non-negative integer"};
          s.seed = static_cast<std::uint64_t>(d);
        } else if (name == "--ringing-bound") {
          if (!cli::parse_double(value, d) || !(d >= 0.0))
            return ToolError{"--ringing-bound must be a number >= 0"};
          s.ringing_bound = d;
        } else if (name == "--model-error") {
          double v[5];
          int n = 0;
          if (!cli::parse_list(value, v, 5, n) || (n != 1 && n != 5))
            return ToolError{"--model-error takes 1 or 5 comma-separated factors"};
          for (int k = 0; k < 5; ++k) {
            const double f = n == 1 ? v[0] : v[k];
            if (!(f > 0.0)) return ToolError{"--model-error factors must be > 0"};
            s.model_error(k) = f;
          }
        } else if (name == "--torque-limit") {
          double v[4];
          int n = 0;
          if (!cli::parse_list(value, v, 4, n) || (n != 1 && n != 4))
            return ToolError{"--torque-limit takes 1 or 4 comma-separated limits"};
          for (int k = 0; k < 4; ++k) {
            const double f = n == 1 ? v[0] : v[k];
            if (!(f > 0.0)) return ToolError{"--torque-limit values must be > 0"};
            s.torque_limit(k) = f;
          }
        }
        return {};
      });
  if (!parsed) return parsed.error();
  return options;
}

}  // namespace nldo::sim
