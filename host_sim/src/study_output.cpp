#include "nldo_sim/study_output.hpp"

#include <cstdio>

#include "nldo_sim/study_io.hpp"

namespace nldo::sim::study {

template <int N>
bool write_log_csv(const std::string& path, const std::vector<SampleRow<N>>& log, const int (&joint_numbers)[N]) {
  std::FILE* f = std::fopen(path.c_str(), "w");
  if (f == nullptr) return false;
  std::fprintf(f, "t");
  for (const char* name : {"q", "q_ref", "tau_d", "tau_hat", "u"})
    for (const int j : joint_numbers) std::fprintf(f, ",%s%d", name, j);
  std::fprintf(f, "\n");
  for (const SampleRow<N>& row : log) {
    std::fprintf(f, "%.17g", row.t);
    for (const double* a : {row.q, row.q_ref, row.tau_d, row.tau_hat, row.u})
      for (int i = 0; i < N; ++i) std::fprintf(f, ",%.17g", a[i]);
    std::fprintf(f, "\n");
  }
  return std::fclose(f) == 0;
}

template <int N>
void write_outcome_json(std::FILE* f, const RunRecord<N>& r, const char* indent) {
  std::fprintf(f, "%s\"stable\": %s,\n", indent, r.stable ? "true" : "false");
  if (r.stable) {
    std::fprintf(f, "%s\"diverged_at_s\": null,\n%s\"message\": null,\n", indent, indent);
    std::fprintf(f, "%s\"rms_position_error\": ", indent);
    json::vector(f, r.rms_position.data(), N);
    std::fprintf(f, ",\n%s\"rms_disturbance_error\": ", indent);
    json::vector(f, r.rms_disturbance.data(), N);
  } else {
    std::fprintf(f, "%s\"diverged_at_s\": %.17g,\n%s\"message\": \"%s\",\n", indent, r.diverged_at_s, indent,
                 json::escape(r.message).c_str());
    std::fprintf(f, "%s\"rms_position_error\": null,\n%s\"rms_disturbance_error\": null", indent, indent);
  }
}

template bool write_log_csv<2>(const std::string&, const std::vector<SampleRow<2>>&, const int (&)[2]);
template bool write_log_csv<4>(const std::string&, const std::vector<SampleRow<4>>&, const int (&)[4]);
template bool write_log_csv<6>(const std::string&, const std::vector<SampleRow<6>>&, const int (&)[6]);
template void write_outcome_json<2>(std::FILE*, const RunRecord<2>&, const char*);
template void write_outcome_json<4>(std::FILE*, const RunRecord<4>&, const char*);
template void write_outcome_json<6>(std::FILE*, const RunRecord<6>&, const char*);

}  // namespace nldo::sim::study
