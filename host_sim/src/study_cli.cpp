#include "nldo_sim/study_cli.hpp"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <system_error>

namespace nldo::sim::study {

Result<OptionParse> parse_common_option(const cli::Option& opt, int& i, int argc,
                                        const char* const* argv, CommonOptions& common,
                                        ScheduleFields schedule) {
  const std::string& arg = opt.name;
  auto fail = [](const std::string& msg) { return ToolError{msg}; };
  if (arg == "--help" || arg == "-h" || arg == "--no-plots" || arg == "--quiet") {
    if (opt.has_value) return fail("option " + arg + " takes no value");
    if (arg == "--no-plots") common.plots = false;
    else if (arg == "--quiet") common.progress = false;
    else common.help = true;
    return OptionParse::kTaken;
  }
  if (arg != "--out" && arg != "--period-us" && arg != "--substeps" && arg != "--duration") return OptionParse::kNotCommon;
  cli::Option o = opt;
  if (!cli::take_value(o, i, argc, argv)) return fail("option " + arg + " needs a value");
  const std::string& value = o.value;
  double d = 0.0;
  if (arg == "--out") {
    if (value.empty()) return fail("--out needs a directory");
    common.out_dir = value;
  } else if (arg == "--period-us") {
    if (!cli::parse_double(value, d) || !(d > 0.0) || d > 1e5) return fail("--period-us must be a number in (0, 100000]");
    schedule.period_s = d * 1e-6;
  } else if (arg == "--substeps") {
    if (!cli::parse_double(value, d) || d != std::floor(d) || d < 10 || d > 100000)
      return fail("--substeps must be an integer in [10, 100000]");
    schedule.substeps = static_cast<int>(d);
  } else {
    if (!cli::parse_double(value, d) || !(d > 0.0) || d > 1e4) return fail("--duration must be in (0, 10000] s");
    schedule.duration_s = d;
  }
  return OptionParse::kTaken;
}

Status parse_study_arguments(
    int argc, const char* const* argv, CommonOptions& common, ScheduleFields schedule,
    std::initializer_list<const char*> flags, std::initializer_list<const char*> with_value,
    const std::function<Status(const std::string& name, const std::string& value)>& take) {
  auto listed = [](std::initializer_list<const char*> names, const std::string& arg) {
    for (const char* n : names)
      if (arg == n) return true;
    return false;
  };
  for (int i = 1; i < argc; ++i) {
    cli::Option opt = cli::split_option(argv[i]);
    const std::string& arg = opt.name;
    const Result<OptionParse> common_option =
        parse_common_option(opt, i, argc, argv, common, schedule);
    if (!common_option) return common_option.error();
    if (common_option.value() == OptionParse::kTaken) continue;
    Status taken;
    if (listed(flags, arg)) {
      if (opt.has_value) return ToolError{"option " + arg + " takes no value"};
      taken = take(arg, "");
    } else if (listed(with_value, arg)) {
      if (!cli::take_value(opt, i, argc, argv))
        return ToolError{"option " + arg + " needs a value"};
      taken = take(arg, opt.value);
    } else {
      return ToolError{"unknown option '" + arg + "'"};
    }
    if (!taken) return taken;
  }
  return {};
}

std::string common_usage(const std::string& default_out, double default_duration_s) {
  char duration[32];
  std::snprintf(duration, sizeof duration, "%g", default_duration_s);
  return "Common options (every study):\n"
         "  --out DIR                       output directory (default " + default_out + ")\n"
         "  --no-plots                      do not write the gnuplot script nor run gnuplot\n"
         "  --quiet                         no progress lines on stderr\n"
         "  --duration S                    T in s; RMS over 0..T (default " + duration + ")\n"
         "  --period-us US                  controller sample period in microseconds (default 1000)\n"
         "  --substeps N                    plant RK4 substeps per sample, >= 10 (default 10)\n"
         "  --help                          this text\n"
         "Exit status: 0 ok, 2 bad option, 3 a case was unstable, 4 output could not be written.\n";
}

std::function<void(double)> progress_printer(const std::string& label) {
  return [label](double frac) {
    std::fprintf(stderr, "\r[%s] %3.0f %%", label.c_str(), 100.0 * frac);
    if (frac >= 1.0) std::fprintf(stderr, "\n");
  };
}

bool make_output_dir(const char* program, const std::string& dir) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (!ec) return true;
  std::fprintf(stderr, "%s: cannot create %s: %s\n", program, dir.c_str(), ec.message().c_str());
  return false;
}

Result<std::vector<ScalarKind>> parse_scalar_option(const std::string& value, const char* fixed_name) {
  if (value == "all") return std::vector<ScalarKind>{ScalarKind::kDouble, ScalarKind::kFloat, ScalarKind::kFixed};
  if (value == "double") return std::vector<ScalarKind>{ScalarKind::kDouble};
  if (value == "float") return std::vector<ScalarKind>{ScalarKind::kDouble, ScalarKind::kFloat};
  if (value == fixed_name) return std::vector<ScalarKind>{ScalarKind::kDouble, ScalarKind::kFixed};
  return ToolError{std::string("--scalar must be double, float, ") + fixed_name + " or all (got '" + value + "')"};
}

}  // namespace nldo::sim::study
