/* The portable runtime core (gs_core.h). */
#include "gs_core.h"

#include <string.h>

void gs_put_u8(uint8_t *p, uint8_t v)
{
    p[0] = v;
}

void gs_put_u32(uint8_t *p, uint32_t v)
{
    p[0] = (uint8_t)v;
    p[1] = (uint8_t)(v >> 8);
    p[2] = (uint8_t)(v >> 16);
    p[3] = (uint8_t)(v >> 24);
}

void gs_put_u64(uint8_t *p, uint64_t v)
{
    gs_put_u32(p, (uint32_t)v);
    gs_put_u32(p + 4, (uint32_t)(v >> 32));
}

void gs_put_f32(uint8_t *p, float v)
{
    uint32_t u;
    memcpy(&u, &v, sizeof u);
    gs_put_u32(p, u);
}

void gs_put_f64(uint8_t *p, double v)
{
    uint64_t u;
    memcpy(&u, &v, sizeof u);
    gs_put_u64(p, u);
}

void gs_core_init(gs_core *c)
{
    memset(c, 0, sizeof *c);
    gs_can_rx_init(&c->rx);
    gs_params_init(&c->params);
    gs_init(&c->state);
}

static void raise_fault(gs_core *c, uint32_t bits)
{
    uint32_t fresh = bits & ~(c->pending | c->latched);
    if (fresh != 0u) {
        c->n.faults++;
    }
    c->pending |= bits;
    c->seen |= bits;
}

void gs_core_fault(gs_core *c, uint32_t bits)
{
    if ((bits & GS_FAULT_OVERRUN) != 0u) {
        c->n.overruns++;
    }
    raise_fault(c, bits);
}

int gs_core_rx(gs_core *c, const gs_frame *f, uint32_t now_us)
{
    gs_can_event ev;
    int kind;
    memset(&ev, 0, sizeof ev);
    kind = gs_can_rx_frame(&c->rx, f, now_us, &ev);
    c->n.frames++;
    switch (kind) {
    case GS_CAN_RX_INPUT:
    case GS_CAN_RX_ENABLE:
        c->n.inputs++;
        break;
    case GS_CAN_RX_SYNC:
        c->n.syncs++;
        break;
    case GS_CAN_RX_PARAM:
        if (c->queued < GS_CORE_PARAM_QUEUE) {
            c->queue[c->queued].index = ev.param_index;
            c->queue[c->queued].value = (gs_param_value)ev.param_value; /* exact when the DBC sends a float32 */
            c->queued++;
        } else {
            c->n.params_refused++; /* more requests in one tick than we keep: not applied */
            c->refused_since_tick = true;
        }
        break;
    case GS_CAN_RX_BAD_LEN:
        c->n.bad_len++;
        raise_fault(c, GS_FAULT_BAD_FRAME);
        break;
    case GS_CAN_RX_OWN:
        c->n.own++;
        break;
    default:
        c->n.unknown++;
        break;
    }
    return kind;
}

static size_t apply_params(gs_core *c, gs_frame *frames, size_t cap)
{
    size_t i;
    size_t n = 0;
    /* torque is enabled when the inputs the last step ran on hold the enable (fresh and true);
     * before the first tick c->in is all zero: disabled */
    bool enabled = gs_spec_enable_held(&c->in);
    for (i = 0; i < c->queued; i++) {
        const gs_param_request *r = &c->queue[i];
        /* only a live parameter changes while enabled: the others re-shape the gait mid-stride */
        int rc = (enabled && gs_spec_param_locked(r->index)) ? GS_ELOCKED : gs_set_param(&c->params, r->index, r->value);
        if (rc == GS_OK) {
            c->n.params_applied++;
        } else {
            c->n.params_refused++;
            c->refused_since_tick = true;
        }
        if (n < cap) {
            /* the ack carries the value in effect afterwards: the old one when refused */
            (void)gs_can_param_ack(r->index, rc, gs_spec_param_value(&c->params, r->index, (double)r->value), &frames[n]);
            n++;
        }
    }
    c->queued = 0;
    return n;
}

size_t gs_core_tick(gs_core *c, uint32_t now_us, gs_frame *frames, size_t cap)
{
    size_t n = apply_params(c, frames, cap);
    uint32_t bits;
    gs_can_inputs(&c->rx, now_us, &c->in);
    gs_step(&c->state, &c->params, &c->in, &c->out);
    gs_spec_clamp_outputs(&c->out);
    /* the status reports what the step decided, also when the supervisor sends safe values */
    gs_can_status_outputs(&c->out, &c->status);
    /* an operator who lets go of the enable re-arms the supervisor (before this tick's faults) */
    if (c->latched != 0u && gs_spec_enable_released(&c->in)) {
        c->latched = 0u;
    }
    c->latched |= c->pending;
    c->pending = 0u;
    /* after any fault, latched or the step's own, torque resumes only once the enable is pressed
     * again: the release that ends the fault must not let a ramp the fault cut off run out as torque */
    if (c->latched != 0u || gs_spec_step_fault(&c->state)) {
        c->rearm = true;
    } else if (gs_spec_enable_held(&c->in)) {
        c->rearm = false;
    }
    if (c->latched != 0u) {
        gs_spec_safe_outputs(&c->out);
        c->n.ticks_safe++;
    } else if (c->rearm && !gs_spec_step_fault(&c->state)) {
        gs_spec_safe_outputs(&c->out);
    }
    bits = c->latched;
    if (gs_spec_step_fault(&c->state)) {
        bits |= GS_FAULT_STEP_FAULT;
    }
    if (c->refused_since_tick) {
        bits |= GS_FAULT_PARAM_REFUSED;
        c->refused_since_tick = false;
    }
    c->status.gait_state = gs_spec_status_state(&c->state);
    c->status.fault_bits = bits;
    c->status.tick = c->tick;
    n += gs_can_tx(&c->out, &c->status, frames + n, cap - n);
    c->tick++;
    return n;
}

size_t gs_core_start(gs_core *c, gs_frame *frames, size_t cap)
{
    (void)c;
    return gs_can_drive_start(frames, cap);
}

size_t gs_core_safe(gs_core *c, gs_frame *frames, size_t cap)
{
    size_t n;
    c->latched |= GS_FAULT_SHUTDOWN;
    c->seen |= GS_FAULT_SHUTDOWN;
    gs_spec_safe_outputs(&c->out);
    c->status.fault_bits = c->latched | (gs_spec_step_fault(&c->state) ? GS_FAULT_STEP_FAULT : 0u);
    c->status.gait_state = gs_spec_status_state(&c->state);
    c->status.tick = c->tick;
    n = gs_can_tx_safe(&c->status, frames, cap);
    n += gs_can_drive_stop(frames + n, cap - n);
    return n;
}

void gs_core_log_record(const gs_core *c, uint64_t time_us, int32_t late_us, uint32_t exec_us,
                        uint32_t latency_us, uint8_t *rec)
{
    gs_put_u32(rec, c->tick - 1u); /* the tick just run */
    gs_put_u64(rec + 4, time_us);
    gs_put_u32(rec + 12, (uint32_t)late_us);
    gs_put_u32(rec + 16, exec_us);
    gs_put_u32(rec + 20, latency_us);
    gs_put_u32(rec + 24, c->status.fault_bits);
    gs_put_u8(rec + 28, c->status.gait_state);
    gs_spec_log_pack(&c->in, &c->state, &c->out, rec + GS_LOG_FIXED_SIZE);
}
