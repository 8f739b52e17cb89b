/* CPU fault handlers: the drives get the safe state (zero torque) before anything else.
 *
 * HardFault, MemManage, BusFault, UsageFault and NMI (on mps2-an386 the watchdog's first
 * expiry) all take the same path: take the running core from the one static pointer, write
 * gs_core_safe's frames through gs_board_can_tx, report the fault registers and the faulting
 * PC, then gs_board_fault(code) (emulation: exit status 64 + code). The pointer is cleared
 * before it is used, so a fault inside this path (a corrupted core) goes straight to the
 * report instead of looping.
 *
 * The frames are written into the run's own frame buffer (the tick that faulted is abandoned),
 * so the handler needs no large stack: a fault caused by a stack overflow still has room. */
#include "fw_fault.h"

#include "fw_text.h"
#include "gs_board.h"

#define SCB_SHCSR (*(volatile uint32_t *)0xE000ED24u)
#define SCB_CFSR (*(volatile uint32_t *)0xE000ED28u)
#define SCB_HFSR (*(volatile uint32_t *)0xE000ED2Cu)
#define SCB_MMFAR (*(volatile uint32_t *)0xE000ED34u)
#define SCB_BFAR (*(volatile uint32_t *)0xE000ED38u)
#define SCB_CCR (*(volatile uint32_t *)0xE000ED14u)
#define SHCSR_MEMFAULTENA (1u << 16)
#define SHCSR_BUSFAULTENA (1u << 17)
#define SHCSR_USGFAULTENA (1u << 18)
#define CCR_DIV_0_TRP (1u << 4)

/* Bounds of the main stack, from the linker script: a stacked frame is read only inside. */
extern uint32_t __stack_top, __stack_limit;

/* The one firmware global besides the board's peripheral state. */
static fw_fault_target *volatile g_target;

void fw_fault_init(void)
{
    /* Without these enables every fault escalates to HardFault and the report loses which one
     * it was. An integer division by zero traps instead of giving 0 silently. */
    SCB_SHCSR |= SHCSR_MEMFAULTENA | SHCSR_BUSFAULTENA | SHCSR_USGFAULTENA;
    SCB_CCR |= CCR_DIV_0_TRP;
    __asm__ volatile("dsb\n\tisb" ::: "memory");
}

void fw_fault_attach(fw_fault_target *t)
{
    g_target = t;
}

/* Called by the handlers below with the stacked exception frame (r0-r3, r12, lr, pc, xpsr) of
 * the interrupted code and the exception number. External so the naked handlers can branch to
 * it; not part of the interface. */
void fw_fault_enter(const uint32_t *frame, uint32_t code) __attribute__((noreturn, used));

void fw_fault_enter(const uint32_t *frame, uint32_t code)
{
    static const char *const names[] = {"", "", "NMI", "HardFault", "MemManage", "BusFault", "UsageFault"};
    fw_fault_target *t = g_target;
    char line[120];
    char *at;
    uint32_t pc = 0u;
    g_target = 0;
#if defined(GS_FW_PROVOKE) && GS_FW_PROVOKE == 7
    while (code == 2u) {
        /* test build: the watchdog's handler hangs too; its second expiry must reset */
    }
#endif
    if (t != 0) {
        size_t n = gs_core_safe(&t->core, t->frames, GS_CORE_MAX_TX);
        size_t i;
        for (i = 0; i < n; i++) {
            (void)gs_board_can_tx(&t->frames[i]); /* a full mailbox: nothing better to do now */
        }
    }
    if ((const uint32_t *)&__stack_limit <= frame && frame + 8 <= (const uint32_t *)&__stack_top) {
        pc = frame[6];
    }
    /* not a "gs-fw: " line (those are the summary's name-number pairs) */
    at = fw_put_str(line, "gs-fw-fault: ");
    at = fw_put_str(at, code < sizeof names / sizeof names[0] ? names[code] : "exception");
    at = fw_put_u64(fw_put_str(at, " "), code);
    at = fw_put_hex(fw_put_str(at, " cfsr "), SCB_CFSR, 8u);
    at = fw_put_hex(fw_put_str(at, " hfsr "), SCB_HFSR, 8u);
    at = fw_put_hex(fw_put_str(at, " mmfar "), SCB_MMFAR, 8u);
    at = fw_put_hex(fw_put_str(at, " bfar "), SCB_BFAR, 8u);
    at = fw_put_hex(fw_put_str(at, " pc "), pc, 8u);
    at = fw_put_str(at, "\n");
    *at = '\0';
    gs_board_print(line);
    gs_board_fault(code);
}

/* Each handler finds the stacked frame (MSP or PSP, from EXC_RETURN bit 2) and the exception
 * number, and branches: naked, so no prologue touches a stack that may be the broken part. */
#define FAULT_HANDLER(name, code)                                                                 \
    __attribute__((naked)) void name(void)                                                       \
    {                                                                                            \
        __asm__ volatile("tst lr, #4\n\t"                                                        \
                         "ite eq\n\t"                                                            \
                         "mrseq r0, msp\n\t"                                                     \
                         "mrsne r0, psp\n\t"                                                     \
                         "movs r1, #" #code "\n\t"                                               \
                         "b fw_fault_enter");                                                    \
    }

void NMI_Handler(void);
void HardFault_Handler(void);
void MemManage_Handler(void);
void BusFault_Handler(void);
void UsageFault_Handler(void);
FAULT_HANDLER(NMI_Handler, 2)
FAULT_HANDLER(HardFault_Handler, 3)
FAULT_HANDLER(MemManage_Handler, 4)
FAULT_HANDLER(BusFault_Handler, 5)
FAULT_HANDLER(UsageFault_Handler, 6)

#ifdef GS_FW_PROVOKE
#ifndef GS_FW_UNMAPPED
#define GS_FW_UNMAPPED 0x60000000u /* mps2-an386: no device or memory there */
#endif
/* Test builds only: make the CPU fault the way a broken step would. */
void fw_provoke(void)
{
#if GS_FW_PROVOKE == 2 || GS_FW_PROVOKE == 7
    for (;;) {
        /* a tick that never completes: only the watchdog ends this */
    }
#elif GS_FW_PROVOKE == 3
    /* A configurable fault while PRIMASK masks its priority escalates to HardFault. */
    __asm__ volatile("cpsid i\n\tudf #0" ::: "memory");
#elif GS_FW_PROVOKE == 4
    /* Executing from the System region (0xE0000000 up) is never allowed: MemManage. */
    __asm__ volatile("ldr r0, =0xE0100001\n\t" /* odd: a Thumb address, the fault is the region's */
                     "blx r0" ::: "r0", "lr", "memory");
#elif GS_FW_PROVOKE == 5
    /* A read where nothing is mapped: a precise BusFault. */
    (void)*(volatile const uint32_t *)GS_FW_UNMAPPED;
#elif GS_FW_PROVOKE == 6
    __asm__ volatile("udf #0" ::: "memory");
#else
#error "GS_FW_PROVOKE: 2 (hang), 3 HardFault, 4 MemManage, 5 BusFault, 6 UsageFault, 7 (hang, NMI too)"
#endif
}
#endif
