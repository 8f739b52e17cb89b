/* The board interface: what a Cortex-M board gives the firmware (fw_main.c, fw_fault.c).
 *
 * The firmware drives the portable core (hw_runtime/core/gs_core.c) unchanged; everything that
 * touches a peripheral goes through these functions. A port writes one C file implementing
 * them (board_mps2.c for QEMU's mps2-an386, stm32f405/board_stm32f405.c for the STM32F405)
 * plus a linker script (see README.md).
 *
 * Rules every implementation keeps:
 *  - none of these functions blocks, except gs_board_idle (until an event), gs_board_fault and
 *    gs_board_exit (which do not return);
 *  - no dynamic memory; the board's own peripheral state may live in file-scope statics (the
 *    only firmware globals besides fw_fault.c's pointer to the running core);
 *  - gs_board_can_tx, gs_board_fault and gs_board_exit are also called from the fault handlers,
 *    i.e. in handler mode with the main loop interrupted at any point: they must not depend on
 *    an interrupt running (no waiting on a CAN-transmit interrupt) and must work when the main
 *    loop was inside gs_board_can_tx itself (at worst a frame is lost, never a second fault).
 */
#ifndef GS_BOARD_H
#define GS_BOARD_H

#include <stdbool.h>
#include <stdint.h>

#include "gs_frame.h"

/* Clocks, CAN controller, the tick timer and the cycle counter, then the watchdog: all running
 * when this returns. The watchdog's timeout must exceed one tick period plus the longest tick
 * (a few periods is usual); from here on only gs_board_watchdog_feed restarts it. Called once,
 * first thing in main(); .data and .bss are already initialised and the FPU is on. */
void gs_board_init(void);

/* Take one received frame, oldest first: 1 when *f was written (id without flag bits,
 * GS_FRAME_EXTENDED for a 29-bit id, len 0..8), 0 when none is waiting now, -1 when the input
 * has ended for good (emulation: the frame file is exhausted; hardware never returns -1) or
 * cannot be read (the board then has its status for gs_board_input_status). Never blocks.
 * A frame the controller could not store (receive FIFO overrun) is lost on the bus, as on any
 * node; a board that can tell counts it in gs_board_rx_lost. */
int gs_board_can_rx(gs_frame *f);

/* Queue one frame for transmission: true when it was accepted (a mailbox or the board's queue
 * had room), false when not; the caller counts the refusal and never retries in a loop. The
 * frame goes out in the order given. Must not block and must be callable from a fault handler. */
bool gs_board_can_tx(const gs_frame *f);

/* Monotonic microseconds since gs_board_init, wrapping at 2^32 (ages are unsigned differences,
 * so the wrap is harmless). Frames in timer mode are stamped with it. */
uint32_t gs_board_time_us(void);

/* Timer mode: true once per tick period (GS_PERIOD_US) since the previous true, on a fixed
 * grid of absolute deadlines (no drift from the time the caller took to ask). When the caller
 * was late by more than a period, the missed deadlines are skipped, not returned as a burst,
 * and counted for gs_board_ticks_missed. */
bool gs_board_tick_due(void);

/* Timer mode: deadlines skipped so far (cumulative since gs_board_init). The firmware raises
 * an overrun when it grows. Boards without a tick timer return 0. */
uint32_t gs_board_ticks_missed(void);

/* Restart the watchdog. The firmware calls it exactly once per completed tick (after the
 * tick's frames were handed to gs_board_can_tx) and nowhere else, so a tick that never
 * completes, or a main loop that stops ticking, ends in a watchdog reset. */
void gs_board_watchdog_feed(void);

/* Nothing to do until the next event (a frame, the tick timer): WFI on hardware. May return
 * early; the caller polls again. Emulation boards may simply return. */
void gs_board_idle(void);

/* A free-running up-counter for cost figures (the gs-fw: summary line), in the board's own
 * units (mps2: SysTick counts, 40 instructions each under QEMU -icount shift=0; hardware: the
 * DWT cycle counter or SysTick). Differences of two reads are unsigned and must be right for
 * intervals up to one tick even across a wrap. */
uint32_t gs_board_cycles(void);

/* The core's tick number, as the firmware advances it: called before every tick with the
 * number of the tick about to run and after it with the next one. Boards that log frames
 * (emulation: the tick field of gs_frames.out) use it; others ignore it. */
void gs_board_note_tick(uint32_t tick);

/* One line of text for the operator (the summary at the end of an emulated run, fault
 * reports): semihosting under emulation, a UART or nothing on hardware. Non-blocking or
 * bounded; the string is NUL-terminated and may lack the final newline. */
void gs_board_print(const char *s);

/* A CPU fault (code: 3 HardFault, 4 MemManage, 5 BusFault, 6 UsageFault) after the safe frames
 * were handed to gs_board_can_tx: get those frames onto the bus (emulation: flush the frame
 * file), report, then stop or reset. Emulation ends with exit status 64 + code. Does not
 * return. Runs in handler mode with the faulting context's state unknown: touch only the
 * board's own peripherals. */
void gs_board_fault(uint32_t code) __attribute__((noreturn));

/* End of the run. Emulation: flush the frame output, end with `status` (0: input ended
 * normally, 1: frame-file I/O error, 2: malformed frame file); hardware: reset. Does not
 * return. */
void gs_board_exit(int status) __attribute__((noreturn));

/* Why gs_board_can_rx returned -1: 0 for the normal end of the input, 1 for an I/O error,
 * 2 for malformed input (the exit statuses above). Hardware boards return 0. */
int gs_board_input_status(void);

/* Frames the board knows were lost on receive (FIFO overrun), 0 when it cannot tell. */
uint32_t gs_board_rx_lost(void);

/* True once each time the CAN controller left normal operation (bus-off, error-passive) since
 * the last call; false otherwise and on boards without such states. Polled by the main loop;
 * each true is one transport fault (zero torque until the operator re-enables). */
bool gs_board_can_fault(void);

#endif /* GS_BOARD_H */
