/* Memory map of the Cortex-M7 build: a real part's budget (STM32H7-class:
 * 2 MiB of internal flash, 512 KiB of SRAM for everything writable) laid
 * over QEMU's mps2-an500, whose RAM at 0x0 stands in for the flash and whose
 * RAM at 0x60000000 stands in for a memory-mapped external (QSPI) flash
 * holding the retrieval bank. The linker fails when a region overflows:
 * that is the check that the firmware fits. */
MEMORY
{
  FLASH  (rx)  : ORIGIN = 0x00000000, LENGTH = 2M
  XFLASH (r)   : ORIGIN = 0x60000000, LENGTH = 2M
  SRAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 512K
}

/* The least stack the firmware may be left with. */
__min_stack = 24K;

ENTRY(__reset);
EXTERN(__vectors);

SECTIONS
{
  .vectors ORIGIN(FLASH) : { KEEP(*(.vectors)) } > FLASH
  .text : { *(.text.reset) *(.text .text.*) } > FLASH
  .rodata : ALIGN(4) { *(.rodata .rodata.*) . = ALIGN(4); } > FLASH
  .xflash : ALIGN(4) { KEEP(*(.xflash .xflash.*)) } > XFLASH

  .data : ALIGN(4)
  {
    __sdata = .;
    *(.data .data.*)
    . = ALIGN(4);
    __edata = .;
  } > SRAM AT > FLASH
  __sidata = LOADADDR(.data);

  .bss (NOLOAD) : ALIGN(4)
  {
    __sbss = .;
    *(.bss .bss.*)
    *(COMMON)
    . = ALIGN(4);
    __ebss = .;
  } > SRAM

  /* The stack: the rest of SRAM. */
  .stack (NOLOAD) : ALIGN(8)
  {
    __stack_bottom = .;
    . = ORIGIN(SRAM) + LENGTH(SRAM);
    __stack_top = .;
  } > SRAM

  /DISCARD/ : { *(.ARM.exidx .ARM.exidx.* .ARM.extab.*) }
}

ASSERT(__stack_top - __stack_bottom >= __min_stack, "the firmware leaves less than __min_stack of SRAM for the stack");
