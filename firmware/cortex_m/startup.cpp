// Bare-metal startup for the nldo joint-controller firmware on Cortex-M3 / Cortex-M4F.
// Linked with -nostartfiles and mps2.ld (QEMU's mps2-an385 / mps2-an386) or stm32f407.ld
// (a real part, documented there).
//
// - vector table at the start of flash (QEMU and the Cortex-M core take SP and PC from it);
// - Reset_Handler: enable the FPU (M4F) before any float instruction, paint the stack with a
//   pattern (the high-water mark is read back after the run), copy .data, zero .bss, run static
//   constructors, call main() and pass its result to nldo_fw_exit;
// - SysTick: one interrupt per reload + 1 processor-clock ticks; its handler only counts, so
//   the cycle budget it steals is a few instructions per period;
// - console and exit through ARM semihosting (bkpt 0xAB) called directly: neither newlib stdio
//   nor rdimon's syscalls (stdio buffers and raise() allocate). On a board without a debugger
//   attached, bkpt 0xAB is a HardFault: the real-board build defines NLDO_FW_NO_SEMIHOSTING,
//   which turns output into nothing and exit into a reset-free halt.
// - _init/_fini stubs for __libc_init_array, and __assert_func / abort() that do not pull in
//   stdio and malloc (newlib's do).

#include <cstdint>

#include "board.hpp"
#include "systick_time.hpp"

extern "C" {
// Linker-script symbols.
extern std::uint32_t _sidata[];
extern std::uint32_t _sdata[];
extern std::uint32_t _edata[];
extern std::uint32_t _sbss[];
extern std::uint32_t _ebss[];
extern std::uint32_t _sstack[];
extern std::uint32_t _estack[];

void __libc_init_array();
void Reset_Handler();
void SysTick_Handler();
void _init();
void _fini();
[[noreturn]] void __assert_func(const char* file, int line, const char* func, const char* expr);
[[noreturn]] void abort();
}

// C++ forbids calling ::main from the program (-Wpedantic): refer to it under another name.
extern "C" int nldo_fw_main() __asm__("main");

namespace {

constexpr std::uint32_t kStackPaint = 0x5AC3A55Cu;

// ARM semihosting (ARM "Semihosting for AArch32 and AArch64", v3).
constexpr std::uint32_t kSysWrite0 = 0x04;
constexpr std::uint32_t kSysExitExtended = 0x20;
constexpr std::uint32_t kAdpStoppedApplicationExit = 0x20026;

// SysTick registers (ARMv7-M ARM B3.3).
volatile std::uint32_t& syst_csr() { return *reinterpret_cast<volatile std::uint32_t*>(0xE000E010u); }
volatile std::uint32_t& syst_rvr() { return *reinterpret_cast<volatile std::uint32_t*>(0xE000E014u); }
volatile std::uint32_t& syst_cvr() { return *reinterpret_cast<volatile std::uint32_t*>(0xE000E018u); }
volatile std::uint32_t& icsr() { return *reinterpret_cast<volatile std::uint32_t*>(0xE000ED04u); }
constexpr std::uint32_t kIcsrPendStSet = 1u << 26;
constexpr std::uint32_t kCsrEnable = 1u << 0, kCsrTickInt = 1u << 1, kCsrClkSourceCpu = 1u << 2;

volatile std::uint32_t g_systick_interrupts = 0;
std::uint32_t g_systick_reload = 0;

// CMSDK APB watchdog (ARM DDI0479C 4.7) on mps2-an385/an386. LOCK: 0x1ACCE551 unlocks the
// write access to the other registers, any other value locks it.
constexpr std::uintptr_t kWdogBase = 0x40008000u;
volatile std::uint32_t& wdog(std::uintptr_t offset) { return *reinterpret_cast<volatile std::uint32_t*>(kWdogBase + offset); }
constexpr std::uintptr_t kWdogLoad = 0x000, kWdogControl = 0x008, kWdogIntClr = 0x00C, kWdogMis = 0x014, kWdogLock = 0xC00;
constexpr std::uint32_t kWdogUnlock = 0x1ACCE551u, kWdogIntEn = 1u << 0, kWdogResEn = 1u << 1;
bool g_wdog_running = false;
volatile std::uint32_t g_wdog_kicks = 0;

#if defined(NLDO_FW_NO_SEMIHOSTING)
std::uint32_t semihost(std::uint32_t, const void*) { return 0; }
#else
std::uint32_t semihost(std::uint32_t operation, const void* argument) {
  std::uint32_t result;
  __asm__ volatile(
      "mov r0, %1\n\t"
      "mov r1, %2\n\t"
      "bkpt 0xab\n\t"
      "mov %0, r0"
      : "=r"(result)
      : "r"(operation), "r"(argument)
      : "r0", "r1", "memory");
  return result;
}
#endif

[[noreturn]] void fault_handler() {
  std::uint32_t ipsr;
  __asm__ volatile("mrs %0, ipsr" : "=r"(ipsr));
  nldo_fw_write0("nldo fw: unexpected exception ");
  nldo_fw_write_u32(ipsr & 0x1FFu, 10);
  nldo_fw_write0(" (3 = HardFault, 6 = UsageFault)\n");
  nldo_fw_exit(static_cast<int>(128u + (ipsr & 0x1FFu)));
}

// NMI: the watchdog's (its masked interrupt status set), else an unexpected one.
void NMI_Handler() {
  if (g_wdog_running && (wdog(kWdogMis) & 1u) != 0u) {
    nldo_fw_on_watchdog();
    nldo_fw_write0("nldo fw: watchdog: the control loop stopped kicking\n");
    nldo_fw_exit(3);
  }
  fault_handler();
}

using Handler = void (*)();

struct VectorTable {
  std::uint32_t* initial_stack_pointer;
  Handler exceptions[15];  // Reset .. SysTick; no external interrupts are enabled
};

__attribute__((used, section(".isr_vector"))) const VectorTable g_vector_table = {
    _estack,
    {
        Reset_Handler,    // 1 Reset
        NMI_Handler,      // 2 NMI (the watchdog on mps2)
        fault_handler,    // 3 HardFault
        fault_handler,    // 4 MemManage
        fault_handler,    // 5 BusFault
        fault_handler,    // 6 UsageFault
        nullptr, nullptr, nullptr, nullptr,
        fault_handler,    // 11 SVCall
        fault_handler,    // 12 DebugMonitor
        nullptr,
        fault_handler,    // 14 PendSV
        SysTick_Handler,  // 15 SysTick
    }};

}  // namespace

