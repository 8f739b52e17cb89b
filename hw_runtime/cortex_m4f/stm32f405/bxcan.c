/* bxCAN driver (see bxcan.h). References are to RM0090 rev. 19, chapter 32. */
#include "bxcan.h"

/* Called where the hardware answers: once each poll of a wait loop, after each write of a
 * write-1-to-clear bit and after each transmit request. Nothing on the target; the host tests define it to let their register
 * model answer, which is how they run the handshakes step by step. */
#ifndef BXCAN_HW_STEP
#define BXCAN_HW_STEP(r) ((void)(r))
#endif

#define TQ_MIN 8u  /* fewer quanta leave the sample point too coarse to place */
#define TQ_MAX 25u /* 1 + BS1 (16) + BS2 (8) */
#define SAMPLE_TARGET 875u
#define N_TX 3u
#define CAN1_BANKS_MAX 28u
#define RELEASE_POLLS 64u /* RFOM clears within a few APB1 cycles */

/* Wait until (MSR & mask) == want, at most `polls` reads. */
static bool wait_msr(bxcan_regs *r, uint32_t mask, uint32_t want, uint32_t polls)
{
    uint32_t k;
    for (k = 0u; k < polls; k++) {
        if ((r->MSR & mask) == want) {
            return true;
        }
        BXCAN_HW_STEP(r);
    }
    return (r->MSR & mask) == want;
}

bool bxcan_timing_for(uint32_t pclk_hz, uint32_t bitrate, bxcan_timing *t)
{
    uint32_t best_err = UINT32_MAX;
    uint32_t brp;
    t->prescaler = 0u; /* all written, whatever the result */
    t->bs1 = 0u;
    t->bs2 = 0u;
    t->sjw = 0u;
    t->sample_permille = 0u;
    if (bitrate == 0u) {
        return false;
    }
    /* Ascending prescaler: more quanta come first, so a tie keeps the finer resolution. */
    for (brp = 1u; brp <= 1024u; brp++) {
        uint32_t tq, bs1, bs2, sp, err;
        if (pclk_hz % (brp * bitrate) != 0u) {
            continue;
        }
        tq = pclk_hz / (brp * bitrate);
        if (tq < TQ_MIN || tq > TQ_MAX) {
            continue;
        }
        bs2 = (tq * (1000u - SAMPLE_TARGET) + 500u) / 1000u; /* round to the nearest quantum */
        if (bs2 < 1u) {
            bs2 = 1u;
        }
        if (tq - 1u - bs2 > 16u) { /* BS1 at most 16: move quanta into BS2 */
            bs2 = tq - 1u - 16u;
        }
        if (bs2 > 8u) {
            continue;
        }
        bs1 = tq - 1u - bs2;
        sp = 1000u * (1u + bs1) / tq;
        err = sp > SAMPLE_TARGET ? sp - SAMPLE_TARGET : SAMPLE_TARGET - sp;
        if (err < best_err) {
            best_err = err;
            t->prescaler = brp;
            t->bs1 = bs1;
            t->bs2 = bs2;
            t->sjw = 1u;
            t->sample_permille = sp;
        }
    }
    return best_err != UINT32_MAX;
}

uint32_t bxcan_btr(const bxcan_timing *t)
{
    return ((t->prescaler - 1u) << CAN_BTR_BRP_SHIFT) | ((t->bs1 - 1u) << CAN_BTR_TS1_SHIFT) |
           ((t->bs2 - 1u) << CAN_BTR_TS2_SHIFT) | ((t->sjw - 1u) << CAN_BTR_SJW_SHIFT);
}

bxcan_status bxcan_enter_init(bxcan_regs *r, uint32_t timeout_polls)
{
    /* 32.4.1: after reset the controller sleeps (SLEEP, SLAK set); INRQ with SLEEP cleared
     * asks for initialization mode, entered when INAK is set and SLAK cleared. */
    r->MCR = (r->MCR & ~CAN_MCR_SLEEP) | CAN_MCR_INRQ;
    if (!wait_msr(r, CAN_MSR_INAK | CAN_MSR_SLAK, CAN_MSR_INAK, timeout_polls)) {
        return BXCAN_ERR_INIT_TIMEOUT;
    }
    return BXCAN_OK;
}

