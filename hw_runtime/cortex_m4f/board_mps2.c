/* The emulation board: QEMU `-M mps2-an386` (Cortex-M4F, 25 MHz), gs_board.h implemented with
 *   CAN       can_semihost.c: gs_frames.in / gs_frames.out on the host (QEMU has no CAN model);
 *   time      SysTick at the 25 MHz processor clock, polled and extended to 32 bits in software
 *             (no interrupt: one read per 2^24 counts, 0.67 s, is enough, and the main loop reads
 *             it every tick); under -icount shift=0 one count is 40 instructions;
 *   watchdog  the CMSDK APB watchdog QEMU models at 0x40008000 (WDOGCLK 25 MHz): its first
 *             expiry raises NMI (fw_fault.c: safe frames, exit 64 + 2), a second one, should the
 *             NMI handler itself hang, resets the machine (QEMU -no-reboot then stops);
 *   exit      SYS_EXIT_EXTENDED with the status.
 * Semihosting traps with bkpt: without a debugger (or QEMU) that is a fault, so this board is for
 * emulation only. */
#include "gs_board.h"

#include "can_semihost.h"
#include "fw_clock.h"
#include "gs_spec.h"
#include "semihosting.h"

#define COUNTS_PER_US 25u /* SysTick runs at the 25 MHz processor clock */

/* Watchdog timeout in ticks of the spec. Generous: without -icount the emulated clock follows
 * the host's, and a semihosting call on a loaded host can take milliseconds. */
#ifndef GS_FW_WDOG_TICKS
#define GS_FW_WDOG_TICKS 20u
#endif

#define WDOG_BASE 0x40008000u
#define WDOG_LOAD (*(volatile uint32_t *)(WDOG_BASE + 0x000u))
#define WDOG_CONTROL (*(volatile uint32_t *)(WDOG_BASE + 0x008u))
#define WDOG_INTCLR (*(volatile uint32_t *)(WDOG_BASE + 0x00Cu))
#define WDOG_LOCK (*(volatile uint32_t *)(WDOG_BASE + 0xC00u))
#define WDOG_UNLOCK_KEY 0x1ACCE551u
#define WDOG_CONTROL_INTEN 0x1u /* expiry: interrupt (wired to NMI on this board) */
#define WDOG_CONTROL_RESEN 0x2u /* second expiry with the interrupt still pending: reset */

/* The board's peripheral state: the SysTick clock. */
static fw_clock g_clock;

void gs_board_init(void)
{
    const uint32_t timeout = GS_FW_WDOG_TICKS * (uint32_t)GS_PERIOD_US * COUNTS_PER_US;
#ifdef GS_FW_TIMER
    const bool paced = true; /* timer mode: each tick sees its frames only */
#else
    const bool paced = false;
#endif
    (void)cs_open(paced); /* a failure shows as the input's end with status 1 */
    /* the tick grid starts once the host files are open: opening them is not the first tick's */
    fw_clock_start(&g_clock, COUNTS_PER_US, (uint32_t)GS_PERIOD_US);
    WDOG_LOCK = WDOG_UNLOCK_KEY;
    WDOG_LOAD = timeout;
    WDOG_CONTROL = WDOG_CONTROL_INTEN | WDOG_CONTROL_RESEN;
    WDOG_LOCK = 0u; /* locked again: a stray write cannot stop it */
}

int gs_board_can_rx(gs_frame *f)
{
    return cs_rx(f);
}

/* Test builds: -DGS_MPS2_TX_FULL_TICK=k refuses every frame of tick k, as a controller with
 * no free mailbox would, so that the firmware's reaction (count, transport fault) is seen. */
#ifdef GS_MPS2_TX_FULL_TICK
static uint32_t g_tick;
#endif

bool gs_board_can_tx(const gs_frame *f)
{
#ifdef GS_MPS2_TX_FULL_TICK
    if (g_tick == (uint32_t)(GS_MPS2_TX_FULL_TICK)) {
        return false;
    }
#endif
    return cs_tx(f);
}

uint32_t gs_board_time_us(void)
{
    fw_clock_update(&g_clock);
    return g_clock.us;
}

bool gs_board_tick_due(void)
{
    return fw_clock_tick_due(&g_clock);
}

uint32_t gs_board_ticks_missed(void)
{
    return g_clock.missed;
}

void gs_board_watchdog_feed(void)
{
    WDOG_LOCK = WDOG_UNLOCK_KEY;
    WDOG_INTCLR = 1u; /* clears the interrupt and reloads the counter */
    WDOG_LOCK = 0u;
}

void gs_board_idle(void)
{
    /* Nothing: no interrupt is enabled to end a WFI, and the frame file is always ready. */
}

uint32_t gs_board_cycles(void)
{
    fw_clock_update(&g_clock);
    return g_clock.counts;
}

void gs_board_note_tick(uint32_t tick)
{
#ifdef GS_MPS2_TX_FULL_TICK
    g_tick = tick;
#endif
    cs_note_tick(tick);
}

void gs_board_print(const char *s)
{
    sh_write0(s);
}

int gs_board_input_status(void)
{
    return cs_status();
}

uint32_t gs_board_rx_lost(void)
{
    return 0u; /* a file loses nothing */
}

bool gs_board_can_fault(void)
{
    return false; /* a file has no bus to go off */
}

void gs_board_fault(uint32_t code)
{
    (void)cs_flush(); /* the safe frames reach the host before the run ends */
    sh_exit(64 + (int)code);
}

void gs_board_exit(int status)
{
    if (cs_flush() != CS_OK && status == 0) {
        status = CS_IO_ERROR;
    }
    sh_exit(status);
}
