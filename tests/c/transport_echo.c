/* Test peer for the runtime's transports (tests/test_runtime_transports.py): opens one
 * transport as gaitspec-rt does and sends every frame it receives back onto the bus unchanged,
 * so that a python-can client can check ids, flags and data bit for bit in both directions.
 *   transport_echo socketcand|slcan|socketcan LISTEN_PORT|DEVICE|IFNAME
 * Prints `listening on WHERE`, and the transport's counters on SIGTERM. */
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "gs_transport.h"

static volatile sig_atomic_t g_stop = 0;
static gs_transport g_t;

static void on_signal(int sig)
{
    (void)sig;
    g_stop = 1;
}

int main(int argc, char **argv)
{
    gs_transport_config cfg;
    struct sigaction sa;
    char err[256];
    if (argc != 3) {
        (void)fprintf(stderr, "usage: transport_echo socketcand|slcan|socketcan PORT|DEVICE|IFNAME\n");
        return 2;
    }
    memset(&cfg, 0, sizeof cfg);
    cfg.kind = strcmp(argv[1], "slcan") == 0 ? GS_TRANSPORT_SLCAN
               : strcmp(argv[1], "socketcan") == 0 ? GS_TRANSPORT_SOCKETCAN : GS_TRANSPORT_SOCKETCAND;
    cfg.listen_host = "127.0.0.1";
    cfg.ifname = argv[2];
    if (argv[2][0] >= '0' && argv[2][0] <= '9') {
        cfg.listen_port = (uint16_t)atoi(argv[2]);
    } else {
        cfg.device = argv[2];
    }
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    (void)sigemptyset(&sa.sa_mask);
    (void)sigaction(SIGTERM, &sa, NULL);
    if (gs_transport_open(&g_t, &cfg, err, sizeof err) != 0) {
        (void)fprintf(stderr, "transport_echo: %s\n", err);
        return 1;
    }
    (void)printf("listening on %s\n", g_t.where);
    (void)fflush(stdout);
    while (!g_stop) {
        gs_frame f;
        int64_t t_ns;
        if (gs_transport_poll(&g_t, 50) < 0) {
            break;
        }
        while (gs_transport_recv(&g_t, &f, &t_ns)) {
            (void)gs_transport_send(&g_t, &f);
        }
    }
    gs_transport_close(&g_t);
    (void)printf("rx %llu tx %llu forwarded %llu dropped %llu malformed %llu accepted %llu lost %llu\n",
                 (unsigned long long)g_t.stats.rx_frames, (unsigned long long)g_t.stats.tx_frames,
                 (unsigned long long)g_t.stats.forwarded, (unsigned long long)g_t.stats.dropped,
                 (unsigned long long)g_t.stats.malformed, (unsigned long long)g_t.stats.clients_accepted,
                 (unsigned long long)g_t.stats.clients_lost);
    return 0;
}
