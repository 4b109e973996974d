// The SCARA study of section 5 as a benchmark: one case, 12 s simulated (T = 10 s + 2 s
// settle), controller at 1 kHz, plant RK4 at 10 kHz with stick-slip friction. The issue's
// target: well under a second per case.
#include <benchmark/benchmark.h>

#include "nldo_sim/scara_study.hpp"

namespace {

template <class Scalar>
void run_case(benchmark::State& state, nldo::sim::StudyCase c) {
  nldo::sim::StudyOptions o;
  o.study_case = c;
  o.duration_s = 10.0;
  o.settle_s = 2.0;
  o.keep_log = true;  // as the CLI runs it (the log feeds the CSV and the digest)
  for (auto _ : state) {
    const nldo::sim::StudyResult r = nldo::sim::run_scara_study<Scalar>(o);
    benchmark::DoNotOptimize(r.digest);
    if (!r.stable) state.SkipWithError("the study case was not stable");
  }
  state.SetLabel("12 s simulated");
}

void BM_ScaraStudyNone(benchmark::State& s) { run_case<double>(s, nldo::sim::StudyCase::kNone); }
void BM_ScaraStudyLiuPeng(benchmark::State& s) { run_case<double>(s, nldo::sim::StudyCase::kLiuPeng); }
void BM_ScaraStudyNldo(benchmark::State& s) { run_case<double>(s, nldo::sim::StudyCase::kNldo); }
void BM_ScaraStudyNldoQ16(benchmark::State& s) { run_case<nldo::sim::StudyFixed>(s, nldo::sim::StudyCase::kNldo); }

BENCHMARK(BM_ScaraStudyNone)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ScaraStudyLiuPeng)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ScaraStudyNldo)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ScaraStudyNldoQ16)->Unit(benchmark::kMillisecond);

}  // namespace
