/* Arm semihosting: console output and the exit status, through the debugger (here QEMU with
 * `-semihosting-config enable=on,target=native`). Each call traps with `bkpt 0xAB`; on real
 * hardware without a debugger attached that is a HardFault, so this is for emulation only. */
#ifndef GS_SEMIHOSTING_H
#define GS_SEMIHOSTING_H

/* Write a NUL-terminated string to the host's console (SYS_WRITE0). */
void sh_write0(const char *s);

/* End the emulation with `code` as the host process's exit status (SYS_EXIT_EXTENDED with
 * ADP_Stopped_ApplicationExit: plain SYS_EXIT cannot pass a status on 32-bit Arm). */
void sh_exit(int code) __attribute__((noreturn));

#endif /* GS_SEMIHOSTING_H */
