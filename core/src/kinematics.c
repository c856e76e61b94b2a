/*
 * kinematics.c - four-wheel holonomic drive kinematics (see mecanav/kinematics.h and
 * docs/derivations/kinematics.md). Everything is precomputed once in mn_kin_init(); the run-time
 * functions are small matrix-vector products.
 */
#include "mecanav/kinematics.h"

#include "mn_math.h"

/* Relative threshold below which a determinant counts as zero (scaled by the matrix's size). */
#define MN_KIN_SINGULAR_EPS MN_R(1e-6)

/* Determinant of the 3x3 matrix formed by rows r0, r1, r2 of a 4x3 matrix. */
static mn_real_t det3_rows(const mn_real_t m[MN_WHEEL_COUNT][3], int r0, int r1, int r2)
{
    const mn_real_t *a = m[r0], *b = m[r1], *c = m[r2];
    return a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0]) +
           a[2] * (b[0] * c[1] - b[1] * c[0]);
}

/* Inverse of a 3x3 matrix by cofactors; returns 0 when |det| <= eps_det. */
static int inv3(const mn_real_t a[3][3], mn_real_t eps_det, mn_real_t out[3][3])
{
    mn_real_t c00 = a[1][1] * a[2][2] - a[1][2] * a[2][1];
    mn_real_t c01 = a[1][2] * a[2][0] - a[1][0] * a[2][2];
    mn_real_t c02 = a[1][0] * a[2][1] - a[1][1] * a[2][0];
    mn_real_t det = a[0][0] * c00 + a[0][1] * c01 + a[0][2] * c02;
    if (!(mn_fabs(det) > eps_det)) {
        return 0;
    }
    mn_real_t k = MN_R(1.0) / det;
    out[0][0] = c00 * k;
    out[1][0] = c01 * k;
    out[2][0] = c02 * k;
    out[0][1] = (a[0][2] * a[2][1] - a[0][1] * a[2][2]) * k;
    out[1][1] = (a[0][0] * a[2][2] - a[0][2] * a[2][0]) * k;
    out[2][1] = (a[0][1] * a[2][0] - a[0][0] * a[2][1]) * k;
    out[0][2] = (a[0][1] * a[1][2] - a[0][2] * a[1][1]) * k;
    out[1][2] = (a[0][2] * a[1][0] - a[0][0] * a[1][2]) * k;
    out[2][2] = (a[0][0] * a[1][1] - a[0][1] * a[1][0]) * k;
    return 1;
}

/* Rows of the inverse kinematics, wheel rad/s per (vx, vy, omega): a . (vx - w y, vy + w x) /
 * (r cos gamma). *scale gets the largest lever arm |x| + |y|. */
static mn_status_t kin_rows(mn_kinematics_t *k, const mn_wheel_geom_t wheels[MN_WHEEL_COUNT],
                            mn_real_t *scale)
{
    *scale = 0;
    for (int i = 0; i < MN_WHEEL_COUNT; i++) {
        const mn_wheel_geom_t *w = &wheels[i];
        if (!mn_is_finite(w->x_m) || !mn_is_finite(w->y_m) || !mn_is_finite(w->drive_angle_rad) ||
            !mn_is_finite(w->roller_angle_rad) || !mn_is_finite(w->radius_m)) {
            return MN_ERR_NONFINITE;
        }
        if (!(w->radius_m > 0) || !(mn_fabs(w->roller_angle_rad) < MN_PI / 2)) {
            return MN_ERR_RANGE;
        }
        mn_real_t cos_g = mn_cos(w->roller_angle_rad);
        if (!(cos_g > MN_KIN_SINGULAR_EPS)) {
            return MN_ERR_RANGE;
        }
        k->wheel[i] = *w;
        /* Roller axis a = drive direction rotated by the roller angle. */
        mn_real_t ax = mn_cos(w->drive_angle_rad + w->roller_angle_rad);
        mn_real_t ay = mn_sin(w->drive_angle_rad + w->roller_angle_rad);
        mn_real_t g = MN_R(1.0) / (w->radius_m * cos_g);
        /* a . (vx - w y, vy + w x) / (r cos gamma) */
        k->inv[i][0] = ax * g;
        k->inv[i][1] = ay * g;
        k->inv[i][2] = (ay * w->x_m - ax * w->y_m) * g;
        mn_real_t arm = mn_fabs(w->x_m) + mn_fabs(w->y_m);
        if (arm > *scale) {
            *scale = arm;
        }
    }
    return MN_OK;
}

