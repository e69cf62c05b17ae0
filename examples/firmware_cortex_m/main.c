/* Replay firmware: feeds a compiled-in input sequence to replay_step() and prints the raw bit
 * pattern of every output. For each of replay_paths paths it calls replay_init() and then
 * replay_step() for k = 0..replay_steps-1, printing
 *     "init <status>"
 *     "<k> <status> <hex bits of out[0]> ... <hex bits of out[OUT-1]>"     (one line per step)
 * and finally "stack <bytes>" (target only) and "end <paths> <steps>".
 * Exit status: 0 if every init and step returned 0, 1 if any returned another status, 3 on a
 * fault (startup.c). Bit patterns are copied with memcpy (no type punning through pointers), so
 * the text is exactly the IEEE-754 encoding. The same file builds for the host (host_io.c,
 * -DFW_HOST) to compare byte for byte. */
#include <stdint.h>
#include <string.h>

#include "fw_io.h"
#include "replay.h"
#ifndef FW_HOST
#include "startup.h"
#endif

static void replay_put_bits(replay_scalar_t v)
{
    replay_bits_t bits;
    (void)memcpy(&bits, &v, sizeof bits);
#if REPLAY_SCALAR_DOUBLE
    fw_hex64(bits);
#else
    fw_hex32(bits);
#endif
}

int main(void)
{
    replay_scalar_t in[REPLAY_IN_PER_STEP];
    replay_scalar_t out[REPLAY_OUT_PER_STEP];
    const replay_bits_t *next = replay_input_bits;
    int all_ok = 1;
    uint32_t p, k;

    for (p = 0; p < replay_paths; ++p) {
        int status = replay_init();
        all_ok = all_ok && status == 0;
        fw_puts("init ");
        fw_dec((int32_t)status);
        fw_endline();
        for (k = 0; k < replay_steps; ++k) {
            unsigned i;
            (void)memcpy(in, next, sizeof in);
            next += REPLAY_IN_PER_STEP;
            for (i = 0; i < REPLAY_OUT_PER_STEP; ++i) {
                out[i] = (replay_scalar_t)0;
            }
            status = replay_step(k, in, out);
            all_ok = all_ok && status == 0;
            fw_dec((int32_t)k);
            fw_puts(" ");
            fw_dec((int32_t)status);
            for (i = 0; i < REPLAY_OUT_PER_STEP; ++i) {
                fw_puts(" ");
                replay_put_bits(out[i]);
            }
            fw_endline();
        }
    }
#ifndef FW_HOST
    fw_puts("stack ");
    fw_dec((int32_t)fw_stack_used());
    fw_endline();
#endif
    fw_puts("end ");
    fw_dec((int32_t)replay_paths);
    fw_puts(" ");
    fw_dec((int32_t)replay_steps);
    fw_endline();
    return all_ok ? 0 : 1;
}
