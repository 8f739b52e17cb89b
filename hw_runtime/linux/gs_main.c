/* gaitspec-rt: the Linux port's main. One thread, one loop: the transport is polled until the
 * tick is due, frames go through the portable core, the tick's frames go out right after the
 * step. Two tick sources:
 *   timer  absolute deadlines on CLOCK_MONOTONIC (clock_nanosleep TIMER_ABSTIME); frames are
 *          stamped with the monotonic time they were read; a tick that ends after the next
 *          deadline is a deadline miss (counted, an OVERRUN fault) and the missed ticks are
 *          skipped, never run late in a burst;
 *   sync   a SYNC frame (its id from the DBC) starts each tick; frames are stamped with the
 *          tick they arrive before (k * period), so a run is deterministic; a SYNC read before
 *          the previous tick's frames were sent is a deadline miss (an OVERRUN fault).
 * SIGTERM / SIGINT end the loop; the zero-torque commands go out before exit. */
#include <errno.h>
#include <sched.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <time.h>

#include "gs_core.h"
#include "gs_transport.h"

#define HIST_BINS 100000u /* latency histograms, 1 us bins up to 100 ms (the last bin: above) */
#define NS_PER_US 1000

static volatile sig_atomic_t g_stop = 0;

static void on_signal(int sig)
{
    (void)sig;
    g_stop = 1;
}

typedef struct {
    uint32_t bins[HIST_BINS];
    uint64_t count;
    uint64_t max_us;
} histogram;

/* Static storage: nothing is allocated after start. */
static gs_transport g_transport;
static gs_core g_core;
static histogram g_latency;
static histogram g_late;

static void hist_add(histogram *h, int64_t us)
{
    uint64_t v = us < 0 ? 0u : (uint64_t)us;
    h->bins[v < HIST_BINS ? v : HIST_BINS - 1u]++;
    h->count++;
    if (v > h->max_us) {
        h->max_us = v;
    }
}

static uint64_t hist_pct(const histogram *h, double q)
{
    uint64_t want = (uint64_t)((double)h->count * q);
    uint64_t acc = 0;
    uint32_t i;
    for (i = 0; i < HIST_BINS; i++) {
        acc += h->bins[i];
        if (acc > want) {
            return i;
        }
    }
    return h->max_us;
}

typedef struct {
    gs_transport_config tr;
    const char *tick;
    const char *log_path;
    double duration_s;
    int rt_priority; /* SCHED_FIFO priority, 0: the default scheduler */
} options;

static void usage(FILE *to)
{
    (void)fprintf(to,
        "usage: gaitspec-rt [options]\n"
        "Runs the %s controller (spec hash %08lx, tick %lu us) on a CAN transport.\n"
        "\n"
        "  --transport socketcand|slcan|socketcan\n"
        "                      socketcand: a socketcand-protocol server that python-can's\n"
        "                      socketcand interface connects to (default); slcan: the adapter\n"
        "                      side of SLCAN over --device or TCP (--listen); socketcan: a raw\n"
        "                      AF_CAN socket on --ifname\n"
        "  --listen HOST:PORT  TCP address for socketcand, or slcan without --device\n"
        "                      (default 127.0.0.1:29536; port 0 picks a free one)\n"
        "  --allow-remote      allow --listen on an address other than loopback (no\n"
        "                      authentication: anyone who reaches it commands the drives)\n"
        "  --channel NAME      socketcand bus name clients open (default can0)\n"
        "  --device PATH       slcan: serial device, or `pty` to create a pseudo-terminal\n"
        "  --ifname NAME       socketcan: CAN interface (default can0)\n"
        "  --tick timer|sync   timer: absolute deadlines on CLOCK_MONOTONIC (default);\n"
        "                      sync: a SYNC frame (id 0x%lx) starts each tick\n"
        "  --log FILE          per-tick binary log (see docs/runtime.md for its reader)\n"
        "  --duration S        stop after S seconds (default: run until SIGTERM / SIGINT)\n"
        "  --rt-priority N     run under SCHED_FIFO at priority N (1..99) with memory locked,\n"
        "                      as a controller board should (needs CAP_SYS_NICE)\n"
        "  --help              this text\n"
        "\n"
        "Prints `listening on WHERE` once ready and, on exit, frames received, sent and\n"
        "dropped, deadline misses and faults. Exit status 0 after a clean run, 1 when the\n"
        "transport fails, 2 for a bad option.\n",
        GS_SPEC_NAME, (unsigned long)GS_SPEC_HASH32, (unsigned long)GS_PERIOD_US, (unsigned long)GS_SYNC_ID);
}