/* m^T m of a 4 x 3 matrix. */
static void gram3(const mn_real_t m[MN_WHEEL_COUNT][3], mn_real_t out[3][3])
{
    for (int r = 0; r < 3; r++) {
        for (int c = 0; c < 3; c++) {
            mn_real_t s = 0;
            for (int i = 0; i < MN_WHEEL_COUNT; i++) {
                s += m[i][r] * m[i][c];
            }
            out[r][c] = s;
        }
    }
}

/* Least squares: fwd = (A^T A)^-1 A^T; the singularity test on the normalised rows a. */
static mn_status_t kin_least_squares(mn_kinematics_t *k, const mn_real_t a[MN_WHEEL_COUNT][3])
{
    mn_real_t ata[3][3], ata_inv[3][3], ata_n[3][3], dummy[3][3];
    gram3(k->inv, ata);
    /* The singularity test is done on the normalised matrix a (entries of order one). */
    gram3(a, ata_n);
    if (!inv3(ata_n, MN_KIN_SINGULAR_EPS, dummy) || !inv3(ata, 0, ata_inv)) {
        return MN_ERR_SINGULAR;
    }
    for (int r = 0; r < 3; r++) {
        for (int i = 0; i < MN_WHEEL_COUNT; i++) {
            mn_real_t s = 0;
            for (int c = 0; c < 3; c++) {
                s += ata_inv[r][c] * k->inv[i][c];
            }
            k->fwd[r][i] = s;
        }
    }
    return MN_OK;
}

/* Triplets: invert the 3x3 matrix of the other three rows; triplet_mask marks those that can. */
static void kin_triplets(mn_kinematics_t *k, const mn_real_t a[MN_WHEEL_COUNT][3])
{
    k->triplet_mask = 0;
    for (int ex = 0; ex < MN_WHEEL_COUNT; ex++) {
        mn_real_t m[3][3], mn[3][3], m_inv[3][3], dummy[3][3];
        int rows[3], n = 0;
        for (int i = 0; i < MN_WHEEL_COUNT; i++) {
            if (i != ex) {
                rows[n++] = i;
            }
        }
        for (int r = 0; r < 3; r++) {
            for (int c = 0; c < 3; c++) {
                m[r][c] = k->inv[rows[r]][c];
                mn[r][c] = a[rows[r]][c];
            }
        }
        for (int r = 0; r < 3; r++) {
            for (int i = 0; i < MN_WHEEL_COUNT; i++) {
                k->triplet[ex][r][i] = 0;
            }
        }
        if (inv3(mn, MN_KIN_SINGULAR_EPS, dummy) && inv3(m, 0, m_inv)) {
            for (int r = 0; r < 3; r++) {
                for (int j = 0; j < 3; j++) {
                    k->triplet[ex][r][rows[j]] = m_inv[r][j];
                }
            }
            k->triplet_mask = (uint8_t)(k->triplet_mask | (1u << ex));
        }
    }
}

/* Left null vector by the generalised cross product: n_j = (-1)^j det(A without row j). Each
 * component is the determinant of the triplet that excludes wheel j. Unit length, first
 * non-zero component positive. */
static mn_status_t kin_null_vector(mn_kinematics_t *k)
{
    mn_real_t nv[MN_WHEEL_COUNT];
    nv[0] = det3_rows(k->inv, 1, 2, 3);
    nv[1] = -det3_rows(k->inv, 0, 2, 3);
    nv[2] = det3_rows(k->inv, 0, 1, 3);
    nv[3] = -det3_rows(k->inv, 0, 1, 2);
    mn_real_t norm2 = 0;
    for (int i = 0; i < MN_WHEEL_COUNT; i++) {
        norm2 += nv[i] * nv[i];
    }
    if (!(norm2 > 0)) {
        return MN_ERR_SINGULAR;
    }
    mn_real_t inv_norm = MN_R(1.0) / mn_sqrt(norm2);
    mn_real_t sign = 0;
    for (int i = 0; i < MN_WHEEL_COUNT && sign == 0; i++) {
        if (mn_fabs(nv[i] * inv_norm) > MN_KIN_SINGULAR_EPS) {
            sign = nv[i] > 0 ? MN_R(1.0) : MN_R(-1.0);
        }
    }
    for (int i = 0; i < MN_WHEEL_COUNT; i++) {
        k->null_vec[i] = sign * nv[i] * inv_norm;
    }
    return MN_OK;
}

