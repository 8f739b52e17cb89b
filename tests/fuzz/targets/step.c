/* fuzz-sources: generated/carry_assist.c */
/* fuzz-options: -max_len=2048 */
/* The generated step under parameters and inputs from the fuzzer, its safety invariants checked
 * after every tick (a violation traps: __builtin_trap, a finding).
 *
 * Input: a list of operations, each an opcode byte then its operands; the low 3 bits of the
 * opcode say what changes, the high 5 bits how many ticks run after it (1..32), so a few bytes
 * hold a walk of hundreds of ticks. The inputs keep their values between operations, as the
 * runtime's latest-frame store does. Operations:
 *   0  left insole:  1 byte, heel load (high nibble) and forefoot load (low nibble), 25 N steps
 *   1  right insole: the same
 *   2  hip velocities: 2 signed bytes, 8 deg/s steps
 *   3  EMG: 1 byte, 0..1.275 (above 1 is out of range)
 *   4  enable: 1 byte, bit 0 the value; bit 1 makes the enable frame stale, bit 2 fresh again
 *   5  an age: 1 byte input (mod 8), 1 byte age in ms (255: never received); inputs 6 and 7
 *      instead overwrite a leg's or the gait machine's state byte with the second byte (a
 *      corrupted state: the step's defensive default must take it to a state of the machine)
 *   6  a raw value: 1 byte field (mod 19: 16 FSRs, 2 hips, EMG), 4 bytes float (NaN, inf, huge)
 *   7  a parameter through the setter: 1 byte index (mod 28: 24..27 are unknown), 1 byte
 *      encoding, then its value bytes (see set_param below)
 * Invariants after every tick (docs/semantics.md, the spec's invariants):
 *   - every output finite; k_l, k_r within [0, 1]; tau_l, tau_r within [0, K_myo in effect];
 *   - a needed input stale, NaN or out of range: the gait machine is in fault this tick;
 *   - in fault the torque is zero; disabled with both ramps settled: zero;
 *   - the machines hold one of their states;
 *   - a leg's phase source is the hips only in auto, and there only while the hips are valid or
 *     the gait is in fault; the source outputs say which.
 */
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "fuzz_input.h"
#include "carry_assist.h"

static float next_float(reader *r)
{
    uint32_t u = next32(r);
    float f;
    memcpy(&f, &u, sizeof f);
    return f;
}

static double next_double(reader *r)
{
    uint64_t u = (uint64_t)next32(r);
    double d;
    u |= (uint64_t)next32(r) << 32;
    memcpy(&d, &u, sizeof d);
    return d;
}

/* Ranges of the parameters, by index (enums: 0..members-1), for the in-range encodings. */
static const double lo[CARRY_ASSIST_N_PARAMS] = {0, 0, 0.05, 0, 0, 0, 0, 0, 0, 0, 100, 0, 0, 0, 0, 0, 0, 0, 20, 20,
                                                 0, 100, 100, 0};
static const double hi[CARRY_ASSIST_N_PARAMS] = {3, 40, 1, 1, 1, 1, 1000, 1000, 2, 2, 10000, 1000, 1, 1, 500, 200,
                                                 500, 4, 500, 500, 100, 10000, 10000, 10000};

/* A parameter request: encoding (mod 8) 0 a raw float, 1 a raw double, 2 a member index or small
 * integer (a byte), 3 a point of the range (a byte: 0 is lo, 255 hi), 4 a special value (NaN,
 * +inf, -inf, -0, 1e300, a denormal, just above hi, just below lo), 5..7 a point of the range
 * (the common case: a valid value, as 3); 6 and 7 the float setter, with a raw float (6) or a
 * point of the range (7). */
