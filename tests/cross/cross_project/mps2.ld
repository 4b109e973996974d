/* Linker script for the QEMU MPS2 boards (mps2-an385 Cortex-M3, mps2-an386 Cortex-M4F).
 * QEMU reads the initial SP and the reset vector from address 0 and ignores the ELF entry,
 * so the vector table must be the first thing in "flash" (ZBT SSRAM1 at 0, 4 MiB).
 * .data is loaded into flash and copied to RAM by Reset_Handler (startup.cpp). */

MEMORY
{
  FLASH (rx)  : ORIGIN = 0x00000000, LENGTH = 4M
  RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 4M
}

ENTRY(Reset_Handler)

/* Minimum space left for the stack above .bss (and the heap, in the negative control). */
_min_stack_size = 16K;

SECTIONS
{
  .isr_vector ORIGIN(FLASH) :
  {
    KEEP(*(.isr_vector))
  } > FLASH

  .text :
  {
    *(.text .text.* .gnu.linkonce.t.*)
    *(.glue_7) *(.glue_7t)
    KEEP(*(.init))
    KEEP(*(.fini))
    *(.rodata .rodata.* .gnu.linkonce.r.*)
    . = ALIGN(4);
  } > FLASH

  .preinit_array :
  {
    PROVIDE_HIDDEN(__preinit_array_start = .);
    KEEP(*(.preinit_array))
    PROVIDE_HIDDEN(__preinit_array_end = .);
  } > FLASH
  .init_array :
  {
    PROVIDE_HIDDEN(__init_array_start = .);
    KEEP(*(SORT(.init_array.*)))
    KEEP(*(.init_array))
    PROVIDE_HIDDEN(__init_array_end = .);
  } > FLASH
  .fini_array :
  {
    PROVIDE_HIDDEN(__fini_array_start = .);
    KEEP(*(SORT(.fini_array.*)))
    KEEP(*(.fini_array))
    PROVIDE_HIDDEN(__fini_array_end = .);
  } > FLASH

  /* ARM EHABI unwind tables. -fno-exceptions code emits none, but libgcc/newlib objects are
   * built with unwind tables, so entries for their functions may remain (harmless; kept so
   * an unwinder, if ever linked, finds a well-formed index). */
  .ARM.extab : { *(.ARM.extab* .gnu.linkonce.armextab.*) } > FLASH
  .ARM.exidx :
  {
    __exidx_start = .;
    *(.ARM.exidx* .gnu.linkonce.armexidx.*)
    __exidx_end = .;
  } > FLASH

  .data : ALIGN(4)
  {
    _sdata = .;
    *(.data .data.* .gnu.linkonce.d.*)
    . = ALIGN(4);
    _edata = .;
  } > RAM AT > FLASH
  _sidata = LOADADDR(.data);

  .bss (NOLOAD) : ALIGN(4)
  {
    _sbss = .;
    __bss_start__ = .;
    *(.bss .bss.* .gnu.linkonce.b.* COMMON)
    . = ALIGN(4);
    _ebss = .;
    __bss_end__ = .;
  } > RAM

  /* Start of the heap for newlib's _sbrk (only the negative control ever calls it). */
  PROVIDE(end = _ebss);
  PROVIDE(_end = _ebss);
  PROVIDE(__end__ = _ebss);

  _estack = ORIGIN(RAM) + LENGTH(RAM);
  ASSERT(_ebss + _min_stack_size <= _estack, "mps2.ld: no room left for the stack")

  /* Debug sections stay; nothing else may be silently placed at address 0. */
  /DISCARD/ : { *(.note.GNU-stack) *(.gnu_debuglink) }
}
