// The command-line surface every study program shares: the common options (output folder,
// figures, progress, help, and the run schedule every study has), their usage text, the
// progress line on stderr and the output folder. A study's CliOptions derives from
// CommonOptions and its parser hands each argument to parse_common_option first.
#pragma once

#include <cstdint>
#include <functional>
#include <initializer_list>
#include <string>
#include <vector>

#include "nldo_sim/result.hpp"
#include "nldo_sim/study_io.hpp"
#include "nldo_sim/study_result.hpp"

namespace nldo::sim::study {

struct CommonOptions {
  std::string out_dir;   // --out DIR
  bool plots = true;     // --no-plots: no gnuplot script, no PNG figures
  bool progress = true;  // --quiet: no progress lines on stderr
  bool help = false;     // --help, -h
};

// The schedule fields of the study's own options, which the common options set.
struct ScheduleFields {
  double& period_s;    // --period-us US
  int& substeps;       // --substeps N
  double& duration_s;  // --duration S
};

enum class OptionParse : std::uint8_t { kNotCommon, kTaken };

// If `opt` (argv[i], split) is a common option, takes it and its value (advancing i for
// `--name value`) and returns kTaken; an error naming the option if its value is bad;
// kNotCommon otherwise (the study's parser goes on with it).
Result<OptionParse> parse_common_option(const cli::Option& opt, int& i, int argc,
                                        const char* const* argv, CommonOptions& common,
                                        ScheduleFields schedule);

// The argument loop of every study's command line. Each argument goes to the common options
// first; then an option named in `flags` (it takes no value) goes to take(name, ""), and one
// named in `with_value` goes to take(name, value) once its value is read (`--name value` or
// `--name=value`). Anything else is an unknown option. take() returns an error if the value is
// bad. Returns the first error.
Status parse_study_arguments(
    int argc, const char* const* argv, CommonOptions& common, ScheduleFields schedule,
    std::initializer_list<const char*> flags, std::initializer_list<const char*> with_value,
    const std::function<Status(const std::string& name, const std::string& value)>& take);

// --scalar VALUE: double | float | <fixed_name> | all. Double is always run too: it is the
// reference the other scalars are compared with. An error names the accepted values.
Result<std::vector<ScalarKind>> parse_scalar_option(const std::string& value, const char* fixed_name);

// One accepted value of --case: its name on the command line and the study's case.
template <typename Case>
struct CaseName {
  const char* name;
  Case value;
};

// --case VALUE: one of `cases` by name, or "all" (every case, in the order given). An error
// names the accepted values.
template <typename Case>
Result<std::vector<Case>> parse_case_option(const std::string& value,
                                            std::initializer_list<CaseName<Case>> cases) {
  std::vector<Case> all;
  std::string accepted;
  for (const CaseName<Case>& c : cases) {
    if (value == c.name) return std::vector<Case>{c.value};
    all.push_back(c.value);
    accepted += std::string(c.name) + ", ";
  }
  if (value == "all") return all;
  return ToolError{"--case must be " + accepted.substr(0, accepted.size() - 2) + " or all (got '" +
                   value + "')"};
}

// The usage lines of the common options and the exit status, with the defaults given.
std::string common_usage(const std::string& default_out, double default_duration_s);

// "\r[label] 42 %" on stderr, a newline at the end: the progress of one run.
std::function<void(double)> progress_printer(const std::string& label);

// Creates the output folder; false (with a message on stderr) if it cannot.
bool make_output_dir(const char* program, const std::string& dir);

// Exit status of every study program.
inline constexpr int kExitOk = 0, kExitBadOption = 2, kExitUnstable = 3, kExitOutputFailed = 4;

}  // namespace nldo::sim::study
