/* Memory map of Arm's MPS2 board with the AN386 image (Cortex-M4F), as QEMU's mps2-an386
 * models it: 4 MiB of SSRAM1 at 0 for code and constants, 4 MiB of SSRAM2/3 at 0x20000000 for
 * data.  A real part (e.g. an STM32F4: 1 MiB flash at 0x08000000, 128 KiB SRAM at 0x20000000)
 * changes only the MEMORY lines. */
MEMORY
{
    CODE (rx)  : ORIGIN = 0x00000000, LENGTH = 4M
    DATA (rwx) : ORIGIN = 0x20000000, LENGTH = 4M
}

/* Stack size; its bottom is painted at reset so the high-water mark can be read. */
STACK_SIZE = 0x4000;

ENTRY(eha_reset_handler)

SECTIONS
{
    .text :
    {
        KEEP(*(.vectors))
        *(.text .text.*)
        *(.rodata .rodata.*)
        . = ALIGN(4);
    } > CODE

    .ARM.exidx : { *(.ARM.exidx* .gnu.linkonce.armexidx.*) } > CODE

    __data_load = LOADADDR(.data);
    .data : ALIGN(8)
    {
        __data_start = .;
        *(.data .data.*)
        . = ALIGN(8);
        __data_end = .;
    } > DATA AT > CODE

    .bss (NOLOAD) : ALIGN(8)
    {
        __bss_start = .;
        *(.bss .bss.* COMMON)
        . = ALIGN(8);
        __bss_end = .;
    } > DATA

    /* newlib's sbrk grows from `end`; the programs here allocate nothing, but newlib's
     * formatted output links a reference to it. */
    .heap (NOLOAD) : ALIGN(8)
    {
        PROVIDE(end = .);
        . = . + 0x1000;
    } > DATA

    .stack (NOLOAD) : ALIGN(8)
    {
        __stack_bottom = .;
        . = . + STACK_SIZE;
        __stack_top = .;
    } > DATA
}
