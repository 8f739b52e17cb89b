/* fuzz-sources: runtime/linux/gs_slcan.c runtime/linux/gs_socketcand.c runtime/linux/gs_socketcan.c runtime/linux/gs_transport.c */
/* fuzz-coverage: runtime/linux/gs_slcan.c */
/* libFuzzer target: the SLCAN parser (gs_slcan_parse) and its connection wrapper
 * (gs_slcan_line), one line at a time, without a device or socket.
 *
 * The input is what a host sends: lines ending in CR (the last one may lack it). Per line it
 * traps unless:
 *  - accepted as a frame (t T d D b B) exactly when an independent decode of all its bytes says
 *    it is one, and then: no reply (no z / Z), the id within 11 / 29 bits, the length the DLC
 *    code's (0..8 classic; FD codes 9..15 = 12..64 bytes), the line exactly as long as that, the
 *    frame equal to the decode; the runtime's own line for it (gs_slcan_format, what the host
 *    reads) parses back to the same frame, reads back as python-can's reader would, and fits a
 *    buffer of its exact size, while one byte less gives no line and no write past it;
 *  - the formatter, given the frame a line's first bytes spell, writes a valid frame's line
 *    (parsing back equal) and nothing for an invalid one;
 *  - refused: answered BEL, the frame untouched, the channel state unchanged;
 *  - a command: the reply of its letter (CR, or V1013 / v1013 / NGS01 / F00 and CR), the channel
 *    opened by O / L, closed by C, unchanged by the rest;
 *  - the wrapper agrees: -1 exactly when refused, the frame (and nothing else) in the receive
 *    ring, the reply queued on the connection, the same channel state.
 */
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "gs_protocol.h"
#include "gs_transport.h"

#include "fuzz_frames.h"
#include "fuzz_input.h"

static gs_transport g_t;
static const unsigned fd_bytes[16] = {0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64};

static int hex_digits(const uint8_t *s, size_t n, uint32_t *v)
{
    size_t i;
    uint32_t x = 0;
    for (i = 0; i < n; i++) {
        int d = hexval(s[i]);
        if (d < 0) {
            return 0;
        }
        x = (x << 4) | (uint32_t)d;
    }
    *v = x;
    return 1;
}

/* Independent decode of a frame line: KIND ID CODE DATA, nothing else. */
static int decode_frame(const uint8_t *m, size_t n, gs_frame *f)
{
    int ext;
    int fd;
    size_t idn;
    uint32_t id;
    uint32_t code;
    size_t i;
    if (n == 0 || memchr("tTdDbB", m[0], 6) == NULL) {
        return 0;
    }
    ext = m[0] == 'T' || m[0] == 'D' || m[0] == 'B';
    fd = m[0] == 'd' || m[0] == 'D' || m[0] == 'b' || m[0] == 'B';
    idn = ext ? 8u : 3u;
    if (n < 2 + idn || !hex_digits(m + 1, idn, &id) || !hex_digits(m + 1 + idn, 1, &code)) {
        return 0;
    }
    if ((!fd && code > 8u) || id > (ext ? 0x1FFFFFFFu : 0x7FFu)) {
        return 0;
    }
    memset(f, 0, sizeof *f);
    f->id = id;
    f->len = (uint8_t)fd_bytes[code];
    f->flags = (uint8_t)((ext ? GS_FRAME_EXTENDED : 0u) | (fd ? GS_FRAME_FD : 0u));
    if (n != 2 + idn + 2u * f->len) {
        return 0;
    }
    for (i = 0; i < f->len; i++) {
        uint32_t b;
        if (!hex_digits(m + 2 + idn + 2 * i, 2, &b)) {
            return 0;
        }
        f->data[i] = (uint8_t)b;
    }
    return 1;
}

/* The runtime's line for f: a line its own parser takes back, and what python-can reads from
 * it (kind letter, id digits, code, data). */
static void check_round_trip(const gs_frame *f)
{
    char line[GS_TR_IN_BUF];
    size_t n = gs_slcan_format(f, line, sizeof line);
    int ext = (f->flags & GS_FRAME_EXTENDED) != 0u;
    int fd = (f->flags & GS_FRAME_FD) != 0u;
    size_t idn = ext ? 8u : 3u;
    uint32_t id;
    uint32_t code;
    size_t i;
    bool open = true;
    gs_frame g;
    gs_proto_reply r;
    char *fits;
    char *short_by_one;
    CHECK(n < sizeof line && n >= 1 && line[n - 1] == '\r' && strlen(line) == n);
    CHECK(line[0] == (fd ? (ext ? 'D' : 'd') : (ext ? 'T' : 't')));
    CHECK(hex_digits((const uint8_t *)line + 1, idn, &id) && id == f->id);
    CHECK(hex_digits((const uint8_t *)line + 1 + idn, 1, &code) && fd_bytes[code] == f->len);
    for (i = 0; i < f->len; i++) {
        uint32_t b;
        CHECK(hex_digits((const uint8_t *)line + 2 + idn + 2 * i, 2, &b) && b == f->data[i]);
    }
    CHECK(n == 3 + idn + 2u * f->len);
    fits = malloc(n + 1);
    short_by_one = malloc(n);
    CHECK(fits != NULL && short_by_one != NULL);
    CHECK(gs_slcan_format(f, fits, n + 1) == n && memcmp(fits, line, n + 1) == 0);
    CHECK(gs_slcan_format(f, short_by_one, n) == 0 && short_by_one[0] == '\0'); /* never cut short */
    CHECK(gs_slcan_format(f, NULL, 0) == 0);
    free(fits);
    free(short_by_one);
    memset(&g, 0, sizeof g);
    CHECK(gs_slcan_parse(&open, line, n - 1, &g, &r) == GS_PROTO_FRAME);
    CHECK(r.len == 0 && open && same_frame(f, &g));
}

