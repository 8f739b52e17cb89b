/* Host unit tests of the bxCAN driver (hw_runtime/cortex_m4f/stm32f405/bxcan.c) against a
 * register model: QEMU has no bxCAN, so this is where the driver meets the reference manual.
 *
 * The driver's register block is ordinary memory. Where the hardware would answer (each poll of
 * a wait loop, each write of a write-1-to-clear bit) the driver calls BXCAN_HW_STEP, defined
 * here as hw_step: it plays the controller's side of RM0090 chapter 32 (INRQ -> INAK, SLEEP ->
 * SLAK, RFOM releases the FIFO output mailbox, FOVR cleared by writing 1), so each handshake
 * runs step by step and a wait that never ends can be counted.
 *
 * Usage: bxcan_test            lists the tests
 *        bxcan_test NAME       runs one; prints "PASS NAME" or each failed check, exit 0 / 1. */
#include <stddef.h>
#include <stdio.h>
#include <string.h>

#include "stm32f405_regs.h"

static void hw_step(bxcan_regs *r);
#define BXCAN_HW_STEP(r) hw_step(r)
#include "bxcan.c"

/* ------------------------------------------------------------------ register model */

typedef struct {
    uint32_t rir, rdtr, rdlr, rdhr;
} mframe;

static struct {
    bxcan_regs regs;
    bool ack_init;  /* the controller answers INRQ / SLEEP (a clocked peripheral) */
    bool join_bus;  /* 11 recessive bits are seen after INRQ is cleared */
    unsigned polls; /* hw_step calls */
    bool btr_outside_init; /* BTR changed while INAK was clear (RM0090 32.9.2: init mode only) */
    uint32_t last_btr;
    mframe fifo[2][3];
    unsigned n[2];
    bool ovr[2];
    uint32_t published[2]; /* RFxR as the model last set it: a difference is a driver write */
    uint32_t writes[2][8]; /* RFxR values the driver wrote, in order */
    unsigned n_writes[2];
    uint32_t aborted; /* mailboxes whose ABRQ the model saw */
} hw;

static void hw_publish(int q)
{
    uint32_t v = hw.n[q];
    if (hw.n[q] == 3u) {
        v |= CAN_RFR_FULL;
    }
    if (hw.ovr[q]) {
        v |= CAN_RFR_FOVR;
    }
    if (hw.n[q] > 0u) {
        hw.regs.RX[q].RIR = hw.fifo[q][0].rir;
        hw.regs.RX[q].RDTR = hw.fifo[q][0].rdtr;
        hw.regs.RX[q].RDLR = hw.fifo[q][0].rdlr;
        hw.regs.RX[q].RDHR = hw.fifo[q][0].rdhr;
    }
    hw.regs.RFR[q] = v;
    hw.published[q] = v;
}

/* The reset values of RM0090 32.9 (MCR 0x00010002: SLEEP, DBF; MSR 0x00000C02: SLAK, SAMP, RX;
 * TSR 0x1C000000: TME0..2; BTR 0x01230000; FMR 0x2A1C0E01: FINIT, CAN2SB = 14). */
static void hw_reset(void)
{
    memset(&hw, 0, sizeof hw);
    hw.regs.MCR = 0x00010002u;
    hw.regs.MSR = 0x00000C02u;
    hw.regs.TSR = 0x1C000000u;
    hw.regs.BTR = 0x01230000u;
    hw.regs.FMR = 0x2A1C0E01u;
    hw.last_btr = hw.regs.BTR;
    hw.ack_init = true;
    hw.join_bus = true;
}

