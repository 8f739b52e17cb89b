/* STM32F405 registers the board and the bxCAN driver use, from the reference manual RM0090
 * (rev. 19): CAN (chapter 32), RCC (chapter 7), GPIO (chapter 8), IWDG (chapter 21), and the
 * interrupt positions of table 61.
 *
 * Peripherals are structs laid out as the manual's register maps, so that code reaches them
 * through a pointer: the bxCAN driver takes a `bxcan_regs *` and never names an address (a host
 * test hands it a block of ordinary memory). The base addresses are for board code only. */
#ifndef STM32F405_REGS_H
#define STM32F405_REGS_H

#include <stdint.h>

/* ------------------------------------------------------------------ interrupt positions */

#define STM32_IRQ_CAN1_TX 19
#define STM32_IRQ_CAN1_RX0 20
#define STM32_IRQ_CAN1_RX1 21
#define STM32_IRQ_CAN1_SCE 22
#define STM32_IRQ_CAN2_TX 63
#define STM32_IRQ_CAN2_RX0 64
#define STM32_IRQ_CAN2_RX1 65
#define STM32_IRQ_CAN2_SCE 66
#define STM32_IRQ_COUNT 82 /* positions 0..81 (FPU is the last) */

/* ------------------------------------------------------------------ bxCAN (RM0090 32.9) */

typedef struct {
    volatile uint32_t TIR;  /* identifier, IDE, RTR, TXRQ */
    volatile uint32_t TDTR; /* DLC, TGT, TIME */
    volatile uint32_t TDLR; /* data bytes 0..3 (byte 0 in bits 7:0) */
    volatile uint32_t TDHR; /* data bytes 4..7 */
} bxcan_tx_mailbox;

typedef struct {
    volatile uint32_t RIR;  /* identifier, IDE, RTR */
    volatile uint32_t RDTR; /* DLC, FMI, TIME */
    volatile uint32_t RDLR;
    volatile uint32_t RDHR;
} bxcan_rx_mailbox;

typedef struct {
    volatile uint32_t FR1; /* mask mode: identifier */
    volatile uint32_t FR2; /* mask mode: mask (1 = the bit must match) */
} bxcan_filter_bank;

/* Register map of RM0090 table 184 (offsets in the comments). */
typedef struct {
    volatile uint32_t MCR;  /* 0x000 master control */
    volatile uint32_t MSR;  /* 0x004 master status */
    volatile uint32_t TSR;  /* 0x008 transmit status */
    volatile uint32_t RFR[2]; /* 0x00C RF0R, 0x010 RF1R: receive FIFO 0 and 1 */
    volatile uint32_t IER;  /* 0x014 interrupt enable */
    volatile uint32_t ESR;  /* 0x018 error status */
    volatile uint32_t BTR;  /* 0x01C bit timing */
    uint32_t reserved0[88]; /* 0x020..0x17F */
    bxcan_tx_mailbox TX[3]; /* 0x180..0x1AF */
    bxcan_rx_mailbox RX[2]; /* 0x1B0..0x1CF: FIFO 0 and FIFO 1 output mailboxes */
    uint32_t reserved1[12]; /* 0x1D0..0x1FF */
    volatile uint32_t FMR;  /* 0x200 filter master */
    volatile uint32_t FM1R; /* 0x204 filter mode (0 mask, 1 list) */
    uint32_t reserved2;
    volatile uint32_t FS1R; /* 0x20C filter scale (1: one 32-bit filter) */
    uint32_t reserved3;
    volatile uint32_t FFA1R; /* 0x214 filter FIFO assignment (0 FIFO0, 1 FIFO1) */
    uint32_t reserved4;
    volatile uint32_t FA1R; /* 0x21C filter activation */
    uint32_t reserved5[8];  /* 0x220..0x23F */
    bxcan_filter_bank FB[28]; /* 0x240..0x31F */
} bxcan_regs;

/* CAN_MCR */
#define CAN_MCR_INRQ (1u << 0)  /* initialization request */
#define CAN_MCR_SLEEP (1u << 1) /* sleep mode request (set after reset) */
#define CAN_MCR_TXFP (1u << 2)  /* transmit FIFO priority: by request order, not by id */
#define CAN_MCR_RFLM (1u << 3)  /* receive FIFO locked mode */
#define CAN_MCR_NART (1u << 4)  /* no automatic retransmission */
#define CAN_MCR_AWUM (1u << 5)  /* automatic wakeup */
#define CAN_MCR_ABOM (1u << 6)  /* automatic bus-off management */
#define CAN_MCR_TTCM (1u << 7)  /* time triggered communication: TIME stamps in RDTxR */
#define CAN_MCR_RESET (1u << 15)
#define CAN_MCR_DBF (1u << 16) /* CAN frozen during debug */