/* Identifier register layout (32.9.3 CAN_RIxR; a 32-bit filter bank uses the same). */
static uint32_t id_bits(uint32_t id, bool extended)
{
    return extended ? ((id << CAN_IR_EXID_SHIFT) | CAN_IR_IDE) : (id << CAN_IR_STID_SHIFT);
}

bool bxcan_set_filters(bxcan_regs *r, const uint32_t *rx_ids, size_t n_rx_ids)
{
    /* CAN1 owns the banks below CAN2SB (32.9.4 CAN_FMR; 14 after reset). */
    uint32_t banks = (r->FMR & CAN_FMR_CAN2SB_MASK) >> CAN_FMR_CAN2SB_SHIFT;
    uint32_t mine, used = 0u, fifo1 = 0u;
    size_t k;
    if (banks > CAN1_BANKS_MAX) {
        banks = CAN1_BANKS_MAX;
    }
    if (rx_ids != NULL && n_rx_ids > banks) {
        return false;
    }
    if (rx_ids == NULL && banks == 0u) {
        return false;
    }
    mine = banks >= 32u ? UINT32_MAX : (1u << banks) - 1u;
    /* FINIT: banks may be changed (the bits above it are reserved, kept at their value). */
    r->FMR |= CAN_FMR_FINIT;
    r->FA1R &= ~mine; /* a bank's FR1/FR2 can change only while it is inactive */
    r->FM1R &= ~mine; /* mask mode */
    r->FS1R |= mine;  /* single 32-bit scale */
    if (rx_ids == NULL) {
        r->FB[0].FR1 = 0u;
        r->FB[0].FR2 = 0u; /* no bit compared: everything to FIFO 0 */
        used = 1u;
    } else {
        for (k = 0u; k < n_rx_ids; k++) {
            const bool ext = (rx_ids[k] & BXCAN_ID_EXTENDED) != 0u;
            const uint32_t id = rx_ids[k] & ~BXCAN_ID_EXTENDED;
            if (id > (ext ? GS_FRAME_EXT_MASK : GS_FRAME_STD_MASK)) {
                r->FMR &= ~CAN_FMR_FINIT;
                return false;
            }
            r->FB[k].FR1 = id_bits(id, ext);
            /* Compare the whole id of its kind, IDE and RTR: a standard filter cannot match
             * an extended frame sharing the top 11 bits, and remote frames are refused. */
            r->FB[k].FR2 = id_bits(ext ? GS_FRAME_EXT_MASK : GS_FRAME_STD_MASK, ext) | CAN_IR_IDE | CAN_IR_RTR;
            used |= 1u << k;
            if ((k & 1u) != 0u) {
                fifo1 |= 1u << k; /* odd banks on FIFO 1: six frames of buffering, not three */
            }
        }
    }
    r->FFA1R = (r->FFA1R & ~mine) | fifo1;
    r->FA1R |= used;
    r->FMR &= ~CAN_FMR_FINIT;
    return true;
}

bxcan_status bxcan_leave_init(bxcan_regs *r, uint32_t timeout_polls)
{
    /* Clearing INRQ: the controller joins the bus after 11 consecutive recessive bits, then
     * clears INAK (32.4.2). A bus held dominant, or a missing transceiver, never does. */
    r->MCR &= ~CAN_MCR_INRQ;
    if (!wait_msr(r, CAN_MSR_INAK, 0u, timeout_polls)) {
        return BXCAN_ERR_NORMAL_TIMEOUT;
    }
    return BXCAN_OK;
}

bxcan_status bxcan_init(bxcan *can, bxcan_regs *r, const bxcan_config *cfg)
{
    bxcan_status st;
    can->r = r;
    can->tx_refused = 0u;
    can->rx_overruns = 0u;
    can->rx_remote = 0u;
    can->esr_faults = 0u;
    st = bxcan_enter_init(r, cfg->timeout_polls);
    if (st != BXCAN_OK) {
        return st;
    }
    /* BTR and the options are writable only in initialization mode. DBF (frozen while a
     * debugger halts the core) keeps its reset value. */
    r->BTR = cfg->btr;
    r->MCR = (r->MCR & CAN_MCR_DBF) | CAN_MCR_INRQ | CAN_MCR_TXFP | CAN_MCR_ABOM | CAN_MCR_TTCM;
    if (!bxcan_set_filters(r, cfg->rx_ids, cfg->n_rx_ids)) {
        return BXCAN_ERR_FILTERS;
    }
    return bxcan_leave_init(r, cfg->timeout_polls);
}

