/* The STM32F405 board (QEMU `-M netduinoplus2`; RM0090): gs_board.h implemented with
 *   clock     hardware: PLL to SYSCLK 168 MHz, AHB 168, APB1 42 (CAN), APB2 84 MHz, from the
 *             crystal when GS_STM32_HSE_HZ is given (what CAN needs: HSI is only 1 % accurate)
 *             or from HSI 16 MHz; should the PLL not lock, the board stays on HSI 16 MHz and
 *             derives SysTick and the bit timing from that.
 *             QEMU (-DGS_SEMIHOST): clock-free start, RCC untouched. QEMU 7.2 does not model
 *             this RCC (its registers read 0, a PLL would never report ready) and runs the core
 *             and SysTick at a fixed 168 MHz, so the code assumes 168 MHz there.
 *   time      SysTick at the core clock, polled and extended to 32 bits in software (no
 *             interrupt: one read per 2^24 counts, 99.9 ms at 168 MHz, is enough, and the main
 *             loop reads it continuously); under -icount shift=0 one count is 1000/168
 *             instructions;
 *   CAN       hardware: bxcan.c on CAN1, PB8 RX / PB9 TX (AF9), at the binding's bit rate
 *             (GS_BITRATE; -DGS_CAN_BITRATE overrides it), accepting the binding's receive ids
 *             (GS_RX_IDS; -DGS_BOARD_RX_IDS overrides them), with a software queue in front of
 *             the three mailboxes;
 *             -DGS_CAN_SEMIHOST: can_semihost.c (QEMU has no bxCAN model);
 *   watchdog  IWDG on the ~32 kHz LSI, GS_FW_WDOG_TICKS tick periods. QEMU's netduinoplus2
 *             does not model the IWDG: the writes go nowhere and nothing resets a hung run;
 *   fault/exit  -DGS_SEMIHOST: flush the frame file, exit status over semihosting; hardware:
 *             the queued frames out (bounded wait), then a system reset (SCB AIRCR). */
#include "gs_board.h"

/* Frames from semihosted files mean a run under QEMU: semihosting for the rest too (console,
 * exit status) and QEMU's fixed clock, even when only -DGS_CAN_SEMIHOST was given. */
#if defined(GS_CAN_SEMIHOST) && !defined(GS_SEMIHOST)
#define GS_SEMIHOST 1
#endif

#include "bxcan.h"
#include "fw_clock.h"
#include "gs_spec.h"
#include "stm32f405_regs.h"

#ifdef GS_CAN_SEMIHOST
#include "can_semihost.h"
#endif
#ifdef GS_SEMIHOST
#include "semihosting.h"
#endif

#ifndef GS_CAN_BITRATE
#define GS_CAN_BITRATE GS_BITRATE /* the binding's `bitrate` */
#endif

/* Watchdog timeout in tick periods (nominal LSI): the LSI may run from 17 to 47 kHz, so the
 * real timeout is 0.68x to 1.9x this; 5 periods keep above three. */
#ifndef GS_FW_WDOG_TICKS
#define GS_FW_WDOG_TICKS 5u
#endif

#define HZ_168MHZ 168000000u
#define HZ_HSI 16000000u
#define CLOCK_POLLS 100000u /* ready-bit reads before a clock is declared absent */
#define CAN_POLLS 100000u   /* MSR reads for a bxCAN mode change (11 recessive bits: 11 us) */
#define IWDG_US_PER_COUNT 125u /* prescaler 4 on the nominal 32 kHz LSI */
#define FAULT_DRAIN_US 5000u /* 32 frames take about 4.3 ms at 1 Mbit/s */

/* The board's peripheral state. */
typedef struct {
    uint32_t core_hz;
    fw_clock clock; /* SysTick extended to 32 bits, and the timer-mode tick grid */
#ifndef GS_CAN_SEMIHOST
    bxcan can;
    bxcan_status can_status;
    bool can_fault_pending; /* the controller never joined the bus: one transport fault */
    bxcan_txq txq; /* one tick's frames even when no mailbox is free */
#endif
} stm32_board;

static stm32_board g_board;

/* ------------------------------------------------------------------ clock */

#ifndef GS_SEMIHOST
static bool wait_set(volatile uint32_t *reg, uint32_t mask, uint32_t want)
{
    uint32_t k;
    for (k = 0u; k < CLOCK_POLLS; k++) {
        if ((*reg & mask) == want) {
            return true;
        }
    }
    return false;
}

/* PLL input 2 MHz (PLLM; RM0090 7.3.2 recommends 2 MHz against jitter), VCO 336 MHz (PLLN 168),
 * SYSCLK 168 MHz (PLLP 2), 48 MHz for USB/SDIO (PLLQ 7). Returns the core clock in use. */
