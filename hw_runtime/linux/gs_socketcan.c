/* SocketCAN raw backend: one CAN_RAW socket bound to an interface, FD frames enabled when the
 * interface allows them. */
#include "gs_socketcan.h"

#include <errno.h>
#include <fcntl.h>
#include <net/if.h>
#include <stdio.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <unistd.h>
#include <linux/can/raw.h>

#include "gs_transport.h"

int gs_from_socketcan(const struct canfd_frame *cf, size_t nbytes, gs_frame *f)
{
    bool fd = nbytes == CANFD_MTU;
    if (nbytes != CAN_MTU && !fd) {
        return -1;
    }
    if ((cf->can_id & (CAN_RTR_FLAG | CAN_ERR_FLAG)) != 0u) {
        return -1;
    }
    memset(f, 0, sizeof *f);
    if ((cf->can_id & CAN_EFF_FLAG) != 0u) {
        f->id = cf->can_id & CAN_EFF_MASK;
        f->flags = GS_FRAME_EXTENDED;
    } else {
        f->id = cf->can_id & CAN_SFF_MASK;
    }
    if (fd) {
        f->flags = (uint8_t)(f->flags | GS_FRAME_FD);
    }
    if (cf->len > (fd ? CANFD_MAX_DLEN : CAN_MAX_DLEN)) {
        return -1;
    }
    f->len = cf->len;
    memcpy(f->data, cf->data, cf->len);
    return gs_frame_len_valid(f) ? 0 : -1;
}

size_t gs_to_socketcan(const gs_frame *f, struct canfd_frame *cf)
{
    if (!gs_frame_len_valid(f)) {
        return 0;
    }
    memset(cf, 0, sizeof *cf);
    cf->can_id = (f->flags & GS_FRAME_EXTENDED) != 0u ? (f->id & CAN_EFF_MASK) | CAN_EFF_FLAG : f->id & CAN_SFF_MASK;
    cf->len = f->len;
    memcpy(cf->data, f->data, f->len);
    return (f->flags & GS_FRAME_FD) != 0u ? CANFD_MTU : CAN_MTU;
}

int gs_socketcan_open(gs_transport *t, char *err, size_t errlen)
{
    struct ifreq ifr;
    struct sockaddr_can addr;
    int on = 1;
    int fd;
    const char *ifname = t->cfg.ifname != NULL ? t->cfg.ifname : "can0";
    fd = socket(PF_CAN, SOCK_RAW, CAN_RAW);
    if (fd < 0) {
        (void)snprintf(err, errlen, "socket(PF_CAN, SOCK_RAW, CAN_RAW): %s (errno %d)%s", strerror(errno), errno,
                       errno == EAFNOSUPPORT ? ": this kernel has no SocketCAN (try --transport socketcand)" : "");
        return -1;
    }
    memset(&ifr, 0, sizeof ifr);
    if (strlen(ifname) >= sizeof ifr.ifr_name) {
        (void)snprintf(err, errlen, "%s: interface name too long", ifname);
        (void)close(fd);
        return -1;
    }
    memcpy(ifr.ifr_name, ifname, strlen(ifname) + 1);
    if (ioctl(fd, SIOCGIFINDEX, &ifr) != 0) {
        (void)snprintf(err, errlen, "%s: %s", ifname, strerror(errno));
        (void)close(fd);
        return -1;
    }
    /* FD frames when the interface has them; a classic interface refuses and stays classic */
    (void)setsockopt(fd, SOL_CAN_RAW, CAN_RAW_FD_FRAMES, &on, (socklen_t)sizeof on);
    memset(&addr, 0, sizeof addr);
    addr.can_family = AF_CAN;
    addr.can_ifindex = ifr.ifr_ifindex;
    if (bind(fd, (struct sockaddr *)&addr, (socklen_t)sizeof addr) != 0) {
        (void)snprintf(err, errlen, "%s: bind: %s", ifname, strerror(errno));
        (void)close(fd);
        return -1;
    }
    {
        int fl = fcntl(fd, F_GETFL, 0);
        (void)fcntl(fd, F_SETFL, fl | O_NONBLOCK);
    }
    t->dev_fd = fd;
    (void)snprintf(t->where, sizeof t->where, "%s", ifname);
    return 0;
}

int gs_socketcan_read(gs_transport *t)
{
    for (;;) {
        struct canfd_frame cf;
        gs_frame f;
        ssize_t r = read(t->dev_fd, &cf, sizeof cf);
        if (r < 0) {
            return (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR) ? 0 : -1;
        }
        if (gs_from_socketcan(&cf, (size_t)r, &f) != 0) {
            t->stats.malformed++;
            t->events |= GS_TR_EVENT_MALFORMED;
            continue;
        }
        gs_tr_push_rx(t, &f, gs_monotonic_ns());
    }
}

bool gs_socketcan_write(gs_transport *t, const gs_frame *f)
{
    struct canfd_frame cf;
    size_t n = gs_to_socketcan(f, &cf);
    ssize_t w;
    if (n == 0) {
        return false;
    }
    w = write(t->dev_fd, &cf, n); /* ENOBUFS / EAGAIN: the queue is full, the frame is lost */
    if (w < 0 && errno != EAGAIN && errno != ENOBUFS && errno != EINTR) {
        t->events |= GS_TR_EVENT_ERROR;
    }
    return w == (ssize_t)n;
}
