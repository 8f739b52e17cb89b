/* SLCAN (LAWICEL ASCII), adapter side: the runtime answers what python-can's slcan client sends
 * (O / L open, C close, S / s / Y bit rate, V / v version, N serial number, F status, Z time
 * stamps; each answered with CR, BEL on an error) and relays frames:
 *   t iii L dd..   standard     T iiiiiiii L dd..  extended
 *   d iii C dd..   FD standard  D iiiiiiii C dd..  FD extended (C the FD DLC code; b / B with
 *   bit-rate switch are taken as d / D)
 * Frames to the host go out only while its channel is open. Remote frames are refused. */
#include <stdio.h>
#include <string.h>

#include "gs_transport.h"

static const uint8_t fd_len[16] = {0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64};

static void reply(gs_transport *t, gs_conn *c, const char *text)
{
    if (!gs_tr_queue(t, c, text, strlen(text))) {
        t->stats.dropped++;
    }
}

static int parse_frame(gs_transport *t, const char *s, size_t n)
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
        return -1;
    }
    if (!fd && code > 8u) {
        return -1;
    }
    f.id = id;
    f.len = fd ? fd_len[code] : (uint8_t)code;
    f.flags = (uint8_t)((ext ? GS_FRAME_EXTENDED : 0u) | (fd ? GS_FRAME_FD : 0u));
    if (n != 2 + idn + 2u * f.len) {
        return -1;
    }
    for (i = 0; i < f.len; i++) {
        uint32_t b;
        if (!gs_hex_field(s + 2 + idn + 2 * i, 2, &b)) {
            return -1;
        }
        f.data[i] = (uint8_t)b;
    }
    if (!gs_frame_len_valid(&f)) {
        return -1;
    }
    gs_tr_push_rx(t, &f, gs_monotonic_ns());
    return 0;
}

int gs_slcan_line(gs_transport *t, gs_conn *c, const char *msg, size_t n)
{
    size_t len = n - 1; /* without the CR */
    int rc = 0;
    if (len == 0) {
        reply(t, c, "\r");
        return 0;
    }
    switch (msg[0]) {
    case 't': case 'T': case 'd': case 'D': case 'b': case 'B':
        rc = parse_frame(t, msg, len);
        if (rc == 0) {
            c->active = true;
        } else {
            reply(t, c, "\a");
        }
        return rc; /* no z / Z acknowledgement: python-can does not wait for one */
    case 'O': case 'L':
        t->slcan_open = true;
        reply(t, c, "\r");
        return 0;
    case 'C':
        t->slcan_open = false;
        reply(t, c, "\r");
        return 0;
    case 'S': case 's': case 'Y': case 'Z': case 'X': case 'W': case 'M': case 'm':
        reply(t, c, "\r");
        return 0;
    case 'V':
        reply(t, c, "V1013\r");
        return 0;
    case 'v':
        reply(t, c, "v1013\r");
        return 0;
    case 'N':
        reply(t, c, "NGS01\r");
        return 0;
    case 'F':
        reply(t, c, "F00\r");
        return 0;
    default:
        reply(t, c, "\a");
        return -1;
    }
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
    for (i = 0; i < f->len && n + 3 < cap; i++) {
        out[n++] = hex[f->data[i] >> 4];
        out[n++] = hex[f->data[i] & 0xFu];
    }
    out[n++] = '\r';
    out[n] = '\0';
    return n;
}
