/* diff_harness.h - the differential test of a fixed-point twin against its float module, shared
 * by test_pid_q.c, test_odometry_q.c, test_odometry_q_float.c and test_posctl_q.c.
 *
 * A twin's test gives one function that makes the inputs of step k (from the seeded generator,
 * so that a run is repeatable), runs both modules on them and hands each compared figure to
 * diff_check with the bound the twin's header states ("Error bound" of its contract block).
 * diff_run loops over the steps; diff_check fails the test at the first figure over its bound
 * (naming the step and the figure); diff_done prints each figure's worst error and share of its
 * bound,
 * and fails when nothing was compared or the twin never differed from the float module (a test
 * comparing a module with itself would pass any bound). Include after cmocka.h.
 */
#ifndef DIFF_HARNESS_H
#define DIFF_HARNESS_H

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

/* xorshift32: the inputs of a run from its seed (0 is replaced: the generator's one fixed point). */
typedef struct diff_rng {
    uint32_t s;
} diff_rng_t;

static inline diff_rng_t diff_rng(uint32_t seed)
{
    diff_rng_t r = {seed != 0 ? seed : 2463534242u};
    return r;
}

static inline uint32_t diff_next(diff_rng_t *r)
{
    r->s ^= r->s << 13;
    r->s ^= r->s >> 17;
    r->s ^= r->s << 5;
    return r->s;
}

/* uniform in [-1, 1) */
static inline double diff_uniform(diff_rng_t *r)
{
    return (double)diff_next(r) / 2147483648.0 - 1.0;
}

/* uniform integer in [lo, hi] (hi - lo < 2^32; the modulo bias is below 2^-16 for spans < 2^16) */
static inline int32_t diff_int(diff_rng_t *r, int32_t lo, int32_t hi)
{
    return (int32_t)((int64_t)lo + (int64_t)(diff_next(r) % (uint32_t)((int64_t)hi - lo + 1)));
}

enum { DIFF_FIGURES = 8 };

/* What a run compared, in all and per figure (by name, up to DIFF_FIGURES of them). */
typedef struct diff_stat {
    const char *name;
    long compared;       /* figures checked */
    long differed;       /* of which the twin's was not the float module's */
    int figures;
    struct {
        const char *what;
        double worst;    /* largest |twin - float| */
        double share;    /* largest |twin - float| / bound */
    } fig[DIFF_FIGURES];
} diff_stat_t;

/* |twin - ref| <= bound, or the test fails naming step k and the figure. */
static inline void diff_check(diff_stat_t *st, int k, const char *what, double twin, double ref, double bound)
{
    const double e = fabs(twin - ref);
    if (!(e <= bound)) {
        fail_msg("%s, step %d: %s = %.9g, float %.9g, |diff| %.3g over the bound %.3g", st->name, k, what, twin, ref,
                 e, bound);
    }
    st->compared++;
    st->differed += twin != ref;
    int f = 0;
    while (f < st->figures && strcmp(st->fig[f].what, what) != 0) {
        f++;
    }
    if (f == st->figures) {
        if (f == DIFF_FIGURES) {
            fail_msg("%s: more than %d figures compared", st->name, DIFF_FIGURES);
        }
        st->fig[f].what = what;
        st->fig[f].worst = 0;
        st->fig[f].share = 0;
        st->figures++;
    }
    st->fig[f].worst = e > st->fig[f].worst ? e : st->fig[f].worst;
    if (bound > 0 && e / bound > st->fig[f].share) {
        st->fig[f].share = e / bound;
    }
}

/* One step of a differential run: inputs of step k from rng, both modules, diff_check per figure. */
typedef void (*diff_step_fn)(void *ctx, diff_rng_t *rng, int k, diff_stat_t *st);

/* The summary (per figure: the largest |twin - float| and the largest share of its bound); fails
 * when nothing was compared or the twin never differed. */
static inline void diff_done(const diff_stat_t *st)
{
    printf("%s: %ld figures compared, %ld differ from the float module\n", st->name, st->compared, st->differed);
    for (int f = 0; f < st->figures; ++f) {
        printf("  %-22s max |diff| %.3g, at most %.0f %% of its bound\n", st->fig[f].what, st->fig[f].worst,
               100.0 * st->fig[f].share);
    }
    if (st->compared == 0 || st->differed == 0) {
        fail_msg("%s: %ld figures compared, %ld differ: the comparison saw no rounding", st->name, st->compared,
                 st->differed);
    }
}

/* Steps 0 .. steps - 1 of step() on inputs from seed; the statistics after diff_done. */
static inline diff_stat_t diff_run(const char *name, uint32_t seed, int steps, diff_step_fn step, void *ctx)
{
    diff_stat_t st;
    memset(&st, 0, sizeof st);
    st.name = name;
    diff_rng_t rng = diff_rng(seed);
    for (int k = 0; k < steps; ++k) {
        step(ctx, &rng, k, &st);
    }
    diff_done(&st);
    return st;
}

#endif /* DIFF_HARNESS_H */
