/* The transport interface (gs_transport.h): connections, buffers, polling; the protocols
 * themselves are in gs_socketcand.c, gs_slcan.c and gs_socketcan.c. */
#include "gs_transport.h"

#include <arpa/inet.h>
#include <errno.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

int64_t gs_monotonic_ns(void)
{
    struct timespec ts;
    (void)clock_gettime(CLOCK_MONOTONIC, &ts);
    return (int64_t)ts.tv_sec * 1000000000 + (int64_t)ts.tv_nsec;
}

const char *gs_transport_kind_name(gs_transport_kind kind)
{
    switch (kind) {
    case GS_TRANSPORT_SOCKETCAND:
        return "socketcand";
    case GS_TRANSPORT_SLCAN:
        return "slcan";
    case GS_TRANSPORT_SOCKETCAN:
        return "socketcan";
    default:
        return "?";
    }
}

int gs_hex_value(char c)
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

bool gs_hex_field(const char *s, size_t n, uint32_t *v)
{
    size_t i;
    uint32_t x = 0;
    if (n == 0 || n > 8) {
        return false;
    }
    for (i = 0; i < n; i++) {
        int d = gs_hex_value(s[i]);
        if (d < 0) {
            return false;
        }
        x = (x << 4) | (uint32_t)d;
    }
    *v = x;
    return true;
}

/* Classic CAN: 0..8 bytes; CAN FD: the DLC steps 0..8, 12, 16, 20, 24, 32, 48, 64. */
bool gs_frame_len_valid(const gs_frame *f)
{
    uint32_t mask = (f->flags & GS_FRAME_EXTENDED) != 0u ? GS_FRAME_EXT_MASK : GS_FRAME_STD_MASK;
    if ((f->id & ~mask) != 0u) {
        return false;
    }
    if (f->len <= 8u) {
        return true;
    }
    if ((f->flags & GS_FRAME_FD) == 0u) {
        return false;
    }
    switch (f->len) {
    case 12u: case 16u: case 20u: case 24u: case 32u: case 48u: case 64u:
        return true;
    default:
        return false;
    }
}

static void set_err(char *err, size_t errlen, const char *what, const char *detail)
{
    (void)snprintf(err, errlen, "%s: %s", what, detail);
}

static int set_nonblock(int fd)
{
    int fl = fcntl(fd, F_GETFL, 0);
    return fl < 0 ? -1 : fcntl(fd, F_SETFL, fl | O_NONBLOCK);
}

static gs_conn *free_slot(gs_transport *t)
{
    size_t i;
    for (i = 0; i < GS_TR_MAX_CLIENTS; i++) {
        if (t->conns[i].fd < 0) {
            return &t->conns[i];
        }
    }
    return NULL;
}

static void conn_reset(gs_conn *c, int fd, bool stream)
{
    c->fd = fd;
    c->state = 0;
    c->active = false;
    c->skipping = false;
    c->stray = false;
    c->stream = stream;
    c->live_at_ns = 0;
    c->opened_ns = 0;
    c->partial_ns = 0;
    c->full_ns = 0;
    c->in_len = 0;
    c->out_head = 0;
    c->out_len = 0;
    c->dropped = 0;
}

bool gs_tr_is_loopback(const char *host)
{
    struct in_addr a;
    if (strcmp(host, "localhost") == 0) {
        return true;
    }
    return inet_pton(AF_INET, host, &a) == 1 && (ntohl(a.s_addr) >> 24) == 127u;
}

static int open_listener(gs_transport *t, char *err, size_t errlen)
{
    const char *host = t->cfg.listen_host != NULL ? t->cfg.listen_host : "127.0.0.1";
    struct sockaddr_in sa;
    socklen_t sl = (socklen_t)sizeof sa;
    int one = 1;
    int fd;
    if (!gs_tr_is_loopback(host) && !t->cfg.allow_remote) {
        set_err(err, errlen, host, "not a loopback address (the runtime listens on 127.0.0.1 unless --allow-remote is given)");
        return -1;
    }
    memset(&sa, 0, sizeof sa);
    sa.sin_family = AF_INET;
    sa.sin_port = htons(t->cfg.listen_port);
    if (strcmp(host, "localhost") == 0) {
        host = "127.0.0.1";
    }
    if (inet_pton(AF_INET, host, &sa.sin_addr) != 1) {
        set_err(err, errlen, host, "not an IPv4 address");
        return -1;
    }
    fd = socket(AF_INET, SOCK_STREAM, 0);
    if (fd < 0) {
        set_err(err, errlen, "socket", strerror(errno));
        return -1;
    }
    (void)setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, (socklen_t)sizeof one);
    if (bind(fd, (struct sockaddr *)&sa, (socklen_t)sizeof sa) != 0 || listen(fd, GS_TR_BACKLOG) != 0 || set_nonblock(fd) != 0) {
        set_err(err, errlen, host, strerror(errno));
        (void)close(fd);
        return -1;
    }
    (void)getsockname(fd, (struct sockaddr *)&sa, &sl);
    (void)snprintf(t->where, sizeof t->where, "%s:%u", host, (unsigned)ntohs(sa.sin_port));
    t->listen_fd = fd;
    return 0;
}

