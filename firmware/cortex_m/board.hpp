// What the bare-metal startup (startup.cpp) offers the application, and what the host twin
// (tests/cross/fw_host_board.cpp) provides so the same application source runs on x86-64.
// C linkage: the startup is the only definition on the target, the host shim on the host.
#pragma once

#include <cstdint>

extern "C" {
// Console and exit through ARM semihosting (QEMU: stdout and QEMU's exit status).
void nldo_fw_write0(const char* text);
void nldo_fw_write_u32(std::uint32_t value, int base);
[[noreturn]] void nldo_fw_exit(int status);

// SysTick on the processor clock (CLKSOURCE = 1), interrupting every reload + 1 ticks.
// Free-running measurement: reload = 0xFFFFFF. 1 kHz pacing: reload = core_clock_hz / 1000 - 1.
// Returns false on the host (no timer: the measurements print as 0).
bool nldo_fw_start_systick(std::uint32_t reload);
// Ticks since nldo_fw_start_systick (SysTick wraps counted by its interrupt).
std::uint32_t nldo_fw_ticks();
// SysTick interrupts so far (1 kHz periods in the paced variant).
std::uint32_t nldo_fw_systick_interrupts();
// Sleeps (WFI) until the SysTick interrupt count differs from `seen`; returns the new count.
std::uint32_t nldo_fw_wait_for_systick(std::uint32_t seen);
// Ticks taken by a loop of exactly 2 * iterations instructions (subs + bne): the tick ->
// instruction calibration under QEMU -icount.
std::uint32_t nldo_fw_calibration_ticks(std::uint32_t iterations);

// Stack painted with a pattern at reset: size of the stack region and the deepest use so far.
std::uint32_t nldo_fw_stack_size_bytes();
std::uint32_t nldo_fw_stack_used_bytes();
}
