/* fuzz-sources: generated/carry_assist.c generated/carry_assist_can.c generated/carry_assist_dbc.c generated/gs_spec.c runtime/core/gs_core.c */
/* fuzz-coverage: generated/carry_assist.c runtime/core/gs_core.c */
/* fuzz-options: -max_len=4096 */
/* Parameter handling: ParamSet frames through the runtime core (queued, applied between steps,
 * acked) and the generated setters called directly, interleaved with ticks of a walk with the
 * enable held or released. A violation traps.
 *
 * Input: operations, an opcode byte (low 3 bits: what; high 5 bits: a count) then operands:
 *   0  a ParamSet frame: index (1 byte mod 28; 0xFF: 2 raw bytes follow), then a value (below)
 *   1  the double setter and the float setter directly: index byte (mod 28), a value
 *   2  count+1 ticks of a walk with fresh sensors, 1 byte: bit 0 the enable, bits 1-7 EMG
 *   3  count+1 copies of one ParamSet frame in a row (past the queue's bound)
 *   4  an enable frame alone (bit 0 of 1 byte), then a tick
 * A value: 1 byte encoding (mod 6), 0 a raw float32, 1 and 5 a point of the range (1 byte),
 * 2 a small integer (1 byte: enum members), 3 a special value (NaN, +-inf, -0, FLT_MAX, a
 * denormal, just outside the range), 4 a raw double (8 bytes; a frame carries it as float32).
 * Checked:
 *   - setters: OK exactly for a value within the range (an enum: a member index), and then the
 *     value in effect is the value (rounded to float); a refusal changes no byte of the params;
 *     an unknown index is EUNKNOWN; the float setter gives the double setter's result and bytes;
 *   - the core: the queue never holds more than GS_CORE_PARAM_QUEUE; each tick sends one ack
 *     per queued request, in order, with its index and a result OK, -1, -2 or -3 (locked: only
 *     while the enable is held, never for the live K_myo); applying the OK ones to a copy with
 *     the setter gives the core's params byte for byte, so a refused request changed nothing;
 *     each ack's value is the value in effect; the PARAM_REFUSED bit and the counters follow.
 */
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "fuzz_input.h"
#include "carry_assist_dbc.h"
#include "gs_core.h"

#define N_INDEX (CARRY_ASSIST_N_PARAMS + 4u) /* the parameters, 4 unknown indices */

/* The default spec's parameter ranges by index; members > 0: an enum of that many members. */
static const double lo[CARRY_ASSIST_N_PARAMS] = {0, 0, 0.05, 0, 0, 0, 0, 0, 0, 0, 100, 0, 0, 0, 0, 0, 0, 0, 20, 20,
                                                 0, 100, 100, 0};
static const double hi[CARRY_ASSIST_N_PARAMS] = {3, 40, 1, 1, 1, 1, 1000, 1000, 2, 2, 10000, 1000, 1, 1, 500, 200,
                                                 500, 4, 500, 500, 100, 10000, 10000, 10000};
static const uint8_t members[CARRY_ASSIST_N_PARAMS] = {4, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 2, 2, 0, 0, 0, 5, 0, 0,
                                                       0, 0, 0, 0};

static bool valid(uint16_t index, double v)
{
    if (index >= CARRY_ASSIST_N_PARAMS || !(v >= lo[index] && v <= hi[index])) {
        return false;
    }
    return members[index] == 0u || (double)(uint8_t)v == v;
}

static double next_value(reader *r, uint16_t index)
{
    const size_t k = index < CARRY_ASSIST_N_PARAMS ? index : 0u;
    const uint8_t enc = (uint8_t)(next(r) % 6u);
    uint32_t u;
    uint64_t w;
    float f;
    double d;
    switch (enc) {
    case 0:
        u = next32(r);
        memcpy(&f, &u, sizeof f);
        return (double)f;
    case 2:
        return (double)next(r);
    case 3: {
        const uint8_t s = (uint8_t)(next(r) % 8u);
        const uint32_t bits[5] = {0x7fc00000u, 0x7f800000u, 0xff800000u, 0x80000000u, 0x7f7fffffu};
        if (s < 5u) {
            memcpy(&f, &bits[s], sizeof f);
            return (double)f;
        }
        return s == 5u ? 1e-40 : (s == 6u ? hi[k] * (1.0 + 1e-7) + 1e-7 : lo[k] - 1e-7);
    }
    case 4:
        w = (uint64_t)next32(r);
        w |= (uint64_t)next32(r) << 32;
        memcpy(&d, &w, sizeof d);
        return d;
    default:
        return lo[k] + (hi[k] - lo[k]) * (double)next(r) / 255.0;
    }
}

/* Every parameter's value in p (NaN-free: they are always in range), for "nothing else changed". */
static void values(const gs_params *p, double *v)
{
    uint16_t i;
    for (i = 0; i < CARRY_ASSIST_N_PARAMS; i++) {
        v[i] = gs_spec_param_value(p, i, 0.0);
    }
}