/* Columns of inv that are +-one magnitude in every row (inv_shared, inv_neg, inv_abs). */
static void kin_shared_columns(mn_kinematics_t *k)
{
    k->inv_shared = 0;
    for (int c = 0; c < 3; c++) {
        const mn_real_t m = mn_fabs(k->inv[0][c]);
        uint8_t neg = 0;
        int same = 1;
        for (int i = 0; i < MN_WHEEL_COUNT; i++) {
            if (mn_fabs(k->inv[i][c]) != m) {
                same = 0;
            }
            if (k->inv[i][c] < 0) {
                neg = (uint8_t)(neg | (1u << i));
            }
        }
        k->inv_abs[c] = m;
        k->inv_neg[c] = neg;
        if (same) {
            k->inv_shared = (uint8_t)(k->inv_shared | (1u << c));
        }
    }
}

mn_status_t mn_kin_init(mn_kinematics_t *kin, const mn_wheel_geom_t wheels[MN_WHEEL_COUNT])
{
    if (kin == NULL || wheels == NULL) {
        return MN_ERR_NULL;
    }
    mn_kinematics_t k;
    mn_real_t scale; /* largest lever arm, to make the singularity test scale-free */
    mn_status_t st = kin_rows(&k, wheels, &scale);
    if (st != MN_OK) {
        return st;
    }
    if (!(scale > 0)) {
        return MN_ERR_SINGULAR; /* all wheels at the origin: rotation unobservable */
    }
    /* Work on columns scaled to the same units (omega column times the lever arm) so that the
     * singularity thresholds do not depend on the robot's size. */
    mn_real_t col_scale[3] = {1, 1, MN_R(1.0) / scale};
    mn_real_t a[MN_WHEEL_COUNT][3];
    for (int i = 0; i < MN_WHEEL_COUNT; i++) {
        /* undo 1/(r cos g) */
        const mn_real_t row_scale = k.wheel[i].radius_m * mn_cos(k.wheel[i].roller_angle_rad);
        for (int c = 0; c < 3; c++) {
            a[i][c] = k.inv[i][c] * row_scale * col_scale[c];
        }
    }
    st = kin_least_squares(&k, a);
    if (st == MN_OK) {
        kin_triplets(&k, a);
        st = kin_null_vector(&k);
    }
    if (st != MN_OK) {
        return st;
    }
    kin_shared_columns(&k);
    *kin = k;
    return MN_OK;
}

mn_status_t mn_kin_init_mecanum(mn_kinematics_t *kin, mn_real_t lx_m, mn_real_t ly_m, mn_real_t radius_m)
{
    if (kin == NULL) {
        return MN_ERR_NULL;
    }
    if (!mn_is_finite(lx_m) || !mn_is_finite(ly_m) || !mn_is_finite(radius_m)) {
        return MN_ERR_NONFINITE;
    }
    if (!(lx_m > 0) || !(ly_m > 0) || !(radius_m > 0)) {
        return MN_ERR_RANGE;
    }
    const mn_real_t q = MN_PI / 4;
    const mn_wheel_geom_t w[MN_WHEEL_COUNT] = {
        [MN_WHEEL_FL] = {lx_m, ly_m, 0, -q, radius_m},
        [MN_WHEEL_FR] = {lx_m, -ly_m, 0, q, radius_m},
        [MN_WHEEL_RL] = {-lx_m, ly_m, 0, q, radius_m},
        [MN_WHEEL_RR] = {-lx_m, -ly_m, 0, -q, radius_m},
    };
    return mn_kin_init(kin, w);
}

static int chassis_finite(const mn_chassis_speeds_t *c)
{
    return mn_is_finite(c->vx_mps) && mn_is_finite(c->vy_mps) && mn_is_finite(c->omega_radps);
}

static int wheels_finite(const mn_wheel_speeds_t *w)
{
    for (int i = 0; i < MN_WHEEL_COUNT; i++) {
        if (!mn_is_finite(w->w_radps[i])) {
            return 0;
        }
    }
    return 1;
}

