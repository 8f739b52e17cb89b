/* The socketcand and SLCAN parsers as pure functions of one message: no transport, no socket,
 * no clock. Each takes the connection's protocol state, returns what the message was (a frame,
 * a command, or refused), fills the frame only when it was one, and writes the reply the message
 * gets into a bounded buffer the caller sends. gs_socketcand.c and gs_slcan.c wrap them with the
 * connection's side effects (the receive ring, forwarding, queued replies); the fuzz targets and
 * the parser test call them directly.
 */
#ifndef GS_PROTOCOL_H
#define GS_PROTOCOL_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "gs_frame.h"

#define GS_PROTO_MSG_MAX 255u  /* socketcand: longer messages are refused */
#define GS_PROTO_REPLY_MAX 32u /* the longest reply, `< error could not open bus >`, fits */

typedef struct {
    char text[GS_PROTO_REPLY_MAX];
    size_t len; /* 0: the message gets no reply */
} gs_proto_reply;

typedef enum {
    GS_PROTO_REFUSED = -1, /* malformed or not allowed in this state: counted by the caller */
    GS_PROTO_DONE = 0,     /* a command, handled */
    GS_PROTO_FRAME = 1     /* a frame, in *f */
} gs_proto_result;

/* socketcand connection states: greeted (`< hi >` sent), bus opened, in rawmode. */
enum { GS_SCD_GREETED = 0, GS_SCD_OPEN = 1, GS_SCD_RAW = 2 };

/* One socketcand message `< ... >` of n bytes, as the stream splitter cut it. *state advances
 * on `< open CHANNEL >` and `< rawmode >`; *f is written only for GS_PROTO_FRAME. A refused
 * message outside rawmode is answered `< error ... >`; in rawmode it gets no reply (a stray
 * line would break the client's frame reader). */
gs_proto_result gs_socketcand_parse(int *state, const char *channel, const char *msg, size_t n, gs_frame *f,
                                    gs_proto_reply *reply);

/* One SLCAN line of n bytes, without its CR. *open is the channel state (O / L set it, C
 * clears it); *f is written only for GS_PROTO_FRAME. A refused line is answered with BEL. */
gs_proto_result gs_slcan_parse(bool *open, const char *line, size_t n, gs_frame *f, gs_proto_reply *reply);

#endif /* GS_PROTOCOL_H */
