/* Services of startup.c besides the reset path. */
#ifndef FW_STARTUP_H
#define FW_STARTUP_H

#include <stdint.h>

/** Exit status of the firmware when a fault or an unexpected exception was taken. */
#define FW_EXIT_FAULT 3

/** Bytes of stack touched since reset (high-water mark of the painted region). */
uint32_t fw_stack_used(void);

#endif