/* CAN_MSR */
#define CAN_MSR_INAK (1u << 0) /* initialization acknowledge */
#define CAN_MSR_SLAK (1u << 1) /* sleep acknowledge */
#define CAN_MSR_ERRI (1u << 2)
#define CAN_MSR_WKUI (1u << 3)
#define CAN_MSR_SLAKI (1u << 4)

/* CAN_TSR: per mailbox m the status bits sit 8 * m higher; TMEm are bits 26..28. */
#define CAN_TSR_RQCP0 (1u << 0)
#define CAN_TSR_TXOK0 (1u << 1)
#define CAN_TSR_ABRQ0 (1u << 7)
#define CAN_TSR_ABRQ_ALL ((1u << 7) | (1u << 15) | (1u << 23))
#define CAN_TSR_TME0 (1u << 26)
#define CAN_TSR_TME_ALL (7u << 26)

/* CAN_RFxR */
#define CAN_RFR_FMP_MASK 0x3u /* FIFO message pending: 0..3 frames */
#define CAN_RFR_FULL (1u << 3)
#define CAN_RFR_FOVR (1u << 4) /* overrun: a frame was lost; rc_w1 */
#define CAN_RFR_RFOM (1u << 5) /* release output mailbox; cleared by hardware */

/* CAN_ESR */
#define CAN_ESR_EWGF (1u << 0) /* error warning: TEC or REC >= 96 */
#define CAN_ESR_EPVF (1u << 1) /* error passive: TEC or REC > 127 */
#define CAN_ESR_BOFF (1u << 2) /* bus-off: TEC > 255 */
#define CAN_ESR_LEC_SHIFT 4u
#define CAN_ESR_LEC_MASK (7u << 4)
#define CAN_ESR_TEC_SHIFT 16u
#define CAN_ESR_REC_SHIFT 24u

/* CAN_BTR: each field holds its value minus one (tq = (BRP + 1) APB1 clocks). */
#define CAN_BTR_BRP_SHIFT 0u /* 10 bits */
#define CAN_BTR_TS1_SHIFT 16u /* 4 bits: BS1 - 1 */
#define CAN_BTR_TS2_SHIFT 20u /* 3 bits: BS2 - 1 */
#define CAN_BTR_SJW_SHIFT 24u /* 2 bits: SJW - 1 */
#define CAN_BTR_LBKM (1u << 30) /* loop back */
#define CAN_BTR_SILM (1u << 31) /* silent */

/* CAN_TIxR / CAN_RIxR (and the filter registers in 32-bit scale, same layout) */
#define CAN_TIR_TXRQ (1u << 0)
#define CAN_IR_RTR (1u << 1)
#define CAN_IR_IDE (1u << 2)
#define CAN_IR_EXID_SHIFT 3u  /* 29-bit id in bits 31:3 */
#define CAN_IR_STID_SHIFT 21u /* 11-bit id in bits 31:21 */

/* CAN_TDTxR / CAN_RDTxR */
#define CAN_DTR_DLC_MASK 0xFu
#define CAN_RDTR_FMI_SHIFT 8u
#define CAN_DTR_TIME_SHIFT 16u

/* CAN_FMR */
#define CAN_FMR_FINIT (1u << 0) /* filter init mode */
#define CAN_FMR_CAN2SB_SHIFT 8u /* first bank of CAN2; banks below it belong to CAN1 */
#define CAN_FMR_CAN2SB_MASK (0x3Fu << 8)

/* ------------------------------------------------------------------ RCC, GPIO, IWDG, SCB */

typedef struct {
    volatile uint32_t CR;       /* 0x00 */
    volatile uint32_t PLLCFGR;  /* 0x04 */
    volatile uint32_t CFGR;     /* 0x08 */
    volatile uint32_t CIR;      /* 0x0C */
    volatile uint32_t AHB1RSTR; /* 0x10 */
    volatile uint32_t AHB2RSTR;
    volatile uint32_t AHB3RSTR;
    uint32_t reserved0;
    volatile uint32_t APB1RSTR; /* 0x20 */
    volatile uint32_t APB2RSTR;
    uint32_t reserved1[2];
    volatile uint32_t AHB1ENR; /* 0x30 */
    volatile uint32_t AHB2ENR;
    volatile uint32_t AHB3ENR;
    uint32_t reserved2;
    volatile uint32_t APB1ENR; /* 0x40 */
    volatile uint32_t APB2ENR;
    uint32_t reserved3[2];
    volatile uint32_t AHB1LPENR[4]; /* 0x50.. (unused here) */
    volatile uint32_t APB1LPENR;    /* 0x60 */
    volatile uint32_t APB2LPENR;
    uint32_t reserved4[2];
    volatile uint32_t BDCR; /* 0x70 */
    volatile uint32_t CSR;  /* 0x74: reset flags, LSI */
} stm32_rcc_regs;

