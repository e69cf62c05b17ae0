/* Probe of a generated scheduled LQG controller with actuator limits (tests/test_lqg_actuator.py):
 * a fixed sequence of init, saturating steps, applied, track, a failed step and init_with, every
 * value printed as a C99 hex float ("%a", exact) for the golden model to compare bit for bit.
 * The prefix is "act"; the test builds it with the strict flags on gcc and clang. */
#include <math.h>
#include <stdio.h>

#include "act.h"

static void put(const char *tag, const act_scalar *v, unsigned count)
{
    unsigned i;
    printf("%s", tag);
    for (i = 0U; i < count; ++i) {
        printf(" %a", (double)v[i]);
    }
    printf("\n");
}

/* the ring in logical order (u_{k-D} first) */
static void put_ring(const act_lqg *s)
{
#if ACT_D > 0
    act_scalar r[ACT_D * ACT_M];
    unsigned j, i;
    for (j = 0U; j < ACT_D; ++j) {
        for (i = 0U; i < ACT_M; ++i) {
            r[j * ACT_M + i] = s->u_hist[((s->core.head + j) % ACT_D) * ACT_M + i];
        }
    }
    put("ring", r, ACT_D * ACT_M);
#else
    (void)s;
    printf("ring\n");
#endif
}

static int within(const act_scalar *u)
{
    unsigned i;
    for (i = 0U; i < ACT_M; ++i) {
        if (u[i] < act_tables.u_min[i] || u[i] > act_tables.u_max[i]) {
            return 0;
        }
    }
    return 1;
}

int main(void)
{
    static act_lqg s;
    act_scalar y[ACT_ROWS], u[ACT_M], ua[ACT_M], up[(ACT_D > 0 ? ACT_D : 1) * ACT_M];
    unsigned i, k;
    int inside = 1;
    tvlqg_status st = act_init(&s);
    printf("init %d\n", (int)st);
    for (k = 0U; k < 6U; ++k) { /* large readings: the law saturates */
        for (i = 0U; i < ACT_ROWS; ++i) {
            y[i] = (act_scalar)(4.0 + (double)k);
        }
        st = act_step(&s, y, act_sensors_next(&s), u);
        printf("step %d %lu\n", (int)st, (unsigned long)s.info);
        put("u", u, ACT_M);
        put("x", s.xhat, ACT_N);
        put_ring(&s);
        inside = inside && within(u);
    }
    for (i = 0U; i < ACT_M; ++i) {
        ua[i] = (act_scalar)0.125;
    }
    st = act_applied(&s, ua);
    printf("applied %d\n", (int)st);
    put("x", s.xhat, ACT_N);
    put_ring(&s);
    ua[0] = (act_scalar)NAN;
    st = act_applied(&s, ua);
    printf("applied %d\n", (int)st);
    put("x", s.xhat, ACT_N);
    put_ring(&s);
    for (i = 0U; i < ACT_M; ++i) {
        ua[i] = (act_scalar)0.5; /* beyond u_max: recorded as given */
    }
    st = act_track(&s, y, act_sensors_next(&s), ua);
    printf("track %d %lu\n", (int)st, (unsigned long)s.info);
    put("x", s.xhat, ACT_N);
    put_ring(&s);
    ua[0] = (act_scalar)NAN;
    st = act_track(&s, y, act_sensors_next(&s), ua);
    printf("track %d %lu\n", (int)st, (unsigned long)s.info);
    put("x", s.xhat, ACT_N);
    put_ring(&s);
    st = act_step(&s, y, act_sensors_next(&s), u);
    printf("step %d %lu\n", (int)st, (unsigned long)s.info);
    put("u", u, ACT_M);
    put("x", s.xhat, ACT_N);
    put_ring(&s);
    inside = inside && within(u);
    st = act_step(&s, y, 0xFFFFFFFFUL, u); /* a bad mask: the fallback */
    printf("step %d %lu\n", (int)st, (unsigned long)s.info);
    put("u", u, ACT_M);
    put("x", s.xhat, ACT_N);
    put_ring(&s);
    inside = inside && within(u);
    printf("within %d\n", inside);
    for (i = 0U; i < (ACT_D > 0 ? ACT_D : 1U) * ACT_M; ++i) {
        up[i] = (act_scalar)0;
    }
    up[0] = act_tables.u_max[0] * (act_scalar)2; /* outside the limits, inside u_bound */
    st = act_init_with(&s, NULL, up);
    printf("init_with %d %lu\n", (int)st, (unsigned long)act_step_index(&s));
    st = act_step(&s, y, act_sensors_next(&s), u);
    printf("after %d\n", (int)st);
    return 0;
}