static int raw_tty(int fd)
{
    struct termios tio;
    if (tcgetattr(fd, &tio) != 0) {
        return -1;
    }
    /* cfmakeraw's effect, spelled out (it is not POSIX) */
    tio.c_iflag &= ~(tcflag_t)(IGNBRK | BRKINT | PARMRK | ISTRIP | INLCR | IGNCR | ICRNL | IXON);
    tio.c_oflag &= ~(tcflag_t)OPOST;
    tio.c_lflag &= ~(tcflag_t)(ECHO | ECHONL | ICANON | ISIG | IEXTEN);
    tio.c_cflag &= ~(tcflag_t)(CSIZE | PARENB);
    tio.c_cflag |= (tcflag_t)(CS8 | CREAD | CLOCAL);
    tio.c_cc[VMIN] = 1;
    tio.c_cc[VTIME] = 0;
    return tcsetattr(fd, TCSANOW, &tio);
}

static int open_slcan_device(gs_transport *t, char *err, size_t errlen)
{
    int fd;
    if (strcmp(t->cfg.device, "pty") == 0) {
        const char *name;
        fd = posix_openpt(O_RDWR | O_NOCTTY);
        if (fd < 0 || grantpt(fd) != 0 || unlockpt(fd) != 0 || (name = ptsname(fd)) == NULL) {
            set_err(err, errlen, "pty", strerror(errno));
            if (fd >= 0) {
                (void)close(fd);
            }
            return -1;
        }
        (void)snprintf(t->where, sizeof t->where, "%s", name);
        t->pty_slave_fd = open(name, O_RDWR | O_NOCTTY);
        if (t->pty_slave_fd < 0 || raw_tty(t->pty_slave_fd) != 0) {
            set_err(err, errlen, name, strerror(errno));
            (void)close(fd);
            return -1;
        }
    } else {
        fd = open(t->cfg.device, O_RDWR | O_NOCTTY);
        if (fd < 0) {
            set_err(err, errlen, t->cfg.device, strerror(errno));
            return -1;
        }
        if (isatty(fd) && raw_tty(fd) != 0) {
            set_err(err, errlen, t->cfg.device, strerror(errno));
            (void)close(fd);
            return -1;
        }
        (void)snprintf(t->where, sizeof t->where, "%s", t->cfg.device);
    }
    if (set_nonblock(fd) != 0) {
        set_err(err, errlen, t->where, strerror(errno));
        (void)close(fd);
        return -1;
    }
    conn_reset(&t->conns[0], fd, false);
    return 0;
}

int gs_transport_open(gs_transport *t, const gs_transport_config *cfg, char *err, size_t errlen)
{
    size_t i;
    memset(t, 0, sizeof *t);
    t->cfg = *cfg;
    t->listen_fd = -1;
    t->dev_fd = -1;
    t->pty_slave_fd = -1;
    for (i = 0; i < GS_TR_MAX_CLIENTS; i++) {
        conn_reset(&t->conns[i], -1, true);
    }
    if (t->cfg.channel == NULL) {
        t->cfg.channel = "can0";
    }
    t->accept_credit_ns = (int64_t)GS_TR_ACCEPT_BURST * (1000000000 / GS_TR_ACCEPT_PER_S);
    t->accept_at_ns = gs_monotonic_ns();
    switch (cfg->kind) {
    case GS_TRANSPORT_SOCKETCAND:
        return open_listener(t, err, errlen);
    case GS_TRANSPORT_SLCAN:
        return cfg->device != NULL ? open_slcan_device(t, err, errlen) : open_listener(t, err, errlen);
    case GS_TRANSPORT_SOCKETCAN:
        return gs_socketcan_open(t, err, errlen);
    default:
        set_err(err, errlen, "transport", "unknown kind");
        return -1;
    }
}

