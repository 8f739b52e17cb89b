/* The few C library functions the firmware's sources call, so that the image links without
 * libc and libm (-nostdlib -lgcc): the portable core and the generated glue use memset and
 * memcpy, and cantools' encoders (generated with --use-round) call round(). A step that called
 * anything else from libm still fails to link, which is the point: no transcendental in the step.
 *
 * Built with -fno-tree-loop-distribute-patterns, so GCC does not turn these loops back into
 * calls to themselves. */
#include <math.h>
#include <stdint.h>
#include <string.h>

void *memset(void *s, int c, size_t n)
{
    unsigned char *p = s;
    while (n-- > 0u) {
        *p++ = (unsigned char)c;
    }
    return s;
}

void *memcpy(void *restrict dst, const void *restrict src, size_t n)
{
    unsigned char *d = dst;
    const unsigned char *s = src;
    while (n-- > 0u) {
        *d++ = *s++;
    }
    return dst;
}

void *memmove(void *dst, const void *src, size_t n)
{
    unsigned char *d = dst;
    const unsigned char *s = src;
    if (d < s) {
        while (n-- > 0u) {
            *d++ = *s++;
        }
    } else {
        while (n-- > 0u) {
            d[n] = s[n];
        }
    }
    return dst;
}

/* Half-way cases away from zero, exactly as C99 round(), on the bits (no double-to-integer
 * conversion: that would pull libgcc's __aeabi_d2lz into the tick and its unknown stack frame).
 * For an exponent e in 0..51 the fraction bits are the low 52 - e; adding half of the unit
 * above them to the magnitude and clearing them rounds half away from zero (a carry into the
 * exponent is right: 1.5 -> 2.0). |x| < 1 gives +-0 or +-1; |x| >= 2^52, infinities and NaN are
 * their own rounding. */
double round(double x)
{
    uint64_t u;
    uint64_t frac;
    int e;
    memcpy(&u, &x, sizeof u);
    e = (int)((u >> 52) & 0x7FFu) - 1023;
    if (e >= 52) {
        return x;
    }
    if (e < 0) {
        u &= 0x8000000000000000u;
        if (e == -1) {
            u |= 0x3FF0000000000000u; /* 0.5 <= |x| < 1 */
        }
    } else {
        frac = 0x000FFFFFFFFFFFFFu >> e;
        if ((u & frac) == 0u) {
            return x; /* already an integer */
        }
        u += 0x0008000000000000u >> e;
        u &= ~frac;
    }
    memcpy(&x, &u, sizeof x);
    return x;
}
