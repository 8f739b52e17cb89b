/* bxCAN driver for the STM32F405's CAN1 (RM0090 chapter 32), polled: no interrupt is used.
 *
 * The driver reaches the controller only through the `bxcan_regs *` it is given (the board
 * passes STM32_CAN1; the host tests pass a block of memory) and keeps its state in the `bxcan`
 * the caller owns. Clocks and pins (RCC, GPIOB PB8/PB9 AF9) are board code.
 *
 * Behaviour chosen for the firmware:
 *  - TXFP: the three transmit mailboxes send in request order, as gs_board_can_tx promises
 *    (by default bxCAN sends the lowest id first);
 *  - ABOM: the controller leaves bus-off by itself after 128 x 11 recessive bits, so that the
 *    safe commands can go out again; the bus-off itself is reported (bxcan_fault_entered);
 *  - TTCM: received frames carry the 16-bit CAN bit-time stamp of their start of frame, which
 *    lets bxcan_receive hand out the heads of FIFO 0 and FIFO 1 in bus order;
 *  - filter banks in 32-bit mask mode, one id each with every id bit, IDE and RTR compared
 *    (remote frames never match), alternately on FIFO 0 and FIFO 1; no id list: one bank
 *    accepting everything on FIFO 0.
 */
#ifndef BXCAN_H
#define BXCAN_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "gs_frame.h"
#include "stm32f405_regs.h"

/* In a receive-id list: the id is a 29-bit one (the same bit as the frame files' records). */
#define BXCAN_ID_EXTENDED 0x80000000u

/* Bit timing at APB1 = 42 MHz (HCLK 168 MHz / 4), 14 time quanta a bit, sample point at
 * (1 + BS1) / 14 = 85.7 %, SJW 1 tq:
 *   1 Mbit/s:   prescaler 3 (tq 71.4 ns), BS1 11, BS2 2
 *   500 kbit/s: prescaler 6 (tq 143 ns),  BS1 11, BS2 2
 * (register fields hold value - 1: BRP 2 / 5, TS1 10, TS2 1, SJW 0). */
#define BXCAN_BTR_1M_APB1_42MHZ 0x001A0002u
#define BXCAN_BTR_500K_APB1_42MHZ 0x001A0005u

typedef enum {
    BXCAN_OK = 0,
    BXCAN_ERR_TIMING,     /* no valid bit timing for this clock and bit rate */
    BXCAN_ERR_FILTERS,    /* more receive ids than CAN1 has filter banks, or a bad id */
    BXCAN_ERR_INIT_TIMEOUT,  /* INAK never set (or SLAK never cleared) after INRQ */
    BXCAN_ERR_NORMAL_TIMEOUT /* INAK never cleared after leaving init: no 11 recessive bits */
} bxcan_status;

typedef struct {
    uint32_t prescaler; /* 1..1024 */
    uint32_t bs1;       /* 1..16 tq */
    uint32_t bs2;       /* 1..8 tq */
    uint32_t sjw;       /* 1..4 tq */
    uint32_t sample_permille;
} bxcan_timing;

typedef struct {
    uint32_t btr;            /* CAN_BTR value (bxcan_btr) */
    const uint32_t *rx_ids;  /* ids to accept (BXCAN_ID_EXTENDED for 29-bit ones); NULL: all */
    size_t n_rx_ids;
    uint32_t timeout_polls;  /* MSR reads before a mode change counts as failed */
} bxcan_config;

typedef struct {
    bxcan_regs *r;
    uint32_t tx_refused; /* all three mailboxes busy, or a frame bxCAN cannot carry (FD, > 8) */
    uint32_t rx_overruns; /* FOVR seen: at least one frame lost each */
    uint32_t rx_remote;   /* remote frames dropped (accept-all filter only) */
    uint32_t esr_faults;  /* EPVF | BOFF as last seen, to report each entry once */
} bxcan;

