/* The socketcand text protocol, server side, rawmode only: what python-can's socketcand client
 * speaks. Handshake (each reply its own message, as the client reads them one recv at a time):
 *   server `< hi >`; client `< open CHANNEL >` -> `< ok >`; client `< rawmode >` -> `< ok >`.
 * Then the client sends `< send ID LEN B0 B1 ... >` (ID in hex, 3 digits standard, more
 * extended; LEN and each byte in hex) and receives `< frame ID SECS.USECS DATA >` (ID 3 or 8
 * hex digits, DATA the bytes run together, as the socketcand daemon writes them).
 * A send with a bad id, length or byte is refused (counted, nothing forwarded).
 * gs_socketcand_parse is the parse alone (gs_protocol.h); gs_socketcand_line adds the
 * connection's part: the receive ring, forwarding, the reply queued and flushed. */
#include <stdio.h>
#include <string.h>
#include <time.h>

#include "gs_protocol.h"
#include "gs_transport.h"

#define MAX_TOKENS 72

static void set_reply(gs_proto_reply *r, const char *text)
{
    r->len = strlen(text);
    memcpy(r->text, text, r->len + 1u);
}

/* Parse 1..maxdigits hex digits (the whole token) into *v. */
static bool parse_hex(const char *s, size_t maxdigits, uint32_t *v)
{
    size_t n = strlen(s);
    return n <= maxdigits && gs_hex_field(s, n, v);
}

static gs_proto_result parse_send(char **tok, size_t ntok, gs_frame *out)
{
    gs_frame f;
    uint32_t id;
    uint32_t len;
    size_t i;
    if (ntok < 3 || !parse_hex(tok[1], 8, &id) || !parse_hex(tok[2], 2, &len) || len > GS_FRAME_MAX_LEN ||
        ntok != 3 + (size_t)len) {
        return GS_PROTO_REFUSED;
    }
    memset(&f, 0, sizeof f);
    f.id = id;
    f.len = (uint8_t)len;
    f.flags = (uint8_t)((strlen(tok[1]) > 3 ? GS_FRAME_EXTENDED : 0u) | (len > 8u ? GS_FRAME_FD : 0u));
    for (i = 0; i < len; i++) {
        uint32_t b;
        if (!parse_hex(tok[3 + i], 2, &b)) {
            return GS_PROTO_REFUSED;
        }
        f.data[i] = (uint8_t)b;
    }
    if (!gs_frame_len_valid(&f)) {
        return GS_PROTO_REFUSED;
    }
    *out = f;
    return GS_PROTO_FRAME;
}

gs_proto_result gs_socketcand_parse(int *state, const char *channel, const char *msg, size_t n, gs_frame *f,
                                    gs_proto_reply *reply)
{
    char buf[GS_PROTO_MSG_MAX + 1u];
    char *tok[MAX_TOKENS];
    size_t ntok = 0;
    size_t i;
    char *p;
    reply->len = 0;
    reply->text[0] = '\0';
    if (n < 3 || n > GS_PROTO_MSG_MAX || msg[0] != '<' || msg[n - 1] != '>') {
        return GS_PROTO_REFUSED;
    }
    for (i = 0; i < n; i++) {
        /* printable text only: a NUL would end the tokens early, and the message would be
         * taken with what follows the NUL unread */
        if ((unsigned char)msg[i] < 0x20u || (unsigned char)msg[i] > 0x7Eu) {
            return GS_PROTO_REFUSED;
        }
    }
    memcpy(buf, msg + 1, n - 2);
    buf[n - 2] = '\0';
    for (p = buf; *p != '\0';) {
        while (*p == ' ') {
            p++;
        }
        if (*p == '\0') {
            break;
        }
        if (ntok == MAX_TOKENS) {
            break; /* more tokens than any message has: no command matches, a send has too many */
        }
        tok[ntok++] = p;
        while (*p != ' ' && *p != '\0') {
            p++;
        }
        if (*p == ' ') {
            *p++ = '\0';
        }
    }
    if (ntok == 0) {
        return GS_PROTO_REFUSED;
    }
    if (strcmp(tok[0], "send") == 0 && *state != GS_SCD_GREETED) {
        return parse_send(tok, ntok, f);
    }
    if (strcmp(tok[0], "open") == 0 && ntok == 2 && *state == GS_SCD_GREETED) {
        if (strcmp(tok[1], channel) != 0) {
            set_reply(reply, "< error could not open bus >");
            return GS_PROTO_REFUSED;
        }
        *state = GS_SCD_OPEN;
        set_reply(reply, "< ok >");
        return GS_PROTO_DONE;
    }
    if (strcmp(tok[0], "rawmode") == 0 && ntok == 1 && *state == GS_SCD_OPEN) {
        *state = GS_SCD_RAW;
        set_reply(reply, "< ok >");
        return GS_PROTO_DONE;
    }
    if (strcmp(tok[0], "echo") == 0 && ntok == 1) {
        set_reply(reply, "< echo >");
        return GS_PROTO_DONE;
    }
    if (*state != GS_SCD_RAW) {
        set_reply(reply, "< error unknown command >"); /* in rawmode such a line would break the client */
    }
    return GS_PROTO_REFUSED;
}

