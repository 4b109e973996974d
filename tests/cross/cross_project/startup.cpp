// Minimal bare-metal startup for the cross link check on QEMU's MPS2 boards
// (mps2-an385 = Cortex-M3, mps2-an386 = Cortex-M4F); linked with -nostartfiles and mps2.ld.
//
// - vector table at address 0 (QEMU takes SP and PC from there, not from the ELF entry);
// - Reset_Handler: enable the FPU (M4F), copy .data, zero .bss, run static constructors,
//   call main() and report its return value as the QEMU exit status;
// - console output and exit through ARM semihosting (bkpt 0xAB) called directly, so neither
//   newlib stdio nor rdimon's syscall layer is pulled in (newlib printf brings malloc);
// - _init/_fini stubs for __libc_init_array (no crti/crtn with -nostartfiles);
// - __assert_func and abort() replacements: newlib's __assert_func uses fiprintf (stdio,
//   malloc) and its abort() goes through raise(), whose signal table is malloc'ed.
//
// The application side uses: extern "C" void nldo_cross_write0(const char*);
//                            extern "C" void nldo_cross_write_u32(std::uint32_t, int base);

#include <cstdint>

extern "C" {
// Linker-script symbols (mps2.ld).
extern std::uint32_t _sidata[];
extern std::uint32_t _sdata[];
extern std::uint32_t _edata[];
extern std::uint32_t _sbss[];
extern std::uint32_t _ebss[];
extern std::uint32_t _estack[];

void __libc_init_array();
void Reset_Handler();
void nldo_cross_write0(const char* text);
void nldo_cross_write_u32(std::uint32_t value, int base);
[[noreturn]] void nldo_cross_exit(int status);
void _init();
void _fini();
[[noreturn]] void __assert_func(const char* file, int line, const char* func, const char* expr);
[[noreturn]] void abort();
}

// The application's main(). C++ forbids calling ::main from the program (-Wpedantic), so the
// startup refers to the same symbol under another name.
extern "C" int nldo_cross_main() __asm__("main");

namespace {

// ARM semihosting operations (ARM "Semihosting for AArch32 and AArch64", v3).
constexpr std::uint32_t kSysWrite0 = 0x04;
constexpr std::uint32_t kSysExitExtended = 0x20;
constexpr std::uint32_t kAdpStoppedApplicationExit = 0x20026;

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

[[noreturn]] void fault_handler() {
  std::uint32_t ipsr;
  __asm__ volatile("mrs %0, ipsr" : "=r"(ipsr));
  nldo_cross_write0("nldo cross: unexpected exception ");
  nldo_cross_write_u32(ipsr & 0x1FFu, 10);
  nldo_cross_write0(" (3 = HardFault, 6 = UsageFault)\n");
  nldo_cross_exit(static_cast<int>(128u + (ipsr & 0x1FFu)));
}

using Handler = void (*)();

struct VectorTable {
  std::uint32_t* initial_stack_pointer;
  Handler exceptions[15];  // Reset .. SysTick; no external interrupts are enabled
};

__attribute__((used, section(".isr_vector"))) const VectorTable g_vector_table = {
    _estack,
    {
        Reset_Handler,   // 1 Reset
        fault_handler,   // 2 NMI
        fault_handler,   // 3 HardFault
        fault_handler,   // 4 MemManage
        fault_handler,   // 5 BusFault
        fault_handler,   // 6 UsageFault
        nullptr, nullptr, nullptr, nullptr,
        fault_handler,   // 11 SVCall
        fault_handler,   // 12 DebugMonitor
        nullptr,
        fault_handler,   // 14 PendSV
        fault_handler,   // 15 SysTick
    }};

}  // namespace

extern "C" {

void nldo_cross_write0(const char* text) { semihost(kSysWrite0, text); }

void nldo_cross_write_u32(std::uint32_t value, int base) {
  const std::uint32_t b = (base == 16) ? 16u : 10u;
  char buffer[12];
  char* p = buffer + sizeof buffer;
  *--p = '\0';
  do {
    const std::uint32_t digit = value % b;
    *--p = static_cast<char>(digit < 10u ? '0' + digit : 'a' + (digit - 10u));
    value /= b;
  } while (value != 0u);
  nldo_cross_write0(p);
}

void nldo_cross_exit(int status) {
  // SYS_EXIT_EXTENDED: QEMU exits with `status` (plain SYS_EXIT only knows success/failure).
  const std::uint32_t block[2] = {kAdpStoppedApplicationExit, static_cast<std::uint32_t>(status)};
  semihost(kSysExitExtended, block);
  for (;;) {
  }
}

void _init() {}
void _fini() {}

void __assert_func(const char* file, int line, const char* func, const char* expr) {
  nldo_cross_write0("assertion failed: ");
  nldo_cross_write0(expr != nullptr ? expr : "?");
  nldo_cross_write0(" at ");
  nldo_cross_write0(file != nullptr ? file : "?");
  nldo_cross_write0(":");
  nldo_cross_write_u32(static_cast<std::uint32_t>(line), 10);
  if (func != nullptr) {
    nldo_cross_write0(" in ");
    nldo_cross_write0(func);
  }
  nldo_cross_write0("\n");
  nldo_cross_exit(134);
}

void abort() {
  nldo_cross_write0("abort()\n");
  nldo_cross_exit(134);
}

void Reset_Handler() {
#if defined(__ARM_FP)
  // Grant full access to CP10/CP11 before any floating-point instruction executes.
  volatile std::uint32_t* const cpacr = reinterpret_cast<volatile std::uint32_t*>(0xE000ED88u);
  *cpacr = *cpacr | (0xFu << 20);
  __asm__ volatile("dsb\n\tisb" ::: "memory");
#endif
  for (std::uint32_t *src = _sidata, *dst = _sdata; dst < _edata;) {
    *dst++ = *src++;
  }
  for (std::uint32_t* dst = _sbss; dst < _ebss;) {
    *dst++ = 0u;
  }
  __libc_init_array();
  nldo_cross_exit(nldo_cross_main());
}

}  // extern "C"
