/* Arm semihosting calls (see semihosting.h). */
#include <stdint.h>

#include "semihosting.h"

#define SYS_OPEN 0x01u
#define SYS_CLOSE 0x02u
#define SYS_WRITE0 0x04u
#define SYS_WRITE 0x05u
#define SYS_READ 0x06u
#define SYS_EXIT_EXTENDED 0x20u
#define ADP_STOPPED_APPLICATION_EXIT 0x20026u

static uint32_t sh_call(uint32_t op, const void *arg)
{
    uint32_t ret;
    /* r0 = operation, r1 = argument; the host writes the result to r0. */
    __asm__ volatile("mov r0, %1\n\t"
                     "mov r1, %2\n\t"
                     "bkpt 0xAB\n\t"
                     "mov %0, r0"
                     : "=r"(ret)
                     : "r"(op), "r"(arg)
                     : "r0", "r1", "memory");
    return ret;
}

void sh_write0(const char *s)
{
    (void)sh_call(SYS_WRITE0, s);
}

int sh_open(const char *name, unsigned mode)
{
    uint32_t len = 0u;
    uint32_t block[3];
    while (name[len] != '\0') {
        len++;
    }
    block[0] = (uint32_t)name;
    block[1] = mode;
    block[2] = len; /* without the terminating NUL */
    return (int)sh_call(SYS_OPEN, block);
}

unsigned sh_read(int handle, void *buf, unsigned len)
{
    const uint32_t block[3] = {(uint32_t)handle, (uint32_t)buf, len};
    return sh_call(SYS_READ, block);
}

unsigned sh_write(int handle, const void *buf, unsigned len)
{
    const uint32_t block[3] = {(uint32_t)handle, (uint32_t)buf, len};
    return sh_call(SYS_WRITE, block);
}

int sh_close(int handle)
{
    const uint32_t block[1] = {(uint32_t)handle};
    return (int)sh_call(SYS_CLOSE, block);
}

void sh_exit(int code)
{
    const uint32_t block[2] = {ADP_STOPPED_APPLICATION_EXIT, (uint32_t)code};
    (void)sh_call(SYS_EXIT_EXTENDED, block);
    for (;;) {
        /* not reached under QEMU; a debugger that ignores the call stops here */
    }
}
