// The width of every diagnostics counter (faults, samples, frames, cycles). 64 bits, so that no
// counter wraps in the life of a controller: at 10^6 events per second, 2^64 lasts 584,000 years
// (a 32-bit counter of 1 kHz cycles wraps after 49.7 days). A counter is incremented with ++ and
// never reset except where its owner documents it (configure(), a new run). Quantities that
// are modular by design (a bus's sample counter, a free-running ring index, the SysTick tick)
// are not EventCounts: each documents how it is compared across its wrap (docs/robustness.md).
#pragma once

#include <cstdint>

namespace nldo {

using EventCount = std::uint64_t;

}  // namespace nldo
