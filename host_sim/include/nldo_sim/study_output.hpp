// The CSV log every study writes per run: t, then q, q_ref, tau_d, tau_hat, u for each joint
// (columns named with the joint's number, e.g. q1, q3), numbers in %.17g. The figure writer
// (study_figures.hpp) reads these columns by position. And the fields of a run's outcome that
// every study's summary JSON starts a run with.
#pragma once

#include <cstdio>
#include <string>
#include <vector>

#include "nldo_sim/study_result.hpp"

namespace nldo::sim::study {

template <int N>
bool write_log_csv(const std::string& path, const std::vector<SampleRow<N>>& log, const int (&joint_numbers)[N]);
extern template bool write_log_csv<2>(const std::string&, const std::vector<SampleRow<2>>&, const int (&)[2]);
extern template bool write_log_csv<4>(const std::string&, const std::vector<SampleRow<4>>&, const int (&)[4]);
extern template bool write_log_csv<6>(const std::string&, const std::vector<SampleRow<6>>&, const int (&)[6]);

// "stable", "diverged_at_s", "message", "rms_position_error", "rms_disturbance_error" (null for
// a run that diverged), one per line after `indent`; the caller writes the separator after.
template <int N>
void write_outcome_json(std::FILE* f, const RunRecord<N>& r, const char* indent);
extern template void write_outcome_json<2>(std::FILE*, const RunRecord<2>&, const char*);
extern template void write_outcome_json<4>(std::FILE*, const RunRecord<4>&, const char*);
extern template void write_outcome_json<6>(std::FILE*, const RunRecord<6>&, const char*);

}  // namespace nldo::sim::study