static void set_param(reader *r, carry_assist_params *p)
{
    static const double special[8] = {0.0, 0.0, 0.0, -0.0, 1e300, 1e-310, 0.0, 0.0};
    const uint8_t raw_id = (uint8_t)(next(r) % (CARRY_ASSIST_N_PARAMS + 4u));
    const uint8_t enc = (uint8_t)(next(r) % 8u);
    const size_t k = raw_id < CARRY_ASSIST_N_PARAMS ? raw_id : 0u;
    double v;
    carry_assist_params before;
    int rc;
    switch (enc) {
    case 0:
        v = (double)next_float(r);
        break;
    case 1:
        v = next_double(r);
        break;
    case 2:
        v = (double)next(r);
        break;
    case 4: {
        const uint8_t s = (uint8_t)(next(r) % 8u);
        uint64_t nan_bits = UINT64_C(0x7ff8000000000000);
        v = special[s];
        if (s == 0u) {
            memcpy(&v, &nan_bits, sizeof v);
        } else if (s == 1u) {
            v = 1e308 * 10.0;
        } else if (s == 2u) {
            v = -1e308 * 10.0;
        } else if (s == 6u) {
            v = hi[k] + 1e-6;
        } else if (s == 7u) {
            v = lo[k] - 1e-6;
        }
        break;
    }
    case 6:
    case 7:
        v = 0.0; /* read below, as a float */
        break;
    default:
        v = lo[k] + (hi[k] - lo[k]) * (double)next(r) / 255.0;
        break;
    }
    memcpy(&before, p, sizeof before);
    if (enc >= 6u) {
        v = (double)(enc == 6u ? next_float(r) : (float)(lo[k] + (hi[k] - lo[k]) * (double)next(r) / 255.0));
        rc = carry_assist_set_param_f(p, (carry_assist_param_id)raw_id, (float)v);
    } else {
        rc = carry_assist_set_param(p, (carry_assist_param_id)raw_id, v);
    }
    CHECK(rc == CARRY_ASSIST_OK || rc == CARRY_ASSIST_ERANGE || rc == CARRY_ASSIST_EUNKNOWN);
    if (rc != CARRY_ASSIST_OK) {
        CHECK(memcmp(&before, p, sizeof before) == 0); /* a refused value changes nothing */
    }
    CHECK((rc == CARRY_ASSIST_EUNKNOWN) == (raw_id >= CARRY_ASSIST_N_PARAMS));
    CHECK(rc != CARRY_ASSIST_OK || (v >= lo[k] && v <= hi[k]));
}

/* An insole: the heel cluster (sensors 1-4) and the forefoot (5-8) share a load each. */
static void insole(float *fsr, uint8_t b)
{
    const float heel = (float)(b >> 4) * 25.0f;
    const float fore = (float)(b & 15u) * 25.0f;
    int i;
    for (i = 0; i < 4; i++) {
        fsr[i] = heel;
        fsr[4 + i] = fore;
    }
}

static bool in_range(float x, float l, float h) { return x >= l && x <= h; }

/* Both hip encoders fresh and within range: the actuators-velocity rules' inputs. */
static bool hips_valid(const carry_assist_inputs *in)
{
    return in->hip_vel_l_age_ms <= 30u && in->hip_vel_r_age_ms <= 30u && in_range(in->hip_vel_l, -1000.0f, 1000.0f)
           && in_range(in->hip_vel_r, -1000.0f, 1000.0f);
}

/* The spec's sensors_ok as far as validity decides it: what the chosen framework needs is valid.
 * In auto a leg needs its insole or both hips; a stuck insole (a judgement over time, not over
 * one tick's inputs) can fault beyond this, so a fault is required here only where validity
 * alone leaves a leg without a source. */
static bool sensors_ok(const carry_assist_params *p, const carry_assist_inputs *in)
{
    bool feet_l = in->fsr_l_age_ms <= 30u, feet_r = in->fsr_r_age_ms <= 30u;
    int i;
    for (i = 0; i < 8; i++) {
        feet_l = feet_l && in_range(in->fsr_l[i], 0.0f, 3000.0f);
        feet_r = feet_r && in_range(in->fsr_r[i], 0.0f, 3000.0f);
    }
    const bool hips = hips_valid(in);
    const bool emg = in->emg_age_ms <= 100u && in_range(in->emg, 0.0f, 1.0f);
    const bool enable = in->enable_age_ms <= 100u;
    bool need;
    switch (p->framework) {
    case CARRY_ASSIST_FRAMEWORK_ACTUATORS_VELOCITY:
        need = hips;
        break;
    case CARRY_ASSIST_FRAMEWORK_AUTO:
        need = (feet_l || hips) && (feet_r || hips);
        break;
    default:
        need = feet_l && feet_r;
        break;
    }
    return emg && enable && need;
}

