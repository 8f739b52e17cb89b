/* fuzz-sources: generated/carry_assist.c generated/carry_assist_can.c generated/carry_assist_dbc.c generated/gs_spec.c runtime/core/gs_core.c */
/* fuzz-coverage: generated/carry_assist_can.c generated/gs_spec.c runtime/core/gs_core.c */
/* fuzz-options: -max_len=4096 */
/* The runtime core (gs_core) with the generated CAN glue and cantools codecs: arbitrary frames
 * in, ticks between them, the frames each tick sends checked (a violation traps).
 *
 * Input: a list of operations, an opcode byte (low 3 bits: what; high 5 bits: a count) then
 * operands:
 *   0  a frame of a known id (any the binding receives or sends) with its DBC length, raw data
 *   1  an arbitrary frame: 2 bytes id, 1 byte flags (extended, FD), 1 byte length (mod 65), data
 *   2  count+1 ticks, 1 byte: the time between them (0: one period, else n * 250 us)
 *   3  count+1 ticks of a walk: both insoles (2 pages each), both drives, EMG and enable, from
 *      5 bytes (left and right loads as nibbles, EMG, hip velocity, enable bit), a tick each
 *   4  a parameter request: 1 byte index (mod 28), 4 bytes float32 value
 *   5  a fault from the port: 1 byte (OVERRUN, TRANSPORT, BAD_FRAME bits)
 *   6  a SYNC frame, then a tick at the SYNC's time
 *   7  a clock jump: 4 bytes added to the clock (wrap-around included)
 * Checked after every tick:
 *   - at most GS_CORE_MAX_TX frames, every one an id this controller sends, classic, its DBC length;
 *   - one command per drive, its torque finite (it decodes to a number) and within
 *     [0, K_myo in effect], equal to the supervised output to the DBC's resolution;
 *   - zero torque while a supervisor fault is latched and while the step is in its fault state,
 *     and after either until the enable is pressed again;
 *   - the status frame carries the state and fault bits; a bad frame since the last tick sets
 *     BAD_FRAME; one parameter ack per queued request;
 *   - the counters add up: every frame counted once, by kind, as the glue counted it.
 */
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "fuzz_input.h"
#include "carry_assist_dbc.h"
#include "gs_core.h"

/* The ids the binding knows and their DBC lengths (received first, then sent). */
static const struct {
    uint32_t id;
    uint8_t len;
} known[] = {
    {CARRY_ASSIST_DBC_SYNC_FRAME_ID, CARRY_ASSIST_DBC_SYNC_LENGTH},
    {CARRY_ASSIST_DBC_INSOLE_L_FRAME_ID, CARRY_ASSIST_DBC_INSOLE_L_LENGTH},
    {CARRY_ASSIST_DBC_INSOLE_R_FRAME_ID, CARRY_ASSIST_DBC_INSOLE_R_LENGTH},
    {CARRY_ASSIST_DBC_DRIVE_STATE_L_FRAME_ID, CARRY_ASSIST_DBC_DRIVE_STATE_L_LENGTH},
    {CARRY_ASSIST_DBC_DRIVE_STATE_R_FRAME_ID, CARRY_ASSIST_DBC_DRIVE_STATE_R_LENGTH},
    {CARRY_ASSIST_DBC_EMG_FRAME_ID, CARRY_ASSIST_DBC_EMG_LENGTH},
    {CARRY_ASSIST_DBC_ENABLE_FRAME_ID, CARRY_ASSIST_DBC_ENABLE_LENGTH},
    {CARRY_ASSIST_DBC_PARAM_SET_FRAME_ID, CARRY_ASSIST_DBC_PARAM_SET_LENGTH},
    {CARRY_ASSIST_DBC_DRIVE_CMD_L_FRAME_ID, CARRY_ASSIST_DBC_DRIVE_CMD_L_LENGTH},
    {CARRY_ASSIST_DBC_DRIVE_CMD_R_FRAME_ID, CARRY_ASSIST_DBC_DRIVE_CMD_R_LENGTH},
    {CARRY_ASSIST_DBC_STATUS_FRAME_ID, CARRY_ASSIST_DBC_STATUS_LENGTH},
    {CARRY_ASSIST_DBC_PARAM_ACK_FRAME_ID, CARRY_ASSIST_DBC_PARAM_ACK_LENGTH},
    {CARRY_ASSIST_DBC_HEARTBEAT_FRAME_ID, CARRY_ASSIST_DBC_HEARTBEAT_LENGTH},
};
#define N_KNOWN (sizeof known / sizeof known[0])
#define FIRST_SENT 8u

