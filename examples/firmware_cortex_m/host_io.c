/* fw_io port for the development machine: the same main.c built natively prints the same lines
 * to stdout, so firmware output and host output can be compared byte for byte. */
#include <stdio.h>
#include <stdlib.h>

#include "fw_io.h"
#include "fw_io_port.h"

void fw_io_write_line(const char *line)
{
    (void)fputs(line, stdout);
}

void fw_exit(int status)
{
    (void)fflush(stdout);
    exit(status);
}