/* A leg's phase source: the hips only in auto, and there only with valid hips unless the gait
 * is in fault (the spec's invariant fallback_has_its_source). */
static void check_sources(const carry_assist_state *s, const carry_assist_params *p, const carry_assist_inputs *in,
                          const carry_assist_outputs *o)
{
    const bool hips = hips_valid(in);
    CHECK(s->src_l <= CARRY_ASSIST_SRC_L_HIPS && s->src_r <= CARRY_ASSIST_SRC_R_HIPS);
    CHECK(o->source_l == (s->src_l == CARRY_ASSIST_SRC_L_HIPS ? 1.0f : 0.0f));
    CHECK(o->source_r == (s->src_r == CARRY_ASSIST_SRC_R_HIPS ? 1.0f : 0.0f));
    if (p->framework != CARRY_ASSIST_FRAMEWORK_AUTO) {
        CHECK(s->src_l == CARRY_ASSIST_SRC_L_FEET && s->src_r == CARRY_ASSIST_SRC_R_FEET);
    }
    if (s->src_l == CARRY_ASSIST_SRC_L_HIPS || s->src_r == CARRY_ASSIST_SRC_R_HIPS) {
        CHECK(hips || s->gait == CARRY_ASSIST_GAIT_FAULT);
        if (s->gait != CARRY_ASSIST_GAIT_FAULT && (o->tau_l > 0.0f || o->tau_r > 0.0f)) {
            CHECK(hips); /* fuzz-reach: fallback_assisting */
        }
    }
}

static bool finite(float x) { return (x - x) == 0.0f; }

static bool ramping(const carry_assist_ramp *r) { return r->k < r->n; }

/* After a fault, torque flows again only once the operator presses the enable (fresh and held):
 * releasing it, which ends the fault, gives none (no leftover of a ramp that was cut off). This
 * found the fault leaving for disabled before the ramps it cut short had run out; the spec's
 * fault -> disabled transition now waits ramp_off_ms. */
static void check_rearm(const carry_assist_state *s, const carry_assist_inputs *in, const carry_assist_outputs *o,
                        bool *after_fault)
{
    const bool pressed = in->enable_age_ms <= 100u && in->enable;
    if (*after_fault && !pressed) {
        CHECK(o->tau_l == 0.0f && o->tau_r == 0.0f);
    }
    if (pressed && s->gait != CARRY_ASSIST_GAIT_FAULT) {
        *after_fault = false;
    }
    if (s->gait == CARRY_ASSIST_GAIT_FAULT) {
        *after_fault = true;
    }
}

