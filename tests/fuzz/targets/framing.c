/* fuzz-sources: runtime/linux/gs_transport.c runtime/linux/gs_socketcand.c runtime/linux/gs_slcan.c runtime/linux/gs_socketcan.c */
/* fuzz-coverage: runtime/linux/gs_transport.c */
/* fuzz-options: -max_len=4096 */
/* libFuzzer target: the transport's byte stream -> messages splitting (gs_transport.c), for
 * socketcand (`< ... >`) and SLCAN (lines ending in CR), through the real read path: the bytes
 * go into one end of a socket pair whose other end is a connection of a gs_transport, and
 * gs_transport_poll reads and splits them. The connection is a device (no TCP time bounds)
 * already on the bus (socketcand rawmode, SLCAN channel open).
 *
 * Input: byte 0 picks the protocol (bit 0: SLCAN), a repeat count of the rest (bits 1-2: 1, 1,
 * 3 or 17 times, so a message can be much longer than the input: over-long lines), and the
 * chunking (bits 3-6 seed it, bit 7: 24 cuts anywhere, else 24 chunks of 1..17 bytes from the
 * start); the rest is the byte stream, any bytes (NULs, half messages, stray text). It traps
 * unless:
 *  - the stream fed whole and fed in chunks (messages cut anywhere) gives the same frames in
 *    the same order, the same malformed count and (unless a reply had to be dropped for a
 *    full output) the same replies byte for byte: splitting does not depend on how reads fall;
 *  - SLCAN: as many BEL replies as lines refused (an over-long line included);
 *  - every frame taken has its id within 11 / 29 bits and a CAN / CAN FD length (socketcand:
 *    FD exactly above 8 bytes), and there are no more frames than message terminators;
 *  - after the stream, a terminator and one good message always give that frame last: no
 *    input leaves the connection unable to frame the next message.
 */
#include <errno.h>
#include <fcntl.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <unistd.h>

#include "gs_protocol.h"
#include "gs_transport.h"

#include "fuzz_frames.h"
#include "fuzz_input.h"

#define MAX_FRAMES 32768 /* more than the shortest frames 17 x 4096 bytes can hold */
#define MAX_CUTS 24 /* reads per chunked run: enough to cut many messages, few system calls */
#define MAX_REPLY (1u << 20)

typedef struct {
    int init;
    gs_transport t;
    int peer; /* our end of the socket pair: we write the stream, read the replies */
    gs_frame frames[MAX_FRAMES];
    size_t nframes;
    size_t lost; /* frames beyond MAX_FRAMES (counted, not kept) */
    char reply[MAX_REPLY];
    size_t nreply;
} run;

static run g_run[2]; /* static: several MB */
static uint8_t g_stream[17 * 4096 + 64];

static int set_nonblock(int fd)
{
    int fl = fcntl(fd, F_GETFL, 0);
    return fl < 0 ? -1 : fcntl(fd, F_SETFL, fl | O_NONBLOCK);
}

static void run_open(run *r, int slcan)
{
    int sv[2];
    size_t i;
    gs_conn *c;
    if (!r->init) {
        memset(&r->t, 0, sizeof r->t); /* once: the transport is most of a MB of buffers */
        r->t.listen_fd = -1;
        r->t.dev_fd = -1;
        r->t.pty_slave_fd = -1;
        for (i = 0; i < GS_TR_MAX_CLIENTS; i++) {
            r->t.conns[i].fd = -1;
        }
        r->init = 1;
    }
    r->t.cfg.kind = slcan ? GS_TRANSPORT_SLCAN : GS_TRANSPORT_SOCKETCAND;
    r->t.cfg.channel = "can0";
    memset(&r->t.stats, 0, sizeof r->t.stats);
    r->t.ring_head = 0;
    r->t.ring_len = 0;
    r->t.events = 0;
    CHECK(socketpair(AF_UNIX, SOCK_STREAM, 0, sv) == 0);
    CHECK(set_nonblock(sv[0]) == 0 && set_nonblock(sv[1]) == 0);
    c = &r->t.conns[0];
    memset(c, 0, offsetof(gs_conn, out)); /* every field but the output bytes */
    c->fd = sv[0];
    c->stream = false; /* a device: EOF and the TCP time bounds do not apply */
    c->state = GS_SCD_RAW;
    r->t.slcan_open = true;
    r->peer = sv[1];
    r->nframes = 0;
    r->lost = 0;
    r->nreply = 0;
}

static void run_close(run *r)
{
    if (r->t.conns[0].fd >= 0) {
        (void)close(r->t.conns[0].fd);
        r->t.conns[0].fd = -1;
    }
    (void)close(r->peer);
}

/* Take what the transport has: frames out of its ring, replies out of the socket. */
static void drain(run *r)
{
    gs_frame f;
    int64_t t_ns;
    for (;;) {
        ssize_t k = read(r->peer, r->reply + r->nreply, MAX_REPLY - r->nreply);
        if (k <= 0 || r->nreply == MAX_REPLY) {
            break;
        }
        r->nreply += (size_t)k;
    }
    while (gs_transport_recv(&r->t, &f, &t_ns)) {
        if (r->nframes < MAX_FRAMES) {
            r->frames[r->nframes++] = f;
        } else {
            r->lost++;
        }
    }
}

static size_t pending(const run *r)
{
    int n = 0;
    if (r->t.conns[0].fd < 0 || ioctl(r->t.conns[0].fd, FIONREAD, &n) != 0 || n < 0) {
        return 0;
    }
    return (size_t)n;
}