static uint32_t le32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}

static void put_le32(uint8_t *p, uint32_t v)
{
    p[0] = (uint8_t)v;
    p[1] = (uint8_t)(v >> 8);
    p[2] = (uint8_t)(v >> 16);
    p[3] = (uint8_t)(v >> 24);
}

bool bxcan_tx_free(const bxcan *can)
{
    return (can->r->TSR & CAN_TSR_TME_ALL) != 0u;
}

/* A frame one mailbox can carry: classic, at most 8 bytes, an id of its kind. */
static bool carriable(const gs_frame *f)
{
    const bool ext = (f->flags & GS_FRAME_EXTENDED) != 0u;
    return (f->flags & GS_FRAME_FD) == 0u && f->len <= 8u && f->id <= (ext ? GS_FRAME_EXT_MASK : GS_FRAME_STD_MASK);
}

bool bxcan_transmit(bxcan *can, const gs_frame *f)
{
    bxcan_regs *r = can->r;
    const uint32_t tsr = r->TSR;
    const bool ext = (f->flags & GS_FRAME_EXTENDED) != 0u;
    uint8_t data[8] = {0u, 0u, 0u, 0u, 0u, 0u, 0u, 0u};
    uint32_t m;
    uint8_t k;
    if (!carriable(f)) {
        can->tx_refused++;
        return false;
    }
    for (m = 0u; m < N_TX; m++) {
        if ((tsr & (CAN_TSR_TME0 << m)) != 0u) {
            break;
        }
    }
    if (m == N_TX) {
        can->tx_refused++; /* never wait: the caller counts it and goes on */
        return false;
    }
    for (k = 0u; k < f->len; k++) {
        data[k] = f->data[k];
    }
    /* An empty mailbox (TMEm) may be written; setting TXRQ last hands it to the hardware. */
    r->TX[m].TDTR = f->len; /* DLC; TGT clear: no time stamp written into the data */
    r->TX[m].TDLR = le32(&data[0]);
    r->TX[m].TDHR = le32(&data[4]);
    r->TX[m].TIR = id_bits(f->id, ext) | CAN_TIR_TXRQ;
    BXCAN_HW_STEP(r); /* the request clears TMEm: the next TSR read sees the mailbox taken */
    return true;
}

/* The FIFO whose output mailbox holds the older frame, or -1 when both are empty. With TTCM
 * the TIME field is the CAN bit timer at start of frame (wrapping at 2^16 bit times, 65 ms at
 * 1 Mbit/s; the two heads are at most six frames apart). */
static int older_fifo(const bxcan_regs *r)
{
    const bool f0 = (r->RFR[0] & CAN_RFR_FMP_MASK) != 0u;
    const bool f1 = (r->RFR[1] & CAN_RFR_FMP_MASK) != 0u;
    uint16_t t0, t1;
    if (!f0 || !f1) {
        return f0 ? 0 : (f1 ? 1 : -1);
    }
    t0 = (uint16_t)(r->RX[0].RDTR >> CAN_DTR_TIME_SHIFT);
    t1 = (uint16_t)(r->RX[1].RDTR >> CAN_DTR_TIME_SHIFT);
    /* t1 - t0 modulo 2^16 in the upper half means t1 came first. */
    return (uint16_t)(t1 - t0) >= 0x8000u ? 1 : 0;
}

/* Hand the output mailbox back (RFOM, 32.9.3 CAN_RFxR). RFOM reads 1 until the next frame
 * has moved into the output mailbox: waiting for it keeps the next FMP read current, so a
 * frame is never read twice. */
static void release(bxcan_regs *r, int fifo)
{
    uint32_t k;
    r->RFR[fifo] = CAN_RFR_RFOM; /* FULL and FOVR are write-1-to-clear: written 0, untouched */
    for (k = 0u; k < RELEASE_POLLS && (r->RFR[fifo] & CAN_RFR_RFOM) != 0u; k++) {
        BXCAN_HW_STEP(r);
    }
}

