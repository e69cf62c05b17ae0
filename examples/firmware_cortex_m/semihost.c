/* fw_io port for bare metal: ARM semihosting (BKPT 0xAB in Thumb state, operation in r0,
 * argument in r1), as implemented by QEMU's -semihosting-config enable=on.
 *   SYS_WRITE0 (0x04): write a NUL-terminated string to the host console.
 *   SYS_EXIT_EXTENDED (0x20): stop with {ADP_Stopped_ApplicationExit, status}; unlike SYS_EXIT
 *   it carries the exit status for 32-bit guests, and QEMU exits with that status.
 * Without a debugger or semihosting host, BKPT halts the core: firmware for a real board would
 * replace this file (e.g. by a UART port). */
#include "fw_io.h"
#include "fw_io_port.h"

#define SEMIHOST_SYS_WRITE0 0x04u
#define SEMIHOST_SYS_EXIT_EXTENDED 0x20u
#define SEMIHOST_ADP_STOPPED_APPLICATION_EXIT 0x20026u

static uint32_t semihost_call(uint32_t op, const void *arg)
{
    register uint32_t r0 __asm__("r0") = op;
    register const void *r1 __asm__("r1") = arg;
    __asm__ volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}

void fw_io_write_line(const char *line)
{
    (void)semihost_call(SEMIHOST_SYS_WRITE0, line);
}

void fw_exit(int status)
{
    uint32_t block[2];
    block[0] = SEMIHOST_ADP_STOPPED_APPLICATION_EXIT;
    block[1] = (uint32_t)status;
    for (;;) {
        (void)semihost_call(SEMIHOST_SYS_EXIT_EXTENDED, block);
    }
}