static int bad_option(const char *what, const char *value)
{
    (void)fprintf(stderr, "gaitspec-rt: %s: %s (see --help)\n", what, value != NULL ? value : "missing value");
    return 2;
}

static int parse_listen(const char *s, options *o, char *host, size_t hostcap)
{
    const char *colon = strrchr(s, ':');
    char *end = NULL;
    long port;
    size_t hl;
    if (colon == NULL || colon == s) {
        return -1;
    }
    hl = (size_t)(colon - s);
    if (hl >= hostcap) {
        return -1;
    }
    memcpy(host, s, hl);
    host[hl] = '\0';
    errno = 0;
    port = strtol(colon + 1, &end, 10);
    if (errno != 0 || end == colon + 1 || *end != '\0' || port < 0 || port > 65535) {
        return -1;
    }
    o->tr.listen_host = host;
    o->tr.listen_port = (uint16_t)port;
    return 0;
}

static int parse_args(int argc, char **argv, options *o, char *host, size_t hostcap)
{
    int i;
    memset(o, 0, sizeof *o);
    o->tr.kind = GS_TRANSPORT_SOCKETCAND;
    o->tr.listen_host = "127.0.0.1";
    o->tr.listen_port = 29536;
    o->tr.channel = "can0";
    o->tr.ifname = "can0";
    o->tick = "timer";
    for (i = 1; i < argc; i++) {
        const char *a = argv[i];
        const char *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (strcmp(a, "--help") == 0 || strcmp(a, "-h") == 0) {
            usage(stdout);
            exit(0);
        } else if (strcmp(a, "--allow-remote") == 0) {
            o->tr.allow_remote = true;
            continue;
        }
        if (v == NULL) {
            return strncmp(a, "--", 2) == 0 ? bad_option(a, NULL) : bad_option("unexpected argument", a);
        }
        if (strcmp(a, "--transport") == 0) {
            if (strcmp(v, "socketcand") == 0) {
                o->tr.kind = GS_TRANSPORT_SOCKETCAND;
            } else if (strcmp(v, "slcan") == 0) {
                o->tr.kind = GS_TRANSPORT_SLCAN;
            } else if (strcmp(v, "socketcan") == 0) {
                o->tr.kind = GS_TRANSPORT_SOCKETCAN;
            } else {
                return bad_option("--transport must be socketcand, slcan or socketcan", v);
            }
        } else if (strcmp(a, "--listen") == 0) {
            if (parse_listen(v, o, host, hostcap) != 0) {
                return bad_option("--listen must be HOST:PORT", v);
            }
        } else if (strcmp(a, "--channel") == 0) {
            o->tr.channel = v;
        } else if (strcmp(a, "--device") == 0) {
            o->tr.device = v;
        } else if (strcmp(a, "--ifname") == 0) {
            o->tr.ifname = v;
        } else if (strcmp(a, "--tick") == 0) {
            if (strcmp(v, "timer") != 0 && strcmp(v, "sync") != 0) {
                return bad_option("--tick must be timer or sync", v);
            }
            o->tick = v;
        } else if (strcmp(a, "--log") == 0) {
            o->log_path = v;
        } else if (strcmp(a, "--duration") == 0) {
            char *end = NULL;
            o->duration_s = strtod(v, &end);
            if (end == v || *end != '\0' || !(o->duration_s >= 0.0)) {
                return bad_option("--duration must be seconds >= 0", v);
            }
        } else if (strcmp(a, "--rt-priority") == 0) {
            char *end = NULL;
            long prio = strtol(v, &end, 10);
            if (end == v || *end != '\0' || prio < 1 || prio > 99) {
                return bad_option("--rt-priority must be 1..99", v);
            }
            o->rt_priority = (int)prio;
        } else {
            return bad_option("unknown option", a);
        }
        i++;
    }
    /* no authentication in either protocol: another address is the operator's explicit choice */
    if ((o->tr.kind == GS_TRANSPORT_SOCKETCAND || (o->tr.kind == GS_TRANSPORT_SLCAN && o->tr.device == NULL)) &&
        !o->tr.allow_remote && !gs_tr_is_loopback(o->tr.listen_host)) {
        return bad_option("--listen on an address other than loopback needs --allow-remote", o->tr.listen_host);
    }
    return 0;
}

