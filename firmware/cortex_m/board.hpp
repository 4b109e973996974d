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

// Hardware watchdog (mps2: the CMSDK APB watchdog at 0x4000_8000, clocked at 25 MHz, its
// interrupt wired to NMI). Started with a timeout in watchdog-clock ticks, it must be kicked
// before the timeout; otherwise the NMI calls nldo_fw_on_watchdog() (the application's: make
// the outputs safe first, then report) and, should that return, exits with status 3. A second
// timeout without a kick resets the core (RESEN): the last line of defence if the NMI path
// itself hangs. Returns false where the board has none (the host twin).
bool nldo_fw_watchdog_start(std::uint32_t timeout_ticks);
void nldo_fw_watchdog_kick();
std::uint32_t nldo_fw_watchdog_kicks();
void nldo_fw_on_watchdog();  // defined by the application (weak default: report and exit 3)

// Stack painted with a pattern at reset: size of the stack region and the deepest use so far.
std::uint32_t nldo_fw_stack_size_bytes();
std::uint32_t nldo_fw_stack_used_bytes();
}
