/* Output and exit for the replay firmware, with two implementations of the same interface:
 * semihost.c (bare metal under QEMU or a debugger: ARM semihosting) and host_io.c (stdio, to
 * build the very same main.c on the development machine and compare the bytes it prints).
 * No printf, no heap: lines are assembled in a caller-visible buffer and written at once. */
#ifndef FW_IO_H
#define FW_IO_H

#include <stdint.h>

/** Append a NUL-terminated string to the current line. */
void fw_puts(const char *s);
/** Append the 8 lowercase hex digits of v. */
void fw_hex32(uint32_t v);
/** Append the 16 lowercase hex digits of v (printed as two 32-bit halves, high first). */
void fw_hex64(uint64_t v);
/** Append v in decimal (with a '-' sign when negative). */
void fw_dec(int32_t v);
/** Terminate the current line with '\n' and send it to the host. */
void fw_endline(void);
/** Flush and stop; status becomes the host's exit status (0..255). Does not return. */
void fw_exit(int status);

#endif