static void hw_step(bxcan_regs *r)
{
    int q;
    uint32_t m;
    hw.polls++;
    for (m = 0u; m < 3u; m++) {
        if ((r->TSR & (CAN_TSR_ABRQ0 << (8u * m))) != 0u) {
            hw.aborted |= 1u << m;
            r->TX[m].TIR &= ~CAN_TIR_TXRQ; /* aborted: the mailbox empty again, ABRQm cleared */
            r->TSR = (r->TSR & ~(CAN_TSR_ABRQ0 << (8u * m))) | (CAN_TSR_TME0 << m);
        }
        if ((r->TX[m].TIR & CAN_TIR_TXRQ) != 0u) {
            r->TSR &= ~(CAN_TSR_TME0 << m); /* a pending request: the mailbox is not empty */
        }
    }
    if (r->BTR != hw.last_btr && (r->MSR & CAN_MSR_INAK) == 0u) {
        hw.btr_outside_init = true;
    }
    hw.last_btr = r->BTR;
    if (hw.ack_init) {
        if ((r->MCR & CAN_MCR_INRQ) != 0u) {
            r->MSR = (r->MSR & ~(CAN_MSR_SLAK | CAN_MSR_INAK)) | CAN_MSR_INAK;
        } else if ((r->MCR & CAN_MCR_SLEEP) != 0u) {
            r->MSR = (r->MSR & ~(CAN_MSR_SLAK | CAN_MSR_INAK)) | CAN_MSR_SLAK;
        } else if (hw.join_bus) {
            r->MSR &= ~(CAN_MSR_SLAK | CAN_MSR_INAK);
        }
    }
    for (q = 0; q < 2; q++) {
        const uint32_t w = r->RFR[q];
        if (w == hw.published[q]) {
            continue;
        }
        if (hw.n_writes[q] < 8u) {
            hw.writes[q][hw.n_writes[q]++] = w;
        }
        if ((w & CAN_RFR_FOVR) != 0u) {
            hw.ovr[q] = false;
        }
        if ((w & CAN_RFR_RFOM) != 0u && hw.n[q] > 0u) {
            memmove(&hw.fifo[q][0], &hw.fifo[q][1], 2u * sizeof(mframe));
            hw.n[q]--;
        }
        hw_publish(q);
    }
}

static void hw_push(int q, uint32_t rir, uint32_t dlc, uint16_t time, uint32_t lo, uint32_t hi)
{
    mframe *f = &hw.fifo[q][hw.n[q]++];
    f->rir = rir;
    f->rdtr = dlc | ((uint32_t)time << CAN_DTR_TIME_SHIFT);
    f->rdlr = lo;
    f->rdhr = hi;
    hw_publish(q);
}

/* The frame in mailbox m went out: TXRQ cleared, TMEm set again (hw_step clears TMEm on a
 * request). */
static void hw_mailbox_sent(uint32_t m)
{
    hw.regs.TX[m].TIR &= ~CAN_TIR_TXRQ;
    hw.regs.TSR |= CAN_TSR_TME0 << m;
}

/* ------------------------------------------------------------------ checks */

static int failures;