void gs_tr_push_rx(gs_transport *t, const gs_frame *f, int64_t t_ns)
{
    gs_rx_entry *e;
    if (t->ring_len == GS_TR_RX_RING) {
        t->stats.dropped++; /* the runtime fell behind by a whole ring: lose the newest */
        t->stats.dropped_ring++;
        return;
    }
    e = &t->ring[(t->ring_head + t->ring_len) % GS_TR_RX_RING];
    e->frame = *f;
    e->t_ns = t_ns;
    t->ring_len++;
    t->stats.rx_frames++;
}

bool gs_transport_recv(gs_transport *t, gs_frame *f, int64_t *t_ns)
{
    if (t->ring_len == 0) {
        return false;
    }
    *f = t->ring[t->ring_head].frame;
    *t_ns = t->ring[t->ring_head].t_ns;
    t->ring_head = (t->ring_head + 1) % GS_TR_RX_RING;
    t->ring_len--;
    return true;
}

/* Append to c's output buffer (false: no room). */
static bool queue_bytes(gs_conn *c, const char *text, size_t n)
{
    if (n > GS_TR_OUT_BUF - c->out_len) {
        return false;
    }
    if (c->out_head + c->out_len + n > GS_TR_OUT_BUF) {
        memmove(c->out, c->out + c->out_head, c->out_len);
        c->out_head = 0;
    }
    memcpy(c->out + c->out_head + c->out_len, text, n);
    c->out_len += n;
    return true;
}

/* A frame for c was dropped: its stall clock starts (a write that makes progress stops it). */
static void note_full(gs_conn *c)
{
    if (c->full_ns == 0) {
        c->full_ns = gs_monotonic_ns();
    }
}

/* What the protocols queue (replies, other clients' frames forwarded) goes in only below
 * GS_TR_FORWARD_LIMIT; the runtime's own frames (gs_transport_send) may use the whole buffer. */
bool gs_tr_queue(gs_transport *t, gs_conn *c, const char *text, size_t n)
{
    if (c->out_len + n > GS_TR_FORWARD_LIMIT || !queue_bytes(c, text, n)) {
        t->stats.dropped_forward++;
        note_full(c);
        return false;
    }
    return true;
}

void gs_tr_drop_conn(gs_transport *t, gs_conn *c)
{
    if (c->fd < 0) {
        return;
    }
    if (c->active) {
        t->events |= GS_TR_EVENT_PEER_LOST;
    }
    t->stats.clients_lost++;
    if (t->cfg.kind == GS_TRANSPORT_SLCAN) {
        t->slcan_open = false;
    }
    (void)close(c->fd);
    conn_reset(c, -1, true);
}

static void flush_conn(gs_transport *t, gs_conn *c, int64_t now)
{
    while (c->fd >= 0 && c->out_len > 0 && now >= c->live_at_ns) {
        ssize_t w = c->stream ? send(c->fd, c->out + c->out_head, c->out_len, MSG_NOSIGNAL)
                              : write(c->fd, c->out + c->out_head, c->out_len);
        if (w > 0) {
            c->full_ns = 0;
            c->out_head += (size_t)w;
            c->out_len -= (size_t)w;
            if (c->out_len == 0) {
                c->out_head = 0;
            }
        } else if (w < 0 && (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR)) {
            return;
        } else {
            if (c->stream) {
                gs_tr_drop_conn(t, c);
            } else {
                t->events |= GS_TR_EVENT_ERROR;
            }
            return;
        }
    }
}

void gs_transport_flush(gs_transport *t)
{
    size_t i;
    int64_t now = gs_monotonic_ns();
    for (i = 0; i < GS_TR_MAX_CLIENTS; i++) {
        flush_conn(t, &t->conns[i], now);
    }
}

static void handle_message(gs_transport *t, gs_conn *c, const char *msg, size_t n)
{
    int rc = t->cfg.kind == GS_TRANSPORT_SOCKETCAND ? gs_socketcand_line(t, c, msg, n) : gs_slcan_line(t, c, msg, n);
    if (rc < 0) {
        t->stats.malformed++;
        t->events |= GS_TR_EVENT_MALFORMED;
    }
}

