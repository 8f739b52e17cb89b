/* One transport interface for the Linux port, three backends behind it:
 *
 *  - socketcand: a server of the socketcand text protocol (rawmode) that stock python-can
 *    `interface="socketcand"` connects to; several clients, each client's frames go to the
 *    runtime and to the other clients, as on a bus;
 *  - slcan: the adapter side of the SLCAN (LAWICEL) serial protocol, over a serial device, a
 *    pty the runtime creates, or one TCP connection (python-can `interface="slcan"`);
 *  - socketcan: a raw AF_CAN socket on a Linux CAN interface (classic and FD frames).
 *
 * Everything is non-blocking and bounded: frames come in through a fixed ring, go out through
 * fixed per-connection buffers, and a peer that does not read loses frames (counted in
 * `dropped`) instead of ever blocking the tick. Nothing is allocated after gs_transport_open.
 * Not thread-safe: one thread calls every function.
 */
#ifndef GS_TRANSPORT_H
#define GS_TRANSPORT_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "gs_frame.h"

/* Limits: what one peer, hostile or broken, can cost the tick and the other peers (each
 * reaction is counted and printed in gaitspec-rt's exit report; docs/runtime.md, "Hostile and
 * broken clients"). Everything below is static storage sized by these. */
#define GS_TR_MAX_CLIENTS 8  /* connections served at once: one more is refused with an error
                              * reply, so a crowd of clients cannot grow the poll set or memory */
#define GS_TR_IN_BUF 256     /* longest protocol message accepted (a 64-byte FD send is ~220): a
                              * longer one (a 1 MB line) is refused whole, skipped to its end */
#define GS_TR_OUT_BUF 65536  /* per connection: ~400 frames of backlog for a slow reader */
#define GS_TR_FORWARD_LIMIT (GS_TR_OUT_BUF / 2) /* other clients' frames are forwarded to a
                              * connection only while its backlog is below this: a flood
                              * forwarded never crowds out the runtime's own commands and status */
#define GS_TR_RX_RING 2048   /* frames received and not yet taken by the runtime */
#define GS_TR_RX_SHARE (GS_TR_RX_RING / GS_TR_MAX_CLIENTS) /* frames one connection may add to
                              * the ring per poll: a flooding peer waits in TCP, never starves
                              * the others' sensor frames */
#define GS_TR_READ_MAX 65536 /* bytes read from one connection per poll: a sender of garbage at
                              * loopback speed cannot hold the loop past the tick */
#define GS_TR_ACCEPT_PER_S 200 /* connections accepted per second (bucket of GS_TR_ACCEPT_BURST):
                              * beyond it a connection is refused at once (error reply, closed), so
                              * a connect/disconnect storm costs two system calls a connection */
#define GS_TR_ACCEPT_BURST 16
#define GS_TR_BACKLOG 16     /* the listen queue; the kernel refuses what does not fit */
#define GS_TR_HANDSHAKE_NS 2000000000 /* a connection must be on the bus (socketcand rawmode,
                              * SLCAN channel open) within 2 s, else it is closed: silent
                              * connections cannot hold the slots */
#define GS_TR_PARTIAL_NS 1000000000 /* a message begun must end within 1 s (TCP delivers one in
                              * microseconds): a peer stuck mid-message is closed */
#define GS_TR_STALL_NS 2000000000 /* a peer whose frames are being dropped (its output full) and
                              * that takes no byte for 2 s is closed: a reader that never reads
                              * costs a slot for that long, never the tick */
#define GS_TR_GRACE_NS 50000000 /* socketcand: hold frames this long after the rawmode `< ok >` */

typedef enum { GS_TRANSPORT_SOCKETCAND = 0, GS_TRANSPORT_SLCAN = 1, GS_TRANSPORT_SOCKETCAN = 2 } gs_transport_kind;

typedef struct {
    gs_transport_kind kind;
    const char *listen_host; /* TCP servers (socketcand, slcan over TCP): address, default 127.0.0.1 */
    uint16_t listen_port;    /* 0: the kernel picks a free port (see gs_transport.where) */
    bool allow_remote;       /* required to listen on anything but a loopback address */
    const char *device;      /* slcan: serial device path, or "pty"; NULL: slcan over TCP */
    const char *ifname;      /* socketcan: interface name, e.g. can0 */
    const char *channel;     /* socketcand: the bus name clients open, default can0 */
} gs_transport_config;

typedef struct {
    uint64_t rx_frames;        /* frames taken in from peers / the bus */
    uint64_t tx_frames;        /* frames the runtime sent (once each, whatever the peer count) */
    uint64_t forwarded;        /* socketcand: copies of one client's frame sent to another */
    uint64_t dropped;          /* frames lost: a peer's output buffer full, the rx ring full */
    uint64_t malformed;        /* input messages refused (syntax, length, id range) */
    uint64_t clients_accepted; /* connections accepted */
    uint64_t clients_lost;     /* connections closed (by the peer, on an error, or by a limit) */
    /* the reactions to hostile and broken peers, each also counted in the totals above */
    uint64_t overlong;         /* messages longer than GS_TR_IN_BUF - 1, refused (in malformed) */
    uint64_t dropped_ring;     /* frames lost because the rx ring was full (in dropped) */
    uint64_t dropped_out;      /* the runtime's frames a peer's full output lost (in dropped) */
    uint64_t dropped_forward;  /* forwarded copies (and replies) lost: backlog at the limit (in dropped) */
    uint64_t refused_full;     /* connections refused: every slot taken (SLCAN: one host) */
    uint64_t refused_rate;     /* connections refused: above GS_TR_ACCEPT_PER_S */
    uint64_t closed_handshake; /* closed: not on the bus within GS_TR_HANDSHAKE_NS (in lost) */
    uint64_t closed_partial;   /* closed: a message left unfinished for GS_TR_PARTIAL_NS (in lost) */
    uint64_t closed_stalled;   /* closed: output full and unread for GS_TR_STALL_NS (in lost) */
} gs_transport_stats;