int bxcan_receive(bxcan *can, gs_frame *f)
{
    bxcan_regs *r = can->r;
    unsigned n;
    int q;
    for (q = 0; q < 2; q++) {
        if ((r->RFR[q] & CAN_RFR_FOVR) != 0u) {
            can->rx_overruns++;
            r->RFR[q] = CAN_RFR_FOVR; /* rc_w1: only this bit written, no release */
            BXCAN_HW_STEP(r);
        }
    }
    /* At most the six frames both FIFOs hold: remote frames are skipped, never waited on. */
    for (n = 0u; n < 6u; n++) {
        uint32_t rir, rdtr, dlc;
        const int fifo = older_fifo(r);
        if (fifo < 0) {
            return 0;
        }
        rir = r->RX[fifo].RIR;
        rdtr = r->RX[fifo].RDTR;
        if ((rir & CAN_IR_RTR) != 0u) {
            can->rx_remote++;
            release(r, fifo);
            continue;
        }
        if ((rir & CAN_IR_IDE) != 0u) {
            f->id = rir >> CAN_IR_EXID_SHIFT;
            f->flags = GS_FRAME_EXTENDED;
        } else {
            f->id = rir >> CAN_IR_STID_SHIFT;
            f->flags = 0u;
        }
        dlc = rdtr & CAN_DTR_DLC_MASK;
        f->len = (uint8_t)(dlc > 8u ? 8u : dlc); /* classic DLC 9..15 still means 8 bytes */
        put_le32(&f->data[0], r->RX[fifo].RDLR);
        put_le32(&f->data[4], r->RX[fifo].RDHR);
        release(r, fifo); /* after every read: the next frame replaces this one */
        return 1;
    }
    return 0;
}

bool bxcan_fault_entered(bxcan *can)
{
    const uint32_t now = can->r->ESR & (CAN_ESR_EPVF | CAN_ESR_BOFF);
    const uint32_t entered = now & ~can->esr_faults;
    can->esr_faults = now;
    return entered != 0u;
}

bool bxcan_bus_off(const bxcan *can)
{
    return (can->r->ESR & CAN_ESR_BOFF) != 0u;
}

uint32_t bxcan_tec(const bxcan *can)
{
    return (can->r->ESR >> CAN_ESR_TEC_SHIFT) & 0xFFu;
}

uint32_t bxcan_rec(const bxcan *can)
{
    return (can->r->ESR >> CAN_ESR_REC_SHIFT) & 0xFFu;
}

void bxcan_txq_init(bxcan_txq *q)
{
    q->head = 0u;
    q->tail = 0u;
}

void bxcan_txq_drain(bxcan_txq *q, bxcan *can)
{
    while (q->head != q->tail && bxcan_tx_free(can)) {
        const bxcan_txq_entry *e = &q->e[q->head];
        gs_frame f;
        uint8_t k;
        f.id = e->id;
        f.len = e->len;
        f.flags = e->flags;
        for (k = 0u; k < 8u; k++) {
            f.data[k] = e->data[k];
        }
        (void)bxcan_transmit(can, &f); /* checked when queued, and a mailbox is free */
        q->head = (uint8_t)((q->head + 1u) % BXCAN_TXQ_LEN);
    }
}

bool bxcan_txq_send(bxcan_txq *q, bxcan *can, const gs_frame *f)
{
    uint8_t next, k;
    bxcan_txq_entry *e;
    if (!carriable(f)) {
        can->tx_refused++;
        return false;
    }
    bxcan_txq_drain(q, can);
    if (q->head == q->tail && bxcan_tx_free(can)) {
        return bxcan_transmit(can, f); /* nothing waits before it: straight out */
    }
    next = (uint8_t)((q->tail + 1u) % BXCAN_TXQ_LEN);
    if (next == q->head) {
        can->tx_refused++; /* full: the caller counts it and goes on */
        return false;
    }
    e = &q->e[q->tail];
    e->id = f->id;
    e->len = f->len;
    e->flags = f->flags;
    for (k = 0u; k < 8u; k++) {
        e->data[k] = k < f->len ? f->data[k] : 0u;
    }
    q->tail = next;
    return true;
}

bool bxcan_txq_idle(const bxcan_txq *q, const bxcan *can)
{
    return q->head == q->tail && (can->r->TSR & CAN_TSR_TME_ALL) == CAN_TSR_TME_ALL;
}

void bxcan_txq_abort(bxcan_txq *q, bxcan *can)
{
    q->head = q->tail;
    /* ABRQm are set-only; the status bits beside them are rc_w1 and written 0: untouched. */
    can->r->TSR = CAN_TSR_ABRQ_ALL;
    BXCAN_HW_STEP(can->r);
}
