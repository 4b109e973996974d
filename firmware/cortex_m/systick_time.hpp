// SysTick time arithmetic, kept apart from the register access so the host tests it across
// its wraps. The 24-bit SysTick counter counts down from `reload` to 0 and reloads, every
// reload + 1 ticks; its interrupt counts the reloads in a 32-bit counter. The tick count is
// formed modulo 2^32, and every product and sum below is modular, so it equals the true tick
// count mod 2^32 even after the reload counter itself has wrapped (49.7 days at 1 kHz). At
// 72 MHz the 32-bit tick count wraps every 59.65 s: an interval is measured as the unsigned
// difference of two readings, exact for any interval shorter than 2^32 ticks.
#pragma once

#include <cstdint>

namespace nldo::fw::cortex_m {

// Ticks since the SysTick start, mod 2^32: `reloads` completed reloads, counter at `value`.
constexpr std::uint32_t systick_ticks(std::uint32_t reloads, std::uint32_t reload, std::uint32_t value) noexcept {
  return reloads * (reload + 1u) + (reload - value);
}

// Ticks from `earlier` to `later` (two systick_ticks() readings less than 2^32 ticks apart).
constexpr std::uint32_t ticks_between(std::uint32_t earlier, std::uint32_t later) noexcept { return later - earlier; }

}  // namespace nldo::fw::cortex_m