/* The timing for `bitrate` from the APB1 clock `pclk_hz`: among prescalers giving an integer
 * 8..25 tq a bit, the sample point nearest 87.5 % (CiA 301), the finer tq on a tie; SJW 1.
 * False when none exists. 42 MHz gives the constants above; 16 MHz (HSI, no PLL) 1 Mbit/s is
 * prescaler 1, BS1 13, BS2 2 (87.5 %). */
bool bxcan_timing_for(uint32_t pclk_hz, uint32_t bitrate, bxcan_timing *t);
uint32_t bxcan_btr(const bxcan_timing *t);

/* Initialization mode (INRQ, leave sleep), bit timing, options, filters, then normal mode.
 * On an error the controller is left in initialization mode (off the bus). */
bxcan_status bxcan_init(bxcan *can, bxcan_regs *r, const bxcan_config *cfg);

/* The steps of bxcan_init, for a re-initialization. */
bxcan_status bxcan_enter_init(bxcan_regs *r, uint32_t timeout_polls);
bool bxcan_set_filters(bxcan_regs *r, const uint32_t *rx_ids, size_t n_rx_ids);
bxcan_status bxcan_leave_init(bxcan_regs *r, uint32_t timeout_polls);

/* Queue a classic data frame into a free transmit mailbox (TMEm): false when all three are
 * busy or the frame is FD / longer than 8 bytes (counted in tx_refused). */
bool bxcan_transmit(bxcan *can, const gs_frame *f);

/* At least one transmit mailbox is empty (TSR TME0..2). */
bool bxcan_tx_free(const bxcan *can);

/* A software queue in front of the three mailboxes: a tick may hand over more frames than three
 * (commands, status, heartbeat, acks), and the caller must not wait. Frames leave in the order
 * given: straight into a mailbox while nothing waits, else behind the queued ones. The ring
 * keeps one slot free: BXCAN_TXQ_LEN - 1 frames wait, plus three in the mailboxes. Indices are
 * single bytes, each written once per operation, so a fault handler interrupting an operation
 * loses or repeats at most that frame. */
#define BXCAN_TXQ_LEN 32u

typedef struct {
    uint32_t id;
    uint8_t len;
    uint8_t flags;
    uint8_t data[8];
} bxcan_txq_entry;

typedef struct {
    bxcan_txq_entry e[BXCAN_TXQ_LEN];
    volatile uint8_t head; /* next to send */
    volatile uint8_t tail; /* next free */
} bxcan_txq;

void bxcan_txq_init(bxcan_txq *q);

/* false (counted in can->tx_refused): a frame bxCAN cannot carry, or the queue is full. */
bool bxcan_txq_send(bxcan_txq *q, bxcan *can, const gs_frame *f);

/* Queued frames into free mailboxes, oldest first; call it whenever the main loop polls. */
void bxcan_txq_drain(bxcan_txq *q, bxcan *can);

/* Nothing queued and all three mailboxes empty: everything handed over has left. */
bool bxcan_txq_idle(const bxcan_txq *q, const bxcan *can);

/* The oldest received data frame: 1 when *f was written, 0 when both FIFOs are empty. The
 * output mailbox is released (RFOM); overruns are counted; remote frames are dropped. */
int bxcan_receive(bxcan *can, gs_frame *f);

/* True once each time the controller entered error-passive (EPVF) or bus-off (BOFF). */
bool bxcan_fault_entered(bxcan *can);

/* The controller is bus-off now (ESR BOFF): nothing it queues can go out until it recovers. */
bool bxcan_bus_off(const bxcan *can);

/* Drop every frame not yet sent: the queue emptied, each pending mailbox aborted (ABRQm), so
 * that commands computed before a bus-off are not sent after the recovery. */
void bxcan_txq_abort(bxcan_txq *q, bxcan *can);

/* Transmit and receive error counters (ESR TEC, REC). */
uint32_t bxcan_tec(const bxcan *can);
uint32_t bxcan_rec(const bxcan *can);

#endif /* BXCAN_H */
