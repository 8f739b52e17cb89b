/* What the fuzz targets share: reading the fuzzer's bytes, and trapping on a violated check.
 * Not a target (the driver builds only *.c); each target includes it once. */
#ifndef FUZZ_INPUT_H
#define FUZZ_INPUT_H

#include <stddef.h>
#include <stdint.h>

/* A violated invariant traps. The line argument keeps each check's trap apart (the optimiser
 * merges bare traps into one, and the report could not say which check failed). */
__attribute__((noinline)) static void fuzz_fail(int line)
{
    volatile int where = line;
    (void)where;
    __builtin_trap();
}

#define CHECK(cond)              \
    do {                         \
        if (!(cond)) {           \
            fuzz_fail(__LINE__); \
        }                        \
    } while (0)

typedef struct {
    const uint8_t *p;
    size_t n;
} reader;

/* The next byte; 0 once the input is used up. */
static inline uint8_t next(reader *r)
{
    uint8_t b = 0u;
    if (r->n > 0u) {
        b = r->p[0];
        r->p++;
        r->n--;
    }
    return b;
}

/* Four bytes, little-endian. */
static inline uint32_t next32(reader *r)
{
    uint32_t v = 0u;
    int i;
    for (i = 0; i < 4; i++) {
        v |= (uint32_t)next(r) << (8 * i);
    }
    return v;
}

/* Bits start..start+len-1 of a frame's data, little-endian (Intel) as the DBC numbers them. */
static inline uint32_t frame_bits(const uint8_t *d, unsigned start, unsigned len)
{
    uint32_t v = 0u;
    unsigned i;
    for (i = 0; i < len; i++) {
        const unsigned b = start + i;
        v |= (uint32_t)((d[b / 8u] >> (b % 8u)) & 1u) << i;
    }
    return v;
}

#endif /* FUZZ_INPUT_H */