/* Split the byte stream into messages: socketcand's `< ... >`, SLCAN's lines ending in CR. */
static void feed(gs_transport *t, gs_conn *c, const char *buf, size_t n, int64_t now)
{
    size_t i;
    bool scd = t->cfg.kind == GS_TRANSPORT_SOCKETCAND;
    for (i = 0; i < n && c->fd >= 0; i++) {
        char ch = buf[i];
        bool end = scd ? ch == '>' : ch == '\r';
        if (c->skipping) {
            c->skipping = !end;
            c->partial_ns = end ? 0 : c->partial_ns;
            continue;
        }
        if (scd && c->in_len == 0 && ch != '<') {
            bool space = ch == ' ' || ch == '\n' || ch == '\r' || ch == '\t';
            if (!space && !c->stray) {
                handle_message(t, c, &ch, 1); /* stray text outside a message: refused, once a run */
            }
            c->stray = !space;
            continue;
        }
        c->stray = false;
        if (!scd && c->in_len == 0 && ch == '\n') {
            continue; /* tolerate CR LF */
        }
        if (c->in_len == GS_TR_IN_BUF - 1) {
            c->in_len = 0; /* longer than any message the protocol has: refuse it whole */
            c->skipping = !end;
            c->partial_ns = end ? 0 : c->partial_ns;
            t->stats.malformed++;
            t->stats.overlong++;
            t->events |= GS_TR_EVENT_MALFORMED;
            if (!scd && !gs_tr_queue(t, c, "\a", 1)) {
                t->stats.dropped++; /* SLCAN answers every refused line with BEL, this one too */
            }
            continue;
        }
        if (c->in_len == 0) {
            c->partial_ns = now; /* a message begins: it must end within GS_TR_PARTIAL_NS */
        }
        c->in[c->in_len++] = ch;
        if (end) {
            size_t len = c->in_len;
            c->in[len] = '\0';
            c->in_len = 0;
            c->partial_ns = 0;
            handle_message(t, c, c->in, len);
        }
    }
}

static void read_conn(gs_transport *t, gs_conn *c)
{
    char buf[4096];
    size_t ring_at_start = t->ring_len;
    size_t bytes = 0;
    int64_t now = gs_monotonic_ns();
    for (;;) {
        /* read no more than the ring can take, and no more than this connection's share of
         * it (6 bytes: the shortest SLCAN frame): the rest waits in the kernel and TCP slows
         * the sender down instead of frames being lost or the other peers starved */
        size_t mine = t->ring_len - ring_at_start;
        size_t share = mine < GS_TR_RX_SHARE ? GS_TR_RX_SHARE - mine : 0u;
        size_t free_frames = GS_TR_RX_RING - t->ring_len;
        size_t room = (share < free_frames ? share : free_frames) * 6u;
        ssize_t r;
        if (room > GS_TR_READ_MAX - bytes) {
            room = GS_TR_READ_MAX - bytes; /* garbage makes no frames: bound the bytes too */
        }
        if (room == 0) {
            return;
        }
        r = read(c->fd, buf, room < sizeof buf ? room : sizeof buf);
#ifdef TCP_QUICKACK
        if (c->stream) {
            /* ack at once (Linux clears this after each read): a client that sends a tick's
             * frames as separate small writes otherwise waits out Nagle against our delayed
             * ack, 40 ms, before its SYNC leaves */
            int one = 1;
            (void)setsockopt(c->fd, IPPROTO_TCP, TCP_QUICKACK, &one, (socklen_t)sizeof one);
        }
#endif
        if (r > 0) {
            bytes += (size_t)r;
            feed(t, c, buf, (size_t)r, now);
            if (c->fd < 0) {
                return;
            }
        } else if (r < 0 && (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR)) {
            return;
        } else {
            if (c->stream) {
                gs_tr_drop_conn(t, c); /* EOF or reset */
            } else if (r < 0) {
                t->events |= GS_TR_EVENT_ERROR;
            }
            return;
        }
    }
}