extern "C" {

void nldo_fw_write0(const char* text) { semihost(kSysWrite0, text); }

void nldo_fw_write_u32(std::uint32_t value, int base) {
  const std::uint32_t b = (base == 16) ? 16u : 10u;
  char buffer[12];
  char* p = buffer + sizeof buffer;
  *--p = '\0';
  do {
    const std::uint32_t digit = value % b;
    *--p = static_cast<char>(digit < 10u ? '0' + digit : 'a' + (digit - 10u));
    value /= b;
  } while (value != 0u);
  nldo_fw_write0(p);
}

void nldo_fw_exit(int status) {
  // SYS_EXIT_EXTENDED: QEMU exits with `status` (plain SYS_EXIT only knows success/failure).
  const std::uint32_t block[2] = {kAdpStoppedApplicationExit, static_cast<std::uint32_t>(status)};
  semihost(kSysExitExtended, block);
  for (;;) {
    __asm__ volatile("wfi");
  }
}

void SysTick_Handler() { g_systick_interrupts = g_systick_interrupts + 1u; }

bool nldo_fw_watchdog_start(std::uint32_t timeout_ticks) {
  wdog(kWdogLock) = kWdogUnlock;
  wdog(kWdogLoad) = timeout_ticks;
  wdog(kWdogIntClr) = 1u;
  wdog(kWdogControl) = kWdogIntEn;
  wdog(kWdogLock) = 0u;  // locked: a stray write cannot stop it
  g_wdog_running = true;
  g_wdog_kicks = 0u;
  return true;
}

void nldo_fw_watchdog_kick() {
  wdog(kWdogLock) = kWdogUnlock;
  wdog(kWdogIntClr) = 1u;  // clears the interrupt and reloads the counter from LOAD
  wdog(kWdogLock) = 0u;
  g_wdog_kicks = g_wdog_kicks + 1u;
}

std::uint32_t nldo_fw_watchdog_kicks() { return g_wdog_kicks; }

__attribute__((weak)) void nldo_fw_on_watchdog() {}

bool nldo_fw_start_systick(std::uint32_t reload) {
  syst_csr() = 0u;
  g_systick_reload = reload & 0x00FFFFFFu;
  g_systick_interrupts = 0u;
  syst_rvr() = g_systick_reload;
  syst_cvr() = 0u;  // any write clears the counter; it reloads on the next tick
  syst_csr() = kCsrEnable | kCsrTickInt | kCsrClkSourceCpu;
  // The counter reads 0 until its first reload: wait for it, so ticks start at 0, not reload.
  while (syst_cvr() == 0u) {
  }
  return true;
}

std::uint32_t nldo_fw_ticks() {
  // A wrap whose interrupt is still pending (PENDSTSET) already reloaded the counter: count it.
  // Retry if the interrupt was taken, or became pending, while the counter was read.
  for (;;) {
    const std::uint32_t before = g_systick_interrupts;
    const bool pending_before = (icsr() & kIcsrPendStSet) != 0u;
    const std::uint32_t value = syst_cvr();
    const bool pending_after = (icsr() & kIcsrPendStSet) != 0u;
    const std::uint32_t after = g_systick_interrupts;
    if (before != after || pending_before != pending_after) continue;
    const std::uint32_t reloads = after + (pending_after ? 1u : 0u);
    return nldo::fw::cortex_m::systick_ticks(reloads, g_systick_reload, value);
  }
}

std::uint32_t nldo_fw_systick_interrupts() { return g_systick_interrupts; }

std::uint32_t nldo_fw_wait_for_systick(std::uint32_t seen) {
  std::uint32_t now;
  while ((now = g_systick_interrupts) == seen) {
    __asm__ volatile("wfi");
  }
  return now;
}

std::uint32_t nldo_fw_calibration_ticks(std::uint32_t iterations) {
  const std::uint32_t start = nldo_fw_ticks();
  __asm__ volatile(
      "1: subs %0, %0, #1\n\t"
      "bne 1b"
      : "+r"(iterations)
      :
      : "cc");
  return nldo_fw_ticks() - start;
}

std::uint32_t nldo_fw_stack_size_bytes() {
  return static_cast<std::uint32_t>(reinterpret_cast<std::uintptr_t>(_estack) -
                                    reinterpret_cast<std::uintptr_t>(_sstack));
}

std::uint32_t nldo_fw_stack_used_bytes() {
  const std::uint32_t* p = _sstack;
  while (p < _estack && *p == kStackPaint) ++p;
  return static_cast<std::uint32_t>(reinterpret_cast<std::uintptr_t>(_estack) -
                                    reinterpret_cast<std::uintptr_t>(p));
}

void _init() {}
void _fini() {}

void __assert_func(const char* file, int line, const char* func, const char* expr) {
  nldo_fw_write0("assertion failed: ");
  nldo_fw_write0(expr != nullptr ? expr : "?");
  nldo_fw_write0(" at ");
  nldo_fw_write0(file != nullptr ? file : "?");
  nldo_fw_write0(":");
  nldo_fw_write_u32(static_cast<std::uint32_t>(line), 10);
  if (func != nullptr) {
    nldo_fw_write0(" in ");
    nldo_fw_write0(func);
  }
  nldo_fw_write0("\n");
  nldo_fw_exit(134);
}

void abort() {
  nldo_fw_write0("abort()\n");
  nldo_fw_exit(134);
}

void Reset_Handler() {
#if defined(__ARM_FP)
  // Grant full access to CP10/CP11 before any floating-point instruction executes.
  volatile std::uint32_t* const cpacr = reinterpret_cast<volatile std::uint32_t*>(0xE000ED88u);
  *cpacr = *cpacr | (0xFu << 20);
  __asm__ volatile("dsb\n\tisb" ::: "memory");
#endif
  // Paint the stack below this frame (64 bytes of margin for it) for the high-water mark.
  std::uint32_t* sp;
  __asm__ volatile("mov %0, sp" : "=r"(sp));
  for (std::uint32_t* p = _sstack; p < sp - 16; ++p) {
    *p = kStackPaint;
  }
  for (std::uint32_t *src = _sidata, *dst = _sdata; dst < _edata;) {
    *dst++ = *src++;
  }
  for (std::uint32_t* dst = _sbss; dst < _ebss;) {
    *dst++ = 0u;
  }
  __libc_init_array();
  nldo_fw_exit(nldo_fw_main());
}

}  // extern "C"
