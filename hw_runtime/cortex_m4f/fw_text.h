/* Text for the firmware's report lines, without libc: each appends at `at` and returns the new
 * end; the caller sizes the buffer and writes the final NUL. */
#ifndef GS_FW_TEXT_H
#define GS_FW_TEXT_H

#include <stdint.h>

static inline char *fw_put_str(char *at, const char *s)
{
    while (*s != '\0') {
        *at++ = *s++;
    }
    return at;
}

/* The low `digits` hex digits of x. */
static inline char *fw_put_hex(char *at, uint32_t x, unsigned digits)
{
    static const char hex[] = "0123456789abcdef";
    unsigned k;
    for (k = digits; k > 0u; k--) {
        at[k - 1u] = hex[x & 0xFu];
        x >>= 4;
    }
    return at + digits;
}

/* x in decimal (at most 20 digits). */
static inline char *fw_put_u64(char *at, uint64_t x)
{
    char tmp[20];
    unsigned n = 0u;
    do {
        tmp[n++] = (char)('0' + (int)(x % 10u));
        x /= 10u;
    } while (x != 0u);
    while (n > 0u) {
        *at++ = tmp[--n];
    }
    return at;
}

#endif /* GS_FW_TEXT_H */
