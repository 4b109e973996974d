// The command line of nldo_phantom_study (nldo_sim/phantom_study.hpp).
#include <cmath>
#include <string>

#include "nldo_sim/phantom_study.hpp"
#include "nldo_sim/study_cli.hpp"
#include "nldo_sim/study_io.hpp"

namespace nldo::sim::phantom {

std::string cli_usage() {
  return std::string("usage: nldo_phantom_study [options]\n"
         "The PHANToM Omni study of section 6 in simulation (joints 1 and 3, joint 2 locked;\n"
         "computed torque Kp = 1.4I, Kd = 0.5I at 1 kHz; plant RK4 at 10 kHz with stick-slip joint\n"
         "friction and the payload (73)). Prints Tables 6 and 7 next to the paper's values and the\n"
         "float / fixed-point agreement with double; writes DIR/<case>.csv (double),\n"
         "DIR/<case>-<scalar>.csv (float, fixed), DIR/summary.json and, through gnuplot,\n"
         "DIR/phantom_*.png.\n"
         "\n"
         "  --case none|liu-peng|katsura|nldo|all   case(s) to run (default all)\n"
         "  --scalar double|float|fixed|all  scalar(s) of the controller (default all; double is\n"
         "                                  always run: it is the reference)\n"
         "  --perturb-parameters            plant alpha_i uniform in the Table 5 ranges (seeded)\n"
         "  --seed N                        seed of --perturb-parameters (default 2024)\n"
         "  --payload-mass KG               metal cube mass in kg, 0 = none (default 0.05)\n"
         "  --payload-sign physical|printed tau_ext3 = -m g l1 s3 (default: adds to the arm's gravity)\n"
         "                                  or +m g l1 s3 as printed in (73) (destabilising)\n"
         "  --no-friction                   no joint friction in the plant\n"
         "  --y Y                           proposed observer Y = Y*I (default 0.02)\n"
         "  --liu-peng-gain K               Liu & Peng L = K*I (default 1)\n"
         "  --katsura-g G                   Katsura g_reac (default 100; K_tn = 1)\n"
         "  --katsura-nhat model|zero       N^ of the Katsura observer (default model; zero double\n"
         "                                  counts N^ with the CTC, see phantom_study.hpp)\n"
         "\n") +
         study::common_usage("out/phantom", 20.0);
}

Result<CliOptions> parse_cli(int argc, const char* const* argv) {
  CliOptions options;
  PhantomOptions& s = options.study;
  const Status parsed = study::parse_study_arguments(
      argc, argv, options, {s.period_s, s.substeps, s.duration_s},
      {"--perturb-parameters", "--no-friction"},
      {"--case", "--scalar", "--seed", "--payload-mass", "--y", "--liu-peng-gain", "--katsura-g",
       "--katsura-nhat", "--payload-sign"},
      [&](const std::string& name, const std::string& value) -> Status {
        if (name == "--perturb-parameters" || name == "--no-friction") {
          if (name == "--perturb-parameters")
            s.perturb_parameters = true;
          else
            s.friction = false;
          return {};
        }
        double d = 0.0;
        if (name == "--case") {
          Result<std::vector<PhantomCase>> parsed_cases =
              study::parse_case_option<PhantomCase>(value, {
                  {"none", PhantomCase::kNone},
                  {"liu-peng", PhantomCase::kLiuPeng},
                  {"katsura", PhantomCase::kKatsura},
                  {"nldo", PhantomCase::kNldo},
              });
          if (!parsed_cases) return parsed_cases.error();
          options.cases = std::move(parsed_cases).value();
        } else if (name == "--scalar") {
          Result<std::vector<ScalarKind>> scalars = study::parse_scalar_option(value, "fixed");
          if (!scalars) return scalars.error();
          options.scalars = std::move(scalars).value();
        } else if (name == "--seed") {
          if (!cli::parse_double(value, d) || d < 0 || d != std::floor(d) || d > 9.0e15)
            return ToolError{"--seed must be a non-negative integer"};
          s.seed = static_cast<std::uint64_t>(d);
        } else if (name == "--payload-mass") {
          if (!cli::parse_double(value, d) || !(d >= 0.0) || d > 1.0)
            return ToolError{"--payload-mass must be in [0, 1] kg"};
          s.payload_mass_kg = d;
        } else if (name == "--y") {
          if (!cli::parse_double(value, d) || !(d > 0.0))
            return ToolError{"--y must be a number > 0"};
          s.y = d;
        } else if (name == "--liu-peng-gain") {
          if (!cli::parse_double(value, d) || !(d > 0.0))
            return ToolError{"--liu-peng-gain must be a number > 0"};
          s.liu_peng_k = d;
        } else if (name == "--katsura-g") {
          if (!cli::parse_double(value, d) || !(d > 0.0))
            return ToolError{"--katsura-g must be a number > 0"};
          s.katsura_g = d;
        } else if (name == "--payload-sign") {
          if (value == "physical")
            s.payload_sign_printed = false;
          else if (value == "printed")
            s.payload_sign_printed = true;
          else
            return ToolError{"--payload-sign must be physical or printed (got '" + value + "')"};
        } else if (name == "--katsura-nhat") {
          if (value == "model")
            s.katsura_nhat_zero = false;
          else if (value == "zero")
            s.katsura_nhat_zero = true;
          else
            return ToolError{"--katsura-nhat must be model or zero (got '" + value + "')"};
        }
        return {};
      });
  if (!parsed) return parsed.error();
  return options;
}

}  // namespace nldo::sim::phantom