static uint32_t clock_init(void)
{
    stm32_rcc_regs *rcc = STM32_RCC;
#ifdef GS_STM32_HSE_HZ
#if (GS_STM32_HSE_HZ % 2000000) != 0
#error "GS_STM32_HSE_HZ must be a multiple of 2 MHz (PLL input 2 MHz)"
#endif
    const uint32_t pllm = (uint32_t)GS_STM32_HSE_HZ / 2000000u;
    const uint32_t src = RCC_PLLCFGR_PLLSRC_HSE;
    rcc->CR |= RCC_CR_HSEON;
    if (!wait_set(&rcc->CR, RCC_CR_HSERDY, RCC_CR_HSERDY)) {
        rcc->CR &= ~RCC_CR_HSEON;
        return HZ_HSI;
    }
#else
    const uint32_t pllm = HZ_HSI / 2000000u;
    const uint32_t src = 0u; /* HSI */
#endif
    /* 5 wait states before the clock goes up (RM0090 table 10: 150-168 MHz at 2.7-3.6 V);
     * caches and prefetch make up for them. Safe at any lower clock too. */
    STM32_FLASH->ACR = FLASH_ACR_LATENCY_5WS | FLASH_ACR_PRFTEN | FLASH_ACR_ICEN | FLASH_ACR_DCEN;
    if ((STM32_FLASH->ACR & 0x7u) != FLASH_ACR_LATENCY_5WS) {
        return HZ_HSI;
    }
    /* AHB /1, APB1 /4 = 42 MHz (at most 42), APB2 /2 = 84 MHz (at most 84). */
    rcc->CFGR = (0u << RCC_CFGR_HPRE_SHIFT) | (5u << RCC_CFGR_PPRE1_SHIFT) | (4u << RCC_CFGR_PPRE2_SHIFT);
    rcc->PLLCFGR = pllm | (168u << 6) | (0u << 16) | src | (7u << 24);
    rcc->CR |= RCC_CR_PLLON;
    if (!wait_set(&rcc->CR, RCC_CR_PLLRDY, RCC_CR_PLLRDY)) {
        rcc->CR &= ~RCC_CR_PLLON;
        rcc->CFGR = 0u; /* HSI with every bus at 16 MHz */
        return HZ_HSI;
    }
    rcc->CFGR = (rcc->CFGR & ~RCC_CFGR_SW_MASK) | RCC_CFGR_SW_PLL;
    if (!wait_set(&rcc->CFGR, RCC_CFGR_SWS_MASK, RCC_CFGR_SWS_PLL)) {
        rcc->CFGR = 0u;
        return HZ_HSI;
    }
    return HZ_168MHZ;
}
#endif

/* ------------------------------------------------------------------ time */

uint32_t gs_board_time_us(void)
{
    fw_clock_update(&g_board.clock);
    return g_board.clock.us;
}

uint32_t gs_board_cycles(void)
{
    fw_clock_update(&g_board.clock);
    return g_board.clock.counts;
}

bool gs_board_tick_due(void)
{
    return fw_clock_tick_due(&g_board.clock);
}

uint32_t gs_board_ticks_missed(void)
{
    return g_board.clock.missed;
}

/* ------------------------------------------------------------------ CAN */

#ifndef GS_CAN_SEMIHOST
#ifndef GS_BOARD_RX_IDS
#define GS_BOARD_RX_IDS GS_RX_IDS /* the ids the glue decodes: SYNC, sensors, parameter set */
#endif
/* Only these ids pass the filter banks (BXCAN_ID_EXTENDED on 29-bit ones); the glue would
 * ignore any other id anyway, so the filters only spare the core the work. */
static const uint32_t rx_ids[] = {GS_BOARD_RX_IDS};
#define RX_IDS rx_ids
#define N_RX_IDS (sizeof rx_ids / sizeof rx_ids[0])

/* CAN1 clocked, reset, and on PB8 (RX) / PB9 (TX), alternate function 9 (datasheet table 9). */
static void can1_pins_and_clock(void)
{
    stm32_rcc_regs *rcc = STM32_RCC;
    stm32_gpio_regs *gpiob = STM32_GPIOB;
    rcc->AHB1ENR |= RCC_AHB1ENR_GPIOBEN;
    rcc->APB1ENR |= RCC_APB1ENR_CAN1EN;
    (void)rcc->APB1ENR; /* the enable takes effect two clocks later (RM0090 7.3.24 note) */
    rcc->APB1RSTR |= RCC_APB1RSTR_CAN1RST; /* a known state after a warm reset through AIRCR */
    rcc->APB1RSTR &= ~RCC_APB1RSTR_CAN1RST;
    gpiob->AFR[1] = (gpiob->AFR[1] & ~0xFFu) | (GPIO_AF9_CAN1 << 0) | (GPIO_AF9_CAN1 << 4);
    gpiob->OSPEEDR = (gpiob->OSPEEDR & ~(0xFu << 16)) | (GPIO_SPEED_HIGH << 18);
    /* RX pulled up: with no transceiver the line idles recessive instead of floating. */
    gpiob->PUPDR = (gpiob->PUPDR & ~(0xFu << 16)) | (GPIO_PUPD_UP << 16);
    gpiob->OTYPER &= ~(1u << 9);
    gpiob->MODER = (gpiob->MODER & ~(0xFu << 16)) | (GPIO_MODE_AF << 16) | (GPIO_MODE_AF << 18);
}

