/* The firmware's main loop: the portable core (hw_runtime/core/gs_core.c, unchanged) on a board
 * (gs_board.h). One loop, no interrupts:
 *   SYNC mode (default)  a SYNC frame runs the tick at once; every frame is stamped with the tick
 *                        it arrives before (tick * GS_PERIOD_US), as the Linux port does, so the
 *                        same frames give the same commands; a tick whose work takes longer than
 *                        a period is an overrun (the next SYNC was due before it ended);
 *   timer mode           (-DGS_FW_TIMER) the board's tick grid (gs_board_tick_due); frames are
 *                        stamped with gs_board_time_us; skipped deadlines are an overrun.
 * At boot the drives' start frames go out; each tick's frames go out through gs_board_can_tx
 * right after the step (a refused frame is counted and is a transport fault: never a wait); the
 * watchdog is fed once per completed tick and nowhere else. When the input ends (emulation) the
 * safe frames go out, the summary line is printed and the board ends the run with the input's
 * status:
 *   gs-fw: ticks N step_cycles S tick_cycles T step_max A tick_max B
 *   gs-fw: rx R tx X tx_refused F rx_lost L overruns O can_faults C fault_bits BITS
 * (cycles in gs_board_cycles units: sums over the run and the largest single tick; every
 * gs-fw: line is name-number pairs in decimal, so one reader parses both).
 *
 * The step alone is timed by linking with -Wl,--wrap=<spec>_step: the call from gs_core_tick
 * then lands in the wrapper below, which reads gs_board_cycles around the real step. A link
 * without the option fails on the undefined __real_<spec>_step instead of printing zeros.
 */
#include <stddef.h>

#include "fw_fault.h"
#include "fw_text.h"
#include "gs_board.h"
#include "gs_core.h"

#ifndef GS_FW_PROVOKE_TICK
#define GS_FW_PROVOKE_TICK 5u /* the tick a -DGS_FW_PROVOKE build faults in */
#endif

typedef struct {
    fw_fault_target t; /* core and tick frame buffer: what a fault handler needs */
    uint32_t step_last; /* the last step's cycles (written by the step wrapper) */
    uint64_t step_sum;
    uint64_t tick_sum;
    uint32_t step_max;
    uint32_t tick_max;
    uint64_t tx;
    uint64_t tx_refused;
    uint32_t rx_lost;      /* gs_board_rx_lost at the last look */
    uint32_t missed;       /* gs_board_ticks_missed at the last look */
    uint64_t overruns;
    uint32_t can_faults;   /* times the controller left normal operation */
} fw_run;

/* The step wrapper (see the top). Its run is found from the state pointer, which gs_core_tick
 * passes as &core.state of this firmware's only core: no global is needed. */
#define FW_CAT(a, b) a##b
#define FW_XCAT(a, b) FW_CAT(a, b)
#define FW_REAL_STEP FW_XCAT(__real_, gs_step)
#define FW_WRAP_STEP FW_XCAT(__wrap_, gs_step)

void FW_REAL_STEP(gs_state *s, const gs_params *p, const gs_inputs *in, gs_outputs *out);
void FW_WRAP_STEP(gs_state *s, const gs_params *p, const gs_inputs *in, gs_outputs *out);

void FW_WRAP_STEP(gs_state *s, const gs_params *p, const gs_inputs *in, gs_outputs *out)
{
    fw_run *r = (fw_run *)(void *)((char *)s - offsetof(fw_run, t.core.state));
    uint32_t t0;
#ifdef GS_FW_PROVOKE
    if (r->t.core.tick == GS_FW_PROVOKE_TICK) {
        fw_provoke();
    }
#endif
    t0 = gs_board_cycles();
    FW_REAL_STEP(s, p, in, out);
    r->step_last = gs_board_cycles() - t0;
}

static void send(fw_run *r, size_t n)
{
    size_t i;
    for (i = 0; i < n; i++) {
        if (gs_board_can_tx(&r->t.frames[i])) {
            r->tx++;
        } else {
            /* no mailbox free: the frame is lost, and the drives must not trust this tick */
            r->tx_refused++;
            gs_core_fault(&r->t.core, GS_FAULT_TRANSPORT);
        }
    }
}

/* Frames the board lost on receive, and a controller that went bus-off or error-passive, are
 * transport faults (inputs may be stale or missing, commands may not arrive). */
static void check_lost(fw_run *r)
{
    const uint32_t lost = gs_board_rx_lost();
    if (lost != r->rx_lost) {
        r->rx_lost = lost;
        gs_core_fault(&r->t.core, GS_FAULT_TRANSPORT);
    }
    if (gs_board_can_fault()) {
        r->can_faults++;
        gs_core_fault(&r->t.core, GS_FAULT_TRANSPORT);
    }
}

