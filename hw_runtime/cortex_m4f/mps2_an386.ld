/* Memory map of QEMU's `-M mps2-an386` (Cortex-M4F): 4 MB of SSRAM at 0x0 that the board boots
 * from (our "flash": code, const data, the initial values of .data) and 4 MB at 0x20000000. */
MEMORY
{
    FLASH (rx)  : ORIGIN = 0x00000000, LENGTH = 4M
    RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 4M
}

ENTRY(Reset_Handler)

/* The stack grows down from the top of RAM; the vector table's first word points here.
 * __stack_limit bounds it (the fault handlers read a stacked frame only inside the stack); the
 * link fails when .data and .bss reach into it. */
__stack_top = ORIGIN(RAM) + LENGTH(RAM);
__stack_size = 16K;
__stack_limit = __stack_top - __stack_size;

SECTIONS
{
    .text :
    {
        KEEP(*(.vectors))    /* must be at 0x0: the core reads SP and PC from it at reset */
        *(.text*)
        *(.rodata*)
        . = ALIGN(4);
    } > FLASH

    /* libgcc's unwinding tables, in case a library routine carries them. */
    .ARM.exidx : { *(.ARM.exidx*) } > FLASH

    .data :
    {
        . = ALIGN(4);
        __data_start = .;
        *(.data*)
        . = ALIGN(4);
        __data_end = .;
    } > RAM AT > FLASH
    __data_load = LOADADDR(.data);

    .bss (NOLOAD) :
    {
        . = ALIGN(4);
        __bss_start = .;
        *(.bss*)
        *(COMMON)
        . = ALIGN(4);
        __bss_end = .;
    } > RAM
}

ASSERT(__bss_end <= __stack_limit, "RAM: .data and .bss overlap the stack")
