/* CAN frames from and to host files over semihosting, for boards run under QEMU (which has no
 * CAN controller model): the mps2-an386 board always, the STM32F405 board when built with
 * -DGS_CAN_SEMIHOST.
 *
 * Files in QEMU's working directory: gs_frames.in (read) and gs_frames.out (written). Each is
 * a sequence of 16-byte little-endian records:
 *   u32 id     arbitration id; bit 31 set: a 29-bit (extended) id
 *   u8  dlc    0..8
 *   u8  flags  bit 0: a frame the firmware sent (tx); 0: a frame it received
 *   u16 tick   low 16 bits of the core's tick (see cs_note_tick)
 *   u8  data[8] (bytes past dlc are 0)
 * gs_frames.out is the bus in order: every received frame echoed (flags 0) as it is consumed,
 * every sent frame (flags 1) as it is queued, so that a bus-log replay checks a run.
 *
 * In gs_frames.in the tick field names the tick a frame belongs to (frames before SYNC k and
 * SYNC k itself: k). A paced reader (timer mode, cs_open(true)) hands out a frame only once
 * the core has reached its tick, so that an emulated timer-mode run sees each tick's frames
 * before that tick, as the bus would deliver them; an unpaced reader (SYNC mode) ignores it.
 *
 * Reads and writes go in chunks (a semihosting call is a trap to the emulator: slow), so
 * cs_flush must run before the run ends (gs_board_exit, gs_board_fault do it). No state but
 * this module's own buffers; not reentrant, but a fault handler calling cs_tx/cs_flush after
 * the main loop was interrupted inside cs_tx loses at most that frame. */
#ifndef GS_CAN_SEMIHOST_H
#define GS_CAN_SEMIHOST_H

#include <stdbool.h>
#include <stdint.h>

#include "gs_frame.h"

#define CS_RECORD_SIZE 16u
#define CS_FLAG_TX 0x01u

#define CS_OK 0          /* no error so far; at the end of the input: ended normally */
#define CS_IO_ERROR 1    /* a file could not be opened, read or written */
#define CS_MALFORMED 2   /* a record of gs_frames.in is not a frame (or the file is cut) */

/* Open gs_frames.in and create gs_frames.out; returns CS_OK or CS_IO_ERROR (then cs_rx
 * reports the end at once and cs_status says why). */
int cs_open(bool paced);

/* 1: *f holds the next frame of gs_frames.in (echoed to gs_frames.out); 0: none now (a paced
 * reader waits for the core's tick); -1: the input ended, or failed (cs_status). */
int cs_rx(gs_frame *f);

/* Append a sent frame to gs_frames.out; false when it cannot be stored (a classic frame over
 * 8 bytes, or the output failed). Never blocks beyond the write of one full chunk. */
bool cs_tx(const gs_frame *f);

/* The core's current tick: stamped into records written from now on, and the pace of a paced
 * reader. Writes out the buffered records when the buffer is half full (between ticks, so the
 * trap's time falls outside the tick). */
void cs_note_tick(uint32_t tick);

/* Write out every buffered record; CS_OK or CS_IO_ERROR. */
int cs_flush(void);

/* CS_OK, CS_IO_ERROR or CS_MALFORMED: the first error seen. */
int cs_status(void);

#endif /* GS_CAN_SEMIHOST_H */
