/* Driver of the pure protocol parsers (hw_runtime/linux/gs_protocol.h) for
 * tests/test_protocol_parsers.py: one case a line on stdin, one result a line on stdout.
 *
 *   in:  scd STATE HEX      a socketcand message (its bytes in hex) in connection state 0..2
 *        slcan OPEN HEX     an SLCAN line without its CR, channel open 0 / 1
 *   out: RESULT STATE REPLY [ID FLAGS LEN DATA SCDLINE SLCANLINE]
 *        RESULT -1 refused, 0 command, 1 frame; STATE the state (or open) after; REPLY, DATA and
 *        the runtime's socketcand `< frame >` and SLCAN lines for the frame in hex ("-": empty);
 *        ID and FLAGS in hex, LEN decimal.
 * A bad input line prints "bad input" and exits 2.
 */
#include <stdio.h>
#include <string.h>

#include "gs_protocol.h"
#include "gs_transport.h"

static void put_hex(const char *p, size_t n)
{
    size_t i;
    if (n == 0) {
        (void)fputs("-", stdout);
    }
    for (i = 0; i < n; i++) {
        (void)printf("%02X", (unsigned)(unsigned char)p[i]);
    }
}

static int from_hex(const char *s, char *out, size_t cap, size_t *n)
{
    size_t len = strlen(s);
    size_t i;
    *n = 0;
    if (strcmp(s, "-") == 0) {
        return 0;
    }
    if (len % 2u != 0u || len / 2u > cap) {
        return -1;
    }
    for (i = 0; i < len; i += 2) {
        int hi = gs_hex_value(s[i]);
        int lo = gs_hex_value(s[i + 1]);
        if (hi < 0 || lo < 0) {
            return -1;
        }
        out[(*n)++] = (char)(hi * 16 + lo);
    }
    return 0;
}

int main(void)
{
    char line[8192];
    while (fgets(line, sizeof line, stdin) != NULL) {
        char kind[8];
        int state;
        char hex[8000];
        char msg[4000];
        size_t n;
        gs_frame f;
        gs_proto_reply r;
        gs_proto_result res;
        if (sscanf(line, "%7s %d %7999s", kind, &state, hex) != 3 || from_hex(hex, msg, sizeof msg, &n) != 0) {
            (void)puts("bad input");
            return 2;
        }
        memset(&f, 0, sizeof f);
        if (strcmp(kind, "scd") == 0) {
            res = gs_socketcand_parse(&state, "can0", msg, n, &f, &r);
        } else if (strcmp(kind, "slcan") == 0) {
            bool open = state != 0;
            res = gs_slcan_parse(&open, msg, n, &f, &r);
            state = open ? 1 : 0;
        } else {
            (void)puts("bad input");
            return 2;
        }
        (void)printf("%d %d ", (int)res, state);
        put_hex(r.text, r.len);
        if (res == GS_PROTO_FRAME) {
            char out[GS_TR_IN_BUF];
            size_t k;
            (void)printf(" %lX %X %u ", (unsigned long)f.id, (unsigned)f.flags, (unsigned)f.len);
            put_hex((const char *)f.data, f.len);
            (void)fputs(" ", stdout);
            k = gs_socketcand_format(&f, out, sizeof out);
            put_hex(out, k);
            (void)fputs(" ", stdout);
            k = gs_slcan_format(&f, out, sizeof out);
            put_hex(out, k);
        }
        (void)fputs("\n", stdout);
    }
    return 0;
}