static void check_tick(const carry_assist_state *s, const carry_assist_params *p, const carry_assist_inputs *in,
                       const carry_assist_outputs *o, uint8_t gait_before)
{
    CHECK(finite(o->k_l) && finite(o->k_r) && finite(o->tau_l) && finite(o->tau_r));
    CHECK(o->k_l >= 0.0f && o->k_l <= 1.0f && o->k_r >= 0.0f && o->k_r <= 1.0f);
    CHECK(o->tau_l >= 0.0f && o->tau_l <= p->k_myo && o->tau_r >= 0.0f && o->tau_r <= p->k_myo);
    CHECK(s->leg_l <= CARRY_ASSIST_LEG_L_SWING && s->leg_r <= CARRY_ASSIST_LEG_R_SWING);
    CHECK(s->gait <= CARRY_ASSIST_GAIT_FAULT);
    CHECK(carry_assist_gait_state_name(s->gait)[0] != '?');
    CHECK(carry_assist_leg_l_state_name(s->leg_l)[0] != '?' && carry_assist_leg_r_state_name(s->leg_r)[0] != '?');
    if (gait_before > CARRY_ASSIST_GAIT_FAULT) {
        CHECK(s->gait == CARRY_ASSIST_GAIT_FAULT); /* a corrupted state is a fault */
    }
    if (!sensors_ok(p, in)) {
        CHECK(s->gait == CARRY_ASSIST_GAIT_FAULT); /* fault_bound_ms: at once */
    }
    if (s->gait == CARRY_ASSIST_GAIT_FAULT) {
        CHECK(o->tau_l == 0.0f && o->tau_r == 0.0f); /* fuzz-reach: fault_zero */
        if (ramping(&s->ramp_k_l) || ramping(&s->ramp_k_r)) {
            CHECK(o->k_l >= 0.0f); /* fuzz-reach: fault_while_ramping */
        }
    }
    if (s->gait == CARRY_ASSIST_GAIT_DISABLED) {
        if (!ramping(&s->ramp_k_l) && !ramping(&s->ramp_k_r)) {
            CHECK(o->tau_l == 0.0f && o->tau_r == 0.0f);
        } else if (o->tau_l > 0.0f || o->tau_r > 0.0f) {
            CHECK(o->k_l > 0.0f || o->k_r > 0.0f); /* fuzz-reach: disabled_ramping_off */
        }
        if (gait_before == CARRY_ASSIST_GAIT_FAULT) {
            CHECK(!in->enable); /* fuzz-reach: fault_recovered */
        }
    }
    if (s->gait == CARRY_ASSIST_GAIT_SINGLE_STANCE_L || s->gait == CARRY_ASSIST_GAIT_SINGLE_STANCE_R) {
        CHECK(s->gait != CARRY_ASSIST_GAIT_FAULT); /* fuzz-reach: single_stance */
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    reader r = {data, size};
    carry_assist_params p;
    carry_assist_state s;
    carry_assist_inputs in;
    carry_assist_outputs o;
    unsigned ops = 0u;
    bool after_fault = false;
    carry_assist_params_init(&p);
    carry_assist_init(&s);
    memset(&in, 0, sizeof in); /* zero loads, still hips, fresh, enable released */
    while (r.n > 0u && ops < 512u) {
        const uint8_t op = next(&r);
        const unsigned ticks = (unsigned)(op >> 3) + 1u;
        unsigned t;
        ops++;
        switch (op & 7u) {
        case 0:
            insole(in.fsr_l, next(&r));
            break;
        case 1:
            insole(in.fsr_r, next(&r));
            break;
        case 2:
            in.hip_vel_l = (float)(int8_t)next(&r) * 8.0f;
            in.hip_vel_r = (float)(int8_t)next(&r) * 8.0f;
            break;
        case 3:
            in.emg = (float)next(&r) / 200.0f;
            break;
        case 4: {
            const uint8_t b = next(&r);
            in.enable = (uint8_t)(b & 1u);
            if (b & 2u) {
                in.enable_age_ms = 150u;
            } else if (b & 4u) {
                in.enable_age_ms = 0u;
            }
            break;
        }
        case 5: {
            const uint8_t which = (uint8_t)(next(&r) % 8u);
            const uint8_t a = next(&r);
            const uint32_t age = a == 255u ? UINT32_MAX : a;
            uint32_t *ages[6] = {&in.fsr_l_age_ms, &in.fsr_r_age_ms, &in.hip_vel_l_age_ms, &in.hip_vel_r_age_ms,
                                 &in.emg_age_ms, &in.enable_age_ms};
            if (which < 6u) {
                *ages[which] = age;
            } else if (which == 6u) {
                s.leg_l = a; /* fuzz-reach: corrupted_leg */
                s.leg_r = (uint8_t)(a >> 1);
            } else {
                s.gait = a; /* fuzz-reach: corrupted_gait */
                /* Another valid state written over the fault is that state to the step (nothing
                 * in it tells them apart), so the re-arm check restarts its history here; an
                 * invalid byte still has to end in fault (check_tick). */
                after_fault = false;
            }
            break;
        }
        case 6: {
            const uint8_t f = (uint8_t)(next(&r) % 19u);
            const float v = next_float(&r);
            if (f < 8u) {
                in.fsr_l[f] = v;
            } else if (f < 16u) {
                in.fsr_r[f - 8u] = v;
            } else if (f == 16u) {
                in.hip_vel_l = v;
            } else if (f == 17u) {
                in.hip_vel_r = v;
            } else {
                in.emg = v;
            }
            break;
        }
        default:
            set_param(&r, &p);
            break;
        }
        for (t = 0u; t < ticks; t++) {
            const uint8_t gait_before = s.gait;
            carry_assist_step(&s, &p, &in, &o);
            check_tick(&s, &p, &in, &o, gait_before);
            check_sources(&s, &p, &in, &o);
            check_rearm(&s, &in, &o, &after_fault);
        }
    }
    return 0;
}
