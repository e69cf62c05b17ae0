/* What a port of fw_io provides: write a NUL-terminated piece of a line (or a whole line). */
#ifndef FW_IO_PORT_H
#define FW_IO_PORT_H

void fw_io_write_line(const char *line);

#endif
