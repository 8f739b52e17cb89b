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

/* Half-way cases away from zero, exactly as C99 round(): t = trunc(x) is exact (the cast, for
 * |x| < 2^52, where every double is an integer or has a fraction), so is x - t; compare that
 * with 0.5. Larger magnitudes, infinities and NaN are their own rounding. */
double round(double x)
{
    double t;
    double d;
    if (!(x > -4503599627370496.0 && x < 4503599627370496.0)) {
        return x;
    }
    t = (double)(int64_t)x;
    d = x - t;
    if (d >= 0.5) {
        t += 1.0;
    } else if (d <= -0.5) {
        t -= 1.0;
    }
    if (t == 0.0 && x < 0.0) {
        t = -0.0; /* round(-0.3) is -0.0 */
    }
    return t;
}
