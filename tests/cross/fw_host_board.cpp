// Host (x86-64) implementation of firmware/cortex_m/board.hpp, so firmware/cortex_m/app.cpp
// runs unchanged on the host and its digests can be compared with the QEMU runs bit for bit.
// There is no timer and no painted stack here: those measurements print as 0.
#include <cstdint>
#include <cstdio>
#include <cstdlib>

#include "board.hpp"

extern "C" {
void nldo_fw_write0(const char* text) { std::fputs(text, stdout); }
void nldo_fw_write_u32(std::uint32_t value, int base) {
  std::printf(base == 16 ? "%x" : "%u", static_cast<unsigned>(value));
}
void nldo_fw_exit(int status) {
  std::fflush(stdout);
  std::exit(status);
}
bool nldo_fw_start_systick(std::uint32_t) { return false; }
std::uint32_t nldo_fw_ticks() { return 0; }
std::uint32_t nldo_fw_systick_interrupts() { return 0; }
std::uint32_t nldo_fw_wait_for_systick(std::uint32_t seen) { return seen + 1u; }
std::uint32_t nldo_fw_calibration_ticks(std::uint32_t) { return 0; }
std::uint32_t nldo_fw_stack_size_bytes() { return 0; }
std::uint32_t nldo_fw_stack_used_bytes() { return 0; }
bool nldo_fw_watchdog_start(std::uint32_t) { return false; }
void nldo_fw_watchdog_kick() {}
std::uint32_t nldo_fw_watchdog_kicks() { return 0; }
}
