/* Interface between the replay firmware (main.c) and what it replays. An adapter (written by
 * tvlqg.targets for a generated controller, or selftest_fparith.c) implements replay_init and
 * replay_step; replay_config.h and the input table are generated next to it.
 *
 * replay_config.h defines:
 *   REPLAY_SCALAR_DOUBLE  1 for double, 0 for float
 *   REPLAY_IN_PER_STEP    scalars read per step (e.g. the state x_k, n values)
 *   REPLAY_OUT_PER_STEP   scalars written per step (e.g. u_k, m values)
 * and the input table is
 *   const replay_bits_t replay_input_bits[replay_paths * replay_steps * REPLAY_IN_PER_STEP],
 * row-major by path, then step, holding raw IEEE-754 bit patterns so that every input reaches
 * the target exactly. */
#ifndef REPLAY_H
#define REPLAY_H

#include <stdint.h>

#include "replay_config.h"

#if REPLAY_SCALAR_DOUBLE
typedef double replay_scalar_t;
typedef uint64_t replay_bits_t;
#else
typedef float replay_scalar_t;
typedef uint32_t replay_bits_t;
#endif

extern const replay_bits_t replay_input_bits[];
extern const uint32_t replay_paths; /* runs, each from replay_init() */
extern const uint32_t replay_steps; /* steps per run */

/** Prepare the replayed object (called before each path); returns its status code. */
int replay_init(void);

/**
 * One step k (0-based within the path): reads in[0..REPLAY_IN_PER_STEP-1], writes out[0..REPLAY_OUT_PER_STEP-1].
 * Returns the status code the object reported (printed, not interpreted).
 */
int replay_step(uint32_t k, const replay_scalar_t *in, replay_scalar_t *out);

#endif