/* Little-endian (Intel) bit field, as the DBC lays out every signal of these frames. */
static void put_bits(uint8_t *d, unsigned start, unsigned len, uint32_t v)
{
    unsigned i;
    for (i = 0; i < len; i++) {
        const unsigned b = start + i;
        if ((v >> i) & 1u) {
            d[b / 8u] = (uint8_t)(d[b / 8u] | (1u << (b % 8u)));
        } else {
            d[b / 8u] = (uint8_t)(d[b / 8u] & ~(1u << (b % 8u)));
        }
    }
}

typedef struct {
    gs_core c;
    uint32_t now;
    uint64_t bad_before;      /* bad_len at the last tick */
    bool after_fault;         /* a supervisor fault latched, the enable not pressed since */
    size_t queued_at_rx;      /* requests queued since the last tick */
} harness;

static void frame(gs_frame *f, uint32_t id, uint8_t len)
{
    memset(f, 0, sizeof *f);
    f->id = id;
    f->len = len;
}

static void rx(harness *h, const gs_frame *f)
{
    const size_t queued = h->c.queued;
    (void)gs_core_rx(&h->c, f, h->now);
    CHECK(h->c.queued <= GS_CORE_PARAM_QUEUE);
    CHECK(h->c.queued == queued || h->c.queued == queued + 1u);
}

static void insole(harness *h, uint32_t id, uint8_t loads)
{
    gs_frame f;
    unsigned page;
    for (page = 0; page < 2u; page++) {
        const uint32_t raw = (uint32_t)((page == 0u ? (loads >> 4) : (loads & 15u)) * 25u * 4u); /* 0.25 N */
        unsigned k;
        frame(&f, id, CARRY_ASSIST_DBC_INSOLE_L_LENGTH);
        put_bits(f.data, 0, 8, page);
        for (k = 0; k < 4u; k++) {
            put_bits(f.data, 8u + 14u * k, 14, raw);
        }
        rx(h, &f);
    }
}

static void walk_frames(harness *h, reader *r)
{
    gs_frame f;
    const uint8_t left = next(r), right = next(r), emg = next(r);
    const int8_t vel = (int8_t)next(r);
    const uint8_t en = next(r);
    insole(h, CARRY_ASSIST_DBC_INSOLE_L_FRAME_ID, left);
    insole(h, CARRY_ASSIST_DBC_INSOLE_R_FRAME_ID, right);
    frame(&f, CARRY_ASSIST_DBC_DRIVE_STATE_L_FRAME_ID, CARRY_ASSIST_DBC_DRIVE_STATE_L_LENGTH);
    put_bits(f.data, 16, 16, (uint32_t)(uint16_t)(int16_t)(vel * 80)); /* 0.1 deg/s */
    rx(h, &f);
    frame(&f, CARRY_ASSIST_DBC_DRIVE_STATE_R_FRAME_ID, CARRY_ASSIST_DBC_DRIVE_STATE_R_LENGTH);
    put_bits(f.data, 16, 16, (uint32_t)(uint16_t)(int16_t)(-vel * 80));
    rx(h, &f);
    frame(&f, CARRY_ASSIST_DBC_EMG_FRAME_ID, CARRY_ASSIST_DBC_EMG_LENGTH);
    put_bits(f.data, 0, 16, (uint32_t)emg * 40u); /* 0.0001: up to 1.02 */
    rx(h, &f);
    frame(&f, CARRY_ASSIST_DBC_ENABLE_FRAME_ID, CARRY_ASSIST_DBC_ENABLE_LENGTH);
    put_bits(f.data, 0, 1, en & 1u);
    rx(h, &f);
}

static float torque_of(const gs_frame *f)
{
    return (float)(int16_t)(uint16_t)frame_bits(f->data, 0, 16) * 0.01f;
}

