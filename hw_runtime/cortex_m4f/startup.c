/* Minimal Cortex-M4F startup for QEMU `-M mps2-an386`: the vector table, and a reset handler
 * that enables the FPU, copies .data from flash, zeroes .bss and runs main(). newlib's crt0
 * (rdimon) has no Cortex-M vector table, hence this file. No interrupts are enabled. Shared by
 * the trace runner (main.c) and the firmware (fw_main.c); other boards' linker scripts place
 * this table too and provide the same symbols. */
#include <stdint.h>

#include "semihosting.h"

int main(void);

/* Defined by mps2_an386.ld. */
extern uint32_t __stack_top;
extern uint32_t __data_start, __data_end, __data_load, __bss_start, __bss_end;

#define CPACR (*(volatile uint32_t *)0xE000ED88u)
#define CPACR_CP10_CP11_FULL (0xFu << 20) /* full access to coprocessors 10 and 11: the FPU */

void Reset_Handler(void);
static void Fault_Handler(void);

/* Weak: the trace runner keeps Fault_Handler for every exception; the firmware's fw_fault.c
 * defines the strong handlers (safe frames first, then the report). */
#define WEAK_HANDLER(name) void name(void) __attribute__((weak, alias("Fault_Handler")))
WEAK_HANDLER(NMI_Handler);
WEAK_HANDLER(HardFault_Handler);
WEAK_HANDLER(MemManage_Handler);
WEAK_HANDLER(BusFault_Handler);
WEAK_HANDLER(UsageFault_Handler);
WEAK_HANDLER(SVC_Handler);
WEAK_HANDLER(DebugMon_Handler);
WEAK_HANDLER(PendSV_Handler);
WEAK_HANDLER(SysTick_Handler);

/* The first word is the initial stack pointer, the rest handler addresses: a union keeps both
 * in one table without converting an object pointer to a function pointer. */
typedef union {
    void (*handler)(void);
    uint32_t *stack;
} vector_entry;

__attribute__((section(".vectors"), used)) static const vector_entry vectors[16] = {
    {.stack = &__stack_top},
    {.handler = Reset_Handler},
    {.handler = NMI_Handler},
    {.handler = HardFault_Handler},
    {.handler = MemManage_Handler},
    {.handler = BusFault_Handler},
    {.handler = UsageFault_Handler}, /* (also: a float instruction with the FPU off) */
    {.handler = 0},
    {.handler = 0},
    {.handler = 0},
    {.handler = 0},
    {.handler = SVC_Handler},
    {.handler = DebugMon_Handler},
    {.handler = 0},
    {.handler = PendSV_Handler},
    {.handler = SysTick_Handler}, /* never enabled as an interrupt */
};

/* Any exception means the program is broken: say so and fail the run. */
static void Fault_Handler(void)
{
    sh_write0("gaitspec-m4f: fault\n");
    sh_exit(70);
}

/* Kept out of line so that the compiler cannot schedule a float instruction (or an FPU register
 * save) before the FPU is enabled in Reset_Handler. */
__attribute__((noinline)) static void start_c(void)
{
    const uint32_t *src = &__data_load;
    uint32_t *dst;
    for (dst = &__data_start; dst < &__data_end; dst++) {
        *dst = *src++;
    }
    for (dst = &__bss_start; dst < &__bss_end; dst++) {
        *dst = 0u;
    }
    sh_exit(main());
}

void Reset_Handler(void)
{
    CPACR |= CPACR_CP10_CP11_FULL;
    __asm__ volatile("dsb\n\tisb" ::: "memory"); /* the new access rights apply from here on */
    start_c();
}