static void run_tick(fw_run *r, uint32_t now_us, bool sync)
{
    gs_core *c = &r->t.core;
    uint32_t t0;
    uint32_t us0;
    uint32_t dt;
    size_t n;
    gs_board_note_tick(c->tick);
    us0 = gs_board_time_us();
    t0 = gs_board_cycles();
    n = gs_core_tick(c, now_us, r->t.frames, GS_CORE_MAX_TX);
    send(r, n);
    dt = gs_board_cycles() - t0;
    r->tick_sum += dt;
    r->step_sum += r->step_last;
    r->tick_max = dt > r->tick_max ? dt : r->tick_max;
    r->step_max = r->step_last > r->step_max ? r->step_last : r->step_max;
    if (sync && gs_board_time_us() - us0 > (uint32_t)GS_PERIOD_US) {
        r->overruns++;
        gs_core_fault(c, GS_FAULT_OVERRUN);
    }
    gs_board_watchdog_feed(); /* the tick completed: the only place the watchdog is fed */
    gs_board_note_tick(c->tick);
}

#ifndef GS_FW_TIMER
/* Returns the input's status when it ends. */
static int loop_sync(fw_run *r)
{
    gs_frame f;
    for (;;) {
        const int got = gs_board_can_rx(&f);
        check_lost(r);
        if (got < 0) {
            return gs_board_input_status();
        }
        if (got == 0) {
            gs_board_idle();
            continue;
        }
        {
            const uint32_t stamp = r->t.core.tick * (uint32_t)GS_PERIOD_US;
            if (gs_core_rx(&r->t.core, &f, stamp) == GS_CAN_RX_SYNC) {
                run_tick(r, stamp, true);
            }
        }
    }
}

#else
/* Timer mode: the input's end is taken once one more tick has run, so that the frames read
 * last (for that tick) are used, as a SYNC-ticked run uses them. */
static int loop_timer(fw_run *r)
{
    gs_frame f;
    bool ended = false;
    uint32_t end_tick = 0u;
    for (;;) {
        const int got = ended ? -1 : gs_board_can_rx(&f);
        check_lost(r);
        if (got > 0) {
            (void)gs_core_rx(&r->t.core, &f, gs_board_time_us());
        } else if (got < 0 && !ended) {
            ended = true;
            end_tick = r->t.core.tick;
        }
        if (gs_board_tick_due()) {
            const uint32_t missed = gs_board_ticks_missed();
            if (missed != r->missed) {
                r->overruns += missed - r->missed;
                r->missed = missed;
                gs_core_fault(&r->t.core, GS_FAULT_OVERRUN);
            }
            run_tick(r, gs_board_time_us(), false);
        } else if (got == 0) {
            gs_board_idle();
        }
        if (ended && r->t.core.tick > end_tick) {
            return gs_board_input_status();
        }
    }
}
#endif

static void print_summary(const fw_run *r)
{
    char line[200];
    char *at = fw_put_str(line, "gs-fw: ticks ");
    at = fw_put_u64(at, r->t.core.tick);
    at = fw_put_u64(fw_put_str(at, " step_cycles "), r->step_sum);
    at = fw_put_u64(fw_put_str(at, " tick_cycles "), r->tick_sum);
    at = fw_put_u64(fw_put_str(at, " step_max "), r->step_max);
    at = fw_put_u64(fw_put_str(at, " tick_max "), r->tick_max);
    at = fw_put_str(at, "\n");
    *at = '\0';
    gs_board_print(line);
    at = fw_put_u64(fw_put_str(line, "gs-fw: rx "), r->t.core.n.frames);
    at = fw_put_u64(fw_put_str(at, " tx "), r->tx);
    at = fw_put_u64(fw_put_str(at, " tx_refused "), r->tx_refused);
    at = fw_put_u64(fw_put_str(at, " rx_lost "), r->rx_lost);
    at = fw_put_u64(fw_put_str(at, " overruns "), r->overruns);
    at = fw_put_u64(fw_put_str(at, " can_faults "), r->can_faults);
    at = fw_put_u64(fw_put_str(at, " fault_bits "), r->t.core.seen);
    at = fw_put_str(at, "\n");
    *at = '\0';
    gs_board_print(line);
}

int main(void)
{
    /* Static: the frame buffer (GS_CORE_MAX_TX frames of 72 bytes) stays off the stack. */
    static fw_run run;
    int status;
    fw_fault_init();
    gs_board_init();
    gs_core_init(&run.t.core);
    fw_fault_attach(&run.t);
    gs_board_note_tick(0u);
    send(&run, gs_core_start(&run.t.core, run.t.frames, GS_CORE_MAX_TX));
#ifdef GS_FW_TIMER
    status = loop_timer(&run);
#else
    status = loop_sync(&run);
#endif
    send(&run, gs_core_safe(&run.t.core, run.t.frames, GS_CORE_MAX_TX)); /* zero torque first */
    print_summary(&run);
    gs_board_exit(status);
}
