/* QEMU's MPS2 boards: mps2-an385 (Cortex-M3) and mps2-an386 (Cortex-M4F). QEMU reads the
 * initial SP and the reset vector from address 0 and ignores the ELF entry, so the vector
 * table is the first thing in "flash" (ZBT SSRAM1 at 0, 4 MiB); RAM is at 0x20000000 (4 MiB).
 * The 8 KiB stack is far more than the firmware needs (the report measures the high-water
 * mark); the LENGTHs below are the board's, not a budget. */
MEMORY
{
  FLASH (rx)  : ORIGIN = 0x00000000, LENGTH = 4M
  RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 4M
}
_stack_size = 8K;
INCLUDE sections.ld
