/* SLCAN (LAWICEL ASCII), adapter side: the runtime answers what python-can's slcan client sends
 * (O / L open, C close, S / s / Y bit rate, V / v version, N serial number, F status, Z time
 * stamps; each answered with CR, BEL on an error) and relays frames:
 *   t iii L dd..   standard     T iiiiiiii L dd..  extended
 *   d iii C dd..   FD standard  D iiiiiiii C dd..  FD extended (C the FD DLC code; b / B with
 *   bit-rate switch are taken as d / D)
 * Frames to the host go out only while its channel is open. Remote frames are refused.
 * gs_slcan_parse is the parse alone (gs_protocol.h); gs_slcan_line adds the connection's part. */
#include <stdio.h>
#include <string.h>

#include "gs_protocol.h"
#include "gs_transport.h"

static const uint8_t fd_len[16] = {0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64};

static void set_reply(gs_proto_reply *r, const char *text)
{
    r->len = strlen(text);
    memcpy(r->text, text, r->len + 1u);
}

static gs_proto_result parse_frame(const char *s, size_t n, gs_frame *out)
{
    gs_frame f;
    bool ext = s[0] == 'T' || s[0] == 'D' || s[0] == 'B';
    bool fd = s[0] == 'd' || s[0] == 'D' || s[0] == 'b' || s[0] == 'B';
    size_t idn = ext ? 8u : 3u;
    uint32_t id;
    uint32_t code;
    size_t i;
    memset(&f, 0, sizeof f);
    if (n < 2 + idn || !gs_hex_field(s + 1, idn, &id) || !gs_hex_field(s + 1 + idn, 1, &code)) {
        return GS_PROTO_REFUSED;
    }
    if (!fd && code > 8u) {
        return GS_PROTO_REFUSED;
    }
    f.id = id;
    f.len = fd ? fd_len[code] : (uint8_t)code;
    f.flags = (uint8_t)((ext ? GS_FRAME_EXTENDED : 0u) | (fd ? GS_FRAME_FD : 0u));
    if (n != 2 + idn + 2u * f.len) {
        return GS_PROTO_REFUSED;
    }
    for (i = 0; i < f.len; i++) {
        uint32_t b;
        if (!gs_hex_field(s + 2 + idn + 2 * i, 2, &b)) {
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

gs_proto_result gs_slcan_parse(bool *open, const char *line, size_t n, gs_frame *f, gs_proto_reply *reply)
{
    gs_proto_result rc;
    reply->len = 0;
    reply->text[0] = '\0';
    if (n == 0) {
        set_reply(reply, "\r");
        return GS_PROTO_DONE;
    }
    switch (line[0]) {
    case 't': case 'T': case 'd': case 'D': case 'b': case 'B':
        rc = parse_frame(line, n, f);
        if (rc != GS_PROTO_FRAME) {
            set_reply(reply, "\a");
        }
        return rc; /* no z / Z acknowledgement: python-can does not wait for one */
    case 'O': case 'L':
        *open = true;
        set_reply(reply, "\r");
        return GS_PROTO_DONE;
    case 'C':
        *open = false;
        set_reply(reply, "\r");
        return GS_PROTO_DONE;
    case 'S': case 's': case 'Y': case 'Z': case 'X': case 'W': case 'M': case 'm':
        set_reply(reply, "\r");
        return GS_PROTO_DONE;
    case 'V':
        set_reply(reply, "V1013\r");
        return GS_PROTO_DONE;
    case 'v':
        set_reply(reply, "v1013\r");
        return GS_PROTO_DONE;
    case 'N':
        set_reply(reply, "NGS01\r");
        return GS_PROTO_DONE;
    case 'F':
        set_reply(reply, "F00\r");
        return GS_PROTO_DONE;
    default:
        set_reply(reply, "\a");
        return GS_PROTO_REFUSED;
    }
}

int gs_slcan_line(gs_transport *t, gs_conn *c, const char *msg, size_t n)
{
    gs_frame f;
    gs_proto_reply r;
    gs_proto_result res = gs_slcan_parse(&t->slcan_open, msg, n > 0 ? n - 1 : 0, &f, &r); /* without the CR */
    if (r.len > 0 && !gs_tr_queue(t, c, r.text, r.len)) {
        t->stats.dropped++;
    }
    if (res == GS_PROTO_FRAME) {
        gs_tr_push_rx(t, &f, gs_monotonic_ns());
        c->active = true;
    }
    return res == GS_PROTO_REFUSED ? -1 : 0;
}

size_t gs_slcan_format(const gs_frame *f, char *out, size_t cap)
{
    static const char hex[] = "0123456789ABCDEF";
    bool ext = (f->flags & GS_FRAME_EXTENDED) != 0u;
    bool fd = (f->flags & GS_FRAME_FD) != 0u;
    unsigned code = f->len;
    int k;
    size_t n;
    size_t i;
    if (fd) {
        for (code = 0; code < 16u && fd_len[code] != f->len; code++) {
        }
    }
    if (ext) {
        k = snprintf(out, cap, "%c%08lX%X", fd ? 'D' : 'T', (unsigned long)f->id, code);
    } else {
        k = snprintf(out, cap, "%c%03lX%X", fd ? 'd' : 't', (unsigned long)f->id, code);
    }
    n = k > 0 ? (size_t)k : 0u;
    if (k < 0 || !gs_frame_len_valid(f) || n + 2u * f->len + 2u > cap) {
        if (cap > 0) {
            out[0] = '\0'; /* a valid frame's whole line or nothing: never a frame cut short */
        }
        return 0;
    }
    for (i = 0; i < f->len; i++) {
        out[n++] = hex[f->data[i] >> 4];
        out[n++] = hex[f->data[i] & 0xFu];
    }
    out[n++] = '\r';
    out[n] = '\0';
    return n;
}