/* Events gs_transport_take_events reports (and clears). */
#define GS_TR_EVENT_PEER_LOST 0x01u /* a peer that had sent frames disconnected */
#define GS_TR_EVENT_ERROR 0x02u     /* the device or socket failed */
#define GS_TR_EVENT_MALFORMED 0x04u /* an input message was refused */

typedef struct {
    int fd;                /* -1: slot free */
    int state;             /* protocol state, backend-defined */
    bool active;           /* it has sent at least one frame */
    bool skipping;         /* an over-long message is being discarded up to its end */
    bool stray;            /* inside a run of text outside any socketcand message */
    bool stream;           /* a TCP connection (closing it on EOF), not a device */
    int64_t live_at_ns;    /* socketcand: frames are flushed to it from this time on */
    int64_t opened_ns;     /* accepted at (the handshake bound) */
    int64_t partial_ns;    /* the first byte of the unfinished message came at, 0: none */
    int64_t full_ns;       /* a frame for it was first dropped at, since its last write; 0: none */
    size_t in_len;
    size_t out_head;
    size_t out_len;
    uint64_t dropped;      /* frames this peer did not get */
    char in[GS_TR_IN_BUF];
    char out[GS_TR_OUT_BUF];
} gs_conn;

typedef struct {
    gs_frame frame;
    int64_t t_ns; /* CLOCK_MONOTONIC time it was read */
} gs_rx_entry;

typedef struct {
    gs_transport_config cfg;
    int listen_fd;
    int dev_fd;       /* socketcan socket */
    int pty_slave_fd; /* slcan over a pty: kept open so the master never sees a hang-up */
    gs_conn conns[GS_TR_MAX_CLIENTS];
    gs_rx_entry ring[GS_TR_RX_RING];
    size_t ring_head;
    size_t ring_len;
    gs_transport_stats stats;
    uint32_t events;
    bool slcan_open; /* the host sent O (or L): frames flow to it */
    int64_t accept_credit_ns; /* the accept-rate bucket, in ns of credit (one connection per
                               * 1e9 / GS_TR_ACCEPT_PER_S ns) */
    int64_t accept_at_ns;     /* when the bucket was last filled */
    char where[128]; /* "127.0.0.1:PORT", the pty path, the device or the interface */
} gs_transport;

/* Open the transport; on failure returns -1 with a message in err. */
int gs_transport_open(gs_transport *t, const gs_transport_config *cfg, char *err, size_t errlen);

/* Wait up to timeout_ms (0: do not wait) for I/O, then accept, read and write what is ready.
 * Returns the number of frames waiting in the ring, or -1 on a fatal error (event ERROR). */
int gs_transport_poll(gs_transport *t, int timeout_ms);

/* Take the oldest received frame (true) with the monotonic time it was read. */
bool gs_transport_recv(gs_transport *t, gs_frame *f, int64_t *t_ns);

/* Queue a frame to every peer and flush what can go without blocking. false: not queued
 * anywhere (counted as dropped), or the frame is invalid. */
bool gs_transport_send(gs_transport *t, const gs_frame *f);

/* Try to write the queued output once more (poll does this too), e.g. before exit. */
void gs_transport_flush(gs_transport *t);

/* Connections that currently take frames (socketcand: in rawmode; slcan: channel open). */
int gs_transport_peers(const gs_transport *t);

uint32_t gs_transport_take_events(gs_transport *t);

void gs_transport_close(gs_transport *t);

const char *gs_transport_kind_name(gs_transport_kind kind);

/* Shared by the backends (gs_transport.c). */
int64_t gs_monotonic_ns(void);
void gs_tr_push_rx(gs_transport *t, const gs_frame *f, int64_t t_ns);
/* Queue a reply or another client's frame to c: below GS_TR_FORWARD_LIMIT only (false: not
 * queued, counted in dropped_forward; the caller counts it in dropped). */
bool gs_tr_queue(gs_transport *t, gs_conn *c, const char *text, size_t n);
/* true: host names a loopback address (127.0.0.0/8, localhost). */
bool gs_tr_is_loopback(const char *host);
void gs_tr_drop_conn(gs_transport *t, gs_conn *c);
bool gs_frame_len_valid(const gs_frame *f);
int gs_hex_value(char c);
bool gs_hex_field(const char *s, size_t n, uint32_t *v); /* n (1..8) hex digits */

/* Backends. */
int gs_socketcand_line(gs_transport *t, gs_conn *c, const char *msg, size_t n);
void gs_socketcand_greet(gs_transport *t, gs_conn *c);
size_t gs_socketcand_format(const gs_frame *f, char *out, size_t cap);
int gs_slcan_line(gs_transport *t, gs_conn *c, const char *msg, size_t n);
size_t gs_slcan_format(const gs_frame *f, char *out, size_t cap);
int gs_socketcan_open(gs_transport *t, char *err, size_t errlen);
int gs_socketcan_read(gs_transport *t);
bool gs_socketcan_write(gs_transport *t, const gs_frame *f);

#endif /* GS_TRANSPORT_H */