/* The accept-rate bucket: true if a connection may be accepted now. */
static bool accept_allowed(gs_transport *t, int64_t now)
{
    const int64_t per = 1000000000 / GS_TR_ACCEPT_PER_S;
    t->accept_credit_ns += now - t->accept_at_ns;
    t->accept_at_ns = now;
    if (t->accept_credit_ns > (int64_t)GS_TR_ACCEPT_BURST * per) {
        t->accept_credit_ns = (int64_t)GS_TR_ACCEPT_BURST * per;
    }
    if (t->accept_credit_ns < per) {
        return false;
    }
    t->accept_credit_ns -= per;
    return true;
}

/* Refuse a connection: the protocol's error reply (socketcand `< error ... >`, SLCAN BEL) and
 * close, so the client fails at once instead of waiting for a greeting. */
static void refuse(gs_transport *t, int fd, const char *why)
{
    char msg[96];
    int k = t->cfg.kind == GS_TRANSPORT_SOCKETCAND ? snprintf(msg, sizeof msg, "< error %s >", why)
                                                   : snprintf(msg, sizeof msg, "\a");
    if (k > 0) {
        (void)send(fd, msg, (size_t)k, MSG_NOSIGNAL | MSG_DONTWAIT);
    }
    (void)close(fd);
}

static void accept_clients(gs_transport *t)
{
    int k;
    /* at most a backlog's worth per poll: a connection storm cannot hold the loop */
    for (k = 0; k < GS_TR_BACKLOG; k++) {
        int one = 1;
        int sndbuf = 65536;
        gs_conn *c;
        int64_t now;
        int fd = accept(t->listen_fd, NULL, NULL);
        if (fd < 0) {
            return;
        }
        now = gs_monotonic_ns();
        c = free_slot(t);
        /* SLCAN is point to point: one host at a time */
        if (c == NULL || (t->cfg.kind == GS_TRANSPORT_SLCAN && c != &t->conns[0])) {
            t->stats.refused_full++;
            refuse(t, fd, "too many clients");
            continue;
        }
        if (!accept_allowed(t, now)) {
            t->stats.refused_rate++;
            refuse(t, fd, "too many connections per second");
            continue;
        }
        if (set_nonblock(fd) != 0) {
            (void)close(fd);
            continue;
        }
        (void)setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, (socklen_t)sizeof one);
        /* a bounded kernel queue too: a peer that stops reading costs frames, not latency */
        (void)setsockopt(fd, SOL_SOCKET, SO_SNDBUF, &sndbuf, (socklen_t)sizeof sndbuf);
        conn_reset(c, fd, true);
        c->opened_ns = now;
        t->stats.clients_accepted++;
        if (t->cfg.kind == GS_TRANSPORT_SOCKETCAND) {
            gs_socketcand_greet(t, c);
        }
    }
}

/* socketcand: in rawmode; SLCAN: the channel open. */
static bool on_bus(const gs_transport *t, const gs_conn *c)
{
    return t->cfg.kind == GS_TRANSPORT_SOCKETCAND ? c->state == 2 : t->slcan_open;
}

/* Close the TCP connections past a time bound (handshake, unfinished message, stalled reader). */
static void enforce_bounds(gs_transport *t, int64_t now)
{
    size_t i;
    for (i = 0; i < GS_TR_MAX_CLIENTS; i++) {
        gs_conn *c = &t->conns[i];
        if (c->fd < 0 || !c->stream) {
            continue;
        }
        if (!on_bus(t, c) && now - c->opened_ns > GS_TR_HANDSHAKE_NS) {
            t->stats.closed_handshake++;
            gs_tr_drop_conn(t, c);
        } else if (c->partial_ns != 0 && now - c->partial_ns > GS_TR_PARTIAL_NS) {
            t->stats.closed_partial++;
            gs_tr_drop_conn(t, c);
        } else if (c->full_ns != 0 && now - c->full_ns > GS_TR_STALL_NS) {
            t->stats.closed_stalled++;
            gs_tr_drop_conn(t, c);
        }
    }
}

