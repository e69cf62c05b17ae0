/* Line assembly shared by semihost.c and host_io.c: both only provide fw_io_write_line and
 * fw_exit. Fixed buffer; a line longer than FW_LINE_MAX is sent in pieces (never truncated). */
#include "fw_io.h"
#include "fw_io_port.h"

#define FW_LINE_MAX 96

static char fw_line[FW_LINE_MAX + 2];
static unsigned fw_len;

static void fw_putc(char c)
{
    if (fw_len == FW_LINE_MAX) {
        fw_line[fw_len] = '\0';
        fw_io_write_line(fw_line);
        fw_len = 0;
    }
    fw_line[fw_len++] = c;
}

void fw_puts(const char *s)
{
    while (*s != '\0') {
        fw_putc(*s++);
    }
}

void fw_hex32(uint32_t v)
{
    static const char digits[] = "0123456789abcdef";
    int shift;
    for (shift = 28; shift >= 0; shift -= 4) {
        fw_putc(digits[(v >> (unsigned)shift) & 0xfu]);
    }
}

void fw_hex64(uint64_t v)
{
    fw_hex32((uint32_t)(v >> 32));
    fw_hex32((uint32_t)(v & 0xffffffffu));
}

void fw_dec(int32_t v)
{
    char tmp[12];
    unsigned n = 0;
    uint32_t mag = (v < 0) ? (uint32_t)0 - (uint32_t)v : (uint32_t)v;
    if (v < 0) {
        fw_putc('-');
    }
    do {
        tmp[n++] = (char)('0' + (int)(mag % 10u));
        mag /= 10u;
    } while (mag != 0u);
    while (n > 0u) {
        fw_putc(tmp[--n]);
    }
}

void fw_endline(void)
{
    fw_line[fw_len++] = '\n';
    fw_line[fw_len] = '\0';
    fw_io_write_line(fw_line);
    fw_len = 0;
}
