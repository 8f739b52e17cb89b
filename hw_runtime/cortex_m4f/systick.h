/* SysTick as a free-running counter of processor clocks, for cost measurements under QEMU.
 *
 * With `-icount shift=0` QEMU advances its virtual clock by 1 ns per executed instruction, and
 * the mps2-an386 processor clock is 25 MHz, so one count is 40 instructions. Without -icount the
 * counter follows host time and means nothing. The 24-bit counter wraps after 2^24 counts;
 * systick_elapsed() reports a wrap as UINT32_MAX rather than a wrong number. */
#ifndef GS_SYSTICK_H
#define GS_SYSTICK_H

#include <stdint.h>

#define SYST_CSR (*(volatile uint32_t *)0xE000E010u)
#define SYST_RVR (*(volatile uint32_t *)0xE000E014u)
#define SYST_CVR (*(volatile uint32_t *)0xE000E018u)
#define SYST_CSR_ENABLE 0x1u
#define SYST_CSR_CLKSOURCE_CPU 0x4u
#define SYST_CSR_COUNTFLAG 0x10000u
#define SYST_MAX 0xFFFFFFu

static inline void systick_start(void)
{
    SYST_CSR = 0u;
    SYST_RVR = SYST_MAX;
    SYST_CVR = 0u; /* any write clears the counter and COUNTFLAG */
    SYST_CSR = SYST_CSR_ENABLE | SYST_CSR_CLKSOURCE_CPU;
    /* The counter starts at 0 and reloads on its first count, which may set COUNTFLAG: start
     * from the reload, with the flag cleared (reading CSR clears it). */
    while (SYST_CVR == 0u) {
    }
    (void)SYST_CSR;
}

/* Counts since systick_start(), or UINT32_MAX if the counter wrapped. */
static inline uint32_t systick_elapsed(void)
{
    const uint32_t now = SYST_CVR;
    if ((SYST_CSR & SYST_CSR_COUNTFLAG) != 0u) {
        return UINT32_MAX;
    }
    return SYST_MAX - now;
}

#endif /* GS_SYSTICK_H */
