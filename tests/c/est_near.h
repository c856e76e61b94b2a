/* est_near.h - tolerance asserts for the core-est tests (this cmocka has no double asserts). */
#ifndef EST_NEAR_H
#define EST_NEAR_H

#include <math.h>
#include <stdio.h>

#define EST_PI 3.14159265358979323846

/* Fails the current cmocka test when |a - b| > tol (or either is NaN); prints both values. */
#define assert_near(a, b, tol) est_assert_near((double)(a), (double)(b), (double)(tol), #a, #b, __FILE__, __LINE__)

static inline void est_assert_near(double a, double b, double tol, const char *sa, const char *sb, const char *file,
                                   int line)
{
    if (!(fabs(a - b) <= tol)) {
        print_error("%s = %.17g vs %s = %.17g: |diff| = %.3g > %.3g\n", sa, a, sb, b, fabs(a - b), tol);
        _fail(file, line);
    }
}

#endif /* EST_NEAR_H */
