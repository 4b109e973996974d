// nldo_contact_study: collision detection and force estimation, NLDO against the momentum
// observer on the same samples (see nldo_sim/contact_study.hpp and docs/contact-study.md).
#include <cstdio>
#include <string>
#include <vector>

#include "nldo_sim/contact_study.hpp"
#include "nldo_sim/study_cli.hpp"

namespace cs = nldo::sim::contact_study;
namespace st = nldo::sim::study;

int main(int argc, char** argv) {
  const nldo::sim::Result<cs::CliOptions> parsed = cs::parse_cli(argc, argv);
  if (!parsed) {
    std::fprintf(stderr, "nldo_contact_study: %s\n%s", parsed.error().message.c_str(), cs::cli_usage().c_str());
    return st::kExitBadOption;
  }
  const cs::CliOptions& c = parsed.value();
  if (c.help) {
    std::fputs(cs::cli_usage().c_str(), stdout);
    return st::kExitOk;
  }
  if (!st::make_output_dir("nldo_contact_study", c.out_dir)) return st::kExitOutputFailed;
  std::vector<cs::StudyResult> results;
  int status = st::kExitOk;
  for (cs::Arm arm : c.arms) {
    cs::StudyOptions o = c.study;
    o.arm = arm;
    if (c.progress) o.progress = st::progress_printer(cs::arm_name(arm));
    nldo::sim::Result<cs::StudyResult> r = cs::run_contact_study(o);
    if (!r) {
      std::fprintf(stderr, "nldo_contact_study: %s: %s\n", cs::arm_name(arm), r.error().message.c_str());
      return st::kExitBadOption;
    }
    for (const cs::RunRecord& run : r.value().runs)
      if (!run.stable) status = st::kExitUnstable;
    results.push_back(std::move(r).value());
  }
  if (!cs::write_outputs(c, results)) return st::kExitOutputFailed;
  std::printf("nldo_contact_study: wrote %s/summary.json\n", c.out_dir.c_str());
  return status;
}
