// Wake-up lateness statistics of the real-time loop: a fixed histogram (no allocation, O(1)
// add), filled from the control thread every cycle and read after the loop.
//
// Bins are 1 us wide over [0, Bins) us; later samples go to an overflow bin. min and max are
// kept exactly (ns). A percentile is reported as the UPPER edge of the bin holding the sample
// of rank ceil(p n) (so "p99 <= 12 us" is a true bound with 1 us resolution); when that rank
// falls in the overflow bin the exact maximum is the bound instead.
#pragma once

#include <cstddef>
#include <cstdint>
#include <limits>

namespace nldo::fw::linux_app {

template <std::size_t Bins = 1000>
class LatencyHistogram {
  static_assert(Bins >= 1, "at least one bin");

 public:
  static constexpr std::int64_t kBinNs = 1000;
  static constexpr std::size_t kBins = Bins;

  // A negative lateness (woken before the deadline: clock_nanosleep never does that with
  // TIMER_ABSTIME, a test clock might) counts as 0 and is counted in early().
  void add(std::int64_t lateness_ns) noexcept {
    if (lateness_ns < 0) {
      ++early_;
      lateness_ns = 0;
    }
    if (count_ == 0 || lateness_ns < min_ns_) min_ns_ = lateness_ns;
    if (count_ == 0 || lateness_ns > max_ns_) max_ns_ = lateness_ns;
    ++count_;
    const std::int64_t bin = lateness_ns / kBinNs;
    if (bin >= static_cast<std::int64_t>(Bins)) ++overflow_;
    else ++bins_[bin];
  }

  std::uint64_t count() const noexcept { return count_; }
  std::uint64_t early() const noexcept { return early_; }
  std::uint64_t overflow() const noexcept { return overflow_; }
  std::int64_t min_ns() const noexcept { return count_ ? min_ns_ : 0; }
  std::int64_t max_ns() const noexcept { return count_ ? max_ns_ : 0; }

  // Upper bound (ns) of the p-quantile, p in (0, 1]; 0 when empty.
  std::int64_t percentile_ns(double p) const noexcept {
    if (count_ == 0) return 0;
    if (!(p > 0.0)) p = std::numeric_limits<double>::min();
    if (p > 1.0) p = 1.0;
    // rank = ceil(p n), computed without float trouble at the top end.
    const double exact = p * static_cast<double>(count_);
    std::uint64_t rank = static_cast<std::uint64_t>(exact);
    if (static_cast<double>(rank) < exact) ++rank;
    if (rank < 1) rank = 1;
    if (rank > count_) rank = count_;
    std::uint64_t seen = 0;
    for (std::size_t b = 0; b < Bins; ++b) {
      seen += bins_[b];
      if (seen >= rank) {
        const std::int64_t upper = static_cast<std::int64_t>(b + 1) * kBinNs;
        return upper < max_ns_ ? upper : max_ns_;  // never above the exact maximum
      }
    }
    return max_ns_;  // in the overflow bin
  }

  void reset() noexcept { *this = LatencyHistogram{}; }

 private:
  std::uint64_t bins_[Bins] = {};
  std::uint64_t overflow_ = 0;
  std::uint64_t count_ = 0;
  std::uint64_t early_ = 0;
  std::int64_t min_ns_ = 0;
  std::int64_t max_ns_ = 0;
};

}  // namespace nldo::fw::linux_app
