/* Trace runner: steps a generated gaitspec model over a trace compiled into flash and reports
 * what it computed over semihosting, so that a host can compare it with the x86 build.
 *
 * fw_trace.h (written by gaitspec.sim.m4f) supplies the trace, the parameters and the glue to
 * the spec's types: fw_set_params, fw_load_inputs, fw_record, FW_STEP and the sizes.
 *
 * Output, one line each, all numbers in hex:
 *   gaitspec-m4f <spec> ticks <run ticks>
 *   T <tick> <machine states...> <output bit patterns...> <violated words...>   (FW_DUMP only)
 *   end <run ticks> fnv <checksum> systick <counts since main started>
 * The checksum is FNV-1a over 32-bit words (states, output bits with NaN canonicalised, violated
 * words, per tick), so that a run without the dump can still be checked. Exit status: 0, or
 * 10 + k when parameter k is refused.
 *
 * Build options: -DFW_DUMP=0 prints only the first and last lines (for cost measurements);
 * -DFW_RUN_TICKS=n runs the first n ticks only; -DFW_NULL_STEP calls an empty function instead
 * of the step, which leaves the loop's own cost. */
#include <stdint.h>

#include "gaitspec_runtime.h"
#include "fw_trace.h"
#include "semihosting.h"
#include "systick.h"

#ifndef FW_DUMP
#define FW_DUMP 1
#endif
#ifndef FW_RUN_TICKS
#define FW_RUN_TICKS FW_TICKS
#endif

#ifdef FW_NULL_STEP
void fw_null_step(void *s, const void *p, const void *in, void *out);
#define FW_CALL(s, p, in, out) fw_null_step(s, p, in, out)
#else
#define FW_CALL(s, p, in, out) FW_STEP(s, p, in, out)
#endif

#define FNV_OFFSET 2166136261u
#define FNV_PRIME 16777619u

static uint32_t fnv(uint32_t h, uint32_t word)
{
    return (h ^ word) * FNV_PRIME;
}

/* Append the low `digits` hex digits of x at *at; returns the new end. */
static char *put_hex(char *at, uint64_t x, unsigned digits)
{
    static const char hex[] = "0123456789abcdef";
    unsigned k;
    for (k = digits; k > 0u; k--) {
        at[k - 1u] = hex[(unsigned)(x & 0xFu)];
        x >>= 4;
    }
    return at + digits;
}

static char *put_str(char *at, const char *s)
{
    while (*s != '\0') {
        *at++ = *s++;
    }
    return at;
}

int main(void)
{
    /* Static, hence zeroed by the startup: FW_NULL_STEP leaves the outputs unwritten. */
    static fw_params p;
    static fw_state s;
    static fw_inputs in;
    static fw_outputs o;
    uint8_t states[FW_N_MACHINES];
    fw_bits outs[FW_N_OUTPUTS];
    uint32_t violated[FW_N_VIOLATED];
    /* A tick line: "T", the tick, 3 characters a state, 17 an output, 9 a violated word. */
    char line[16u + 3u * FW_N_MACHINES + 17u * FW_N_OUTPUTS + 9u * FW_N_VIOLATED];
    uint32_t h = FNV_OFFSET;
    uint32_t k;
    uint32_t j;
    uint32_t elapsed;
    int rc;
    char *at;

    systick_start();
    rc = fw_set_params(&p);
    if (rc != 0) {
        return rc;
    }
    FW_INIT(&s);

    sh_write0("gaitspec-m4f " FW_SPEC_NAME " ticks ");
    at = put_str(put_hex(line, FW_RUN_TICKS, 8u), "\n");
    *at = '\0';
    sh_write0(line);

    for (k = 0u; k != FW_RUN_TICKS; k++) {
        fw_load_inputs(k, &in);
        FW_CALL(&s, &p, &in, &o);
        fw_record(&s, &o, states, outs, violated);
        for (j = 0u; j < FW_N_MACHINES; j++) {
            h = fnv(h, states[j]);
        }
        for (j = 0u; j < FW_N_OUTPUTS; j++) {
            const fw_bits c = fw_canonical(outs[j]);
            h = fnv(h, (uint32_t)c);
            if (sizeof(fw_bits) > 4u) {
                h = fnv(h, (uint32_t)((uint64_t)c >> 32));
            }
        }
        for (j = 0u; j < FW_N_VIOLATED; j++) {
            h = fnv(h, violated[j]);
        }
        if (FW_DUMP) {
            at = put_hex(put_str(line, "T "), k, 8u);
            for (j = 0u; j < FW_N_MACHINES; j++) {
                at = put_hex(put_str(at, " "), states[j], 2u);
            }
            for (j = 0u; j < FW_N_OUTPUTS; j++) {
                at = put_hex(put_str(at, " "), outs[j], 2u * (unsigned)sizeof(fw_bits));
            }
            for (j = 0u; j < FW_N_VIOLATED; j++) {
                at = put_hex(put_str(at, " "), violated[j], 8u);
            }
            at = put_str(at, "\n");
            *at = '\0';
            sh_write0(line);
        }
    }

    elapsed = systick_elapsed();
    at = put_hex(put_str(line, "end "), FW_RUN_TICKS, 8u);
    at = put_hex(put_str(at, " fnv "), h, 8u);
    at = put_hex(put_str(at, " systick "), elapsed, 8u);
    at = put_str(at, "\n");
    *at = '\0';
    sh_write0(line);
    return 0;
}
