/* Arm semihosting: console output, host files and the exit status, through the debugger (here QEMU with
 * `-semihosting-config enable=on,target=native`). Each call traps with `bkpt 0xAB`; on real
 * hardware without a debugger attached that is a HardFault, so this is for emulation only. */
#ifndef GS_SEMIHOSTING_H
#define GS_SEMIHOSTING_H

/* Write a NUL-terminated string to the host's console (SYS_WRITE0). */
void sh_write0(const char *s);

/* Files on the host, relative to QEMU's working directory. sh_open returns a handle, or -1;
 * mode is SH_MODE_RB (read) or SH_MODE_WB (create or truncate, write). sh_read and sh_write
 * return the number of bytes NOT transferred (0: all of them), as the semihosting calls do;
 * sh_read returning len means the end of the file. sh_close returns 0 on success. */
#define SH_MODE_RB 1u
#define SH_MODE_WB 5u
int sh_open(const char *name, unsigned mode);
unsigned sh_read(int handle, void *buf, unsigned len);
unsigned sh_write(int handle, const void *buf, unsigned len);
int sh_close(int handle);

/* End the emulation with `code` as the host process's exit status (SYS_EXIT_EXTENDED with
 * ADP_Stopped_ApplicationExit: plain SYS_EXIT cannot pass a status on 32-bit Arm). */
void sh_exit(int code) __attribute__((noreturn));

#endif /* GS_SEMIHOSTING_H */
