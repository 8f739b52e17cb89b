/* fuzz-sources: runtime/linux/gs_socketcand.c runtime/linux/gs_slcan.c runtime/linux/gs_socketcan.c runtime/linux/gs_transport.c */
/* fuzz-coverage: runtime/linux/gs_socketcand.c */
/* libFuzzer target: the socketcand parser (gs_socketcand_parse) and its connection wrapper
 * (gs_socketcand_line), one message at a time, without sockets.
 *
 * The input is what a client sends, one message a line ('\n' is never part of a message the
 * parser accepts); the connection starts greeted, so a handshake in the input reaches rawmode.
 * Per message it traps unless:
 *  - accepted as a frame exactly when an independent decode of all n bytes of the message says
 *    it is one (so nothing after a NUL or other stray byte is ignored), and then: no reply, the
 *    state past the greeting and unchanged, the id within 11 / 29 bits, the length a CAN or
 *    CAN FD one with FD set exactly above 8, the frame equal to that decode; re-encoded as
 *    python-can writes it (`< send ID LEN b0 .. >`) it parses back equal, and the runtime's own
 *    `< frame ID SECS.USECS DATA >` line for it decodes back equal, and fits a buffer of its
 *    exact size, while one byte less gives no line and no write past it;
 *  - the formatter, given the frame a message's first bytes spell, writes a valid frame's
 *    line (decoding back equal) and nothing for an invalid one;
 *  - refused: the frame untouched, the state unchanged, the reply the protocol's error
 *    (`< error ... >` outside rawmode, nothing in rawmode, where a line would break the client);
 *  - a command: `< open can0 >` and `< rawmode >` answered `< ok >`, moving the state one step,
 *    `< echo >` answered `< echo >`;
 *  - the wrapper agrees: -1 exactly when refused, the frame (and nothing else) in the receive
 *    ring and forwarded as a `< frame >` line to another client in rawmode, the reply queued
 *    on the connection, the same state.
 */
#include <fcntl.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "gs_protocol.h"
#include "gs_transport.h"

#include "fuzz_frames.h"
#include "fuzz_input.h"

static gs_transport g_t; /* static: about 700 kB, too big for the stack */