#define CHECK(cond)                                                                   \
    do {                                                                              \
        if (!(cond)) {                                                                \
            printf("FAIL %s:%d: %s\n", __FILE__, __LINE__, #cond);                   \
            failures++;                                                               \
        }                                                                             \
    } while (0)

#define CHECK_EQ(got, want)                                                           \
    do {                                                                              \
        const unsigned long g_ = (unsigned long)(got), w_ = (unsigned long)(want);    \
        if (g_ != w_) {                                                               \
            printf("FAIL %s:%d: %s == 0x%lx, want 0x%lx\n", __FILE__, __LINE__, #got, g_, w_); \
            failures++;                                                               \
        }                                                                             \
    } while (0)

static bxcan_config config(const uint32_t *ids, size_t n)
{
    bxcan_config c;
    c.btr = BXCAN_BTR_1M_APB1_42MHZ;
    c.rx_ids = ids;
    c.n_rx_ids = n;
    c.timeout_polls = 100u;
    return c;
}

static bxcan started(void)
{
    bxcan can;
    const bxcan_config c = config(NULL, 0u);
    hw_reset();
    CHECK_EQ(bxcan_init(&can, &hw.regs, &c), BXCAN_OK);
    return can;
}

/* ------------------------------------------------------------------ tests */

/* RM0090 table 184 (CAN register map) and 7.3.25 / 8.4.11: the structs sit where the manual
 * puts each register. */
static void test_register_layout(void)
{
    CHECK_EQ(offsetof(bxcan_regs, MCR), 0x000u);
    CHECK_EQ(offsetof(bxcan_regs, MSR), 0x004u);
    CHECK_EQ(offsetof(bxcan_regs, TSR), 0x008u);
    CHECK_EQ(offsetof(bxcan_regs, RFR), 0x00Cu);
    CHECK_EQ(offsetof(bxcan_regs, IER), 0x014u);
    CHECK_EQ(offsetof(bxcan_regs, ESR), 0x018u);
    CHECK_EQ(offsetof(bxcan_regs, BTR), 0x01Cu);
    CHECK_EQ(offsetof(bxcan_regs, TX), 0x180u);
    CHECK_EQ(offsetof(bxcan_regs, TX[2].TDHR), 0x1ACu);
    CHECK_EQ(offsetof(bxcan_regs, RX), 0x1B0u);
    CHECK_EQ(offsetof(bxcan_regs, RX[1].RDHR), 0x1CCu);
    CHECK_EQ(offsetof(bxcan_regs, FMR), 0x200u);
    CHECK_EQ(offsetof(bxcan_regs, FM1R), 0x204u);
    CHECK_EQ(offsetof(bxcan_regs, FS1R), 0x20Cu);
    CHECK_EQ(offsetof(bxcan_regs, FFA1R), 0x214u);
    CHECK_EQ(offsetof(bxcan_regs, FA1R), 0x21Cu);
    CHECK_EQ(offsetof(bxcan_regs, FB), 0x240u);
    CHECK_EQ(offsetof(bxcan_regs, FB[27].FR2), 0x31Cu);
    CHECK_EQ(offsetof(stm32_rcc_regs, AHB1ENR), 0x30u);
    CHECK_EQ(offsetof(stm32_rcc_regs, APB1RSTR), 0x20u);
    CHECK_EQ(offsetof(stm32_rcc_regs, APB1ENR), 0x40u);
    CHECK_EQ(offsetof(stm32_rcc_regs, CSR), 0x74u);
    CHECK_EQ(offsetof(stm32_gpio_regs, AFR), 0x20u);
    CHECK_EQ(offsetof(stm32_iwdg_regs, SR), 0x0Cu);
}

/* 32.4.1: INRQ set and SLEEP cleared, wait for INAK set / SLAK clear; BTR written in
 * initialization mode; INRQ cleared, wait for INAK clear (normal mode). */
static void test_init_handshake(void)
{
    bxcan can;
    const bxcan_config c = config(NULL, 0u);
    hw_reset();
    CHECK_EQ(bxcan_init(&can, &hw.regs, &c), BXCAN_OK);
    CHECK(hw.polls >= 2u); /* it waited for both acknowledgements, not read MSR once */
    CHECK(!hw.btr_outside_init);
    CHECK_EQ(hw.regs.BTR, 0x001A0002u);
    /* Normal mode: INRQ and SLEEP clear; TXFP, ABOM, TTCM set; DBF kept at its reset value. */
    CHECK_EQ(hw.regs.MCR, CAN_MCR_DBF | CAN_MCR_TXFP | CAN_MCR_ABOM | CAN_MCR_TTCM);
    CHECK_EQ(hw.regs.MSR & (CAN_MSR_INAK | CAN_MSR_SLAK), 0u);
    CHECK(can.r == &hw.regs);
}

/* A controller without its clock (or QEMU's unmodelled block) never sets INAK: the driver gives
 * up after its poll budget, with BTR untouched (it is writable in init mode only). */
static void test_init_timeout(void)
{
    bxcan can;
    const bxcan_config c = config(NULL, 0u);
    hw_reset();
    hw.ack_init = false;
    CHECK_EQ(bxcan_init(&can, &hw.regs, &c), BXCAN_ERR_INIT_TIMEOUT);
    CHECK_EQ(hw.polls, 100u);
    CHECK_EQ(hw.regs.BTR, 0x01230000u);
    CHECK_EQ(hw.regs.MCR & (CAN_MCR_INRQ | CAN_MCR_SLEEP), CAN_MCR_INRQ);
}

/* A bus held dominant: INAK stays set after INRQ is cleared (32.4.2, 11 recessive bits). */
static void test_leave_init_timeout(void)
{
    bxcan can;
    const bxcan_config c = config(NULL, 0u);
    hw_reset();
    hw.join_bus = false;
    CHECK_EQ(bxcan_init(&can, &hw.regs, &c), BXCAN_ERR_NORMAL_TIMEOUT);
    CHECK_EQ(hw.regs.MSR & CAN_MSR_INAK, CAN_MSR_INAK);
    CHECK_EQ(hw.regs.MCR & CAN_MCR_INRQ, 0u);
}

/* 32.7.7: bit time = tq * (1 + BS1 + BS2), tq = (BRP + 1) / APB1; fields hold value - 1. */
static void test_bit_timing(void)
{
    bxcan_timing t;
    CHECK(bxcan_timing_for(42000000u, 1000000u, &t));
    CHECK_EQ(t.prescaler, 3u);
    CHECK_EQ(t.bs1, 11u);
    CHECK_EQ(t.bs2, 2u);
    CHECK_EQ(t.sjw, 1u);
    CHECK_EQ(t.sample_permille, 857u);
    CHECK_EQ(bxcan_btr(&t), BXCAN_BTR_1M_APB1_42MHZ);
    CHECK_EQ(42000000u / (t.prescaler * (1u + t.bs1 + t.bs2)), 1000000u);
    CHECK(bxcan_timing_for(42000000u, 500000u, &t));
    CHECK_EQ(t.prescaler, 6u);
    CHECK_EQ(t.bs1, 11u);
    CHECK_EQ(t.bs2, 2u);
    CHECK_EQ(bxcan_btr(&t), BXCAN_BTR_500K_APB1_42MHZ);
    /* BRP in bits 9:0, TS1 19:16, TS2 22:20, SJW 25:24 */
    CHECK_EQ(BXCAN_BTR_500K_APB1_42MHZ & 0x3FFu, 5u);
    CHECK_EQ((BXCAN_BTR_500K_APB1_42MHZ >> 16) & 0xFu, 10u);
    CHECK_EQ((BXCAN_BTR_500K_APB1_42MHZ >> 20) & 0x7u, 1u);
    CHECK_EQ((BXCAN_BTR_500K_APB1_42MHZ >> 24) & 0x3u, 0u);
    /* HSI without PLL: APB1 16 MHz */
    CHECK(bxcan_timing_for(16000000u, 1000000u, &t));
    CHECK_EQ(t.prescaler, 1u);
    CHECK_EQ(t.bs1, 13u);
    CHECK_EQ(t.bs2, 2u);
    CHECK_EQ(t.sample_permille, 875u);
    /* 7 MHz cannot make 1 Mbit/s with at least 8 quanta; 0 bit/s is no rate. */
    CHECK(!bxcan_timing_for(7000000u, 1000000u, &t));
    CHECK(!bxcan_timing_for(42000000u, 0u, &t));
}

/* 32.7.4: 32-bit mask mode (FM1R 0, FS1R 1), identifier in FR1, mask in FR2 with the
 * CAN_RIxR layout; FFA1R picks the FIFO, FA1R activates; FINIT around the change. */
static void test_filters_ids(void)
{
    bxcan can;
    const uint32_t ids[3] = {0x080u, 0x101u, 0x18FF0001u | BXCAN_ID_EXTENDED};
    const bxcan_config c = config(ids, 3u);
    hw_reset();
    hw.regs.FM1R = 0x3FFFu; /* list mode everywhere, as a previous configuration might leave */
    CHECK_EQ(bxcan_init(&can, &hw.regs, &c), BXCAN_OK);
    CHECK_EQ(hw.regs.FM1R & 0x3FFFu, 0u);
    CHECK_EQ(hw.regs.FS1R & 0x3FFFu, 0x3FFFu);
    CHECK_EQ(hw.regs.FA1R, 0x7u);
    CHECK_EQ(hw.regs.FFA1R, 0x2u);
    CHECK_EQ(hw.regs.FB[0].FR1, 0x080u << 21);
    CHECK_EQ(hw.regs.FB[0].FR2, 0xFFE00006u); /* STID[10:0], IDE, RTR compared */
    CHECK_EQ(hw.regs.FB[1].FR1, 0x101u << 21);
    CHECK_EQ(hw.regs.FB[2].FR1, (0x18FF0001u << 3) | CAN_IR_IDE);
    CHECK_EQ(hw.regs.FB[2].FR2, 0xFFFFFFFEu); /* EXID[28:0], IDE, RTR */
    CHECK_EQ(hw.regs.FMR, 0x2A1C0E00u); /* FINIT cleared, CAN2SB and reserved bits kept */
}

static void test_filters_accept_all_and_refusals(void)
{
    bxcan can;
    uint32_t many[15];
    const uint32_t bad[1] = {0x800u}; /* 12 bits: not a standard id */
    bxcan_config c = config(NULL, 0u);
    size_t k;
    hw_reset();
    CHECK_EQ(bxcan_init(&can, &hw.regs, &c), BXCAN_OK);
    CHECK_EQ(hw.regs.FA1R, 0x1u);
    CHECK_EQ(hw.regs.FB[0].FR1, 0u);
    CHECK_EQ(hw.regs.FB[0].FR2, 0u);
    CHECK_EQ(hw.regs.FFA1R, 0u);
    for (k = 0u; k < 15u; k++) {
        many[k] = 0x100u + (uint32_t)k;
    }
    hw_reset();
    c = config(many, 15u); /* CAN1 has banks 0..13 (CAN2SB 14) */
    CHECK_EQ(bxcan_init(&can, &hw.regs, &c), BXCAN_ERR_FILTERS);
    CHECK_EQ(hw.regs.FA1R, 0u);
    CHECK_EQ(hw.regs.MSR & CAN_MSR_INAK, CAN_MSR_INAK); /* left off the bus */
    hw_reset();
    c = config(bad, 1u);
    CHECK_EQ(bxcan_init(&can, &hw.regs, &c), BXCAN_ERR_FILTERS);
    CHECK_EQ(hw.regs.FMR & CAN_FMR_FINIT, 0u);
}

static gs_frame frame(uint32_t id, uint8_t flags, uint8_t len)
{
    gs_frame f;
    uint8_t k;
    memset(&f, 0, sizeof f);
    f.id = id;
    f.flags = flags;
    f.len = len;
    for (k = 0u; k < len; k++) {
        f.data[k] = (uint8_t)(0x11u * (k + 1u));
    }
    return f;
}

/* 32.7.1: an empty mailbox (TSR TMEm) takes TDTR (DLC), TDLR/TDHR (data), then TIR with TXRQ;
 * the hardware clears TMEm. With all three busy the frame is refused, nothing written. */
static void test_transmit_mailboxes(void)
{
    bxcan can = started();
    gs_frame f = frame(0x123u, 0u, 3u);
    CHECK(bxcan_tx_free(&can));
    CHECK(bxcan_transmit(&can, &f));
    CHECK_EQ(hw.regs.TX[0].TIR, (0x123u << 21) | CAN_TIR_TXRQ);
    CHECK_EQ(hw.regs.TX[0].TDTR, 3u);
    CHECK_EQ(hw.regs.TX[0].TDLR, 0x00332211u);
    CHECK_EQ(hw.regs.TX[0].TDHR, 0u);
    CHECK_EQ(hw.regs.TSR & CAN_TSR_TME_ALL, CAN_TSR_TME_ALL & ~CAN_TSR_TME0); /* mailbox 0 taken */
    f = frame(0x1ABCDEFu, GS_FRAME_EXTENDED, 8u);
    CHECK(bxcan_transmit(&can, &f));
    CHECK_EQ(hw.regs.TX[1].TIR, (0x1ABCDEFu << 3) | CAN_IR_IDE | CAN_TIR_TXRQ);
    CHECK_EQ(hw.regs.TX[1].TDTR, 8u);
    CHECK_EQ(hw.regs.TX[1].TDLR, 0x44332211u);
    CHECK_EQ(hw.regs.TX[1].TDHR, 0x88776655u);
    f = frame(0x7FFu, 0u, 0u);
    CHECK(bxcan_transmit(&can, &f));
    CHECK_EQ(hw.regs.TX[2].TIR, (0x7FFu << 21) | CAN_TIR_TXRQ);
    /* all three busy */
    CHECK(!bxcan_tx_free(&can));
    f = frame(0x200u, 0u, 1u);
    CHECK(!bxcan_transmit(&can, &f));
    CHECK_EQ(can.tx_refused, 1u);
    CHECK_EQ(hw.regs.TX[0].TIR, (0x123u << 21) | CAN_TIR_TXRQ);
    /* mailbox 1 sent (TME1 set again): the next frame goes there */
    hw_mailbox_sent(1u);
    CHECK(bxcan_transmit(&can, &f));
    CHECK_EQ(hw.regs.TX[1].TIR, (0x200u << 21) | CAN_TIR_TXRQ);
    CHECK_EQ(hw.regs.TX[1].TDTR, 1u);
}

static void test_transmit_refuses_what_bxcan_cannot_carry(void)
{
    bxcan can = started();
    gs_frame fd = frame(0x100u, GS_FRAME_FD, 8u);
    gs_frame long_frame = frame(0x100u, 0u, 8u);
    gs_frame wide = frame(0x800u, 0u, 1u);
    long_frame.len = 9u;
    CHECK(!bxcan_transmit(&can, &fd));
    CHECK(!bxcan_transmit(&can, &long_frame));
    CHECK(!bxcan_transmit(&can, &wide));
    CHECK_EQ(can.tx_refused, 3u);
    CHECK_EQ(hw.regs.TX[0].TIR, 0u);
}

/* 32.7.5: FMP counts pending frames; the output mailbox is read, then RFOM releases it and the
 * next frame moves in. The driver writes RFOM alone (FULL and FOVR are rc_w1). */
static void test_receive_fifo0_release(void)
{
    bxcan can = started();
    gs_frame f;
    hw_push(0, 0x081u << 21, 4u, 10u, 0x04030201u, 0u);
    hw_push(0, 0x082u << 21, 2u, 20u, 0x0000BBAAu, 0u);
    CHECK_EQ(hw.regs.RFR[0] & CAN_RFR_FMP_MASK, 2u);
    CHECK_EQ(bxcan_receive(&can, &f), 1);
    CHECK_EQ(f.id, 0x081u);
    CHECK_EQ(f.flags, 0u);
    CHECK_EQ(f.len, 4u);
    CHECK_EQ(f.data[0], 1u);
    CHECK_EQ(f.data[3], 4u);
    CHECK_EQ(hw.n_writes[0], 1u);
    CHECK_EQ(hw.writes[0][0], CAN_RFR_RFOM);
    CHECK_EQ(hw.regs.RFR[0] & CAN_RFR_FMP_MASK, 1u);
    CHECK_EQ(bxcan_receive(&can, &f), 1);
    CHECK_EQ(f.id, 0x082u);
    CHECK_EQ(f.data[1], 0xBBu);
    CHECK_EQ(hw.regs.RFR[0] & CAN_RFR_FMP_MASK, 0u);
    CHECK_EQ(bxcan_receive(&can, &f), 0);
    CHECK_EQ(hw.n_writes[0], 2u);
}

/* Both FIFOs pending: the older start of frame (TTCM TIME stamp in RDTxR 31:16) first, also
 * across the 16-bit timer's wrap. */
static void test_receive_fifo1_in_bus_order(void)
{
    bxcan can = started();
    gs_frame f;
    hw_push(0, 0x100u << 21, 1u, 0x0010u, 0xA0u, 0u);
    hw_push(1, 0x101u << 21, 1u, 0x0008u, 0xA1u, 0u);
    CHECK_EQ(bxcan_receive(&can, &f), 1);
    CHECK_EQ(f.id, 0x101u);
    CHECK_EQ(hw.writes[1][0], CAN_RFR_RFOM);
    CHECK_EQ(hw.n_writes[0], 0u);
    CHECK_EQ(bxcan_receive(&can, &f), 1);
    CHECK_EQ(f.id, 0x100u);
    hw_push(0, 0x200u << 21, 0u, 0x0002u, 0u, 0u); /* after the wrap */
    hw_push(1, 0x201u << 21, 0u, 0xFFF0u, 0u, 0u); /* before it */
    CHECK_EQ(bxcan_receive(&can, &f), 1);
    CHECK_EQ(f.id, 0x201u);
    CHECK_EQ(f.len, 0u);
    CHECK_EQ(bxcan_receive(&can, &f), 1);
    CHECK_EQ(f.id, 0x200u);
    CHECK_EQ(bxcan_receive(&can, &f), 0);
}

/* CAN_RIxR: IDE set, EXID in bits 31:3; DLC 9..15 of a classic frame is 8 bytes. */
static void test_receive_extended_and_dlc(void)
{
    bxcan can = started();
    gs_frame f;
    hw_push(0, (0x1FFFFFFFu << 3) | CAN_IR_IDE, 12u, 1u, 0x44332211u, 0x88776655u);
    CHECK_EQ(bxcan_receive(&can, &f), 1);
    CHECK_EQ(f.id, 0x1FFFFFFFu);
    CHECK_EQ(f.flags, GS_FRAME_EXTENDED);
    CHECK_EQ(f.len, 8u);
    CHECK_EQ(f.data[7], 0x88u);
    hw_push(1, (0x0000001u << 3) | CAN_IR_IDE, 8u, 2u, 0u, 0u);
    CHECK_EQ(bxcan_receive(&can, &f), 1);
    CHECK_EQ(f.id, 1u);
    CHECK_EQ(f.flags, GS_FRAME_EXTENDED);
}

/* A remote frame (RTR) under the accept-all filter is released and skipped; an overrun (FOVR)
 * is counted and cleared by writing FOVR alone, without releasing a frame. */
static void test_receive_remote_and_overrun(void)
{
    bxcan can = started();
    gs_frame f;
    hw_push(0, (0x300u << 21) | CAN_IR_RTR, 0u, 1u, 0u, 0u);
    hw_push(0, 0x301u << 21, 1u, 2u, 0x5Au, 0u);
    CHECK_EQ(bxcan_receive(&can, &f), 1);
    CHECK_EQ(f.id, 0x301u);
    CHECK_EQ(can.rx_remote, 1u);
    CHECK_EQ(hw.n_writes[0], 2u);
    hw_reset();
    can = started();
    hw.n_writes[0] = 0u;
    hw_push(0, 0x400u << 21, 1u, 1u, 1u, 0u);
    hw_push(0, 0x401u << 21, 1u, 2u, 2u, 0u);
    hw_push(0, 0x402u << 21, 1u, 3u, 3u, 0u);
    hw.ovr[0] = true;
    hw_publish(0);
    CHECK_EQ(hw.regs.RFR[0], 3u | CAN_RFR_FULL | CAN_RFR_FOVR);
    CHECK_EQ(bxcan_receive(&can, &f), 1);
    CHECK_EQ(can.rx_overruns, 1u);
    CHECK_EQ(f.id, 0x400u);
    CHECK_EQ(hw.n_writes[0], 2u);
    CHECK_EQ(hw.writes[0][0], CAN_RFR_FOVR);
    CHECK_EQ(hw.writes[0][1], CAN_RFR_RFOM);
    CHECK(!hw.ovr[0]);
    CHECK_EQ(bxcan_receive(&can, &f), 1);
    CHECK_EQ(can.rx_overruns, 1u); /* counted once */
}

/* 32.7.6 / CAN_ESR: error passive (EPVF, TEC or REC > 127) and bus-off (BOFF, TEC > 255) are
 * reported once each time they are entered; TEC in bits 23:16, REC in 31:24. */
static void test_bus_off_reported(void)
{
    bxcan can = started();
    CHECK(!bxcan_fault_entered(&can));
    hw.regs.ESR = CAN_ESR_EWGF | (100u << CAN_ESR_TEC_SHIFT); /* warning only: no fault */
    CHECK(!bxcan_fault_entered(&can));
    hw.regs.ESR = CAN_ESR_EWGF | CAN_ESR_EPVF | (130u << CAN_ESR_TEC_SHIFT) | (5u << CAN_ESR_REC_SHIFT);
    CHECK(bxcan_fault_entered(&can));
    CHECK_EQ(bxcan_tec(&can), 130u);
    CHECK_EQ(bxcan_rec(&can), 5u);
    CHECK(!bxcan_fault_entered(&can)); /* still passive: not a new fault */
    hw.regs.ESR = CAN_ESR_EWGF | CAN_ESR_EPVF | CAN_ESR_BOFF | (255u << CAN_ESR_TEC_SHIFT) | (3u << CAN_ESR_LEC_SHIFT);
    CHECK(bxcan_fault_entered(&can));
    CHECK_EQ(bxcan_tec(&can), 255u);
    hw.regs.ESR = 0u; /* ABOM: recovered after 128 x 11 recessive bits */
    CHECK(!bxcan_fault_entered(&can));
    hw.regs.ESR = CAN_ESR_BOFF;
    CHECK(bxcan_fault_entered(&can));
}


/* The queue in front of the mailboxes: frames leave in the order given, the queue takes what the
 * mailboxes cannot, a full queue refuses (counted), and draining refills freed mailboxes oldest
 * first (with TXFP the mailboxes then send in that order too). */
static void test_tx_queue_keeps_the_order(void)
{
    bxcan can = started();
    bxcan_txq q;
    gs_frame f;
    uint32_t k;
    bxcan_txq_init(&q);
    for (k = 0u; k < 5u; k++) {
        f = frame(0x100u + k, 0u, 1u);
        CHECK(bxcan_txq_send(&q, &can, &f));
    }
    CHECK_EQ(hw.regs.TX[0].TIR >> 21, 0x100u);
    CHECK_EQ(hw.regs.TX[1].TIR >> 21, 0x101u);
    CHECK_EQ(hw.regs.TX[2].TIR >> 21, 0x102u);
    CHECK(!bxcan_txq_idle(&q, &can));
    bxcan_txq_drain(&q, &can); /* nothing free: nothing moves */
    CHECK_EQ(hw.regs.TX[0].TIR >> 21, 0x100u);
    hw_mailbox_sent(1u);
    bxcan_txq_drain(&q, &can);
    CHECK_EQ(hw.regs.TX[1].TIR, (0x103u << 21) | CAN_TIR_TXRQ); /* the oldest waiting one */
    hw_mailbox_sent(0u);
    hw_mailbox_sent(2u);
    /* a new frame while 0x104 still waits goes behind it, not straight into the free mailbox */
    f = frame(0x1FFu, 0u, 2u);
    CHECK(bxcan_txq_send(&q, &can, &f));
    CHECK_EQ(hw.regs.TX[0].TIR >> 21, 0x104u);
    CHECK_EQ(hw.regs.TX[2].TIR >> 21, 0x1FFu);
    CHECK_EQ(hw.regs.TX[2].TDTR, 2u);
    hw_mailbox_sent(0u);
    hw_mailbox_sent(1u);
    hw_mailbox_sent(2u);
    CHECK(bxcan_txq_idle(&q, &can));
    CHECK_EQ(can.tx_refused, 0u);
}

static void test_tx_queue_full_and_refusals(void)
{
    bxcan can = started();
    bxcan_txq q;
    gs_frame f = frame(0x300u, 0u, 8u);
    gs_frame fd = frame(0x301u, GS_FRAME_FD, 8u);
    uint32_t k, accepted = 0u;
    bxcan_txq_init(&q);
    hw.regs.TSR &= ~CAN_TSR_TME_ALL; /* all three mailboxes busy: everything queues */
    for (k = 0u; k < BXCAN_TXQ_LEN + 2u; k++) {
        accepted += bxcan_txq_send(&q, &can, &f) ? 1u : 0u;
    }
    CHECK_EQ(accepted, BXCAN_TXQ_LEN - 1u);
    CHECK_EQ(can.tx_refused, 3u);
    CHECK(!bxcan_txq_send(&q, &can, &fd)); /* FD: refused before queueing */
    CHECK_EQ(can.tx_refused, 4u);
    CHECK_EQ(hw.regs.TX[0].TIR, 0u);
    hw.regs.TSR |= CAN_TSR_TME_ALL;
    bxcan_txq_drain(&q, &can); /* three of the queued frames, one a mailbox */
    CHECK_EQ(hw.regs.TX[2].TIR, (0x300u << 21) | CAN_TIR_TXRQ);
    CHECK_EQ(hw.regs.TX[2].TDHR, 0x88776655u);
}

/* 32.7.1 / CAN_TSR: ABRQm aborts a pending mailbox. After a bus-off the board drops what it
 * had not sent, so no command computed before the fault goes out after the recovery (ABOM). */
static void test_tx_abort_after_bus_off(void)
{
    bxcan can = started();
    bxcan_txq q;
    gs_frame f = frame(0x120u, 0u, 2u);
    uint32_t k;
    bxcan_txq_init(&q);
    for (k = 0u; k < 5u; k++) {
        CHECK(bxcan_txq_send(&q, &can, &f));
    }
    CHECK(!bxcan_bus_off(&can));
    hw.regs.ESR = CAN_ESR_BOFF | CAN_ESR_EPVF | (255u << CAN_ESR_TEC_SHIFT);
    CHECK(bxcan_bus_off(&can));
    bxcan_txq_abort(&q, &can);
    CHECK_EQ(hw.aborted, 0x7u);
    CHECK(bxcan_txq_idle(&q, &can)); /* queue empty, TME0..2 set again */
    CHECK_EQ(hw.regs.TX[0].TIR & CAN_TIR_TXRQ, 0u);
    hw.regs.ESR = 0u;
    CHECK(!bxcan_bus_off(&can));
    f = frame(0x121u, 0u, 1u);
    CHECK(bxcan_txq_send(&q, &can, &f)); /* after the recovery: straight into mailbox 0 */
    CHECK_EQ(hw.regs.TX[0].TIR, (0x121u << 21) | CAN_TIR_TXRQ);
}

typedef struct {
    const char *name;
    void (*run)(void);
} test_case;

static const test_case tests[] = {
    {"register_layout", test_register_layout},
    {"init_handshake", test_init_handshake},
    {"init_timeout", test_init_timeout},
    {"leave_init_timeout", test_leave_init_timeout},
    {"bit_timing", test_bit_timing},
    {"filters_ids", test_filters_ids},
    {"filters_accept_all_and_refusals", test_filters_accept_all_and_refusals},
    {"transmit_mailboxes", test_transmit_mailboxes},
    {"transmit_refuses_what_bxcan_cannot_carry", test_transmit_refuses_what_bxcan_cannot_carry},
    {"receive_fifo0_release", test_receive_fifo0_release},
    {"receive_fifo1_in_bus_order", test_receive_fifo1_in_bus_order},
    {"receive_extended_and_dlc", test_receive_extended_and_dlc},
    {"receive_remote_and_overrun", test_receive_remote_and_overrun},
    {"bus_off_reported", test_bus_off_reported},
    {"tx_queue_keeps_the_order", test_tx_queue_keeps_the_order},
    {"tx_queue_full_and_refusals", test_tx_queue_full_and_refusals},
    {"tx_abort_after_bus_off", test_tx_abort_after_bus_off},
};

int main(int argc, char **argv)
{
    size_t k;
    if (argc < 2) {
        for (k = 0u; k < sizeof tests / sizeof tests[0]; k++) {
            printf("%s\n", tests[k].name);
        }
        return 0;
    }
    for (k = 0u; k < sizeof tests / sizeof tests[0]; k++) {
        if (strcmp(argv[1], tests[k].name) == 0) {
            tests[k].run();
            if (failures == 0) {
                printf("PASS %s\n", tests[k].name);
            }
            return failures == 0 ? 0 : 1;
        }
    }
    printf("no test %s\n", argv[1]);
    return 2;
}