static FILE *open_log(const char *path, const char *tick)
{
    FILE *f = fopen(path, "wb");
    if (f == NULL) {
        return NULL;
    }
    (void)fprintf(f, "GSRTLOG 1\nspec %s %08lx\nperiod_us %lu\ntick %s\nrecord %lu\ncolumns %s %s\nend\n",
                  GS_SPEC_NAME, (unsigned long)GS_SPEC_HASH32, (unsigned long)GS_PERIOD_US, tick,
                  (unsigned long)GS_LOG_RECORD_SIZE, GS_LOG_FIXED_COLUMNS, GS_SPEC_LOG_COLUMNS);
    return f;
}

typedef struct {
    int64_t t0;
    int64_t last_input_ns; /* newest sensor / enable frame since the last tick, -1: none */
    int64_t last_sent_ns;  /* when the last tick's frames were sent */
    uint64_t deadline_misses;
    FILE *log;
    bool sync;
} loop_state;

static void send_frames(const gs_frame *frames, size_t n)
{
    size_t i;
    for (i = 0; i < n; i++) {
        (void)gs_transport_send(&g_transport, &frames[i]);
    }
}

/* The drives' start frames (AK enter-motor-mode) go out once the bus has a peer: a socketcand
 * or SLCAN host that connects after start would miss frames sent before it came. */
static bool g_started = false;

static void start_drives(void)
{
    gs_frame frames[GS_CORE_MAX_TX];
    size_t n;
    if (g_started || gs_transport_peers(&g_transport) == 0) {
        return;
    }
    g_started = true;
    n = gs_core_start(&g_core, frames, GS_CORE_MAX_TX);
    send_frames(frames, n);
}

static void take_events(void)
{
    start_drives();
    uint32_t ev = gs_transport_take_events(&g_transport);
    if ((ev & (GS_TR_EVENT_PEER_LOST | GS_TR_EVENT_ERROR)) != 0u) {
        gs_core_fault(&g_core, GS_FAULT_TRANSPORT);
    }
    if ((ev & GS_TR_EVENT_MALFORMED) != 0u) {
        gs_core_fault(&g_core, GS_FAULT_BAD_FRAME);
    }
}

/* One tick at now_us (the core's clock), woken at wake_ns, due at due_ns. */
static void run_tick(loop_state *ls, uint32_t now_us, uint64_t time_us, int64_t wake_ns, int64_t due_ns)
{
    gs_frame frames[GS_CORE_MAX_TX];
    uint8_t rec[GS_LOG_RECORD_SIZE];
    size_t n = gs_core_tick(&g_core, now_us, frames, GS_CORE_MAX_TX);
    int64_t sent_ns;
    int64_t exec_ns;
    uint32_t latency_us = UINT32_MAX;
    send_frames(frames, n);
    sent_ns = gs_monotonic_ns();
    exec_ns = sent_ns - wake_ns;
    if (ls->last_input_ns >= 0) {
        int64_t lat = (sent_ns - ls->last_input_ns) / NS_PER_US;
        hist_add(&g_latency, lat);
        latency_us = (uint32_t)(lat > (int64_t)UINT32_MAX ? (int64_t)UINT32_MAX : lat);
        ls->last_input_ns = -1;
    }
    hist_add(&g_late, (wake_ns - due_ns) / NS_PER_US);
    ls->last_sent_ns = sent_ns;
    if (ls->log != NULL) {
        gs_core_log_record(&g_core, time_us, (int32_t)((wake_ns - due_ns) / NS_PER_US),
                           (uint32_t)(exec_ns / NS_PER_US), latency_us, rec);
        (void)fwrite(rec, 1, sizeof rec, ls->log);
    }
}

