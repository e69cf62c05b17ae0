/* Minimal Cortex-M startup of our own (no CMSIS, no crt0): vector table, FPU enable on cores
 * that have one, .data copy, .bss zero, stack painting for the high-water mark, then main().
 *
 * newlib's rdimon crt0 has no vector table and leaves the FPU off (the first VFP instruction
 * would take a UsageFault), so the firmware brings its own. Symbols come from sections.ld. */
#include <stdint.h>

#include "fw_io.h"
#include "startup.h"

extern uint32_t fw_data_load[];  /* .data image in flash */
extern uint32_t fw_data_start[]; /* .data in RAM */
extern uint32_t fw_data_end[];
extern uint32_t fw_bss_start[];
extern uint32_t fw_bss_end[];
extern uint32_t fw_stack_limit[]; /* lowest address the stack may reach */
extern uint32_t fw_stack_top[];   /* initial SP */

int main(void);

void fw_reset_handler(void);
void fw_fault_handler(void);

#define FW_STACK_PAINT 0xa5a5a5a5u
#define FW_CPACR (*(volatile uint32_t *)0xe000ed88u)

/* Vector table: initial SP, reset, then the system exceptions. The M0 (ARMv6-M) treats the
 * slots of MemManage, BusFault and UsageFault as reserved; pointing them at the fault handler
 * is harmless. Interrupts are never enabled. */
__attribute__((section(".vectors"), used)) static void (*const fw_vectors[16])(void) = {
    (void (*)(void))(uintptr_t)fw_stack_top,
    fw_reset_handler,
    fw_fault_handler, /* NMI */
    fw_fault_handler, /* HardFault */
    fw_fault_handler, /* MemManage */
    fw_fault_handler, /* BusFault */
    fw_fault_handler, /* UsageFault */
    0, 0, 0, 0,
    fw_fault_handler, /* SVCall */
    fw_fault_handler, /* DebugMonitor */
    0,
    fw_fault_handler, /* PendSV */
    fw_fault_handler, /* SysTick */
};

static void fw_enable_fpu(void)
{
#if defined(__ARM_FP)
    FW_CPACR |= (0xfu << 20); /* CP10 and CP11: full access */
    __asm__ volatile("dsb\n\tisb" ::: "memory");
#endif
}

void fw_reset_handler(void)
{
    uint32_t *src = fw_data_load;
    uint32_t *dst = fw_data_start;
    uint32_t *p;

    fw_enable_fpu();
    while (dst < fw_data_end) {
        *dst++ = *src++;
    }
    for (p = fw_bss_start; p < fw_bss_end; ++p) {
        *p = 0u;
    }
    /* Paint the stack below the current frame (with a margin) for fw_stack_used(). */
    {
        uint32_t here;
        __asm__ volatile("mov %0, sp" : "=r"(here));
        for (p = fw_stack_limit; (uintptr_t)p < here - 64u; ++p) {
            *p = FW_STACK_PAINT;
        }
    }
    fw_exit(main());
}

uint32_t fw_stack_used(void)
{
    const uint32_t *p = fw_stack_limit;
    while (p < fw_stack_top && *p == FW_STACK_PAINT) {
        ++p;
    }
    return (uint32_t)((uintptr_t)fw_stack_top - (uintptr_t)p);
}

void fw_fault_handler(void)
{
    fw_puts("fault");
    fw_endline();
    fw_exit(FW_EXIT_FAULT);
}