/* The setters directly, on a params struct of their own. */
static void direct(gs_params *p, uint16_t index, double v)
{
    gs_params before, viaf_d, viaf_f;
    double was[CARRY_ASSIST_N_PARAMS], now[CARRY_ASSIST_N_PARAMS];
    uint16_t i;
    int rc, rc_d, rc_f;
    const float vf = (float)v;
    memcpy(&before, p, sizeof before);
    values(p, was);
    rc = carry_assist_set_param(p, (carry_assist_param_id)index, v);
    CHECK((rc == CARRY_ASSIST_OK) == valid(index, v));
    CHECK(rc == CARRY_ASSIST_OK || rc == CARRY_ASSIST_ERANGE || rc == CARRY_ASSIST_EUNKNOWN);
    CHECK((rc == CARRY_ASSIST_EUNKNOWN) == (index >= CARRY_ASSIST_N_PARAMS));
    values(p, now);
    if (rc != CARRY_ASSIST_OK) {
        CHECK(memcmp(&before, p, sizeof before) == 0);
    } else {
        CHECK(now[index] == (members[index] ? v : (double)vf)); /* fuzz-reach: direct_applied */
        for (i = 0; i < CARRY_ASSIST_N_PARAMS; i++) {
            CHECK(i == index || now[i] == was[i]);
        }
    }
    /* the float setter: the double setter's result and bytes, for the same float */
    memcpy(&viaf_d, &before, sizeof before);
    memcpy(&viaf_f, &before, sizeof before);
    rc_d = carry_assist_set_param(&viaf_d, (carry_assist_param_id)index, (double)vf);
    rc_f = carry_assist_set_param_f(&viaf_f, (carry_assist_param_id)index, vf);
    CHECK(rc_d == rc_f);
    CHECK(memcmp(&viaf_d, &viaf_f, sizeof viaf_d) == 0);
}

typedef struct {
    gs_core c;
    gs_params direct;
    uint32_t now;
    uint16_t req_index[64];   /* requests sent since the last tick, in order */
    float req_value[64];
    size_t requests;
    size_t overflowed;        /* of those, refused at once: the queue was full */
} harness;

static void param_frame(harness *h, uint16_t index, float value)
{
    gs_frame f;
    uint32_t u;
    int kind;
    const size_t queued = h->c.queued;
    memset(&f, 0, sizeof f);
    f.id = CARRY_ASSIST_DBC_PARAM_SET_FRAME_ID;
    f.len = CARRY_ASSIST_DBC_PARAM_SET_LENGTH;
    memcpy(&u, &value, sizeof u);
    f.data[0] = (uint8_t)index;
    f.data[1] = (uint8_t)(index >> 8);
    f.data[2] = (uint8_t)u;
    f.data[3] = (uint8_t)(u >> 8);
    f.data[4] = (uint8_t)(u >> 16);
    f.data[5] = (uint8_t)(u >> 24);
    kind = gs_core_rx(&h->c, &f, h->now);
    CHECK(kind == GS_CAN_RX_PARAM);
    CHECK(h->c.queued <= GS_CORE_PARAM_QUEUE);
    if (queued == GS_CORE_PARAM_QUEUE) {
        CHECK(h->c.queued == queued); /* fuzz-reach: queue_full */
        h->overflowed++;
    } else {
        CHECK(h->c.queued == queued + 1u);
        if (h->requests < 64u) {
            h->req_index[h->requests] = index;
            h->req_value[h->requests] = value;
            h->requests++;
        }
    }
}

static void sensor_frame(harness *h, uint32_t id, uint8_t len, const uint8_t *data)
{
    gs_frame f;
    memset(&f, 0, sizeof f);
    f.id = id;
    f.len = len;
    memcpy(f.data, data, len);
    (void)gs_core_rx(&h->c, &f, h->now);
}

/* Fresh, valid sensor frames: both insoles loaded (double stance), still hips, EMG, enable. */
static void walk_frames(harness *h, uint8_t b)
{
    static const uint8_t page0[8] = {0, 0x20, 0x03, 0x20, 0x03, 0x20, 0x03, 0x20};
    static const uint8_t page1[8] = {1, 0x20, 0x03, 0x20, 0x03, 0x20, 0x03, 0x20};
    static const uint8_t still[4] = {0, 0, 0, 0};
    const uint16_t emg = (uint16_t)((b >> 1) * 78u); /* up to 0.99 */
    const uint8_t emg_data[2] = {(uint8_t)emg, (uint8_t)(emg >> 8)};
    const uint8_t en = (uint8_t)(b & 1u);
    sensor_frame(h, CARRY_ASSIST_DBC_INSOLE_L_FRAME_ID, 8, page0);
    sensor_frame(h, CARRY_ASSIST_DBC_INSOLE_L_FRAME_ID, 8, page1);
    sensor_frame(h, CARRY_ASSIST_DBC_INSOLE_R_FRAME_ID, 8, page0);
    sensor_frame(h, CARRY_ASSIST_DBC_INSOLE_R_FRAME_ID, 8, page1);
    sensor_frame(h, CARRY_ASSIST_DBC_DRIVE_STATE_L_FRAME_ID, 4, still);
    sensor_frame(h, CARRY_ASSIST_DBC_DRIVE_STATE_R_FRAME_ID, 4, still);
    sensor_frame(h, CARRY_ASSIST_DBC_EMG_FRAME_ID, 2, emg_data);
    sensor_frame(h, CARRY_ASSIST_DBC_ENABLE_FRAME_ID, 1, &en);
}