static void reply(gs_transport *t, gs_conn *c, const gs_proto_reply *r)
{
    if (!gs_tr_queue(t, c, r->text, r->len)) {
        t->stats.dropped++;
    }
    gs_transport_flush(t);
}

void gs_socketcand_greet(gs_transport *t, gs_conn *c)
{
    gs_proto_reply r;
    c->state = GS_SCD_GREETED;
    set_reply(&r, "< hi >");
    reply(t, c, &r);
}

/* A client's frame: to the runtime, and to every other client as on a bus. */
static void take_frame(gs_transport *t, gs_conn *c, const gs_frame *f)
{
    char line[GS_TR_IN_BUF];
    size_t n;
    size_t i;
    int64_t now = gs_monotonic_ns();
    c->active = true;
    c->live_at_ns = now; /* it has read our `< ok >`: frames may follow at once */
    gs_tr_push_rx(t, f, now);
    n = gs_socketcand_format(f, line, sizeof line);
    for (i = 0; i < GS_TR_MAX_CLIENTS; i++) {
        gs_conn *o = &t->conns[i];
        if (o == c || o->fd < 0 || o->state != GS_SCD_RAW) {
            continue;
        }
        if (gs_tr_queue(t, o, line, n)) {
            t->stats.forwarded++;
        } else {
            o->dropped++;
            t->stats.dropped++;
        }
    }
}

int gs_socketcand_line(gs_transport *t, gs_conn *c, const char *msg, size_t n)
{
    gs_frame f;
    gs_proto_reply r;
    int before = c->state;
    gs_proto_result res = gs_socketcand_parse(&c->state, t->cfg.channel, msg, n, &f, &r);
    if (r.len > 0) {
        reply(t, c, &r);
    }
    if (res == GS_PROTO_FRAME) {
        take_frame(t, c, &f);
    } else if (c->state == GS_SCD_RAW && before != GS_SCD_RAW) {
        /* The client reads `< ok >` with one recv and compares it whole: frames sent right
         * behind it could share that recv, so hold them a moment (or until it sends). */
        c->live_at_ns = gs_monotonic_ns() + GS_TR_GRACE_NS;
    }
    return res == GS_PROTO_REFUSED ? -1 : 0;
}

size_t gs_socketcand_format(const gs_frame *f, char *out, size_t cap)
{
    static const char hex[] = "0123456789ABCDEF";
    struct timespec ts;
    int k;
    size_t n;
    size_t i;
    (void)clock_gettime(CLOCK_REALTIME, &ts);
    if ((f->flags & GS_FRAME_EXTENDED) != 0u) {
        k = snprintf(out, cap, "< frame %08lX %ld.%06ld ", (unsigned long)f->id, (long)ts.tv_sec, (long)(ts.tv_nsec / 1000));
    } else {
        k = snprintf(out, cap, "< frame %03lX %ld.%06ld ", (unsigned long)f->id, (long)ts.tv_sec, (long)(ts.tv_nsec / 1000));
    }
    n = k > 0 ? (size_t)k : 0u;
    if (k < 0 || !gs_frame_len_valid(f) || n + 2u * f->len + 3u > cap) {
        if (cap > 0) {
            out[0] = '\0'; /* a valid frame's whole line or nothing: never a frame cut short */
        }
        return 0;
    }
    for (i = 0; i < f->len; i++) {
        out[n++] = hex[f->data[i] >> 4];
        out[n++] = hex[f->data[i] & 0xFu];
    }
    out[n++] = ' ';
    out[n++] = '>';
    out[n] = '\0';
    return n;
}