static void check_tick(harness *h, const gs_frame *out, size_t n, size_t queued, uint32_t latched_before)
{
    const gs_core *c = &h->c;
    const gs_core_counters *k = &c->n;
    size_t i;
    size_t acks = 0u, cmd_l = 0u, cmd_r = 0u, status = 0u;
    const float k_myo = c->params.k_myo;
    CHECK(n <= GS_CORE_MAX_TX);
    CHECK(c->queued == 0u);
    for (i = 0; i < n; i++) {
        const gs_frame *f = &out[i];
        size_t j;
        bool ours = false;
        CHECK(f->flags == 0u);
        for (j = FIRST_SENT; j < N_KNOWN; j++) {
            if (known[j].id == f->id) {
                ours = true;
                CHECK(f->len == known[j].len);
            }
        }
        CHECK(ours);
        if (f->id == CARRY_ASSIST_DBC_DRIVE_CMD_L_FRAME_ID || f->id == CARRY_ASSIST_DBC_DRIVE_CMD_R_FRAME_ID) {
            const bool left = f->id == CARRY_ASSIST_DBC_DRIVE_CMD_L_FRAME_ID;
            const float tau = torque_of(f);
            const float want = left ? c->out.tau_l : c->out.tau_r;
            CHECK(tau >= 0.0f && tau <= k_myo + 0.005f);
            CHECK(tau - want <= 0.0051f && want - tau <= 0.0051f); /* the DBC's 0.01 Nm, rounded */
            CHECK(frame_bits(f->data, 16, 8) == (c->tick - 1u) % 256u);
            if (c->latched != 0u || gs_spec_step_fault(&c->state)) {
                CHECK(tau == 0.0f); /* fuzz-reach: zero_while_faulted */
            }
            cmd_l += left ? 1u : 0u;
            cmd_r += left ? 0u : 1u;
        } else if (f->id == CARRY_ASSIST_DBC_PARAM_ACK_FRAME_ID) {
            const int8_t result = (int8_t)(uint8_t)frame_bits(f->data, 16, 8);
            CHECK(result == 0 || result == -1 || result == -2 || result == -3);
            CHECK(i == acks); /* the acks come first */
            acks++;
        } else if (f->id == CARRY_ASSIST_DBC_STATUS_FRAME_ID) {
            CHECK(frame_bits(f->data, 0, 8) == c->state.gait);
            CHECK(frame_bits(f->data, 8, 8) == (c->status.fault_bits & 0xFFu));
            CHECK(frame_bits(f->data, 32, 32) == GS_SPEC_HASH32);
            status++;
        }
    }
    CHECK(cmd_l == 1u && cmd_r == 1u && status == 1u);
    CHECK(acks == queued);
    /* the supervised outputs: finite and within their spec ranges */
    CHECK(c->out.k_l >= 0.0f && c->out.k_l <= 1.0f && c->out.k_r >= 0.0f && c->out.k_r <= 1.0f);
    CHECK(c->out.tau_l >= 0.0f && c->out.tau_l <= 40.0f && c->out.tau_r >= 0.0f && c->out.tau_r <= 40.0f);
    if (k->bad_len != h->bad_before) {
        CHECK((c->status.fault_bits & GS_FAULT_BAD_FRAME) != 0u); /* fuzz-reach: bad_frame_latched */
    }
    if (latched_before != 0u && c->latched == 0u) {
        CHECK(gs_spec_enable_released(&c->in)); /* fuzz-reach: supervisor_rearmed */
    }
    h->bad_before = k->bad_len;
    {
        /* after any fault, latched or the step's own, torque only once the operator presses the
         * enable again (releasing it ends the fault; a ramp it cut off must not run out as torque) */
        const bool pressed = c->in.enable_age_ms <= 100u && c->in.enable;
        const bool fault = c->latched != 0u || gs_spec_step_fault(&c->state);
        if (h->after_fault && !pressed) {
            CHECK(c->out.tau_l == 0.0f && c->out.tau_r == 0.0f); /* fuzz-reach: rearm_wait */
        }
        if (pressed && !fault) {
            h->after_fault = false;
        }
        if (fault) {
            h->after_fault = true;
        }
    }
    /* every frame counted once, by kind; parameter frames as applied or refused */
    CHECK(k->frames == k->inputs + k->syncs + k->unknown + k->bad_len + k->own + k->params_applied
                           + k->params_refused);
    CHECK(k->unknown == c->rx.n_unknown && k->bad_len == c->rx.n_bad && k->own == c->rx.n_own);
    CHECK(k->ticks_safe <= c->tick);
}