static uint32_t core_clock_us(const loop_state *ls, int64_t t_ns)
{
    return (uint32_t)(uint64_t)((t_ns - ls->t0) / NS_PER_US);
}

/* Hand every received frame to the core; in SYNC mode a SYNC runs the tick at once. */
static void drain(loop_state *ls)
{
    gs_frame f;
    int64_t t_ns;
    while (gs_transport_recv(&g_transport, &f, &t_ns)) {
        uint32_t stamp = ls->sync ? g_core.tick * (uint32_t)GS_PERIOD_US : core_clock_us(ls, t_ns);
        int kind = gs_core_rx(&g_core, &f, stamp);
        if (kind == GS_CAN_RX_INPUT || kind == GS_CAN_RX_ENABLE) {
            ls->last_input_ns = t_ns;
        } else if (kind == GS_CAN_RX_SYNC && ls->sync) {
            uint32_t k = g_core.tick;
            if (k > 0u && t_ns < ls->last_sent_ns) {
                /* this SYNC was already here before the last tick's frames had left: the
                 * runtime is a tick behind the bus */
                ls->deadline_misses++;
                gs_core_fault(&g_core, GS_FAULT_OVERRUN);
            }
            take_events();
            run_tick(ls, k * (uint32_t)GS_PERIOD_US, (uint64_t)k * GS_PERIOD_US, gs_monotonic_ns(), t_ns);
        }
    }
}

static bool expired(const loop_state *ls, const options *o)
{
    return o->duration_s > 0.0 && (double)(gs_monotonic_ns() - ls->t0) >= o->duration_s * 1e9;
}

static int loop_timer(loop_state *ls, const options *o)
{
    const int64_t period = (int64_t)GS_PERIOD_US * NS_PER_US;
    int64_t deadline = ls->t0 + period;
    while (!g_stop && !expired(ls, o)) {
        int64_t now = gs_monotonic_ns();
        int64_t wake;
        int64_t done;
        /* poll for frames while more than a millisecond remains, then sleep to the deadline */
        while (!g_stop && deadline - now > 1000000) {
            if (gs_transport_poll(&g_transport, (int)((deadline - now) / 1000000) - 1 > 0 ? (int)((deadline - now) / 1000000) - 1 : 0) < 0) {
                return 1;
            }
            drain(ls);
            now = gs_monotonic_ns();
        }
        if (g_stop) {
            break;
        }
        if (deadline > now) {
            struct timespec ts;
            ts.tv_sec = (time_t)(deadline / 1000000000);
            ts.tv_nsec = (long)(deadline % 1000000000);
            while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, NULL) == EINTR && !g_stop) {
            }
        }
        if (gs_transport_poll(&g_transport, 0) < 0) {
            return 1;
        }
        drain(ls);
        take_events();
        wake = gs_monotonic_ns();
        run_tick(ls, core_clock_us(ls, wake), (uint64_t)((wake - ls->t0) / NS_PER_US), wake, deadline);
        done = gs_monotonic_ns();
        deadline += period;
        if (done > deadline) {
            /* missed: skip to the next deadline still ahead instead of a burst of late ticks */
            int64_t missed = (done - deadline) / period + 1;
            ls->deadline_misses += (uint64_t)missed;
            deadline += missed * period;
            gs_core_fault(&g_core, GS_FAULT_OVERRUN);
        }
    }
    return 0;
}

static int loop_sync(loop_state *ls, const options *o)
{
    while (!g_stop && !expired(ls, o)) {
        if (gs_transport_poll(&g_transport, 50) < 0) {
            return 1;
        }
        take_events();
        drain(ls);
    }
    return 0;
}