static void can1_init(uint32_t apb1_hz)
{
    bxcan_timing t;
    bxcan_config cfg;
    can1_pins_and_clock();
    if (!bxcan_timing_for(apb1_hz, GS_CAN_BITRATE, &t)) {
        g_board.can_status = BXCAN_ERR_TIMING;
        return;
    }
    cfg.btr = bxcan_btr(&t);
    /* One id a bank: more ids than CAN1's 14 banks after reset and every id passes instead (the
     * glue ignores the others, counted), rather than a bus the board refuses to join. */
    cfg.rx_ids = N_RX_IDS <= 14u ? RX_IDS : (const uint32_t *)0;
    cfg.n_rx_ids = N_RX_IDS <= 14u ? N_RX_IDS : 0u;
    cfg.timeout_polls = CAN_POLLS;
    bxcan_txq_init(&g_board.txq);
    g_board.can_status = bxcan_init(&g_board.can, STM32_CAN1, &cfg);
}

/* Why CAN1 is off the bus, for the operator (QEMU: its registers read 0, INAK never comes). */
static const char *can_status_text(bxcan_status st)
{
    switch (st) {
    case BXCAN_ERR_TIMING:
        return "stm32f405: bxCAN off the bus: no bit timing for this clock\n";
    case BXCAN_ERR_FILTERS:
        return "stm32f405: bxCAN off the bus: receive ids do not fit the filter banks\n";
    case BXCAN_ERR_INIT_TIMEOUT:
        return "stm32f405: bxCAN off the bus: INAK never set (no controller or no clock)\n";
    case BXCAN_ERR_NORMAL_TIMEOUT:
        return "stm32f405: bxCAN off the bus: no 11 recessive bits (bus dominant or no transceiver)\n";
    case BXCAN_OK:
    default:
        return "";
    }
}

static bool in_handler_mode(void)
{
    uint32_t ipsr;
    __asm__ volatile("mrs %0, ipsr" : "=r"(ipsr));
    return ipsr != 0u;
}

/* Bounded wait for the queue and the mailboxes to empty: from a fault handler and before a
 * reset, which would abort the safe frames still pending. */
static void tx_flush(void)
{
    const uint32_t start = gs_board_time_us();
    if (g_board.can_status != BXCAN_OK) {
        return; /* off the bus: nothing was queued (and the driver may hold no registers) */
    }
    while (gs_board_time_us() - start < FAULT_DRAIN_US) {
        bxcan_txq_drain(&g_board.txq, &g_board.can);
        if (bxcan_txq_idle(&g_board.txq, &g_board.can)) {
            return;
        }
    }
}
#endif

int gs_board_can_rx(gs_frame *f)
{
#ifdef GS_CAN_SEMIHOST
    return cs_rx(f);
#else
    if (g_board.can_status != BXCAN_OK) {
        return 0; /* off the bus: the missing frames age, the supervisor reacts */
    }
    bxcan_txq_drain(&g_board.txq, &g_board.can); /* the main loop polls here: refill freed mailboxes */
    return bxcan_receive(&g_board.can, f);
#endif
}

bool gs_board_can_tx(const gs_frame *f)
{
#ifdef GS_CAN_SEMIHOST
    return cs_tx(f);
#else
    bool queued;
    if (g_board.can_status != BXCAN_OK) {
        return false;
    }
    if (bxcan_bus_off(&g_board.can)) {
        /* Refused, so that the firmware raises a transport fault now (zero torque, latched);
         * what waits is dropped, so that no command from before goes out after the recovery. */
        bxcan_txq_abort(&g_board.txq, &g_board.can);
        g_board.can.tx_refused++;
        return false;
    }
    queued = bxcan_txq_send(&g_board.txq, &g_board.can, f);
    if (in_handler_mode()) {
        tx_flush(); /* a fault handler: the safe frames must reach the bus before the reset */
    }
    return queued;
#endif
}

