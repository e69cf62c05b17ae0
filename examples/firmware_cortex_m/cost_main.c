/* Cost firmware: the replay of main.c, but instead of outputs it prints how many SysTick ticks
 * each replay_step() call took, for instruction counting under `qemu-system-arm -icount`:
 *     "calib <ticks over 64 NOPs> <ticks over 128 NOPs> <ticks over none>"
 *     "init <status>"
 *     "<k> <status> <ticks>"      (one line per step of path 0)
 *     "end <steps>"
 * Under -icount shift=S the virtual clock advances 2^S ns per guest instruction, and SysTick
 * counts the board's CPU clock, so ticks are proportional to instructions; the NOP runs check
 * the ratio on each board (tvlqg.targets.cost). The DWT cycle counter would be the
 * natural tool on hardware, but QEMU does not model the DWT (CYCCNT reads as zero). */
#include <stdint.h>
#include <string.h>

#include "fw_io.h"
#include "replay.h"

#define COST_REG(addr) (*(volatile uint32_t *)(addr))
#define COST_SYST_CSR COST_REG(0xe000e010u)
#define COST_SYST_RVR COST_REG(0xe000e014u)
#define COST_SYST_CVR COST_REG(0xe000e018u)
#define COST_SYST_MASK 0x00ffffffu

/* SysTick counts down; the difference of two reads modulo 2^24 is the elapsed ticks. */
static uint32_t cost_elapsed(uint32_t before, uint32_t after)
{
    return (before - after) & COST_SYST_MASK;
}

/* Ticks between two SysTick loads separated by exactly 0, 64 or 128 NOPs, all in one asm
 * block so that the compiler cannot add instructions (low registers "l": Thumb-1 loads on the
 * M0 need r0-r7): the loads are 1, 65 and 129
 * instructions apart. */
#define COST_TIMED_NOPS(count, t_before, t_after)                                             \
    __asm__ volatile("ldr %0, [%2]\n\t.rept " #count "\n\tnop\n\t.endr\n\tldr %1, [%2]"       \
                     : "=&l"(t_before), "=&l"(t_after)                                       \
                     : "l"(&COST_SYST_CVR)                                                   \
                     : "memory")

static void cost_calibrate(void)
{
    uint32_t a0, b0, a64, b64, a128, b128;
    /* warm-up, discarded: the first interval after enabling SysTick is one instruction long */
    COST_TIMED_NOPS(0, a0, b0);
    COST_TIMED_NOPS(64, a64, b64);
    COST_TIMED_NOPS(128, a128, b128);
    COST_TIMED_NOPS(0, a0, b0);
    fw_puts("calib ");
    fw_dec((int32_t)cost_elapsed(a64, b64));
    fw_puts(" ");
    fw_dec((int32_t)cost_elapsed(a128, b128));
    fw_puts(" ");
    fw_dec((int32_t)cost_elapsed(a0, b0));
    fw_endline();
}

int main(void)
{
    replay_scalar_t in[REPLAY_IN_PER_STEP];
    replay_scalar_t out[REPLAY_OUT_PER_STEP];
    uint32_t k;
    int status;

    COST_SYST_RVR = COST_SYST_MASK;
    COST_SYST_CVR = 0u;
    COST_SYST_CSR = 5u; /* enable, processor clock, no interrupt */
    cost_calibrate();
    status = replay_init();
    fw_puts("init ");
    fw_dec((int32_t)status);
    fw_endline();
    for (k = 0; k < replay_steps; ++k) {
        uint32_t before, after;
        (void)memcpy(in, &replay_input_bits[(uint32_t)REPLAY_IN_PER_STEP * k], sizeof in);
        before = COST_SYST_CVR;
        status = replay_step(k, in, out);
        after = COST_SYST_CVR;
        fw_dec((int32_t)k);
        fw_puts(" ");
        fw_dec((int32_t)status);
        fw_puts(" ");
        fw_dec((int32_t)cost_elapsed(before, after));
        fw_endline();
    }
    fw_puts("end ");
    fw_dec((int32_t)replay_steps);
    fw_endline();
    return 0;
}