static void print_faults(uint32_t bits)
{
    static const struct {
        uint32_t bit;
        const char *name;
    } names[] = {
        {GS_FAULT_STEP_FAULT, "step_fault"}, {GS_FAULT_OVERRUN, "overrun"}, {GS_FAULT_TRANSPORT, "transport"},
        {GS_FAULT_BAD_FRAME, "bad_frame"}, {GS_FAULT_PARAM_REFUSED, "param_refused"}, {GS_FAULT_SHUTDOWN, "shutdown"},
    };
    size_t i;
    const char *sep = "";
    (void)printf("faults: %llu (", (unsigned long long)g_core.n.faults);
    for (i = 0; i < sizeof names / sizeof names[0]; i++) {
        if ((bits & names[i].bit) != 0u && names[i].bit != GS_FAULT_SHUTDOWN) {
            (void)printf("%s%s", sep, names[i].name);
            sep = ", ";
        }
    }
    (void)printf("%s)\n", *sep == '\0' ? "none" : "");
}

static void report(const loop_state *ls)
{
    const gs_transport_stats *s = &g_transport.stats;
    (void)printf("ticks: %lu\n", (unsigned long)g_core.tick);
    (void)printf("frames received: %llu\n", (unsigned long long)s->rx_frames);
    (void)printf("frames sent: %llu\n", (unsigned long long)s->tx_frames);
    (void)printf("frames dropped: %llu\n", (unsigned long long)s->dropped);
    (void)printf("frames malformed: %llu (wrong length %llu), unknown ids: %llu, forwarded: %llu\n",
                 (unsigned long long)s->malformed, (unsigned long long)g_core.n.bad_len,
                 (unsigned long long)g_core.n.unknown, (unsigned long long)s->forwarded);
    (void)printf("frames dropped by cause: rx ring full %llu, output full %llu, forwarded copies and replies %llu\n",
                 (unsigned long long)s->dropped_ring, (unsigned long long)s->dropped_out,
                 (unsigned long long)s->dropped_forward);
    (void)printf("messages over-long: %llu (refused, in malformed)\n", (unsigned long long)s->overlong);
    (void)printf("clients: accepted %llu, closed %llu, refused %llu (slots full %llu, accept rate %llu)\n",
                 (unsigned long long)s->clients_accepted, (unsigned long long)s->clients_lost,
                 (unsigned long long)(s->refused_full + s->refused_rate), (unsigned long long)s->refused_full,
                 (unsigned long long)s->refused_rate);
    (void)printf("clients closed by a bound: no handshake %llu, unfinished message %llu, stalled reader %llu\n",
                 (unsigned long long)s->closed_handshake, (unsigned long long)s->closed_partial,
                 (unsigned long long)s->closed_stalled);
    (void)printf("deadline misses: %llu\n", (unsigned long long)ls->deadline_misses);
    print_faults(g_core.seen);
    (void)printf("params: applied %llu, refused %llu\n", (unsigned long long)g_core.n.params_applied,
                 (unsigned long long)g_core.n.params_refused);
    if (g_latency.count > 0) {
        (void)printf("latency us (sensor frame read to commands sent): p50 %llu p99 %llu max %llu over %llu ticks\n",
                     (unsigned long long)hist_pct(&g_latency, 0.5), (unsigned long long)hist_pct(&g_latency, 0.99),
                     (unsigned long long)g_latency.max_us, (unsigned long long)g_latency.count);
    }
    if (!ls->sync && g_late.count > 0) {
        (void)printf("wake-up lateness us: p50 %llu p99 %llu max %llu\n", (unsigned long long)hist_pct(&g_late, 0.5),
                     (unsigned long long)hist_pct(&g_late, 0.99), (unsigned long long)g_late.max_us);
    }
}

