/* Benchmark harness for bench/step_cost.py: steps a recorded trace through either the generated
 * carry_assist step or the hand-written one (-DHANDWRITTEN) and writes the outputs and gait
 * states, so that the two can be checked for identical behaviour.
 *
 * usage: bench TRACE.bin FRAMEWORK RAMP RAMP_ON_MS RAMP_OFF_MS OUT.bin
 * TRACE.bin: uint32 ticks, then ticks x 20 float values (fsr_l[8], fsr_r[8], hip_vel_l,
 * hip_vel_r, emg, enable), then ticks x 6 uint32 ages, in that input order.
 * OUT.bin: ticks x (6 float outputs k_l, k_r, tau_l, tau_r, source_l, source_r, then 5 uint8
 * machine states src_l, src_r, leg_l, leg_r, gait, padded to 32 bytes). */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifdef HANDWRITTEN
#include "handwritten_carry_assist.h"
typedef hw_inputs inputs_t;
typedef hw_params params_t;
typedef hw_state state_t;
typedef hw_outputs outputs_t;
#define SRC_L(s) ((s).src[0])
#define SRC_R(s) ((s).src[1])
#define STATE_L(s) ((s).leg[0])
#define STATE_R(s) ((s).leg[1])
#define STATE_G(s) ((s).gait)
#else
#include "carry_assist.h"
typedef carry_assist_inputs inputs_t;
typedef carry_assist_params params_t;
typedef carry_assist_state state_t;
typedef carry_assist_outputs outputs_t;
#define SRC_L(s) ((s).src_l)
#define SRC_R(s) ((s).src_r)
#define STATE_L(s) ((s).leg_l)
#define STATE_R(s) ((s).leg_r)
#define STATE_G(s) ((s).gait)
#endif

#define NV 20u
#define NA 6u

static void set_params(params_t *p, int framework, int ramp, float on_ms, float off_ms)
{
#ifdef HANDWRITTEN
    hw_params_init(p);
    hw_set_framework(p, (uint8_t)framework);
    hw_set_ramp(p, (uint8_t)ramp, on_ms, off_ms);
#else
    carry_assist_params_init(p);
    if (carry_assist_set_param(p, CARRY_ASSIST_PARAM_FRAMEWORK, framework) != 0
        || carry_assist_set_param(p, CARRY_ASSIST_PARAM_RAMP, ramp) != 0
        || carry_assist_set_param(p, CARRY_ASSIST_PARAM_RAMP_ON_MS, (double)on_ms) != 0
        || carry_assist_set_param(p, CARRY_ASSIST_PARAM_RAMP_OFF_MS, (double)off_ms) != 0) {
        fprintf(stderr, "bad parameter\n");
        exit(2);
    }
#endif
}

static void step(state_t *s, const params_t *p, const inputs_t *in, outputs_t *o)
{
#ifdef HANDWRITTEN
    hw_step(s, p, in, o);
#else
    carry_assist_step(s, p, in, o);
#endif
}

int main(int argc, char **argv)
{
    FILE *f;
    uint32_t ticks, k;
    float *values;
    uint32_t *ages;
    unsigned char *out;
    params_t p;
    state_t s;
    inputs_t in;
    outputs_t o;
    const size_t row = 6 * sizeof(float) + 8;

    if (argc != 7) {
        fprintf(stderr, "usage: %s TRACE.bin FRAMEWORK RAMP RAMP_ON_MS RAMP_OFF_MS OUT.bin\n", argv[0]);
        return 2;
    }
    f = fopen(argv[1], "rb");
    if (!f || fread(&ticks, sizeof ticks, 1, f) != 1) {
        return 2;
    }
    values = malloc((size_t)ticks * NV * sizeof(float));
    ages = malloc((size_t)ticks * NA * sizeof(uint32_t));
    out = calloc((size_t)ticks, row);
    if (!values || !ages || !out || fread(values, sizeof(float), (size_t)ticks * NV, f) != (size_t)ticks * NV
        || fread(ages, sizeof(uint32_t), (size_t)ticks * NA, f) != (size_t)ticks * NA) {
        return 2;
    }
    fclose(f);
    set_params(&p, atoi(argv[2]), atoi(argv[3]), (float)atof(argv[4]), (float)atof(argv[5]));
#ifdef HANDWRITTEN
    hw_init(&s);
#else
    carry_assist_init(&s);
#endif
    for (k = 0; k < ticks; k++) {
        const float *v = values + (size_t)k * NV;
        const uint32_t *a = ages + (size_t)k * NA;
        unsigned char *r = out + (size_t)k * row;
        memcpy(in.fsr_l, v, 8 * sizeof(float));
        memcpy(in.fsr_r, v + 8, 8 * sizeof(float));
        in.hip_vel_l = v[16];
        in.hip_vel_r = v[17];
        in.emg = v[18];
        in.enable = v[19] != 0.0f;
        in.fsr_l_age_ms = a[0];
        in.fsr_r_age_ms = a[1];
        in.hip_vel_l_age_ms = a[2];
        in.hip_vel_r_age_ms = a[3];
        in.emg_age_ms = a[4];
        in.enable_age_ms = a[5];
        step(&s, &p, &in, &o);
        memcpy(r, &o.k_l, sizeof(float));
        memcpy(r + 4, &o.k_r, sizeof(float));
        memcpy(r + 8, &o.tau_l, sizeof(float));
        memcpy(r + 12, &o.tau_r, sizeof(float));
        memcpy(r + 16, &o.source_l, sizeof(float));
        memcpy(r + 20, &o.source_r, sizeof(float));
        r[24] = (unsigned char)SRC_L(s);
        r[25] = (unsigned char)SRC_R(s);
        r[26] = (unsigned char)STATE_L(s);
        r[27] = (unsigned char)STATE_R(s);
        r[28] = (unsigned char)STATE_G(s);
    }
    f = fopen(argv[6], "wb");
    if (!f || fwrite(out, row, ticks, f) != ticks) {
        return 2;
    }
    fclose(f);
    free(values);
    free(ages);
    free(out);
    return 0;
}
