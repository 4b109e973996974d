// The Cortex-M SysTick time arithmetic (firmware/cortex_m/systick_time.hpp) across its wraps:
// the 32-bit tick count (every 59.65 s at 72 MHz) and the 32-bit reload counter (every 49.7
// days at 1 kHz). The true tick count is computed in 64 bits and compared mod 2^32.
#include <gtest/gtest.h>

#include <cstdint>

#include "systick_time.hpp"

namespace nldo::fw::cortex_m {
namespace {

constexpr std::uint32_t kReload72MHz1kHz = 71999u;  // 72 MHz / 1 kHz - 1

// Reading at `reloads` completed reloads (64-bit, true) with the counter at `value`.
std::uint32_t reading(std::uint64_t reloads, std::uint32_t value) {
  return systick_ticks(static_cast<std::uint32_t>(reloads), kReload72MHz1kHz, value);
}
std::uint64_t true_ticks(std::uint64_t reloads, std::uint32_t value) {
  return reloads * (kReload72MHz1kHz + 1u) + (kReload72MHz1kHz - value);
}

TEST(SysTickTime, TickCountIsTheTrueCountModulo2To32) {
  // Around the first tick-count wrap (2^32 / 72000 = 59652.3 reloads) and around the reload
  // counter's own wrap (2^32 reloads).
  for (const std::uint64_t base : {std::uint64_t{59650}, (std::uint64_t{1} << 32) - 3u}) {
    for (std::uint64_t r = base; r < base + 6; ++r)
      for (const std::uint32_t value : {kReload72MHz1kHz, 36000u, 1u, 0u})
        EXPECT_EQ(reading(r, value), static_cast<std::uint32_t>(true_ticks(r, value))) << r << " " << value;
  }
}

TEST(SysTickTime, IntervalsAcrossEitherWrapAreExact) {
  struct Interval {
    std::uint64_t r0;
    std::uint32_t v0;
    std::uint64_t r1;
    std::uint32_t v1;
  };
  // 2^32 ticks = 59652 reloads + 23296 ticks: the first interval crosses the tick-count wrap
  // inside reload 59652; the second crosses the reload counter's wrap at 2^32 reloads.
  for (const Interval& i : {Interval{59652u, kReload72MHz1kHz, 59652u, 20000u},
                            Interval{(std::uint64_t{1} << 32) - 1u, 30000u, std::uint64_t{1} << 32, 50000u}}) {
    const std::uint32_t t0 = reading(i.r0, i.v0), t1 = reading(i.r1, i.v1);
    EXPECT_EQ(ticks_between(t0, t1), true_ticks(i.r1, i.v1) - true_ticks(i.r0, i.v0));
  }
  const std::uint32_t before = reading(59652u, kReload72MHz1kHz), after = reading(59652u, 20000u);
  EXPECT_LT(after, before);  // teeth: the tick count did wrap between these two readings
  EXPECT_EQ(ticks_between(before, after), 51999u);
}

static_assert(systick_ticks(0u, kReload72MHz1kHz, kReload72MHz1kHz) == 0u, "ticks start at 0");
static_assert(systick_ticks(1u, kReload72MHz1kHz, kReload72MHz1kHz) == 72000u, "one reload is reload + 1 ticks");

}  // namespace
}  // namespace nldo::fw::cortex_m
