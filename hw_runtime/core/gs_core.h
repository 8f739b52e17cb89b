/* The portable runtime core: frames in, one tick, frames out, with the supervisor.
 *
 * Plain C99 with no POSIX and no libc beyond <stdint.h>, <stddef.h>, <stdbool.h> and
 * <string.h>: the Linux port and the Cortex-M4F firmware use it unchanged. It is generic over
 * the spec: "gs_spec.h", written by `gaitspec build` for one spec and CAN binding, maps the
 * gs_* names used here to the generated step (<name>.h) and glue (<name>_can.h) and declares
 * the few per-spec helpers the supervisor needs (gs_spec.c).
 *
 * Timing: the caller stamps every frame with its arrival time (uint32 us on its own monotonic
 * clock; wrap-around is harmless, ages are unsigned differences) and calls gs_core_tick once a
 * tick with that clock's time. In SYNC mode the caller's clock is the tick clock: frames
 * received after SYNC k-1 and before SYNC k are stamped k * GS_PERIOD_US and tick k runs at
 * k * GS_PERIOD_US, so the same frames give the same commands.
 *
 * The supervisor, outside the generated step (a second line, not a replacement for the step's
 * own fault state):
 *  - every output is saturated to its spec range (NaN -> its safe value) before the glue
 *    saturates it again to its DBC signal and encodes it;
 *  - a malformed frame (wrong DLC), an overrun or a lost transport latches a fault bit: the
 *    outputs are the spec's safe values (zero torque) and the status carries the bit;
 *  - a latched fault clears only when the operator's enable input is seen released (valid and
 *    false): torque resumes after an explicit re-enable, as the step's own fault state needs;
 *  - parameters are applied only between steps through the generated setter, each acked with
 *    the setter's result code; a refused value is never applied. While torque is enabled (the
 *    enable input fresh and true in the inputs the last step ran on) a parameter the spec does
 *    not mark `live` is refused with GS_ELOCKED without calling the setter;
 *  - the heartbeat and status go out every tick; on shutdown gs_core_safe gives the zero-torque
 *    commands, a status with the SHUTDOWN bit and the drives' stop frames. The outputs the
 *    status reports (the binding's `status.outputs`) are the step's, saturated to their spec
 *    ranges, taken before the supervisor replaces them by the safe values.
 *
 * No allocation, no globals: everything lives in the gs_core the caller owns. Not reentrant
 * for one gs_core; gs_core_rx and gs_core_tick must not run concurrently on it.
 */
#ifndef GS_CORE_H
#define GS_CORE_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "gs_frame.h"
#include "gs_spec.h"

#define GS_CORE_PARAM_QUEUE 16u /* parameter requests kept between two ticks */
#define GS_CORE_MAX_TX 32u      /* frames one tick may send (commands, status, heartbeat, acks) */

/* Fixed part of a log record (the spec part, gs_spec_log_*, follows it). */
#define GS_LOG_FIXED_COLUMNS "tick:u4 time_us:u8 late_us:i4 exec_us:u4 latency_us:u4 fault_bits:u4 status_state:u1"
#define GS_LOG_FIXED_SIZE 29u
#define GS_LOG_RECORD_SIZE (GS_LOG_FIXED_SIZE + GS_SPEC_LOG_SIZE)

typedef struct {
    uint64_t frames;         /* frames given to gs_core_rx */
    uint64_t inputs;         /* sensor / enable frames stored */
    uint64_t syncs;
    uint64_t unknown;        /* ids not in the binding: ignored */
    uint64_t bad_len;        /* wrong DLC for a known id: dropped, a BAD_FRAME fault */
    uint64_t own;            /* frames this controller sends (echoes): ignored */
    uint64_t params_applied;
    uint64_t params_refused; /* the setter said no (range, unknown index), locked, or the queue was full */
    uint64_t faults;         /* supervisor fault bits raised (each raise counted once) */
    uint64_t overruns;
    uint64_t ticks_safe;     /* ticks whose outputs were forced to the safe values */
} gs_core_counters;

typedef struct {
    uint16_t index;
    gs_param_value value; /* float with GS_PARAM_FLOAT32, else double (gs_spec.h) */
} gs_param_request;

typedef struct {
    gs_can_rx rx;
    gs_params params;
    gs_state state;
    gs_inputs in;
    gs_outputs out;
    gs_can_status status;      /* what the last tick sent */
    uint32_t tick;             /* ticks stepped so far (the next tick's number) */
    uint32_t latched;          /* supervisor fault bits, held until the enable is released */
    uint32_t pending;          /* faults raised since the last tick */
    uint32_t seen;             /* every supervisor fault bit raised since start */
    bool refused_since_tick;   /* a parameter was refused since the last tick */
    bool rearm;                /* a fault ended, the enable not pressed since: outputs safe */
    gs_param_request queue[GS_CORE_PARAM_QUEUE];
    size_t queued;
    gs_core_counters n;
} gs_core;

/* Defaults, initial states, nothing received. */
void gs_core_init(gs_core *c);

/* One received frame at now_us. Returns the glue's event (GS_CAN_RX_*); GS_CAN_RX_SYNC tells
 * a SYNC-ticked caller to run a tick now. A parameter request is queued for the next tick. */
int gs_core_rx(gs_core *c, const gs_frame *f, uint32_t now_us);

/* A fault the port detected (GS_FAULT_OVERRUN, GS_FAULT_TRANSPORT, GS_FAULT_BAD_FRAME). */
void gs_core_fault(gs_core *c, uint32_t bits);

/* One tick at now_us: queued parameters applied and acked, inputs with their ages, the step,
 * the supervisor; writes the tick's frames (at most cap; GS_CORE_MAX_TX is always enough)
 * and returns their count. */
size_t gs_core_tick(gs_core *c, uint32_t now_us, gs_frame *frames, size_t cap);

/* Frames for the drives at start (AK enter-motor-mode; none for the own protocol). */
size_t gs_core_start(gs_core *c, gs_frame *frames, size_t cap);

/* The safe state on shutdown: zero-torque commands, status with GS_FAULT_SHUTDOWN, then the
 * drives' exit frames. */
size_t gs_core_safe(gs_core *c, gs_frame *frames, size_t cap);

/* The last tick's log record (GS_LOG_RECORD_SIZE bytes, little-endian, packed; columns
 * GS_LOG_FIXED_COLUMNS then GS_SPEC_LOG_COLUMNS). The port adds its timing. */
void gs_core_log_record(const gs_core *c, uint64_t time_us, int32_t late_us, uint32_t exec_us,
                        uint32_t latency_us, uint8_t *rec);

/* Little-endian packing for log records (the spec part uses them too). */
void gs_put_u8(uint8_t *p, uint8_t v);
void gs_put_u32(uint8_t *p, uint32_t v);
void gs_put_u64(uint8_t *p, uint64_t v);
void gs_put_f32(uint8_t *p, float v);
void gs_put_f64(uint8_t *p, double v);

#endif /* GS_CORE_H */
