/* Time from a polled SysTick, for boards (board_mps2.c; any board whose SysTick runs at a known
 * clock): the 24-bit down-counter extended to 32-bit counts and microseconds in software, and
 * the timer-mode tick grid. No interrupt: the caller must read at least once per 2^24 counts
 * (0.67 s at 25 MHz, 99.9 ms at 168 MHz), which a main loop that polls does. Header-only so a
 * board needs no extra source file. */
#ifndef GS_FW_CLOCK_H
#define GS_FW_CLOCK_H

#include <stdbool.h>
#include <stdint.h>

#include "systick.h"

typedef struct {
    uint32_t counts_per_us;
    uint32_t last_cvr; /* SysTick at the last read (it counts down) */
    uint32_t counts;   /* counts since fw_clock_start, wrapping at 2^32 */
    uint32_t us;       /* microseconds since fw_clock_start, wrapping at 2^32 */
    uint32_t us_rem;   /* counts not yet a whole microsecond */
    uint32_t period_us;
    uint32_t next_due; /* the next tick's deadline, us */
    uint32_t missed;   /* deadlines skipped so far */
} fw_clock;

/* SysTick started free-running at the processor clock (counts_per_us counts a microsecond). */
static inline void fw_clock_start(fw_clock *c, uint32_t counts_per_us, uint32_t period_us)
{
    systick_start();
    c->counts_per_us = counts_per_us;
    c->last_cvr = SYST_CVR;
    c->counts = 0u;
    c->us = 0u;
    c->us_rem = 0u;
    c->period_us = period_us;
    c->next_due = period_us;
    c->missed = 0u;
}

/* Fold the counts since the last read into the counters. */
static inline void fw_clock_update(fw_clock *c)
{
    const uint32_t cvr = SYST_CVR;
    const uint32_t delta = (c->last_cvr - cvr) & SYST_MAX;
    c->last_cvr = cvr;
    c->counts += delta;
    c->us_rem += delta;
    c->us += c->us_rem / c->counts_per_us;
    c->us_rem %= c->counts_per_us;
}

/* gs_board_tick_due: true once per period on the grid of absolute deadlines; when later than
 * a whole period, the missed deadlines are skipped (counted in c->missed), never a burst. */
static inline bool fw_clock_tick_due(fw_clock *c)
{
    uint32_t late;
    fw_clock_update(c);
    late = c->us - c->next_due;
    if (late >= 0x80000000u) {
        return false; /* the deadline is still ahead (unsigned difference: wrap-safe) */
    }
    c->next_due += c->period_us;
    if (late >= c->period_us) {
        const uint32_t skipped = late / c->period_us;
        c->missed += skipped;
        c->next_due += skipped * c->period_us;
    }
    return true;
}

#endif /* GS_FW_CLOCK_H */