#define STM32_RCC ((stm32_rcc_regs *)0x40023800u)
#define RCC_CR_HSION (1u << 0)
#define RCC_CR_HSIRDY (1u << 1)
#define RCC_CR_HSEON (1u << 16)
#define RCC_CR_HSERDY (1u << 17)
#define RCC_CR_PLLON (1u << 24)
#define RCC_CR_PLLRDY (1u << 25)
#define RCC_PLLCFGR_PLLSRC_HSE (1u << 22)
#define RCC_CFGR_SW_MASK 0x3u
#define RCC_CFGR_SW_PLL 0x2u
#define RCC_CFGR_SWS_MASK (0x3u << 2)
#define RCC_CFGR_SWS_PLL (0x2u << 2)
#define RCC_CFGR_HPRE_SHIFT 4u
#define RCC_CFGR_PPRE1_SHIFT 10u
#define RCC_CFGR_PPRE2_SHIFT 13u
#define RCC_AHB1ENR_GPIOBEN (1u << 1)
#define RCC_APB1ENR_CAN1EN (1u << 25)
#define RCC_APB1ENR_PWREN (1u << 28)
#define RCC_APB1RSTR_CAN1RST (1u << 25)
#define RCC_CSR_LSION (1u << 0)
#define RCC_CSR_LSIRDY (1u << 1)
#define RCC_CSR_IWDGRSTF (1u << 29)
#define RCC_CSR_RMVF (1u << 24)

typedef struct {
    volatile uint32_t MODER;   /* 2 bits a pin: 10 = alternate function */
    volatile uint32_t OTYPER;  /* 0 = push-pull */
    volatile uint32_t OSPEEDR; /* 2 bits a pin */
    volatile uint32_t PUPDR;   /* 2 bits a pin: 01 = pull-up */
    volatile uint32_t IDR;
    volatile uint32_t ODR;
    volatile uint32_t BSRR;
    volatile uint32_t LCKR;
    volatile uint32_t AFR[2]; /* AFRL pins 0..7, AFRH pins 8..15, 4 bits a pin */
} stm32_gpio_regs;

#define STM32_GPIOB ((stm32_gpio_regs *)0x40020400u)
#define GPIO_MODE_AF 0x2u
#define GPIO_PUPD_UP 0x1u
#define GPIO_SPEED_HIGH 0x2u
#define GPIO_AF9_CAN1 9u

#define STM32_CAN1 ((bxcan_regs *)0x40006400u)

typedef struct {
    volatile uint32_t KR;  /* key: 0xCCCC start, 0xAAAA reload, 0x5555 unlock PR/RLR */
    volatile uint32_t PR;  /* prescaler: LSI / 4 << PR */
    volatile uint32_t RLR; /* 12-bit reload */
    volatile uint32_t SR;  /* PVU, RVU: an update of PR / RLR in progress */
} stm32_iwdg_regs;

#define STM32_IWDG ((stm32_iwdg_regs *)0x40003000u)
#define IWDG_KEY_START 0xCCCCu
#define IWDG_KEY_RELOAD 0xAAAAu
#define IWDG_KEY_UNLOCK 0x5555u
#define IWDG_SR_PVU (1u << 0)
#define IWDG_SR_RVU (1u << 1)

typedef struct {
    volatile uint32_t ACR; /* 0x00: LATENCY in bits 2:0, caches */
} stm32_flash_regs;

#define STM32_FLASH ((stm32_flash_regs *)0x40023C00u)
#define FLASH_ACR_LATENCY_5WS 5u /* 150 < HCLK <= 168 MHz at 2.7-3.6 V (RM0090 table 10) */
#define FLASH_ACR_PRFTEN (1u << 8)
#define FLASH_ACR_ICEN (1u << 9)
#define FLASH_ACR_DCEN (1u << 10)

/* Cortex-M4 system control (ARMv7-M ARM B3.2): application interrupt and reset control. */
#define SCB_AIRCR (*(volatile uint32_t *)0xE000ED0Cu)
#define SCB_AIRCR_VECTKEY (0x05FAu << 16)
#define SCB_AIRCR_SYSRESETREQ (1u << 2)
#define SCB_VTOR (*(volatile uint32_t *)0xE000ED08u)

#endif /* STM32F405_REGS_H */
