/* SocketCAN raw frames <-> gs_frame, kept apart from the socket code so that a unit test can
 * check the conversion where the kernel has no AF_CAN. */
#ifndef GS_SOCKETCAN_H
#define GS_SOCKETCAN_H

#include <stddef.h>
#include <linux/can.h>

#include "gs_frame.h"

/* A frame read from a CAN_RAW socket (nbytes: CAN_MTU or CANFD_MTU) -> 0, or -1 for what the
 * runtime does not take: remote and error frames, a short read, an invalid length. */
int gs_from_socketcan(const struct canfd_frame *cf, size_t nbytes, gs_frame *f);

/* A gs_frame -> the bytes to write (returns CAN_MTU or CANFD_MTU; 0 for an invalid frame). */
size_t gs_to_socketcan(const gs_frame *f, struct canfd_frame *cf);

#endif /* GS_SOCKETCAN_H */