static void one_line(const uint8_t *m, size_t n, bool *open)
{
    static char with_cr[8192];
    gs_frame f;
    gs_frame want;
    gs_frame sentinel;
    gs_proto_reply r;
    bool before = *open;
    bool after;
    gs_proto_result res;
    gs_conn *c = &g_t.conns[0];
    int rc;
    int is_frame = decode_frame(m, n, &want);
    uint8_t k = n > 0 ? m[0] : 0;

    check_format_any(m, n, gs_slcan_format, check_round_trip);
    memset(&sentinel, 0x5A, sizeof sentinel);
    f = sentinel;
    res = gs_slcan_parse(open, (const char *)m, n, &f, &r);
    after = *open;
    CHECK(r.len < GS_PROTO_REPLY_MAX && r.text[r.len] == '\0');
    CHECK((res == GS_PROTO_FRAME) == (is_frame != 0));
    if (res == GS_PROTO_FRAME) {
        CHECK(r.len == 0 && after == before);
        CHECK((f.flags & ~(GS_FRAME_EXTENDED | GS_FRAME_FD)) == 0u);
        CHECK(f.id <= ((f.flags & GS_FRAME_EXTENDED) != 0u ? 0x1FFFFFFFu : 0x7FFu));
        CHECK(same_frame(&f, &want));
        if ((f.flags & GS_FRAME_FD) != 0u && f.len > 8u) {
            (void)0; /* fuzz-reach: fd_frame_accepted */
        }
        check_round_trip(&f);
    } else if (res == GS_PROTO_REFUSED) {
        CHECK(memcmp(&f, &sentinel, sizeof f) == 0); /* a refused line leaves no frame */
        CHECK(reply_is(&r, "\a") && after == before);
        CHECK(n > 0 && (memchr("tTdDbB", k, 6) != NULL || memchr("OLCSsYZXWMmVvNF", k, 15) == NULL || k == 0));
    } else {
        CHECK(res == GS_PROTO_DONE && memcmp(&f, &sentinel, sizeof f) == 0);
        CHECK(n == 0 || (k != 0 && memchr("OLCSsYZXWMmVvNF", k, 15) != NULL));
        if (k == 'V' && n > 0) {
            CHECK(reply_is(&r, "V1013\r"));
        } else if (k == 'v' && n > 0) {
            CHECK(reply_is(&r, "v1013\r"));
        } else if (k == 'N' && n > 0) {
            CHECK(reply_is(&r, "NGS01\r"));
        } else if (k == 'F' && n > 0) {
            CHECK(reply_is(&r, "F00\r"));
        } else {
            CHECK(reply_is(&r, "\r"));
        }
        if (n > 0 && (k == 'O' || k == 'L')) {
            CHECK(after);
        } else if (n > 0 && k == 'C') {
            CHECK(!after);
        } else {
            CHECK(after == before);
        }
    }

    /* the wrapper takes the line with its CR */
    if (n + 1 > sizeof with_cr) {
        return;
    }
    memcpy(with_cr, m, n);
    with_cr[n] = '\r';
    g_t.slcan_open = before;
    c->out_head = 0;
    c->out_len = 0;
    g_t.ring_head = 0;
    g_t.ring_len = 0;
    rc = gs_slcan_line(&g_t, c, with_cr, n + 1);
    CHECK((rc == -1) == (res == GS_PROTO_REFUSED) && (rc == 0 || rc == -1));
    CHECK(g_t.slcan_open == after);
    CHECK(c->out_len == r.len && memcmp(c->out + c->out_head, r.text, r.len) == 0);
    CHECK(g_t.ring_len == (res == GS_PROTO_FRAME ? 1u : 0u));
    if (res == GS_PROTO_FRAME) {
        CHECK(same_frame(&g_t.ring[g_t.ring_head].frame, &f));
    }
}

int LLVMFuzzerInitialize(int *argc, char ***argv)
{
    size_t i;
    (void)argc;
    (void)argv;
    memset(&g_t, 0, sizeof g_t);
    g_t.cfg.kind = GS_TRANSPORT_SLCAN;
    g_t.listen_fd = -1;
    g_t.dev_fd = -1;
    g_t.pty_slave_fd = -1;
    for (i = 0; i < GS_TR_MAX_CLIENTS; i++) {
        g_t.conns[i].fd = -1;
    }
    return 0;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    bool open = false;
    size_t i = 0;
    while (i < size) {
        const uint8_t *cr = memchr(data + i, '\r', size - i);
        size_t end = cr != NULL ? (size_t)(cr - data) : size;
        one_line(data + i, end - i, &open);
        i = end + 1;
    }
    return 0;
}