int gs_transport_poll(gs_transport *t, int timeout_ms)
{
    struct pollfd pfd[GS_TR_MAX_CLIENTS + 2];
    gs_conn *who[GS_TR_MAX_CLIENTS + 2];
    nfds_t n = 0;
    size_t i;
    int64_t now = gs_monotonic_ns();
    int rc;
    if (t->listen_fd >= 0) {
        pfd[n].fd = t->listen_fd;
        pfd[n].events = POLLIN;
        who[n++] = NULL;
    }
    if (t->dev_fd >= 0) {
        pfd[n].fd = t->dev_fd;
        pfd[n].events = POLLIN;
        who[n++] = NULL;
    }
    for (i = 0; i < GS_TR_MAX_CLIENTS; i++) {
        gs_conn *c = &t->conns[i];
        if (c->fd < 0) {
            continue;
        }
        pfd[n].fd = c->fd;
        pfd[n].events = t->ring_len < GS_TR_RX_RING ? POLLIN : 0;
        if (c->out_len > 0) {
            if (now >= c->live_at_ns) {
                pfd[n].events |= POLLOUT;
            } else {
                int64_t wait_ms = (c->live_at_ns - now) / 1000000 + 1;
                if (timeout_ms < 0 || wait_ms < timeout_ms) {
                    timeout_ms = (int)wait_ms; /* wake when its grace ends to flush */
                }
            }
        }
        who[n++] = c;
    }
    rc = poll(pfd, n, timeout_ms);
    if (rc < 0) {
        if (errno == EINTR) {
            return (int)t->ring_len;
        }
        t->events |= GS_TR_EVENT_ERROR;
        return -1;
    }
    for (i = 0; i < (size_t)n; i++) {
        short re = pfd[i].revents;
        if (re == 0) {
            continue;
        }
        if (who[i] == NULL) {
            if (pfd[i].fd == t->listen_fd) {
                accept_clients(t);
            } else if (gs_socketcan_read(t) < 0) {
                t->events |= GS_TR_EVENT_ERROR;
            }
            continue;
        }
        if ((re & (POLLIN | POLLHUP | POLLERR)) != 0) {
            read_conn(t, who[i]);
        }
    }
    enforce_bounds(t, gs_monotonic_ns());
    gs_transport_flush(t);
    return (int)t->ring_len;
}

bool gs_transport_send(gs_transport *t, const gs_frame *f)
{
    char line[GS_TR_IN_BUF];
    size_t n;
    size_t i;
    bool any = false;
    if (!gs_frame_len_valid(f)) {
        return false;
    }
    t->stats.tx_frames++;
    if (t->cfg.kind == GS_TRANSPORT_SOCKETCAN) {
        if (!gs_socketcan_write(t, f)) {
            t->stats.dropped++;
            return false;
        }
        return true;
    }
    n = t->cfg.kind == GS_TRANSPORT_SOCKETCAND ? gs_socketcand_format(f, line, sizeof line) : gs_slcan_format(f, line, sizeof line);
    for (i = 0; i < GS_TR_MAX_CLIENTS; i++) {
        gs_conn *c = &t->conns[i];
        if (c->fd < 0 || !on_bus(t, c)) {
            continue;
        }
        if (queue_bytes(c, line, n)) {
            any = true;
        } else {
            c->dropped++;
            t->stats.dropped++;
            t->stats.dropped_out++;
            note_full(c);
        }
    }
    gs_transport_flush(t);
    return any;
}

int gs_transport_peers(const gs_transport *t)
{
    int n = 0;
    size_t i;
    if (t->cfg.kind == GS_TRANSPORT_SOCKETCAN) {
        return t->dev_fd >= 0 ? 1 : 0;
    }
    for (i = 0; i < GS_TR_MAX_CLIENTS; i++) {
        const gs_conn *c = &t->conns[i];
        if (c->fd >= 0 && on_bus(t, c)) {
            n++;
        }
    }
    return n;
}

uint32_t gs_transport_take_events(gs_transport *t)
{
    uint32_t e = t->events;
    t->events = 0;
    return e;
}

void gs_transport_close(gs_transport *t)
{
    size_t i;
    gs_transport_flush(t);
    for (i = 0; i < GS_TR_MAX_CLIENTS; i++) {
        if (t->conns[i].fd >= 0) {
            if (t->conns[i].stream) {
                (void)shutdown(t->conns[i].fd, SHUT_WR);
            }
            (void)close(t->conns[i].fd);
            t->conns[i].fd = -1;
        }
    }
    if (t->listen_fd >= 0) {
        (void)close(t->listen_fd);
        t->listen_fd = -1;
    }
    if (t->dev_fd >= 0) {
        (void)close(t->dev_fd);
        t->dev_fd = -1;
    }
    if (t->pty_slave_fd >= 0) {
        (void)close(t->pty_slave_fd);
        t->pty_slave_fd = -1;
    }
}
