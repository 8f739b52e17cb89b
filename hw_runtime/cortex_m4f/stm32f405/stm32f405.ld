/* Memory map of the STM32F405 (RM0090 section 2.3; QEMU `-M netduinoplus2`): 1 MB of flash at
 * 0x08000000 (aliased at 0x0 when booting from flash, so the core finds the vector table there
 * at reset) and 128 kB of contiguous SRAM (SRAM1 112 kB + SRAM2 16 kB) at 0x20000000. The
 * 64 kB core-coupled memory at 0x10000000 is left out: QEMU 7.2 does not map it on this machine
 * (a stack placed there faulted at the first push), and nothing here needs it. The symbols are
 * the ones startup.c expects. */
MEMORY
{
    FLASH (rx)  : ORIGIN = 0x08000000, LENGTH = 1M
    RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 128K
}

ENTRY(Reset_Handler)

/* The stack grows down from the top of SRAM, towards .bss; __stack_limit bounds it (the fault
 * handlers read a stacked frame only inside it) and the link fails when .data and .bss reach
 * into it. */
__stack_top = ORIGIN(RAM) + LENGTH(RAM);
__stack_size = 16K;
__stack_limit = __stack_top - __stack_size;

SECTIONS
{
    .text :
    {
        /* The 16 core entries (startup.c) and, right after them, the 82 STM32F405 interrupt
         * entries (vectors_stm32f405.c): one table of 98 words at the start of flash. */
        __vectors_start = .;
        KEEP(*(.vectors))
        __vectors_irq_start = .;
        KEEP(*(.vectors_irq))
        __vectors_end = .;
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

/* A missing or extra entry would shift every interrupt handler: the table is 16 core words
 * followed by the 82 interrupt words of RM0090 table 61, at the start of flash. */
ASSERT(__vectors_start == ORIGIN(FLASH), "stm32f405: the vector table is not at the start of flash")
ASSERT(__vectors_irq_start - __vectors_start == 16 * 4, "stm32f405: the core part of the vector table is not 16 words")
ASSERT(__vectors_end - __vectors_start == 98 * 4, "stm32f405: the vector table is not 16 + 82 words")
ASSERT(__bss_end <= __stack_limit, "RAM: .data and .bss overlap the stack")