static void tick(harness *h)
{
    gs_frame out[GS_CORE_MAX_TX];
    gs_params before, shadow;
    double now_v[CARRY_ASSIST_N_PARAMS];
    const gs_core_counters n0 = h->c.n;
    /* enabled: the enable was fresh and held in the inputs the step last ran on */
    const bool enabled = h->c.tick > 0u && h->c.in.enable_age_ms <= 100u && h->c.in.enable;
    size_t n, i, acks = 0u, ok = 0u, refused = 0u;
    memcpy(&before, &h->c.params, sizeof before);
    memcpy(&shadow, &h->c.params, sizeof shadow);
    h->now += GS_PERIOD_US;
    n = gs_core_tick(&h->c, h->now, out, GS_CORE_MAX_TX);
    values(&h->c.params, now_v);
    for (i = 0; i < n && out[i].id == CARRY_ASSIST_DBC_PARAM_ACK_FRAME_ID; i++) {
        const uint16_t index = (uint16_t)frame_bits(out[i].data, 0, 16);
        const int8_t result = (int8_t)(uint8_t)frame_bits(out[i].data, 16, 8);
        const uint32_t vbits = frame_bits(out[i].data, 24, 32);
        float acked;
        size_t later;
        bool last = true;
        memcpy(&acked, &vbits, sizeof acked);
        CHECK(i < h->requests && index == h->req_index[i]);
        CHECK(result == 0 || result == -1 || result == -2 || result == -3);
        if (result == -3) {
            CHECK(enabled && index != CARRY_ASSIST_PARAM_K_MYO); /* fuzz-reach: locked */
        } else {
            const int rc = carry_assist_set_param(&shadow, (carry_assist_param_id)index, (double)h->req_value[i]);
            CHECK(rc == result);
        }
        if (result == 0) {
            CHECK(valid(index, (double)h->req_value[i])); /* fuzz-reach: core_applied */
            ok++;
        } else {
            refused++;
        }
        for (later = i + 1u; later < h->requests; later++) {
            last = last && h->req_index[later] != index;
        }
        if (last && index < CARRY_ASSIST_N_PARAMS) {
            CHECK((double)acked == now_v[index]); /* the value in effect */
        }
        acks++;
    }
    CHECK(acks == h->requests);
    CHECK(memcmp(&shadow, &h->c.params, sizeof shadow) == 0);
    if (ok == 0u) {
        CHECK(memcmp(&before, &h->c.params, sizeof before) == 0);
    }
    CHECK(h->c.n.params_applied == n0.params_applied + ok);
    CHECK(h->c.n.params_refused == n0.params_refused + refused);
    CHECK(((h->c.status.fault_bits & GS_FAULT_PARAM_REFUSED) != 0u) == (refused + h->overflowed > 0u));
    CHECK(h->c.queued == 0u);
    h->requests = 0u;
    h->overflowed = 0u;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static harness h; /* large: kept off the fuzzer's stack */
    reader r = {data, size};
    unsigned ops = 0u;
    memset(&h, 0, sizeof h);
    gs_core_init(&h.c);
    carry_assist_params_init(&h.direct);
    h.now = 1000u;
    while (r.n > 0u && ops < 1024u) {
        const uint8_t op = next(&r);
        const unsigned count = (unsigned)(op >> 3) + 1u;
        unsigned t;
        uint16_t index;
        ops++;
        switch (op & 7u) {
        case 0:
        case 3: {
            const uint8_t b = next(&r);
            float v;
            index = b == 0xFFu ? (uint16_t)(next(&r) | next(&r) << 8) : (uint16_t)(b % N_INDEX);
            v = (float)next_value(&r, index);
            for (t = 0; t < ((op & 7u) == 3u ? count : 1u); t++) {
                param_frame(&h, index, v);
            }
            break;
        }
        case 1:
            index = (uint16_t)(next(&r) % N_INDEX);
            direct(&h.direct, index, next_value(&r, index));
            break;
        case 2: {
            const uint8_t b = next(&r);
            for (t = 0; t < count; t++) {
                walk_frames(&h, b);
                tick(&h);
            }
            break;
        }
        default: {
            const uint8_t en = (uint8_t)(next(&r) & 1u);
            sensor_frame(&h, CARRY_ASSIST_DBC_ENABLE_FRAME_ID, 1, &en);
            tick(&h);
            break;
        }
        }
    }
    tick(&h); /* the requests still queued */
    return 0;
}