/* Write n bytes (as one write where the socket takes it) and let the transport read them all. */
static void feed(run *r, const uint8_t *p, size_t n)
{
    size_t done = 0;
    int spins = 0;
    while (done < n || pending(r) > 0) {
        if (done < n) {
            ssize_t w = write(r->peer, p + done, n - done);
            if (w > 0) {
                done += (size_t)w;
            } else {
                CHECK(w < 0 && (errno == EAGAIN || errno == EWOULDBLOCK));
            }
        }
        CHECK(gs_transport_poll(&r->t, 0) >= 0);
        drain(r);
        CHECK(r->t.conns[0].fd >= 0); /* a device connection is never dropped for its input */
        CHECK(++spins < 1000000);     /* the transport keeps reading what is there */
    }
}

static void check_frame(const gs_frame *f, int slcan)
{
    CHECK(frame_valid(f));
    CHECK((f->flags & ~(GS_FRAME_EXTENDED | GS_FRAME_FD)) == 0u);
    if (!slcan) {
        CHECK(((f->flags & GS_FRAME_FD) != 0u) == (f->len > 8u));
    }
}

static uint32_t next_rand(uint32_t *s)
{
    uint32_t x = *s;
    x ^= x << 13;
    x ^= x >> 17;
    x ^= x << 5;
    *s = x;
    return x;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static const size_t repeats[4] = {1, 1, 3, 17}; /* 17 x 4096: more than one poll reads */
    static const char scd_tail[] = "> < send 1AB 2 de ad >";
    static const char slc_tail[] = "\rt1AB2DEAD\r";
    int slcan;
    size_t body;
    size_t n = 0;
    size_t i;
    size_t ends = 0;
    uint32_t seed;
    int small;
    size_t cuts[MAX_CUTS];
    size_t ncuts;
    size_t prev;
    run *a = &g_run[0];
    run *b = &g_run[1];
    const char *tail;
    size_t tail_len;
    gs_frame want;

    if (size < 1 || size - 1 > 4096) {
        return 0;
    }
    slcan = (data[0] & 1u) != 0u;
    body = size - 1;
    for (i = 0; i < repeats[(data[0] >> 1) & 3u]; i++) {
        memcpy(g_stream + n, data + 1, body);
        n += body;
    }
    seed = 0x9E3779B9u ^ (uint32_t)((data[0] >> 3) & 0xFu);
    small = (data[0] & 0x80u) == 0u;
    for (i = 0; i < n; i++) {
        ends += g_stream[i] == (slcan ? '\r' : '>');
    }

    run_open(a, slcan);
    run_open(b, slcan);
    feed(a, g_stream, n);
    /* the cuts: small chunks from the start, or cut points anywhere; then the rest at once */
    ncuts = 0;
    for (i = 0; i < MAX_CUTS && n > 0; i++) {
        size_t at = small ? (ncuts > 0 ? cuts[ncuts - 1] : 0u) + 1u + next_rand(&seed) % 17u : next_rand(&seed) % n;
        size_t j = ncuts++;
        for (; j > 0 && cuts[j - 1] > at; j--) {
            cuts[j] = cuts[j - 1];
        }
        cuts[j] = at < n ? at : n;
    }
    for (i = 0, prev = 0; i <= ncuts; i++) {
        size_t at = i < ncuts ? cuts[i] : n;
        feed(b, g_stream + prev, at - prev);
        prev = at;
    }

    CHECK(a->nframes == b->nframes && a->lost == b->lost);
    for (i = 0; i < a->nframes; i++) {
        check_frame(&a->frames[i], slcan);
        CHECK(same_frame(&a->frames[i], &b->frames[i]));
    }
    CHECK(a->nframes + a->lost <= ends);
    if (a->nframes > 0 && n > 255 && a->t.stats.malformed > 0) {
        (void)0; /* fuzz-reach: frames_among_refused_long_input */
    }
    CHECK(a->t.stats.malformed == b->t.stats.malformed);
    if (a->t.stats.dropped == 0 && b->t.stats.dropped == 0) {
        /* (a flood of commands read in one go can fill the connection's output, and its
         * replies are then dropped and counted: a defined reaction that depends on reads) */
        CHECK(a->nreply == b->nreply && memcmp(a->reply, b->reply, a->nreply) == 0);
        if (slcan && a->nreply < MAX_REPLY) {
            /* SLCAN answers every refused line with BEL, once (an over-long one too) */
            size_t bels = 0;
            for (i = 0; i < a->nreply; i++) {
                bels += a->reply[i] == '\a';
            }
            CHECK(bels == a->t.stats.malformed);
        }
    }
    CHECK(a->t.stats.rx_frames == a->nframes + a->lost);

    /* resynchronisation: end whatever was left open, then one good message */
    tail = slcan ? slc_tail : scd_tail;
    tail_len = strlen(tail);
    i = b->nframes + b->lost;
    feed(b, (const uint8_t *)tail, tail_len);
    CHECK(b->nframes + b->lost - i >= 1 && b->nframes + b->lost - i <= 2 && b->lost == 0);
    memset(&want, 0, sizeof want);
    want.id = 0x1ABu;
    want.len = 2;
    want.data[0] = 0xDE;
    want.data[1] = 0xAD;
    CHECK(same_frame(&b->frames[b->nframes - 1], &want));

    run_close(a);
    run_close(b);
    return 0;
}