mn_status_t mn_kin_inverse(const mn_kinematics_t *kin, const mn_chassis_speeds_t *chassis, mn_wheel_speeds_t *wheels)
{
    if (kin == NULL || chassis == NULL || wheels == NULL) {
        return MN_ERR_NULL;
    }
    if (!chassis_finite(chassis)) {
        return MN_ERR_NONFINITE;
    }
    mn_wheel_speeds_t out;
    if (kin->inv_shared == 7u) {
        /* every column is +-inv_abs[c]: (+-m) v = +-(m v) exactly, so this is the general sum
         * below, in the same order, with 3 multiplications instead of 12 */
        const mn_real_t p0 = kin->inv_abs[0] * chassis->vx_mps;
        const mn_real_t p1 = kin->inv_abs[1] * chassis->vy_mps;
        const mn_real_t p2 = kin->inv_abs[2] * chassis->omega_radps;
        const uint8_t n0 = kin->inv_neg[0], n1 = kin->inv_neg[1], n2 = kin->inv_neg[2];
        for (uint8_t i = 0; i < MN_WHEEL_COUNT; i++) {
            const uint8_t b = (uint8_t)(1u << i);
            const mn_real_t a0 = (n0 & b) ? -p0 : p0;
            const mn_real_t a1 = (n1 & b) ? -p1 : p1;
            const mn_real_t a2 = (n2 & b) ? -p2 : p2;
            out.w_radps[i] = a0 + a1 + a2;
        }
    } else {
        for (int i = 0; i < MN_WHEEL_COUNT; i++) {
            out.w_radps[i] = kin->inv[i][0] * chassis->vx_mps + kin->inv[i][1] * chassis->vy_mps +
                             kin->inv[i][2] * chassis->omega_radps;
        }
    }
    *wheels = out;
    return MN_OK;
}

static void apply_3x4(const mn_real_t m[3][MN_WHEEL_COUNT], const mn_wheel_speeds_t *w, mn_chassis_speeds_t *out)
{
    mn_real_t r[3];
    for (int row = 0; row < 3; row++) {
        mn_real_t s = 0;
        for (int i = 0; i < MN_WHEEL_COUNT; i++) {
            s += m[row][i] * w->w_radps[i];
        }
        r[row] = s;
    }
    out->vx_mps = r[0];
    out->vy_mps = r[1];
    out->omega_radps = r[2];
}

mn_status_t mn_kin_forward(const mn_kinematics_t *kin, const mn_wheel_speeds_t *wheels, mn_chassis_speeds_t *chassis)
{
    if (kin == NULL || wheels == NULL || chassis == NULL) {
        return MN_ERR_NULL;
    }
    if (!wheels_finite(wheels)) {
        return MN_ERR_NONFINITE;
    }
    apply_3x4(kin->fwd, wheels, chassis);
    return MN_OK;
}

mn_status_t mn_kin_forward_triplet(const mn_kinematics_t *kin, const mn_wheel_speeds_t *wheels,
                                   uint8_t excluded_wheel, mn_chassis_speeds_t *chassis)
{
    if (kin == NULL || wheels == NULL || chassis == NULL) {
        return MN_ERR_NULL;
    }
    if (excluded_wheel >= MN_WHEEL_COUNT) {
        return MN_ERR_RANGE;
    }
    if (!(kin->triplet_mask & (1u << excluded_wheel))) {
        return MN_ERR_SINGULAR;
    }
    if (!wheels_finite(wheels)) {
        return MN_ERR_NONFINITE;
    }
    apply_3x4(kin->triplet[excluded_wheel], wheels, chassis);
    return MN_OK;
}

mn_status_t mn_kin_residual(const mn_kinematics_t *kin, const mn_wheel_speeds_t *wheels, mn_real_t *residual_radps)
{
    if (kin == NULL || wheels == NULL || residual_radps == NULL) {
        return MN_ERR_NULL;
    }
    if (!wheels_finite(wheels)) {
        return MN_ERR_NONFINITE;
    }
    mn_real_t s = 0;
    for (int i = 0; i < MN_WHEEL_COUNT; i++) {
        s += kin->null_vec[i] * wheels->w_radps[i];
    }
    *residual_radps = s;
    return MN_OK;
}

mn_status_t mn_kin_desaturate(const mn_wheel_speeds_t *in, mn_real_t max_radps, mn_wheel_speeds_t *out)
{
    if (in == NULL || out == NULL) {
        return MN_ERR_NULL;
    }
    if (!mn_is_finite(max_radps) || !wheels_finite(in)) {
        return MN_ERR_NONFINITE;
    }
    if (!(max_radps > 0)) {
        return MN_ERR_RANGE;
    }
    mn_real_t peak = 0;
    for (int i = 0; i < MN_WHEEL_COUNT; i++) {
        mn_real_t a = mn_fabs(in->w_radps[i]);
        if (a > peak) {
            peak = a;
        }
    }
    mn_wheel_speeds_t r = *in;
    if (peak > max_radps) {
        mn_real_t k = max_radps / peak;
        for (int i = 0; i < MN_WHEEL_COUNT; i++) {
            r.w_radps[i] *= k;
        }
    }
    *out = r;
    return MN_OK;
}
