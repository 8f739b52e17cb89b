/* Unit test of the SocketCAN frame conversion (hw_runtime/linux/gs_socketcan.h), which the
 * live SocketCAN test cannot reach where the kernel has no AF_CAN. Exit 0: all checks hold;
 * otherwise prints each failed check. */
#include <stdio.h>
#include <string.h>

#include "gs_socketcan.h"
#include "gs_transport.h"

static int g_failed = 0;

#define CHECK(cond)                                                          \
    do {                                                                     \
        if (!(cond)) {                                                       \
            (void)printf("FAILED line %d: %s\n", __LINE__, #cond);           \
            g_failed++;                                                      \
        }                                                                    \
    } while (0)

int main(void)
{
    struct canfd_frame cf;
    gs_frame f;
    gs_frame g;
    size_t i;

    /* standard classic frame, both ways */
    memset(&f, 0, sizeof f);
    f.id = 0x7FFu;
    f.len = 8;
    for (i = 0; i < 8; i++) {
        f.data[i] = (uint8_t)(0xA0u + i);
    }
    CHECK(gs_to_socketcan(&f, &cf) == CAN_MTU);
    CHECK(cf.can_id == 0x7FFu);
    CHECK(cf.len == 8);
    CHECK(memcmp(cf.data, f.data, 8) == 0);
    CHECK(gs_from_socketcan(&cf, CAN_MTU, &g) == 0);
    CHECK(g.id == f.id && g.len == f.len && g.flags == 0u && memcmp(g.data, f.data, 8) == 0);

    /* extended id keeps its 29 bits and the EFF flag */
    memset(&f, 0, sizeof f);
    f.id = 0x1FFFFFFFu;
    f.flags = GS_FRAME_EXTENDED;
    f.len = 3;
    f.data[0] = 1;
    f.data[1] = 2;
    f.data[2] = 3;
    CHECK(gs_to_socketcan(&f, &cf) == CAN_MTU);
    CHECK(cf.can_id == (0x1FFFFFFFu | CAN_EFF_FLAG));
    CHECK(gs_from_socketcan(&cf, CAN_MTU, &g) == 0);
    CHECK(g.id == 0x1FFFFFFFu && g.flags == GS_FRAME_EXTENDED && g.len == 3 && g.data[2] == 3);

    /* CAN FD: 64 bytes, CANFD_MTU */
    memset(&f, 0, sizeof f);
    f.id = 0x123u;
    f.flags = GS_FRAME_FD;
    f.len = 64;
    for (i = 0; i < 64; i++) {
        f.data[i] = (uint8_t)i;
    }
    CHECK(gs_to_socketcan(&f, &cf) == CANFD_MTU);
    CHECK(gs_from_socketcan(&cf, CANFD_MTU, &g) == 0);
    CHECK(g.flags == GS_FRAME_FD && g.len == 64 && memcmp(g.data, f.data, 64) == 0);

    /* refused: a standard id above 11 bits, an FD length that is no DLC step, 9 bytes classic */
    memset(&f, 0, sizeof f);
    f.id = 0x800u;
    CHECK(gs_to_socketcan(&f, &cf) == 0);
    f.id = 0x100u;
    f.flags = GS_FRAME_FD;
    f.len = 13;
    CHECK(gs_to_socketcan(&f, &cf) == 0);
    f.flags = 0;
    f.len = 9;
    CHECK(gs_to_socketcan(&f, &cf) == 0);

    /* refused on receive: remote and error frames, a short read, a classic frame claiming 9 */
    memset(&cf, 0, sizeof cf);
    cf.can_id = 0x100u | CAN_RTR_FLAG;
    CHECK(gs_from_socketcan(&cf, CAN_MTU, &g) != 0);
    cf.can_id = CAN_ERR_FLAG | 0x4u;
    CHECK(gs_from_socketcan(&cf, CAN_MTU, &g) != 0);
    cf.can_id = 0x100u;
    CHECK(gs_from_socketcan(&cf, 8, &g) != 0);
    cf.len = 9;
    CHECK(gs_from_socketcan(&cf, CAN_MTU, &g) != 0);
    cf.len = 0;
    CHECK(gs_from_socketcan(&cf, CAN_MTU, &g) == 0 && g.len == 0 && g.id == 0x100u);

    if (g_failed == 0) {
        (void)printf("ok\n");
    }
    return g_failed == 0 ? 0 : 1;
}
