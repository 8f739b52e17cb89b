/* What the protocol targets share: the frame comparisons and the independent hex reading their
 * oracles use (written apart from the runtime's own parser on purpose: an oracle that called
 * gs_hex_value would agree with its bugs). Not a target; each protocol target includes it once. */
#ifndef FUZZ_FRAMES_H
#define FUZZ_FRAMES_H

#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "gs_frame.h"
#include "gs_protocol.h"
#include "gs_transport.h"

#include "fuzz_input.h" /* CHECK */

static inline int hexval(uint8_t c)
{
    if (c >= '0' && c <= '9') {
        return c - '0';
    }
    if (c >= 'a' && c <= 'f') {
        return c - 'a' + 10;
    }
    if (c >= 'A' && c <= 'F') {
        return c - 'A' + 10;
    }
    return -1;
}

static inline int same_frame(const gs_frame *a, const gs_frame *b)
{
    return a->id == b->id && a->len == b->len && a->flags == b->flags && memcmp(a->data, b->data, a->len) == 0;
}

/* The frame a message's first bytes spell (id, flags, len, data), valid or not: the formatter
 * gives a valid one its whole line and an invalid one nothing. */
static inline int frame_from_bytes(const uint8_t *m, size_t n, gs_frame *f)
{
    size_t k;
    memset(f, 0, sizeof *f);
    if (n < 6) {
        return 0;
    }
    f->id = (uint32_t)m[0] | (uint32_t)m[1] << 8 | (uint32_t)m[2] << 16 | (uint32_t)m[3] << 24;
    f->flags = (uint8_t)(m[4] & (GS_FRAME_EXTENDED | GS_FRAME_FD));
    f->len = m[5];
    k = n - 6 < sizeof f->data ? n - 6 : sizeof f->data;
    memcpy(f->data, m + 6, k);
    return 1;
}

static inline int frame_valid(const gs_frame *f)
{
    static const unsigned fd_steps[] = {12, 16, 20, 24, 32, 48, 64};
    size_t i;
    int len_ok = f->len <= 8u;
    for (i = 0; i < sizeof fd_steps / sizeof fd_steps[0]; i++) {
        len_ok = len_ok || ((f->flags & GS_FRAME_FD) != 0u && f->len == fd_steps[i]);
    }
    return len_ok && f->id <= ((f->flags & GS_FRAME_EXTENDED) != 0u ? 0x1FFFFFFFu : 0x7FFu);
}

static inline int reply_is(const gs_proto_reply *r, const char *text)
{
    return r->len == strlen(text) && memcmp(r->text, text, r->len) == 0;
}

/* The frame a message's first bytes spell, through a protocol's formatter: a valid one goes to
 * the protocol's own round-trip check, an invalid one must give no line at all. */
static inline void check_format_any(const uint8_t *m, size_t n, size_t (*format)(const gs_frame *, char *, size_t),
                                    void (*check_valid)(const gs_frame *))
{
    gs_frame f;
    char line[GS_TR_IN_BUF];
    if (!frame_from_bytes(m, n, &f)) {
        return;
    }
    if (frame_valid(&f)) {
        check_valid(&f);
    } else {
        CHECK(format(&f, line, sizeof line) == 0 && line[0] == '\0');
    }
}

#endif /* FUZZ_FRAMES_H */
