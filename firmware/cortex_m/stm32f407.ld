/* A real part: STM32F407VG (Cortex-M4F, 168 MHz; e.g. the STM32F4DISCOVERY board).
 *   flash 1 MiB at 0x08000000 (aliased at 0 when booting from flash: the core fetches SP/PC
 *   from the vector table at the start of flash), SRAM1+SRAM2 128 KiB at 0x20000000.
 *   (The 64 KiB CCM RAM at 0x10000000 is not DMA-reachable and is left unused.)
 * For a Cortex-M3 part (e.g. STM32F103RB: 128 KiB flash at 0x08000000, 20 KiB SRAM at
 * 0x20000000, 72 MHz) copy this file and change the two LENGTHs; the firmware needs < 24 KiB
 * of flash and < 4 KiB of RAM, so it fits either.
 * The clock tree (HSE + PLL to 168 MHz) is the board support's job, not this image's: out of
 * reset the part runs on the 16 MHz HSI, and the image's SysTick reload must match the clock
 * that is actually running (NLDO_FW_CORE_CLOCK_HZ). */
MEMORY
{
  FLASH (rx)  : ORIGIN = 0x08000000, LENGTH = 1024K
  RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 128K
}
_stack_size = 4K;
INCLUDE sections.ld
