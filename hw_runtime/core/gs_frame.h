/* One CAN frame as the portable runtime core and every transport see it.
 *
 * Plain C99, no libc: the Linux port and the Cortex-M4F firmware share it, and the generated
 * glue (<spec>_can.h) includes it. Classic CAN frames carry up to 8 bytes; a CAN FD frame
 * (GS_FRAME_FD) up to 64, with `len` the byte count (not the DLC code). Bytes past `len` are
 * unspecified.
 */
#ifndef GS_FRAME_H
#define GS_FRAME_H

#include <stdint.h>

#define GS_FRAME_EXTENDED 0x01u /* 29-bit id; otherwise 11-bit */
#define GS_FRAME_FD 0x02u       /* CAN FD (len up to 64) */

#define GS_FRAME_MAX_LEN 64u
#define GS_FRAME_STD_MASK 0x7FFu
#define GS_FRAME_EXT_MASK 0x1FFFFFFFu

typedef struct {
    uint32_t id;    /* arbitration id, without flag bits */
    uint8_t len;    /* data bytes, 0..8 classic, 0..64 FD */
    uint8_t flags;  /* GS_FRAME_* */
    uint8_t data[64];
} gs_frame;

#endif /* GS_FRAME_H */
