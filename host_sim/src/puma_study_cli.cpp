// The command line of nldo_puma_study (nldo_sim/puma_study.hpp).
#include <cmath>
#include <string>

#include "nldo_sim/puma_study.hpp"
#include "nldo_sim/study_cli.hpp"
#include "nldo_sim/study_io.hpp"

namespace nldo::sim::puma {

std::string cli_usage() {
  return std::string(
             "usage: nldo_puma_study [options]\n"
             "The PUMA 560 with drives under computed torque (Kp = 100I, Kv = 20I at 1 kHz)\n"
             "with the designed NLDO gain Y = 23.2I, against no DOB and a linear DOB\n"
             "(constant diag M(0)); plant RK4 at 10 kHz with a 2 kg payload and joint\n"
             "friction the controller does not know; the manoeuvre (65) from 0 to\n"
             "(1.2, -0.8, 1.0, 1.5, 1.0, 2.0) rad in 3 s, then holding. Prints the RMS\n"
             "tracking and disturbance-estimation errors per joint and case, and the\n"
             "agreement of float and Q<20> with double; writes DIR/<case>[_<scalar>].csv,\n"
             "DIR/summary.json and, through gnuplot, DIR/puma_*.png.\n"
             "\n"
             "  --case none|linear-dob|nldo|all which case(s) to run (default all)\n"
             "  --scalar double|float|q20|all   controller/observer scalar(s) (default all;\n"
             "                                  the plant is double; double is always run\n"
             "                                  as the reference)\n"
             "  --y Y                           observer gain Y = Y*I, both observers\n"
             "                                  (default 23.2)\n"
             "  --manoeuvre S                   time of the move to the target, s (default 3)\n"
             "  --payload-mass KG               point mass 0.1 m beyond the flange, 0 = none\n"
             "                                  (default 2)\n"
             "  --no-friction                   no joint friction in the plant\n"
             "\n") +
         study::common_usage("out/puma", 5.0);
}

Result<CliOptions> parse_cli(int argc, const char* const* argv) {
  CliOptions options;
  PumaOptions& s = options.study;
  const Status parsed = study::parse_study_arguments(
      argc, argv, options, {s.period_s, s.substeps, s.duration_s}, {"--no-friction"},
      {"--case", "--scalar", "--y", "--manoeuvre", "--payload-mass"},
      [&](const std::string& name, const std::string& value) -> Status {
        double d = 0.0;
        if (name == "--no-friction") {
          s.friction = false;
        } else if (name == "--case") {
          Result<std::vector<PumaCase>> parsed_cases =
              study::parse_case_option<PumaCase>(value, {{"none", PumaCase::kNone},
                                                         {"linear-dob", PumaCase::kLinearDob},
                                                         {"nldo", PumaCase::kNldo}});
          if (!parsed_cases) return parsed_cases.error();
          options.cases = std::move(parsed_cases).value();
        } else if (name == "--scalar") {
          Result<std::vector<ScalarKind>> scalars = study::parse_scalar_option(value, "q20");
          if (!scalars) return scalars.error();
          options.scalars = std::move(scalars).value();
        } else if (name == "--y") {
          if (!cli::parse_double(value, d) || !(d > 0.0))
            return ToolError{"--y must be a number > 0"};
          s.y = d;
        } else if (name == "--manoeuvre") {
          if (!cli::parse_double(value, d) || !(d > 0.0) || d > 1e4)
            return ToolError{"--manoeuvre must be in (0, 10000] s"};
          s.manoeuvre_s = d;
        } else if (name == "--payload-mass") {
          if (!cli::parse_double(value, d) || !(d >= 0.0) || d > 20.0)
            return ToolError{"--payload-mass must be in [0, 20] kg"};
          s.payload.mass_kg = d;
        }
        return {};
      });
  if (!parsed) return parsed.error();
  return options;
}

}  // namespace nldo::sim::puma