bool gs_board_can_fault(void)
{
#ifdef GS_CAN_SEMIHOST
    return false;
#else
    if (g_board.can_fault_pending) {
        g_board.can_fault_pending = false;
        return true;
    }
    return g_board.can_status == BXCAN_OK && bxcan_fault_entered(&g_board.can);
#endif
}

uint32_t gs_board_rx_lost(void)
{
#ifdef GS_CAN_SEMIHOST
    return 0u; /* a file loses nothing */
#else
    return g_board.can.rx_overruns; /* at least one frame each */
#endif
}

int gs_board_input_status(void)
{
#ifdef GS_CAN_SEMIHOST
    return cs_status();
#else
    return 0;
#endif
}

void gs_board_note_tick(uint32_t tick)
{
#ifdef GS_CAN_SEMIHOST
    cs_note_tick(tick);
#else
    (void)tick;
#endif
}

/* ------------------------------------------------------------------ watchdog */

/* IWDG: counts LSI / (4 << PR) down from RLR (12 bits); the smallest prescaler that fits the
 * timeout keeps the finest resolution. 0xCCCC starts it (and the LSI); from then on nothing
 * but a reset stops it. */
static void iwdg_start(uint32_t timeout_us)
{
    stm32_iwdg_regs *w = STM32_IWDG;
    uint32_t pr = 0u, reload, k;
    uint32_t counts = timeout_us / IWDG_US_PER_COUNT; /* 32-bit: no 64-bit division routine from libgcc */
    while (counts > 4096u && pr < 6u) {
        counts /= 2u;
        pr++;
    }
    reload = counts > 4096u ? 4095u : (counts == 0u ? 0u : counts - 1u);
    w->KR = IWDG_KEY_START;
    w->KR = IWDG_KEY_UNLOCK;
    w->PR = pr;
    w->RLR = reload;
    for (k = 0u; k < CLOCK_POLLS && (w->SR & (IWDG_SR_PVU | IWDG_SR_RVU)) != 0u; k++) {
    }
    w->KR = IWDG_KEY_RELOAD;
}

void gs_board_watchdog_feed(void)
{
    STM32_IWDG->KR = IWDG_KEY_RELOAD;
}

/* ------------------------------------------------------------------ init, idle, end */

void gs_board_init(void)
{
#ifdef GS_SEMIHOST
    const uint32_t core_hz = HZ_168MHZ; /* QEMU's fixed SYSCLK; RCC is not modelled */
#else
    const uint32_t core_hz = clock_init();
#endif
#ifdef GS_FW_TIMER
    const bool paced = true; /* timer mode: each tick sees its frames only */
#else
    const bool paced = false;
#endif
    g_board.core_hz = core_hz;
    fw_clock_start(&g_board.clock, core_hz / 1000000u, (uint32_t)GS_PERIOD_US);
#ifdef GS_CAN_SEMIHOST
    (void)cs_open(paced); /* a failure shows as the input's end with status 1 */
#else
    (void)paced;
    /* APB1 is core / 4 on the PLL, the core clock itself on HSI (CFGR prescalers at /1). */
    can1_init(core_hz == HZ_168MHZ ? core_hz / 4u : core_hz);
    if (g_board.can_status != BXCAN_OK) {
        g_board.can_fault_pending = true;
        gs_board_print(can_status_text(g_board.can_status));
    }
#endif
    iwdg_start(GS_FW_WDOG_TICKS * (uint32_t)GS_PERIOD_US);
}

void gs_board_idle(void)
{
    /* Nothing: no interrupt is enabled to end a WFI, and the bxCAN FIFOs are polled. */
}

void gs_board_print(const char *s)
{
#ifdef GS_SEMIHOST
    sh_write0(s);
#else
    (void)s; /* no console on this board */
#endif
}

#ifndef GS_SEMIHOST
__attribute__((noreturn)) static void system_reset(void)
{
    __asm__ volatile("dsb" ::: "memory");
    SCB_AIRCR = SCB_AIRCR_VECTKEY | SCB_AIRCR_SYSRESETREQ;
    __asm__ volatile("dsb" ::: "memory");
    for (;;) {
    }
}
#endif

void gs_board_fault(uint32_t code)
{
#ifdef GS_CAN_SEMIHOST
    (void)cs_flush(); /* the safe frames reach the host before the run ends */
#else
    tx_flush();
#endif
#ifdef GS_SEMIHOST
    sh_exit(64 + (int)code);
#else
    (void)code;
    system_reset();
#endif
}

void gs_board_exit(int status)
{
#ifdef GS_CAN_SEMIHOST
    if (cs_flush() != CS_OK && status == 0) {
        status = CS_IO_ERROR;
    }
#else
    tx_flush();
#endif
#ifdef GS_SEMIHOST
    sh_exit(status);
#else
    (void)status;
    system_reset();
#endif
}
