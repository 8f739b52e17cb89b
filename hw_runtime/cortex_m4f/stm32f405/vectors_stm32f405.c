/* The STM32F405's 82 interrupt vectors (RM0090 table 61, positions 0..81), placed by
 * stm32f405.ld right after the 16 core entries of startup.c's table.
 *
 * The firmware enables no interrupt: the bxCAN driver polls its mailboxes and FIFOs, and time
 * comes from polling SysTick. Every slot therefore points at a weak handler that treats the
 * interrupt as a program error; the CAN1 and CAN2 slots carry their reference-manual names so
 * that an interrupt-driven driver only has to define CAN1_RX0_IRQHandler and friends. */
#include "stm32f405_regs.h"

void stm32_unexpected_irq(void);

/* Undefined instruction: with the IRQ running at a priority the fault cannot preempt, this
 * escalates to HardFault, whose handler sends the safe frames and reports the fault. Reporting
 * from here instead would skip the safe frames. */
void stm32_unexpected_irq(void)
{
    __asm__ volatile("udf #0");
    for (;;) {
    }
}

#define WEAK_IRQ(name) void name(void) __attribute__((weak, alias("stm32_unexpected_irq")))
WEAK_IRQ(CAN1_TX_IRQHandler);
WEAK_IRQ(CAN1_RX0_IRQHandler);
WEAK_IRQ(CAN1_RX1_IRQHandler);
WEAK_IRQ(CAN1_SCE_IRQHandler);
WEAK_IRQ(CAN2_TX_IRQHandler);
WEAK_IRQ(CAN2_RX0_IRQHandler);
WEAK_IRQ(CAN2_RX1_IRQHandler);
WEAK_IRQ(CAN2_SCE_IRQHandler);

typedef void (*irq_handler)(void);
#define U stm32_unexpected_irq

__attribute__((section(".vectors_irq"), used)) static const irq_handler irq_vectors[STM32_IRQ_COUNT] = {
    U, U, U, U, U, U,         /*  0 WWDG, PVD, TAMP_STAMP, RTC_WKUP, FLASH, RCC */
    U, U, U, U, U,            /*  6 EXTI0..EXTI4 */
    U, U, U, U, U, U, U,      /* 11 DMA1_Stream0..6 */
    U,                        /* 18 ADC */
    [STM32_IRQ_CAN1_TX] = CAN1_TX_IRQHandler,
    [STM32_IRQ_CAN1_RX0] = CAN1_RX0_IRQHandler,
    [STM32_IRQ_CAN1_RX1] = CAN1_RX1_IRQHandler,
    [STM32_IRQ_CAN1_SCE] = CAN1_SCE_IRQHandler,
    U,                        /* 23 EXTI9_5 */
    U, U, U, U,               /* 24 TIM1_BRK_TIM9, TIM1_UP_TIM10, TIM1_TRG_COM_TIM11, TIM1_CC */
    U, U, U,                  /* 28 TIM2, TIM3, TIM4 */
    U, U, U, U,               /* 31 I2C1_EV, I2C1_ER, I2C2_EV, I2C2_ER */
    U, U,                     /* 35 SPI1, SPI2 */
    U, U, U,                  /* 37 USART1, USART2, USART3 */
    U, U, U,                  /* 40 EXTI15_10, RTC_Alarm, OTG_FS_WKUP */
    U, U, U, U,               /* 43 TIM8_BRK_TIM12, TIM8_UP_TIM13, TIM8_TRG_COM_TIM14, TIM8_CC */
    U, U, U,                  /* 47 DMA1_Stream7, FSMC, SDIO */
    U, U, U, U,               /* 50 TIM5, SPI3, UART4, UART5 */
    U, U,                     /* 54 TIM6_DAC, TIM7 */
    U, U, U, U, U,            /* 56 DMA2_Stream0..4 */
    U, U,                     /* 61 ETH, ETH_WKUP (absent on the F405: reserved slots) */
    [STM32_IRQ_CAN2_TX] = CAN2_TX_IRQHandler,
    [STM32_IRQ_CAN2_RX0] = CAN2_RX0_IRQHandler,
    [STM32_IRQ_CAN2_RX1] = CAN2_RX1_IRQHandler,
    [STM32_IRQ_CAN2_SCE] = CAN2_SCE_IRQHandler,
    U,                        /* 67 OTG_FS */
    U, U, U,                  /* 68 DMA2_Stream5..7 */
    U,                        /* 71 USART6 */
    U, U,                     /* 72 I2C3_EV, I2C3_ER */
    U, U, U, U,               /* 74 OTG_HS_EP1_OUT, OTG_HS_EP1_IN, OTG_HS_WKUP, OTG_HS */
    U, U,                     /* 78 DCMI, CRYP (F407/F415 only: reserved slots) */
    U,                        /* 80 HASH_RNG */
    U,                        /* 81 FPU */
};
