/* The firmware's CPU fault handling (fw_fault.c): the safe frames first, then the report. */
#ifndef GS_FW_FAULT_H
#define GS_FW_FAULT_H

#include "gs_core.h"

/* What a fault handler needs of the running firmware: the core (for gs_core_safe) and a frame
 * buffer to write its frames into (the tick's own: a faulted tick is abandoned anyway). */
typedef struct {
    gs_core core;
    gs_frame frames[GS_CORE_MAX_TX];
} fw_fault_target;

/* Enable MemManage, BusFault and UsageFault (else each escalates to HardFault) and the
 * division-by-zero trap. Call first thing in main(). */
void fw_fault_init(void);

/* From now on a fault sends t's safe frames. Call once t->core is initialised. */
void fw_fault_attach(fw_fault_target *t);

#ifdef GS_FW_PROVOKE
/* Test builds (-DGS_FW_PROVOKE=n, n the exception number; 2: a hang the watchdog must end):
 * fault now. fw_main.c calls it in tick GS_FW_PROVOKE_TICK, before the step. 7: a hang whose
 * watchdog NMI handler hangs as well, so that only the watchdog's reset ends it. */
void fw_provoke(void);
#endif

#endif /* GS_FW_FAULT_H */