/* A token of 1..maxd hex digits (every byte a digit). */
static int hex_token(const uint8_t *s, size_t n, size_t maxd, uint32_t *v)
{
    size_t i;
    uint32_t x = 0;
    if (n == 0 || n > maxd) {
        return 0;
    }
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

static int can_len(unsigned len, int fd)
{
    static const unsigned fd_steps[] = {12, 16, 20, 24, 32, 48, 64};
    size_t i;
    if (len <= 8u) {
        return 1;
    }
    for (i = 0; fd && i < sizeof fd_steps / sizeof fd_steps[0]; i++) {
        if (fd_steps[i] == len) {
            return 1;
        }
    }
    return 0;
}

/* Independent decode of `< send ID LEN B0 .. >` over all n bytes: tokens split at spaces only. */
static int decode_send(const uint8_t *m, size_t n, gs_frame *f)
{
    size_t start[80];
    size_t tlen[80];
    size_t nt = 0;
    size_t i = 1;
    uint32_t id;
    uint32_t len;
    if (n < 3 || n > 255 || m[0] != '<' || m[n - 1] != '>') {
        return 0;
    }
    while (i < n - 1) {
        size_t j;
        if (m[i] == ' ') {
            i++;
            continue;
        }
        for (j = i; j < n - 1 && m[j] != ' '; j++) {
        }
        if (nt == 80) {
            return 0;
        }
        start[nt] = i;
        tlen[nt++] = j - i;
        i = j;
    }
    if (nt < 3 || tlen[0] != 4 || memcmp(m + start[0], "send", 4) != 0) {
        return 0;
    }
    if (!hex_token(m + start[1], tlen[1], 8, &id) || !hex_token(m + start[2], tlen[2], 2, &len)) {
        return 0;
    }
    memset(f, 0, sizeof *f);
    f->flags = (uint8_t)((tlen[1] > 3 ? GS_FRAME_EXTENDED : 0u) | (len > 8 ? GS_FRAME_FD : 0u));
    if (nt != 3 + (size_t)len || len > 64 || !can_len(len, 1)) {
        return 0;
    }
    if (id > ((f->flags & GS_FRAME_EXTENDED) != 0u ? 0x1FFFFFFFu : 0x7FFu)) {
        return 0;
    }
    f->id = id;
    f->len = (uint8_t)len;
    for (i = 0; i < len; i++) {
        uint32_t b;
        if (!hex_token(m + start[3 + i], tlen[3 + i], 2, &b)) {
            return 0;
        }
        f->data[i] = (uint8_t)b;
    }
    return 1;
}

static void check_frame(const gs_frame *f)
{
    CHECK((f->flags & ~(GS_FRAME_EXTENDED | GS_FRAME_FD)) == 0u);
    CHECK(f->id <= ((f->flags & GS_FRAME_EXTENDED) != 0u ? 0x1FFFFFFFu : 0x7FFu));
    CHECK(f->len <= 64u && can_len(f->len, 1));
    CHECK(((f->flags & GS_FRAME_FD) != 0u) == (f->len > 8u)); /* socketcand: FD is a length above 8 */
}

/* Re-encode as python-can's socketcand client does: id 3 / 8 digits, length and bytes hex. */
static void check_python_can_encoding(const gs_frame *f)
{
    char line[300];
    size_t n;
    size_t i;
    int state = GS_SCD_RAW;
    gs_frame g;
    gs_proto_reply r;
    if ((f->flags & GS_FRAME_EXTENDED) != 0u) {
        n = (size_t)snprintf(line, sizeof line, "< send %08X %X ", (unsigned)f->id, (unsigned)f->len);
    } else {
        n = (size_t)snprintf(line, sizeof line, "< send %03X %X ", (unsigned)f->id, (unsigned)f->len);
    }
    for (i = 0; i < f->len; i++) {
        n += (size_t)snprintf(line + n, sizeof line - n, i + 1 < f->len ? "%x " : "%x", (unsigned)f->data[i]);
    }
    n += (size_t)snprintf(line + n, sizeof line - n, " >");
    CHECK(n < sizeof line);
    memset(&g, 0, sizeof g);
    CHECK(gs_socketcand_parse(&state, "can0", line, n, &g, &r) == GS_PROTO_FRAME);
    CHECK(r.len == 0 && state == GS_SCD_RAW && same_frame(f, &g));
}

/* The line of n characters fits a buffer of exactly n + 1 bytes; one byte less gives nothing
 * (never a frame cut short), and nothing is written past either buffer (ASan watches them). */
static void check_tight_buffers(const gs_frame *f, size_t n)
{
    char *fits = malloc(n + 1);
    char *short_by_one = malloc(n);
    CHECK(fits != NULL && short_by_one != NULL);
    CHECK(gs_socketcand_format(f, fits, n + 1) == n && fits[n] == '\0' && memcmp(fits, "< frame ", 8) == 0);
    CHECK(gs_socketcand_format(f, short_by_one, n) == 0 && short_by_one[0] == '\0');
    CHECK(gs_socketcand_format(f, NULL, 0) == 0);
    free(fits);
    free(short_by_one);
}

/* The runtime's `< frame ID SECS.USECS DATA >` for f, decoded back. */
static void check_frame_line(const gs_frame *f)
{
    char line[GS_TR_IN_BUF];
    size_t n = gs_socketcand_format(f, line, sizeof line);
    size_t idn = (f->flags & GS_FRAME_EXTENDED) != 0u ? 8u : 3u;
    size_t p = 8;
    uint32_t id;
    size_t i;
    CHECK(n < sizeof line && strlen(line) == n);
    CHECK(memcmp(line, "< frame ", 8) == 0);
    CHECK(hex_token((const uint8_t *)line + p, idn, 8, &id) && id == f->id && line[p + idn] == ' ');
    p += idn + 1;
    for (i = p; line[i] >= '0' && line[i] <= '9'; i++) {
    }
    CHECK(i > p && line[i] == '.');
    p = i + 1;
    for (i = p; line[i] >= '0' && line[i] <= '9'; i++) {
    }
    CHECK(i == p + 6 && line[i] == ' ');
    p = i + 1;
    for (i = 0; i < f->len; i++) {
        uint32_t b;
        CHECK(hex_token((const uint8_t *)line + p + 2 * i, 2, 2, &b) && b == f->data[i]);
    }
    p += 2u * f->len;
    CHECK(n == p + 2 && line[p] == ' ' && line[p + 1] == '>');
    check_tight_buffers(f, n);
}

static int printable(const uint8_t *m, size_t n)
{
    size_t i;
    for (i = 0; i < n; i++) {
        if (m[i] < 0x20u || m[i] > 0x7Eu) {
            return 0;
        }
    }
    return 1;
}

/* The first token of a `< ... >` message, as a C string (empty when none). */
static void first_token(const uint8_t *m, size_t n, char *out, size_t cap)
{
    size_t i = 1;
    size_t k = 0;
    out[0] = '\0';
    if (n < 2 || m[0] != '<' || m[n - 1] != '>') {
        return;
    }
    while (i < n - 1 && m[i] == ' ') {
        i++;
    }
    while (i < n - 1 && m[i] != ' ' && k + 1 < cap) {
        out[k++] = (char)m[i++];
    }
    out[k] = '\0';
}

static void one_message(const uint8_t *m, size_t n, int *state)
{
    gs_frame f;
    gs_frame want;
    gs_frame sentinel;
    gs_proto_reply r;
    int before = *state;
    int after;
    gs_proto_result res;
    gs_conn *c = &g_t.conns[0];
    gs_conn *other = &g_t.conns[1];
    uint64_t forwarded;
    int rc;
    char tok0[16];
    int is_send = decode_send(m, n, &want);

    check_format_any(m, n, gs_socketcand_format, check_frame_line);
    memset(&sentinel, 0xA5, sizeof sentinel);
    f = sentinel;
    res = gs_socketcand_parse(state, "can0", (const char *)m, n, &f, &r);
    after = *state;
    CHECK(r.len < GS_PROTO_REPLY_MAX && r.text[r.len] == '\0');
    CHECK((res == GS_PROTO_FRAME) == (is_send && before != GS_SCD_GREETED));
    first_token(m, n, tok0, sizeof tok0);
    if (res == GS_PROTO_FRAME) {
        CHECK(r.len == 0 && after == before);
        check_frame(&f);
        if (f.len > 8u) {
            (void)0; /* fuzz-reach: fd_frame_accepted */
        }
        CHECK(same_frame(&f, &want));
        check_python_can_encoding(&f);
        check_frame_line(&f);
    } else {
        CHECK(memcmp(&f, &sentinel, sizeof f) == 0); /* a refused message leaves no frame */
        if (res == GS_PROTO_REFUSED) {
            CHECK(after == before);
            if (before == GS_SCD_RAW) {
                CHECK(r.len == 0);
            } else if (r.len > 0) {
                CHECK(reply_is(&r, "< error unknown command >") || reply_is(&r, "< error could not open bus >"));
            }
            if (before != GS_SCD_RAW && n <= 255 && n >= 3 && m[0] == '<' && m[n - 1] == '>' &&
                printable(m, n) && strcmp(tok0, "send") != 0 && tok0[0] != '\0') {
                CHECK(r.len > 0); /* a command the server does not take, answered with an error */
            }
        } else {
            CHECK(res == GS_PROTO_DONE);
            if (reply_is(&r, "< echo >")) {
                CHECK(after == before && strcmp(tok0, "echo") == 0);
            } else {
                CHECK(reply_is(&r, "< ok >"));
                CHECK((before == GS_SCD_GREETED && after == GS_SCD_OPEN && strcmp(tok0, "open") == 0) ||
                      (before == GS_SCD_OPEN && after == GS_SCD_RAW && strcmp(tok0, "rawmode") == 0));
            }
        }
    }

    /* the wrapper on a connection without a socket: replies queue, nothing is written; a
     * second client in rawmode (its output to /dev/null) gets each frame forwarded */
    c->state = before;
    c->out_head = 0;
    c->out_len = 0;
    other->out_head = 0;
    other->out_len = 0;
    forwarded = g_t.stats.forwarded;
    g_t.ring_head = 0;
    g_t.ring_len = 0;
    rc = gs_socketcand_line(&g_t, c, (const char *)m, n);
    CHECK((rc == -1) == (res == GS_PROTO_REFUSED) && (rc == 0 || rc == -1));
    CHECK(c->state == after);
    CHECK(c->out_len == r.len && memcmp(c->out + c->out_head, r.text, r.len) == 0);
    CHECK(g_t.ring_len == (res == GS_PROTO_FRAME ? 1u : 0u));
    if (res == GS_PROTO_FRAME) {
        const char *o = other->out + other->out_head;
        CHECK(same_frame(&g_t.ring[g_t.ring_head].frame, &f));
        CHECK(g_t.stats.forwarded == forwarded + 1u);
        CHECK(other->out_len > 10 && memcmp(o, "< frame ", 8) == 0 && memcmp(o + other->out_len - 2, " >", 2) == 0);
    } else {
        CHECK(g_t.stats.forwarded == forwarded && other->out_len == 0);
    }
}

int LLVMFuzzerInitialize(int *argc, char ***argv)
{
    size_t i;
    (void)argc;
    (void)argv;
    memset(&g_t, 0, sizeof g_t);
    g_t.cfg.kind = GS_TRANSPORT_SOCKETCAND;
    g_t.cfg.channel = "can0";
    g_t.listen_fd = -1;
    g_t.dev_fd = -1;
    g_t.pty_slave_fd = -1;
    for (i = 0; i < GS_TR_MAX_CLIENTS; i++) {
        g_t.conns[i].fd = -1;
    }
    g_t.conns[1].fd = open("/dev/null", O_WRONLY);
    CHECK(g_t.conns[1].fd >= 0);
    g_t.conns[1].state = GS_SCD_RAW;
    g_t.conns[1].stream = false; /* a device: written with write(), never closed on EOF */
    return 0;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    int state = GS_SCD_GREETED;
    size_t i = 0;
    while (i <= size) {
        const uint8_t *nl = i < size ? memchr(data + i, '\n', size - i) : NULL;
        size_t end = nl != NULL ? (size_t)(nl - data) : size;
        one_message(data + i, end - i, &state);
        i = end + 1;
    }
    return 0;
}