static void tick(harness *h)
{
    gs_frame out[GS_CORE_MAX_TX];
    const size_t queued = h->c.queued;
    const uint32_t latched = h->c.latched;
    uint8_t rec[GS_LOG_RECORD_SIZE];
    size_t n = gs_core_tick(&h->c, h->now, out, GS_CORE_MAX_TX);
    check_tick(h, out, n, queued, latched);
    gs_core_log_record(&h->c, h->now, 0, 0u, 0u, rec);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static harness h; /* large: kept off the fuzzer's stack */
    reader r = {data, size};
    gs_frame f;
    unsigned ops = 0u;
    size_t i, n;
    gs_frame out[GS_CORE_MAX_TX];
    memset(&h, 0, sizeof h);
    gs_core_init(&h.c);
    h.now = 1000u;
    while (r.n > 0u && ops < 1024u) {
        const uint8_t op = next(&r);
        const unsigned count = (unsigned)(op >> 3) + 1u;
        unsigned t;
        ops++;
        switch (op & 7u) {
        case 0: {
            const uint8_t k = (uint8_t)(next(&r) % N_KNOWN);
            frame(&f, known[k].id, known[k].len);
            for (i = 0; i < f.len; i++) {
                f.data[i] = next(&r);
            }
            rx(&h, &f);
            break;
        }
        case 1: {
            const uint32_t id = (uint32_t)next(&r) | (uint32_t)next(&r) << 8;
            const uint8_t flags = (uint8_t)(next(&r) & (GS_FRAME_EXTENDED | GS_FRAME_FD));
            frame(&f, id & ((flags & GS_FRAME_EXTENDED) ? GS_FRAME_EXT_MASK : GS_FRAME_STD_MASK),
                  (uint8_t)(next(&r) % (GS_FRAME_MAX_LEN + 1u)));
            f.flags = flags;
            for (i = 0; i < f.len; i++) {
                f.data[i] = next(&r);
            }
            rx(&h, &f);
            break;
        }
        case 2: {
            const uint8_t b = next(&r);
            for (t = 0; t < count; t++) {
                h.now += b == 0u ? GS_PERIOD_US : (uint32_t)b * 250u;
                tick(&h);
            }
            break;
        }
        case 3: {
            const reader at = r;
            for (t = 0; t < count; t++) {
                r = at; /* the same walk frames each tick */
                walk_frames(&h, &r);
                h.now += GS_PERIOD_US;
                tick(&h);
            }
            break;
        }
        case 4: {
            const uint16_t index = (uint16_t)(next(&r) % (CARRY_ASSIST_N_PARAMS + 4u));
            const uint32_t value = next32(&r);
            frame(&f, CARRY_ASSIST_DBC_PARAM_SET_FRAME_ID, CARRY_ASSIST_DBC_PARAM_SET_LENGTH);
            put_bits(f.data, 0, 16, index);
            put_bits(f.data, 16, 32, value);
            rx(&h, &f);
            break;
        }
        case 5:
            gs_core_fault(&h.c, next(&r) & (GS_FAULT_OVERRUN | GS_FAULT_TRANSPORT | GS_FAULT_BAD_FRAME));
            break;
        case 6:
            frame(&f, GS_SYNC_ID, CARRY_ASSIST_DBC_SYNC_LENGTH);
            rx(&h, &f);
            h.now += GS_PERIOD_US;
            tick(&h);
            break;
        default:
            h.now += next32(&r);
            break;
        }
    }
    /* shutdown: zero torque, the SHUTDOWN bit */
    n = gs_core_safe(&h.c, out, GS_CORE_MAX_TX);
    CHECK(n >= 3u && n <= GS_CORE_MAX_TX);
    for (i = 0; i < n; i++) {
        if (out[i].id == CARRY_ASSIST_DBC_DRIVE_CMD_L_FRAME_ID || out[i].id == CARRY_ASSIST_DBC_DRIVE_CMD_R_FRAME_ID) {
            CHECK(torque_of(&out[i]) == 0.0f);
        }
        if (out[i].id == CARRY_ASSIST_DBC_STATUS_FRAME_ID) {
            CHECK((frame_bits(out[i].data, 8, 8) & GS_FAULT_SHUTDOWN) != 0u);
        }
    }
    return 0;
}