static void wait_drained(void)
{
    int64_t until = gs_monotonic_ns() + 300000000;
    while (gs_monotonic_ns() < until) {
        size_t i;
        bool pending = false;
        for (i = 0; i < GS_TR_MAX_CLIENTS; i++) {
            pending = pending || (g_transport.conns[i].fd >= 0 && g_transport.conns[i].out_len > 0);
        }
        if (!pending || gs_transport_poll(&g_transport, 10) < 0) {
            return;
        }
        (void)gs_transport_take_events(&g_transport);
        while (gs_transport_recv(&g_transport, &(gs_frame){0}, &(int64_t){0})) {
        }
    }
}

int main(int argc, char **argv)
{
    options o;
    char host[64];
    char err[256];
    loop_state ls;
    struct sigaction sa;
    gs_frame frames[GS_CORE_MAX_TX];
    size_t n;
    int rc;
    bool remote;
    rc = parse_args(argc, argv, &o, host, sizeof host);
    if (rc != 0) {
        return rc;
    }
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal; /* no SA_RESTART: poll and clock_nanosleep return at once */
    (void)sigemptyset(&sa.sa_mask);
    (void)sigaction(SIGTERM, &sa, NULL);
    (void)sigaction(SIGINT, &sa, NULL);
    signal(SIGPIPE, SIG_IGN);

    memset(&ls, 0, sizeof ls);
    ls.sync = strcmp(o.tick, "sync") == 0;
    ls.last_input_ns = -1;
    if (o.log_path != NULL) {
        ls.log = open_log(o.log_path, o.tick);
        if (ls.log == NULL) {
            (void)fprintf(stderr, "gaitspec-rt: %s: %s\n", o.log_path, strerror(errno));
            return 2;
        }
    }
    if (gs_transport_open(&g_transport, &o.tr, err, sizeof err) != 0) {
        (void)fprintf(stderr, "gaitspec-rt: %s transport: %s\n", gs_transport_kind_name(o.tr.kind), err);
        return 1;
    }
    remote = g_transport.listen_fd >= 0 && !gs_tr_is_loopback(o.tr.listen_host);
    if (remote) {
        (void)fprintf(stderr, "gaitspec-rt: warning: listening on %s, not loopback: anyone who reaches it commands the drives\n",
                      g_transport.where);
    }
    if (o.rt_priority > 0) {
        struct sched_param sp;
        memset(&sp, 0, sizeof sp);
        sp.sched_priority = o.rt_priority;
        if (sched_setscheduler(0, SCHED_FIFO, &sp) != 0 || mlockall(MCL_CURRENT | MCL_FUTURE) != 0) {
            (void)fprintf(stderr, "gaitspec-rt: --rt-priority %d: %s\n", o.rt_priority, strerror(errno));
            gs_transport_close(&g_transport);
            return 1;
        }
    }
    gs_core_init(&g_core);
    (void)printf("gaitspec-rt: %s (spec hash %08lx), tick %s every %lu us, transport %s\n", GS_SPEC_NAME,
                 (unsigned long)GS_SPEC_HASH32, o.tick, (unsigned long)GS_PERIOD_US, gs_transport_kind_name(o.tr.kind));
    if (g_transport.listen_fd >= 0) {
        /* its own line: `listening on WHERE` stays what scripts parse */
        (void)printf("%s\n", remote ? "reachable from other hosts (--allow-remote): no authentication"
                                     : "loopback only: other hosts cannot connect (--allow-remote to change)");
    }
    (void)printf("listening on %s\n", g_transport.where);
    (void)fflush(stdout);

    ls.t0 = gs_monotonic_ns();
    start_drives();
    rc = ls.sync ? loop_sync(&ls, &o) : loop_timer(&ls, &o);

    n = gs_core_safe(&g_core, frames, GS_CORE_MAX_TX); /* zero torque before anything else */
    send_frames(frames, n);
    wait_drained();
    gs_transport_close(&g_transport);
    if (ls.log != NULL) {
        (void)fclose(ls.log);
    }
    report(&ls);
    if (rc != 0) {
        (void)fprintf(stderr, "gaitspec-rt: the transport failed\n");
    }
    return rc;
}
