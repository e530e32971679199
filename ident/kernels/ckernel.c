/* Compiled backend of the closed-loop engine and of the driven friction models.
 *
 * A line-by-line transcription of the plain-Python reference:
 *   ident/kernels/friction.py (friction step kernels, same parameter/state layouts)
 *   ident/control/pid.py      (pid_step)     ident/control/smc.py (smc_step)
 *   ident/control/cascade.py  (cascade_step) ident/control/emps.py (emps_step)
 *   ident/simulation/engine.py (run_loop: loop properties and the exact static-friction plant step)
 *   ident/simulation/engine.py (run_closed_loop, with the disturbance observer)
 *   ident/control/repetitive.py (repetitive_step: the memory loop of one period)
 *   ident/models/dynamic.py    (simulate_displacement of the dynamic models)
 * Every expression keeps the reference's operation order. The transcendental functions
 * are the C library's (exp, pow, log, floor, fmod, sin...), which CPython's math module
 * and float power call too, except in the Stribeck level and the GMS relaxation factor:
 * there the kernel's own exp and pow (ident_exp, ident_pow below: IEEE + - * / and bit
 * operations, the same text for the scalar code and the vector lanes, so that a run's
 * numbers are the same bits in a vector lane as alone): exp within about an ulp of the C
 * library's, pow within a few ulp for exponents near 2. So the two backends agree to
 * rounding a step (the test suite checks 1e-9 relative); a loop that amplifies rounding
 * (encoder quantisation, a sign-law SMC) then differs at its noise level. Compile without -ffast-math and with -ffp-contract=off (no fused
 * multiply-add: Python rounds every product).
 *
 * Units: SI throughout (m, m/s, N, s), as in the Python modules.
 * No allocation, no global state: every call works on the buffers it is given.
 */

#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#define IDENT_KERNEL_ABI 7

/* Kind numbers: the #define block that ident/kernels/layout.py (c_header) prepends to
 * this file at build time, the one table of both backends. */
#ifndef IDENT_KIND_STATIC
#error "build through ident.kernels.native: the kind numbers come from ident/kernels/layout.py"
#endif
enum {
    STATIC = IDENT_KIND_STATIC, DAHL = IDENT_KIND_DAHL, LUGRE = IDENT_KIND_LUGRE,
    MAXWELL_SLIP = IDENT_KIND_MAXWELL_SLIP, GMS = IDENT_KIND_GMS, BRISTLE = IDENT_KIND_BRISTLE,
    POSITION = IDENT_KIND_POSITION
};
enum { PID = IDENT_KIND_PID, SMC = IDENT_KIND_SMC, CASCADE = IDENT_KIND_CASCADE, EMPS_LAW = IDENT_KIND_EMPS };

int ident_kernel_abi(void) { return IDENT_KERNEL_ABI; }

int ident_gradient(const double *f, int64_t n, double dx, double *out);

/* ---- friction kernels (ident/kernels/friction.py) ------------------------------ */

/* The kernel's own exp, log and pow of the Stribeck level and the GMS relaxation factor, in
 * IEEE + - * / and exact bit operations only: IDENT_VMATH_ARITH below is their arithmetic,
 * written once and instantiated for double here and for the vector lanes' types in the vector
 * section, so that a run's numbers are the same bits in a vector lane as alone. exp: k =
 * round(x / ln 2) by the 1.5 * 2^52 rounding constant, x - k ln 2 with ln 2 split in a 32-bit
 * head (k ln2_hi exact) and a tail, a degree-11 polynomial on [-ln2/2, ln2/2] (a Chebyshev fit,
 * relative error 1.6e-17) evaluated in Estrin's scheme (the step is one chain of dependent
 * operations: its latency is what costs), then 2^k; beyond |x| = 708 two factors 2^(k/2) so that
 * overflow and gradual underflow round once, as exp does. Near 0 (|x| <= 1/16, the relaxation
 * factor's C dt / |s|) the Taylor polynomial of degree 9 without reduction. log: x = 2^k m, m in
 * [sqrt(1/2), sqrt(2)), log(m) = 2 atanh(s), s = (m - 1) / (m + 1), by a degree-7 fit in s^2 and
 * the exact identity f - f^2/2 + s (f^2/2 + R). pow(u, delta) = exp(delta log u). Against exact
 * values: exp within about 1.2 ulp, log 1 ulp; pow within a few ulp for delta in [1.5, 2.5], else
 * up to about 2 |delta log u| + 2 ulp (the rounding of delta log u); tests/test_vmath.py checks
 * them against the math module. */
#define IDENT_EXP_MAGIC 6755399441055744.0 /* 1.5 * 2^52: x + it rounds x to an integer */
#define IDENT_EXP_MAGIC_BITS 0x4338000000000000LL
#define IDENT_LOG2E 1.4426950408889634
#define IDENT_LN2_HI 0.6931471803691238 /* 0x3fe62e42fee00000: 32 significant bits */
#define IDENT_LN2_LO 1.9082149292705877e-10
#define IDENT_SQRT_HALF_BITS 0x3fe6a09e667f3bcdLL

#define IDENT_VMATH_ARITH(T, ATTR, EXP_CORE, EXP_SMALL, LOG_TAIL)                                                    \
    /* exp(x) = 2^k p for |x| <= 1000: returns p, and in *t the rounding sum whose low bits are k. */                \
    ATTR T EXP_CORE(T x, T *t)                                                                                       \
    {                                                                                                                \
        const T tt = x * IDENT_LOG2E + IDENT_EXP_MAGIC;                                                              \
        const T kd = tt - IDENT_EXP_MAGIC;                                                                           \
        const T r = (x - kd * IDENT_LN2_HI) - kd * IDENT_LN2_LO;                                                     \
        const T r2 = r * r, r4 = r2 * r2, r8 = r4 * r4;                                                              \
        const T a0 = 0.50000000000000011 + 0.16666666666666669 * r;                                                  \
        const T a1 = 0.041666666666624136 + 0.0083333333333300633 * r;                                               \
        const T a2 = 0.001388888891720967 + 0.00019841269863050506 * r;                                              \
        const T a3 = 2.4801521302241082e-05 + 2.7557268464831627e-06 * r;                                            \
        const T a4 = 2.7620085455018414e-07 + 2.5100383195867021e-08 * r;                                            \
        *t = tt;                                                                                                     \
        return 1.0 + ((r + a0 * r2) + ((a1 + a2 * r2) * r4 + (a3 + a4 * r2) * r8));                                  \
    }                                                                                                                \
    /* exp(y) for |y| <= 1/16: Taylor to degree 9 (remainder below 3e-19 relative), no reduction. */                 \
    ATTR T EXP_SMALL(T y)                                                                                            \
    {                                                                                                                \
        const T y2 = y * y, y4 = y2 * y2, y8 = y4 * y4;                                                              \
        const T a = 0.5 + 0.16666666666666666 * y;                                                                   \
        const T b = (0.041666666666666664 + 0.008333333333333333 * y)                                                \
                    + (0.001388888888888889 + 0.0001984126984126984 * y) * y2;                                       \
        const T c = 2.48015873015873e-05 + 2.7557319223985893e-06 * y;                                               \
        return 1.0 + ((y + a * y2) + (b * y4 + c * y8));                                                             \
    }                                                                                                                \
    /* log(2^kd m), m in [sqrt(1/2), sqrt(2)): with f = m - 1, s = f / (m + 1), z = s^2,                             \
     * log m = f - f^2/2 + s (f^2/2 + R(z)), the terms grouped for a short chain. */                                 \
    ATTR T LOG_TAIL(T m, T kd)                                                                                       \
    {                                                                                                                \
        const T f = m - 1.0;                                                                                         \
        const T s = f / (m + 1.0);                                                                                   \
        const T hfsq = 0.5 * f * f;                                                                                  \
        const T head = kd * IDENT_LN2_HI + f, low = (s * hfsq - hfsq) + kd * IDENT_LN2_LO;                           \
        const T z = s * s, w = z * z, z3 = z * w, z5 = z3 * w;                                                       \
        const T R = ((0.66666666666666696 * z + 0.39999999999899383 * w)                                             \
                     + (0.28571428626031065 + 0.2222221112572281 * z) * z3)                                          \
                    + ((0.18182889786191042 + 0.15331699633543858 * z) + 0.14616721179861816 * w) * z5;              \
        return head + (s * R + low);                                                                                 \
    }

IDENT_VMATH_ARITH(double, static inline, ident_exp_core, ident_exp_small, ident_log_tail)

/* Bits of a double and back (exact). */
typedef union {
    double d;
    long long i;
} ident_bits_t;

static inline long long ident_bits(double x)
{
    ident_bits_t b;
    b.d = x;
    return b.i;
}

static inline double ident_from_bits(long long i)
{
    ident_bits_t b;
    b.i = i;
    return b.d;
}

/* exp beyond |x| = 708, inf and NaN: x clamped to [-1000, 1000] (exp gives 0 and inf there
 * alike), then 2^k in two factors, so that the product rounds once. */
static double ident_exp_wide(double x)
{
    if (x != x) {
        return x + x;
    }
    x = x > 1000.0 ? 1000.0 : (x < -1000.0 ? -1000.0 : x);
    double t;
    const double p = ident_exp_core(x, &t);
    const long long k = ident_bits(t) - IDENT_EXP_MAGIC_BITS;
    const long long k1 = (k + 2048) / 2 - 1024; /* floor(k / 2) */
    return p * ident_from_bits((k1 + 1023) << 52) * ident_from_bits((k - k1 + 1023) << 52);
}

static inline double ident_exp(double x)
{
    if (!(fabs(x) <= 708.0)) {
        return ident_exp_wide(x);
    }
    double t;
    const double p = ident_exp_core(x, &t);
    return p * ident_from_bits((ident_bits(t) - IDENT_EXP_MAGIC_BITS + 1023) << 52);
}

/* exp(x), by the short polynomial near 0 (the GMS relaxation factor). */
static inline double ident_exp_near0(double x)
{
    return fabs(x) <= 0x1p-4 ? ident_exp_small(x) : ident_exp(x);
}

/* log of a positive normal x, plus off ln 2. */
static inline double ident_log_normal(double x, double off)
{
    const long long b = ident_bits(x) - IDENT_SQRT_HALF_BITS; /* k 2^52 + the bits of m above sqrt(1/2)'s */
    const long long k = (long long)((unsigned long long)(b + (1023LL << 52)) >> 52) - 1023;
    const double m = ident_from_bits((b & ((1LL << 52) - 1)) + IDENT_SQRT_HALF_BITS);
    return ident_log_tail(m, (double)k + off);
}

/* log of 0, subnormal, negative, inf and NaN arguments, as log gives them. */
static double ident_log_special(double x)
{
    if (x > 0.0 && x < 0x1p-1022) {
        return ident_log_normal(x * 0x1p54, -54.0);
    }
    if (x == 0.0) {
        return -INFINITY;
    }
    return x < 0.0 ? NAN : x + x;
}

static inline double ident_log(double x)
{
    return x >= 0x1p-1022 && x < INFINITY ? ident_log_normal(x, 0.0) : ident_log_special(x);
}

/* u^delta for u >= 0 and delta > 0 (u = 0 gives 0: log 0 = -inf): exp(delta log u), or for delta
 * in [1.5, 2.5] (the fitted Stribeck shapes near the Gaussian 2) u^2 exp((delta - 2) log u), whose
 * small exponent takes the short polynomial and rounds less. */
static inline double ident_pow(double u, double delta)
{
    const double lg = ident_log(u);
    if (delta >= 1.5 && delta <= 2.5 && u >= 0x1p-500 && u <= 0x1p500) {
        return u * u * ident_exp_near0((delta - 2.0) * lg);
    }
    return ident_exp(delta * lg);
}

/* Speed |v| beyond which the Stribeck level F_c + (F_s - F_c) exp(-(|v| / v_s)^delta) is
 * exactly F_c: there the product (F_s - F_c) exp(...) is below a quarter of the gap between
 * F_c and its nearer neighbour, so the sum rounds to F_c (round to nearest), or the
 * exponential underflows to 0. The speed has a 1 % margin for the rounding of the division,
 * pow and exp (a factor of at least (1.01)^delta on the exponent). Skipping the division,
 * pow and exp there gives the identical number and takes them off the step's critical path;
 * the GMS relaxation factor, computed from the level, then repeats too (see gms_decay). */
static double exact_level_speed(double F_c, double F_s, double v_s, double delta)
{
    if (!(delta > 0.0) || !(v_s > 0.0) || !isfinite(F_c) || !isfinite(F_s)) {
        return INFINITY;
    }
    const double d = fabs(F_s - F_c);
    double w = 746.0; /* exp(-w) underflows to 0 beyond 745.14 */
    if (d == 0.0) {
        return 0.0;
    }
    const double gap = fmin(nextafter(F_c, INFINITY) - F_c, F_c - nextafter(F_c, -INFINITY));
    const double small = 0.25 * gap / d; /* largest exp(-w) whose product rounds away */
    if (small > 0.0 && isfinite(small) && -log(small) < w) {
        w = -log(small) + 1.0; /* one more unit on the exponent: a factor e of margin */
    }
    if (!(w > 0.0)) {
        return 0.0;
    }
    const double v = pow(w, 1.0 / delta) * 1.01 * v_s;
    return isfinite(v) ? v : INFINITY;
}

/* Per-run constants of a parameter vector (exact_level_speed of both directions) and the
 * last GMS relaxation factor exp(-C dt / |s|) with its (s, dt): in fast sliding s(v) is
 * exactly F_c, so the factor repeats and its exp is skipped (same number). */
typedef struct {
    const double *p;
    double v_pos, v_neg; /* speeds beyond which the level is F_c exactly [m/s] (exact_level_speed) */
    double decay_s, decay_dt, decay;
} model_t;

static inline model_t model_of(const double *p)
{
    model_t m = {p, exact_level_speed(p[0], p[1], p[2], p[3]), exact_level_speed(p[5], p[6], p[7], p[8]), NAN, NAN,
                 0.0};
    return m;
}

/* The relaxation factor exp(-C dt / |s|) (its argument is small: the short polynomial). */
static inline double gms_decay(model_t *m, double s, double dt)
{
    if (s != m->decay_s || dt != m->decay_dt) {
        m->decay_s = s;
        m->decay_dt = dt;
        m->decay = ident_exp_near0(-m->p[10] * dt / fabs(s));
    }
    return m->decay;
}

/* (|v| / v_s)^delta of the Stribeck curve. delta = 1 gives u exactly, as pow does; delta =
 * 2, the common Gaussian shape, is u * u: the correctly rounded square. kernels.stribeck_power
 * does the same, so there the backends' powers are the same bits; other exponents take
 * ident_pow here and the float power there (a few ulp apart: tests/test_vmath.py). */
static inline double stribeck_power(double u, double delta)
{
    if (delta == 2.0) {
        return u * u;
    }
    return delta == 1.0 ? u : ident_pow(u, delta);
}

static inline double stribeck_level(const model_t *m, double v)
{
    const double *p = m->p;
    if (v > 0.0) {
        return p[0] + (p[1] - p[0]) * (v > m->v_pos ? 0.0 : ident_exp(-stribeck_power(v / p[2], p[3])));
    }
    if (v < 0.0) {
        return -(p[5] + (p[6] - p[5]) * (-v > m->v_neg ? 0.0 : ident_exp(-stribeck_power(-v / p[7], p[8]))));
    }
    return 0.0;
}

static inline double viscous(const double *p, double v)
{
    return v >= 0.0 ? p[4] * v : p[9] * v;
}

static inline double static_step(const model_t *m, double v)
{
    return stribeck_level(m, v) + viscous(m->p, v);
}

static inline double dahl_step(const double *p, double *st, double v, double dt)
{
    double F = st[0];
    if (v == 0.0) {
        return F;
    }
    const double sigma_0 = p[10], delta_d = p[11];
    const double F_c = v > 0.0 ? p[0] : p[5];
    const double d = v > 0.0 ? 1.0 : -1.0;
    double u = 1.0 - F * d / F_c;
    const double r = sigma_0 / F_c * fabs(v) * dt;
    double au = fabs(u);
    if (delta_d == 1.0) {
        au = au * exp(-r);
    } else if (delta_d < 1.0) {
        const double base = pow(au, 1.0 - delta_d) - (1.0 - delta_d) * r;
        au = base > 0.0 ? pow(base, 1.0 / (1.0 - delta_d)) : 0.0;
    } else if (au > 0.0) {
        au = pow(pow(au, 1.0 - delta_d) + (delta_d - 1.0) * r, 1.0 / (1.0 - delta_d));
    }
    u = u >= 0.0 ? au : -au;
    F = d * F_c * (1.0 - u);
    st[0] = F;
    return F + viscous(p, v);
}

static inline double lugre_step(const model_t *m, double *st, double v, double dt)
{
    const double *p = m->p;
    double z = st[0];
    const double sigma_0 = p[10], sigma_1 = p[11];
    if (v == 0.0) {
        return sigma_0 * z;
    }
    const double s = stribeck_level(m, v);
    const double a = sigma_0 * fabs(v) / fabs(s);
    const double z_ss = s / sigma_0;
    z = z_ss + (z - z_ss) * exp(-a * dt);
    st[0] = z;
    return sigma_0 * z + sigma_1 * (v - a * z) + viscous(p, v);
}

static inline double maxwell_slip_step(const double *p, double *st, double v, double dt)
{
    const int n = (int)p[10];
    const double dx = v * dt;
    double total = 0.0;
    for (int i = 0; i < n; i++) {
        double F = st[i] + p[11 + i] * dx;
        const double W = p[11 + n + i];
        if (F > W) {
            F = W;
        } else if (F < -W) {
            F = -W;
        }
        st[i] = F;
        total += F;
    }
    return total + viscous(p, v);
}

/* Bristle model: strain_i follows the displacement; at |strain_i| >= delta_s the bond
 * snaps and re-forms at zero strain: the exact remainder fmod(strain_i + v dt, delta_s). */
static inline double bristle_step(const double *p, double *st, double v, double dt)
{
    const int n = (int)p[10];
    const double sigma_0 = p[11], delta_s = p[12];
    const double dx = v * dt;
    double total = 0.0;
    for (int i = 0; i < n; i++) {
        double s = st[i] + dx;
        if (fabs(s) >= delta_s) {
            s = fmod(s, delta_s);
        }
        st[i] = s;
        total += s;
    }
    return sigma_0 * total + viscous(p, v);
}

/* GMS with the Stribeck level s = s(v) given (a driven record reuses it over the
 * sub-steps of one interval); the relaxation factor exp(-C dt / |s|) is computed only
 * when an element slips, and reused while (s, dt) repeat: the numbers of the reference. */
static inline double gms_core(model_t *m, double *st, double v, double dt, double s)
{
    const double *p = m->p;
    const int n = (int)p[11];
    const double d = v > 0.0 ? 1.0 : -1.0;
    double total = 0.0;
    if (d != st[0]) {
        /* A reversal (or the first motion): every element sticks. */
        st[0] = d;
        for (int i = 0; i < n; i++) {
            st[1 + n + i] = 0.0;
        }
    }
    for (int i = 0; i < n; i++) {
        double F = st[1 + i];
        const double target = p[12 + n + i] * s;
        if (st[1 + n + i] == 0.0 && d * F < d * target) {
            F += p[12 + i] * v * dt;
            if (d * F >= d * target) {
                F = target;
                st[1 + n + i] = 1.0;
            }
        } else {
            st[1 + n + i] = 1.0;
            F = target + (F - target) * gms_decay(m, s, dt);
        }
        st[1 + i] = F;
        total += F;
    }
    return total + viscous(p, v);
}

static inline double gms_rest(const double *p, const double *st)
{
    const int n = (int)p[11];
    double total = 0.0;
    for (int i = 0; i < n; i++) {
        total += st[1 + i];
    }
    return total;
}

static inline double gms_step(model_t *m, double *st, double v, double dt)
{
    if (v == 0.0) {
        return gms_rest(m->p, st);
    }
    return gms_core(m, st, v, dt, stribeck_level(m, v));
}

static inline double base_friction_step(int kind, model_t *m, double *st, double v, double dt)
{
    switch (kind) {
    case GMS:
        return gms_step(m, st, v, dt);
    case LUGRE:
        return lugre_step(m, st, v, dt);
    case DAHL:
        return dahl_step(m->p, st, v, dt);
    case MAXWELL_SLIP:
        return maxwell_slip_step(m->p, st, v, dt);
    case BRISTLE:
        return bristle_step(m->p, st, v, dt);
    default:
        return static_step(m, v);
    }
}

/* Position force g(x) of the block q (kernels.position_force_value): form 0 periodic,
 * sum A_j sin(w_j x + phi_j); form 1 a cubic spline on m knots, held at its end values. */
static inline double position_force_value(const double *q, int form, int m, double x)
{
    if (form == 0) {
        double total = 0.0;
        for (int j = 0; j < m; j++) {
            total += q[m + j] * sin(q[j] * x + q[2 * m + j]);
        }
        return total;
    }
    if (x <= q[0]) {
        return q[m];
    }
    if (x >= q[m - 1]) {
        return q[2 * m - 1];
    }
    int lo = 0, hi = m - 1;
    while (hi - lo > 1) {
        const int mid = (lo + hi) / 2;
        if (q[mid] <= x) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    const double d = x - q[lo];
    return ((q[4 * m + lo] * d + q[3 * m + lo]) * d + q[2 * m + lo]) * d + q[m + lo];
}

/* Composite kernel (kernels.position_step): the position integrates x += v dt, the inner
 * kernel (parameters from IDENT_POSITION_HEADER, same static block, so the same exact-level
 * speeds) runs on st + 1 with its own GMS decay cache carried in m, then g(x) is added. */
static inline double position_step(model_t *m, double *st, double v, double dt)
{
    const double *p = m->p;
    const double x = st[0] + v * dt;
    st[0] = x;
    const int n_p = (int)p[11];
    model_t inner = *m;
    inner.p = p + IDENT_POSITION_HEADER;
    const double f = base_friction_step((int)p[10], &inner, st + 1, v, dt);
    m->decay_s = inner.decay_s;
    m->decay_dt = inner.decay_dt;
    m->decay = inner.decay;
    return f + position_force_value(p + IDENT_POSITION_HEADER + n_p, (int)p[13], (int)p[14], x);
}

static inline double friction_step(int kind, model_t *m, double *st, double v, double dt)
{
    return kind == POSITION ? position_step(m, st, v, dt) : base_friction_step(kind, m, st, v, dt);
}

/* ---- controllers (ident/control/pid.py, smc.py) --------------------------------- */

static inline double pid_step(const double *c, double *cs, double r, double v_ref, double a_ref,
                              double y, double u_ff, double Ts)
{
    const double kp = c[0], ki = c[1], kd = c[2], tf = c[3], u_max = c[4], tt = c[5], m_ff = c[6],
                 d_ff = c[7];
    const double e = r - y;
    if (cs[3] != 0.0) {
        cs[2] = e;
        cs[3] = 0.0;
    }
    const double D = (tf * cs[1] + kd * (e - cs[2])) / (tf + Ts);
    const double u = u_ff + m_ff * a_ref + d_ff * v_ref + kp * e + cs[0] + D;
    const double u_sat = u > u_max ? u_max : (u < -u_max ? -u_max : u);
    cs[0] += ki * Ts * e + (Ts / tt) * (u_sat - u);
    cs[1] = D;
    cs[2] = e;
    return u_sat;
}

static inline double smc_step(const double *c, double *cs, double r, double v_ref, double a_ref,
                              double y, double u_ff, double Ts)
{
    const double law = c[0], lam = c[1], K = c[2], width = c[3], mass = c[4], damping = c[5],
                 tf = c[6], u_max = c[7];
    if (cs[2] != 0.0) {
        cs[0] = y;
        cs[2] = 0.0;
    }
    const double v_hat = (tf * cs[1] + (y - cs[0])) / (tf + Ts);
    cs[0] = y;
    cs[1] = v_hat;
    const double e = r - y;
    const double de = v_ref - v_hat;
    const double s = lam * e + de;
    double sw;
    if (law == 0.0) {
        sw = s > 0.0 ? 1.0 : (s < 0.0 ? -1.0 : 0.0);
    } else if (law == 1.0) {
        sw = s / (fabs(s) + width);
    } else {
        sw = s / width;
        sw = sw > 1.0 ? 1.0 : (sw < -1.0 ? -1.0 : sw);
    }
    const double u = mass * (a_ref + lam * de) + damping * v_ref + u_ff + K * sw;
    return u > u_max ? u_max : (u < -u_max ? -u_max : u);
}

static inline double cascade_step(const double *c, double *cs, double r, double v_ref, double a_ref,
                                  double y, double u_ff, double Ts)
{
    const double kp = c[0], kv = c[1], ti = c[2], kvff = c[3], kaff = c[4], tf = c[5], u_max = c[6];
    if (cs[3] != 0.0) {
        cs[2] = y;
        cs[3] = 0.0;
    }
    const double v_hat = (tf * cs[1] + (y - cs[2])) / (tf + Ts);
    cs[1] = v_hat;
    cs[2] = y;
    const double ev = kp * (r - y) + kvff * v_ref - v_hat;
    const double u = u_ff + kaff * a_ref + kv * ev + cs[0];
    const double u_sat = u > u_max ? u_max : (u < -u_max ? -u_max : u);
    if (u == u_sat || (u > u_sat) != (ev > 0.0)) {
        cs[0] += kv * Ts / ti * ev;
    }
    return u_sat;
}

static inline double emps_step(const double *c, double *cs, double r, double y, double u_ff, double Ts)
{
    const double kp = c[0], kv = c[1], w = c[2];
    if (cs[2] != 0.0) {
        cs[0] = y;
        cs[1] = y;
        cs[2] = 0.0;
    }
    const double y_f = w * y + (1.0 - w) * cs[1];
    const double dq_f = (y_f - cs[0]) / Ts;
    cs[0] = y_f;
    cs[1] = y;
    return u_ff + kp * kv * (r - y) - kv * dq_f;
}

static inline int control_known(int ck)
{
    return ck == PID || ck == SMC || ck == CASCADE || ck == EMPS_LAW;
}

static inline double control_step(int ck, const double *c, double *cs, double r, double v_ref, double a_ref,
                                  double y, double u_ff, double Ts)
{
    switch (ck) {
    case PID:
        return pid_step(c, cs, r, v_ref, a_ref, y, u_ff, Ts);
    case SMC:
        return smc_step(c, cs, r, v_ref, a_ref, y, u_ff, Ts);
    case CASCADE:
        return cascade_step(c, cs, r, v_ref, a_ref, y, u_ff, Ts);
    default:
        return emps_step(c, cs, r, y, u_ff, Ts);
    }
}

/* ---- closed loop (ident/simulation/engine.py: run_closed_loop) ----------------- */

/* The plant sub-steps of one sample with a friction kernel inlined (one copy of the loop
 * per kind, so no switch runs per step): semi-implicit Euler, as the reference. */
#define SUBSTEPS(STEP)                                                                    \
    for (int j = 0; j < substeps; j++) {                                                  \
        v += h * (force - damping * v - F) * inv_m;                                       \
        x += h * v;                                                                       \
        F = STEP;                                                                         \
    }

/* ---- repetitive control (ident/control/repetitive.py: repetitive_step) --------- */

/* rp = [on, N, lead, k_rc, nq, q (nq)], rs = [slot, u_rc ring (N + nq / 2 + 1), e ring (same)]. */
static inline double repetitive_step(const double *rp, double *rs, double e)
{
    const int n = (int)rp[1], lead = (int)rp[2], nq = (int)rp[4];
    const double k_rc = rp[3];
    const int m = nq / 2;
    const int size = n + m + 1;
    const int slot = (int)rs[0];
    double u = 0.0;
    for (int i = 0; i < nq; i++) {
        int iu = slot - n + i - m;
        if (iu < 0) {
            iu += size;
        }
        int ie = iu + lead;
        if (ie >= size) {
            ie -= size;
        }
        u += rp[5 + i] * (rs[1 + iu] + k_rc * rs[1 + size + ie]);
    }
    rs[1 + slot] = u;
    rs[1 + size + slot] = e;
    rs[0] = (double)(slot + 1 < size ? slot + 1 : 0);
    return u;
}

/* ident_closed_loop and ident_loop: both run loop_core (below, after the exact static step). */
static int loop_core(int fk, const double *fp, double *fs, int ck, const double *cp, double *cs,
                     const double *ob, double *obs, const double *rp, double *rs, const double *lp,
                     double *ls, double command_scale, double mass, double damping, double u_max,
                     double Ts, int substeps, int64_t n, const double *r, const double *v_ref,
                     const double *a_ref, const double *u_ff, const double *f_ext, int per_substep,
                     const double *y_noise, double quantum, double x0, int exact, double *out_x,
                     double *out_y, double *out_v, double *out_u, double *out_f);

/* Returns 0, or -1 for an unknown friction or controller kind. u_ff, f_ext and y_noise
 * may be NULL (all zero); rp and rs NULL: no repetitive controller; lp and ls NULL: no
 * loop properties (else as ident_loop, the controller's force times command_scale being
 * the command). The states fs, cs, obs, rs and ls are updated in place. */
int ident_closed_loop(int fk, const double *fp, double *fs, int ck, const double *cp, double *cs,
                      const double *ob, double *obs, const double *rp, double *rs, const double *lp,
                      double *ls, double command_scale, double mass, double damping, double u_max,
                      double Ts, int substeps, int64_t n, const double *r, const double *v_ref,
                      const double *a_ref, const double *u_ff, const double *f_ext,
                      const double *y_noise, double quantum, double x0, double *out_x,
                      double *out_y, double *out_v, double *out_u, double *out_f)
{
    return loop_core(fk, fp, fs, ck, cp, cs, ob, obs, rp, rs, lp, ls, command_scale, mass, damping, u_max, Ts,
                     substeps, n, r, v_ref, a_ref, u_ff, f_ext, 0, y_noise, quantum, x0, 0, out_x, out_y,
                     out_v, out_u, out_f);
}

/* ---- driven model (ident/models/dynamic.py: _Dynamic._drive) ------------------- */

/* out[0] = step(0, 0); then v[j] is held for `substeps` steps of h[j] and out[j + 1] is
 * the force after the last of them (j < n). The GMS reuses s(v) and its decay over the
 * sub-steps of an interval: the same numbers the reference recomputes. */
int ident_drive(int kind, const double *p, double *st, int64_t n, const double *v,
                const double *h, int substeps, double *out)
{
    if (kind < STATIC || kind > IDENT_KIND_FRICTION_MAX || substeps < 1) {
        return -1;
    }
    model_t model = model_of(p);
    model_t *m = &model;
    out[0] = friction_step(kind, m, st, 0.0, 0.0);
    if (kind == GMS) {
        for (int64_t j = 0; j < n; j++) {
            const double vj = v[j], hj = h[j];
            double f = 0.0;
            if (vj == 0.0) {
                f = gms_rest(p, st);
            } else {
                const double s = stribeck_level(m, vj);
                for (int i = 0; i < substeps; i++) {
                    f = gms_core(m, st, vj, hj, s);
                }
            }
            out[j + 1] = f;
        }
        return 0;
    }
    for (int64_t j = 0; j < n; j++) {
        double f = 0.0;
        for (int i = 0; i < substeps; i++) {
            f = friction_step(kind, m, st, v[j], h[j]);
        }
        out[j + 1] = f;
    }
    return 0;
}

/* ---- numpy.gradient of a uniformly sampled signal (edge_order=1) --------------- */

/* out = numpy.gradient(f, dx): the same operations (central differences over 2 dx
 * inside, one-sided at the ends), so the same numbers; n >= 2. */
int ident_gradient(const double *f, int64_t n, double dx, double *out)
{
    if (n < 2) {
        return -1;
    }
    const double dx2 = 2. * dx;
    for (int64_t i = 1; i < n - 1; i++) {
        out[i] = (f[i + 1] - f[i - 1]) / dx2;
    }
    out[0] = (f[1] - f[0]) / dx;
    out[n - 1] = (f[n - 1] - f[n - 2]) / dx;
    return 0;
}

/* ---- one call for simulate_closed_loop ------------------------------------------ */

/* Rows t, v_ref, a_ref of out[8 n]: t[k] = k Ts as numpy.arange(n) * Ts; v_ref and a_ref
 * copied, or numpy.gradient of r and of v_ref when NULL. */
static void prepare_signals(double Ts, int64_t n, const double *r, const double *v_ref, const double *a_ref,
                            double *out)
{
    double *t = out, *vr = out + n, *ar = out + 2 * n;
    for (int64_t k = 0; k < n; k++) {
        t[k] = (double)k * Ts;
    }
    if (v_ref) {
        for (int64_t k = 0; k < n; k++) {
            vr[k] = v_ref[k];
        }
    } else {
        ident_gradient(r, n, Ts, vr);
    }
    if (a_ref) {
        for (int64_t k = 0; k < n; k++) {
            ar[k] = a_ref[k];
        }
    } else {
        ident_gradient(vr, n, Ts, ar);
    }
}

/* Fills out[8 n] = t, v_ref, a_ref, x, y, v, u, f (rows of n samples): prepare_signals,
 * then the closed loop. Other arguments as ident_closed_loop. */
int ident_simulate(int fk, const double *fp, double *fs, int ck, const double *cp, double *cs,
                   const double *ob, double *obs, const double *rp, double *rs, const double *lp,
                   double *ls, double command_scale, double mass, double damping, double u_max,
                   double Ts, int substeps, int64_t n, const double *r, const double *v_ref,
                   const double *a_ref, const double *u_ff, const double *f_ext,
                   const double *y_noise, double quantum, double x0, double *out)
{
    if (n < 2) {
        return -1;
    }
    prepare_signals(Ts, n, r, v_ref, a_ref, out);
    return ident_closed_loop(fk, fp, fs, ck, cp, cs, ob, obs, rp, rs, lp, ls, command_scale, mass, damping,
                             u_max, Ts, substeps, n, r, out + n, out + 2 * n, u_ff, f_ext, y_noise, quantum, x0,
                             out + 3 * n, out + 4 * n, out + 5 * n, out + 6 * n, out + 7 * n);
}

/* ---- loop of a measured experiment (ident/simulation/engine.py: run_loop) ------ */

/* static_exact_step of the reference: mass a = force - s - c v with the level s held
 * over the step, solved in closed form, sticking at a zero crossing of the velocity. */
static inline void static_exact_step(const model_t *m, double *px, double *pv, double force, double inv_m,
                                     double damping, double h)
{
    const double *p = m->p;
    double x = *px, v = *pv, rem = h;
    while (rem > 0.0) {
        double d, s;
        if (v == 0.0) {
            if (force > p[1]) {
                d = 1.0;
            } else if (force < -p[6]) {
                d = -1.0;
            } else {
                *px = x;
                *pv = 0.0;
                return;
            }
            s = d * (d > 0.0 ? p[1] : p[6]);
        } else {
            d = v > 0.0 ? 1.0 : -1.0;
            s = stribeck_level(m, v);
        }
        const double c = (d > 0.0 ? p[4] : p[9]) + damping;
        const double a0 = (force - s - c * v) * inv_m;
        const double lam = c * inv_m;
        const double z = lam * rem;
        const double phi1 = lam == 0.0 ? rem : -expm1(-z) / lam;
        const double vn = v + a0 * phi1;
        if (vn * d > 0.0) {
            const double phi2 = lam == 0.0 ? 0.5 * rem * rem : (rem - phi1) / lam;
            *px = x + v * rem + a0 * phi2;
            *pv = vn;
            return;
        }
        double tc = lam == 0.0 ? -v / a0 : -log1p(lam * v / a0) / lam;
        tc = !(tc < rem) ? rem : tc;
        const double p1 = lam == 0.0 ? tc : -expm1(-lam * tc) / lam;
        const double phi2 = lam == 0.0 ? 0.5 * tc * tc : (tc - p1) / lam;
        x = x + v * tc + a0 * phi2;
        v = 0.0;
        rem = rem - tc;
    }
    *px = x;
    *pv = v;
}

/* The arguments of one closed loop (ident/simulation/engine.py: run_closed_loop), as
 * ident_simulate_many receives them (ident/kernels/native.py: _Run mirrors it). */
typedef struct {
    const double *fp;
    double *fs;
    const double *cp;
    double *cs;
    const double *ob;
    double *obs;
    const double *rp;
    double *rs;
    const double *lp;
    double *ls;
    const double *r, *v_ref, *a_ref, *u_ff, *f_ext, *y_noise;
    double *out_x, *out_y, *out_v, *out_u, *out_f;
    double command_scale, mass, damping, u_max, Ts, quantum, x0;
    int64_t n;
    int32_t fk, ck, substeps, per_substep, exact;
    int32_t outputs; /* ident_simulate_many: its row mask (IDENT_OUT_T ... IDENT_OUT_F); ignored elsewhere */
} ident_run_t;

/* One loop in flight: its arguments, the plant's state (x, v, F) between samples and the
 * constants of the run (its model_t, whose address the friction kernels take, apart: so
 * that a lane held in a local variable lives in registers). Several lanes stepped in turn are independent chains, which the
 * core's pipeline overlaps; each lane computes exactly what it computes alone. */
typedef struct {
    ident_run_t a;
    double x, v, F, h, inv_m, gain, u_sat;
    double force, force_prev; /* the force of the sample, and the previous one (first lag sub-steps) */
    int looped, n_delay, lag, n_taps, observer, exact_static;
    double *hist, *line;
} lane_t;

/* The sample of a lane is inlined into each loop that steps lanes, so that the lanes' states
 * live in registers (this section is not exported: the attribute is no concern of C99). */
#if defined(__GNUC__)
#define LANE_INLINE static inline __attribute__((always_inline))
#else
#define LANE_INLINE static inline
#endif

/* Starts a lane (the friction at rest); -1 for an unknown friction or controller kind. */
static inline int lane_start(lane_t *L, model_t *m, const ident_run_t *a)
{
    if (a->fk < STATIC || a->fk > IDENT_KIND_FRICTION_MAX || !control_known(a->ck) || a->substeps < 1) {
        return -1;
    }
    L->a = *a;
    const double *lp = a->lp;
    double *ls = a->ls;
    L->looped = lp != NULL && ls != NULL;
    L->gain = L->looped ? lp[0] : 1.0;
    L->u_sat = L->looped ? lp[1] : INFINITY;
    L->n_delay = L->looped ? (int)lp[2] : 0;
    L->lag = L->looped ? (int)lp[3] : 0;
    L->n_taps = L->looped ? (int)lp[4] : 1;
    L->h = a->Ts / a->substeps;
    L->x = a->x0;
    L->v = 0.0;
    *m = model_of(a->fp);
    L->F = friction_step(a->fk, m, a->fs, 0.0, 0.0);
    L->inv_m = 1.0 / a->mass;
    L->observer = a->ob != NULL && a->ob[0] != 0.0;
    /* A static map, alone or with a position force around it (the same static block first). */
    L->exact_static = a->exact && (a->fk == STATIC || (a->fk == POSITION && (int)a->fp[10] == STATIC));
    if (L->exact_static && a->fk == POSITION) {
        /* At rest the map holds g(x0) as it holds any force (lane_plant), up to its break-away levels. */
        const double g = L->F, held = -g > a->fp[1] ? a->fp[1] : (-g < -a->fp[6] ? -a->fp[6] : -g);
        L->F = held + g;
    }
    L->hist = L->looped ? ls + 3 : NULL;
    L->line = L->looped ? ls + 3 + L->n_taps - 1 : NULL;
    return 0;
}

/* The one closed loop (ident/simulation/engine.py: run_closed_loop), sample k of a lane. Per
 * sample: the encoder (noise, quantum), the loop's FIR, the controller, the repetitive
 * controller, the observer, the force limit u_max; with loop properties the command (times
 * command_scale) through the delay line, the loop's saturation and the drive gain, the
 * previous command acting for lag sub-steps; then the plant with f_ext per sample (or per
 * sub-step), by semi-implicit Euler, or exactly for a static map (with or without a position force) with
 * `exact`. */
LANE_INLINE void lane_control(lane_t *L, int64_t k)
{
    const ident_run_t *a = &L->a;
    const int looped = L->looped;
    const double *lp = a->lp;
    double *ls = a->ls;
    const double u_max = a->u_max, Ts = a->Ts;
    const int n_taps = L->n_taps;
    const double x = L->x, v = L->v, F = L->F;
    double y = a->y_noise ? x + a->y_noise[k] : x;
    if (a->quantum > 0.0) {
        y = a->quantum * floor(y / a->quantum + 0.5);
    }
    if (looped) {
        double *hist = L->hist;
        if (ls[0] != 0.0) {
            for (int i = 0; i < n_taps - 1; i++) {
                hist[i] = y;
            }
            ls[0] = 0.0;
        }
        const double ym = y;
        y = lp[5] * ym;
        for (int i = 1; i < n_taps; i++) {
            y += lp[5 + i] * hist[i - 1];
        }
        for (int i = n_taps - 2; i > 0; i--) {
            hist[i] = hist[i - 1];
        }
        if (n_taps > 1) {
            hist[0] = ym;
        }
    }
    const double uff = a->u_ff ? a->u_ff[k] : 0.0;
    const double r = a->r[k];
    double u = control_step(a->ck, a->cp, a->cs, r, a->v_ref[k], a->a_ref[k], y, uff, Ts);
    if (a->rp && a->rs) {
        u += repetitive_step(a->rp, a->rs, r - y);
    }
    if (L->observer) {
        const double *ob = a->ob;
        double *obs = a->obs;
        const double m_hat = ob[1], d_hat = ob[2], l1 = ob[3], l2 = ob[4], l3 = ob[5];
        if (obs[3] != 0.0) {
            obs[0] = y;
            obs[3] = 0.0;
        }
        u += obs[2];
        if (u > u_max) {
            u = u_max;
        } else if (u < -u_max) {
            u = -u_max;
        }
        const double ex = y - obs[0];
        const double x_hat = obs[0], v_hat = obs[1];
        obs[0] = x_hat + Ts * (v_hat + l1 * ex);
        /* The observer's force is the command less the friction feedforward: it estimates what the
         * feedforward leaves of the disturbance (the two add up to it, not to twice the friction). */
        obs[1] = v_hat + Ts * ((u - uff - d_hat * v_hat - obs[2]) / m_hat + l2 * ex);
        obs[2] -= Ts * m_hat * l3 * ex;
    }
    if (u > u_max) {
        u = u_max;
    } else if (u < -u_max) {
        u = -u_max;
    }
    double force_prev = u, force = u;
    if (looped) {
        u = u * a->command_scale;
        if (L->n_delay > 0) {
            double *line = L->line;
            const int j = (int)ls[1];
            const double held = line[j];
            line[j] = u;
            u = held;
            ls[1] = (double)((j + 1) % L->n_delay);
        }
        if (u > L->u_sat) {
            u = L->u_sat;
        } else if (u < -L->u_sat) {
            u = -L->u_sat;
        }
        force_prev = L->gain * ls[2];
        force = L->gain * u;
        ls[2] = u;
    }
    /* A NULL row is not stored (an output not selected); the branches always go the same way. */
    if (a->out_x) {
        a->out_x[k] = x;
    }
    if (a->out_y) {
        a->out_y[k] = y;
    }
    if (a->out_v) {
        a->out_v[k] = v;
    }
    if (a->out_u) {
        a->out_u[k] = u;
    }
    if (a->out_f) {
        a->out_f[k] = F;
    }
    L->force = force;
    L->force_prev = force_prev;
}

/* The plant's sub-steps of sample k after lane_control: the kind's kernel inlined in one
 * copy of the sub-step loop per kind (no switch per step) on the common path. */
LANE_INLINE void lane_plant(lane_t *L, model_t *m, int64_t k)
{
    const ident_run_t *a = &L->a;
    const int fk = a->fk, substeps = a->substeps, per_substep = a->per_substep;
    const double *fp = a->fp;
    double *fs = a->fs;
    const double *f_ext = a->f_ext;
    const double h = L->h, inv_m = L->inv_m, damping = a->damping;
    const int lag = L->lag;
    double x = L->x, v = L->v, F = L->F, force = L->force;
    const double force_prev = L->force_prev;
    if (L->exact_static) {
        /* A position force g(x) is held over each sub-step at its start, as a force on the mass. */
        const double *g = fk == POSITION ? fp + IDENT_POSITION_HEADER + (int)fp[11] : NULL;
        const int form = g ? (int)fp[13] : 0, n_g = g ? (int)fp[14] : 0;
        double net = 0.0;
        for (int i = 0; i < substeps; i++) {
            const double fi = i < lag ? force_prev : force;
            const double fe = f_ext ? (per_substep ? f_ext[k * substeps + i] : f_ext[k]) : 0.0;
            const double fg = g ? position_force_value(g, form, n_g, x) : 0.0;
            net = fi + fe - fg;
            static_exact_step(m, &x, &v, net, inv_m, damping, h);
        }
        /* At rest the map holds the force on the mass, up to its break-away levels. */
        F = v != 0.0 ? static_step(m, v) : (net > fp[1] ? fp[1] : (net < -fp[6] ? -fp[6] : net));
        if (g) {
            fs[0] = x;
            F += position_force_value(g, form, n_g, x);
        }
    } else if (lag == 0 && !per_substep) {
        force = force + (f_ext ? f_ext[k] : 0.0);
        switch (fk) {
        case GMS:
            SUBSTEPS(gms_step(m, fs, v, h))
            break;
        case LUGRE:
            SUBSTEPS(lugre_step(m, fs, v, h))
            break;
        case DAHL:
            SUBSTEPS(dahl_step(fp, fs, v, h))
            break;
        case MAXWELL_SLIP:
            SUBSTEPS(maxwell_slip_step(fp, fs, v, h))
            break;
        case BRISTLE:
            SUBSTEPS(bristle_step(fp, fs, v, h))
            break;
        case POSITION:
            SUBSTEPS(position_step(m, fs, v, h))
            break;
        default:
            SUBSTEPS(static_step(m, v))
            break;
        }
    } else {
        for (int j = 0; j < substeps; j++) {
            const double fi = j < lag ? force_prev : force;
            const double fe = f_ext ? (per_substep ? f_ext[k * substeps + j] : f_ext[k]) : 0.0;
            v += h * (fi + fe - damping * v - F) * inv_m;
            x += h * v;
            F = friction_step(fk, m, fs, v, h);
        }
    }
    L->x = x;
    L->v = v;
    L->F = F;
}

/* One loop alone (ident_closed_loop, ident_simulate, ident_loop). */
static int loop_core(int fk, const double *fp, double *fs, int ck, const double *cp, double *cs,
                     const double *ob, double *obs, const double *rp, double *rs, const double *lp,
                     double *ls, double command_scale, double mass, double damping, double u_max,
                     double Ts, int substeps, int64_t n, const double *r, const double *v_ref,
                     const double *a_ref, const double *u_ff, const double *f_ext, int per_substep,
                     const double *y_noise, double quantum, double x0, int exact, double *out_x,
                     double *out_y, double *out_v, double *out_u, double *out_f)
{
    const ident_run_t a = {fp, fs, cp, cs, ob, obs, rp, rs, lp, ls, r, v_ref, a_ref, u_ff, f_ext, y_noise,
                           out_x, out_y, out_v, out_u, out_f, command_scale, mass, damping, u_max, Ts, quantum,
                           x0, n, fk, ck, substeps, per_substep, exact, 0};
    lane_t lane;
    model_t model;
    if (lane_start(&lane, &model, &a) != 0) {
        return -1;
    }
    for (int64_t k = 0; k < n; k++) {
        lane_control(&lane, k);
        lane_plant(&lane, &model, k);
    }
    return 0;
}

/* lp = [drive_gain, saturation, delay, lag_substeps, L, taps (L)], ls = [first, index,
 * previous command, history (L - 1), delay line (delay)]; f_sub has n * substeps forces; out has 5 n values
 * (rows x, y, v, u, f). Returns 0, or -1 for an unknown kind. The loop of run_loop: loop_core with the loop
 * properties, no noise, no observer, no force limit before the command's, f_sub per sub-step, exact static step. */
int ident_loop(int fk, const double *fp, double *fs, int ck, const double *cp, double *cs,
               const double *lp, double *ls, double mass, double damping, double Ts, int substeps,
               int64_t n, const double *r, const double *v_ref, const double *a_ref, const double *f_sub,
               double x0, double *out)
{
    return loop_core(fk, fp, fs, ck, cp, cs, NULL, NULL, NULL, NULL, lp, ls, 1.0, mass, damping, INFINITY, Ts,
                     substeps, n, r, v_ref, a_ref, NULL, f_sub, 1, NULL, 0.0, x0, 1, out, out + n, out + 2 * n,
                     out + 3 * n, out + 4 * n);
}

/* ---- several closed loops interleaved (simulation/batch.py: simulate_batch) ---- */

#define IDENT_MAX_LANES 8

/* Rows of a run's buffer in ident_simulate_many: t, x, y, v, u, f, then v_ref when the run
 * has none (numpy.gradient of r), then a_ref when it has none (numpy.gradient of v_ref). */
#define IDENT_MANY_ROWS 6

/* Bits of ident_run_t.outputs: the rows t, x, y, v, u, f a run stores, in that order (a row
 * not selected has no place in the buffer and is not stored). */
#define IDENT_OUT_T 1
#define IDENT_OUT_X 2
#define IDENT_OUT_Y 4
#define IDENT_OUT_V 8
#define IDENT_OUT_U 16
#define IDENT_OUT_F 32
#define IDENT_OUT_ALL 63

/* ---- same-structure runs in data-parallel lanes (ident_simulate_many's hot case) ---- */

/* VEC_W (or VEC_WIDE) runs of one structure (GMS or a static map stepped by the friction kernel, PID or SMC
 * with one law, the same sub-steps, length and GMS element count; no loop properties, repetitive controller,
 * observer or exact static step)
 * stepped as the lanes of AVX vectors: IEEE +, -, *, / give the same bits in a vector lane as alone (no
 * fused multiply-add: -ffp-contract=off), the branches of the scalar code become selects of both
 * sides' values, and exp/log/pow are the scalar functions' operations on vectors. So each lane
 * computes exactly the numbers of its run alone. Sample 0 (the controllers' first-sample set-up)
 * runs on the scalar path. The one chain of a sub-step is latency-bound, so eight lanes in 512-bit
 * vectors step about twice the runs of four in the same time where the core has full-width AVX-512
 * units. x86-64 with AVX2 (four lanes) and AVX-512F and DQ (eight) only, checked at run time;
 * elsewhere the scalar loops. */
#if defined(__GNUC__) && defined(__x86_64__) && !defined(IDENT_NO_VECTOR_LANES)
#define IDENT_VECTOR_LANES 1
#include <immintrin.h>

#define VEC_W 4    /* lanes of the AVX2 loop (256-bit vectors) */
#define VEC_WIDE 8 /* lanes of the AVX-512 loop (512-bit vectors), where the CPU has AVX-512F and DQ */
#define VEC_MAX_ELEMENTS 16
#define VEC_BLOCK 64 /* samples whose inputs are packed lane by lane at a time */
typedef double vd4_t __attribute__((vector_size(4 * sizeof(double))));
typedef int64_t vm4_t __attribute__((vector_size(4 * sizeof(double))));
typedef double vd8_t __attribute__((vector_size(8 * sizeof(double))));
typedef int64_t vm8_t __attribute__((vector_size(8 * sizeof(double))));

/* The vector section below is written once for vectors vd_t of VW lanes (masks vm_t) and instantiated
 * for each width: VW, vd_t, vm_t, VEC_TARGET and the three width-specific operations are defined before
 * each instance, and its functions are named with the width (vec_loop4, vec_loop8: the macros below). */
#define VCAT_(a, b) a##b
#define VCAT(a, b) VCAT_(a, b)
#define VFN(name) VCAT(name, VW)
#define vrow VFN(vrow)
#define vbits VFN(vbits)
#define vec_stribeck_exp VFN(vec_stribeck_exp)
#define vec_decay VFN(vec_decay)
#define vexp_core VFN(vexp_core)
#define vexp_small VFN(vexp_small)
#define vlog_tail VFN(vlog_tail)
#define vexp VFN(vexp)
#define vexp_wide VFN(vexp_wide)
#define vexp_near0 VFN(vexp_near0)
#define vlog VFN(vlog)
#define vpow VFN(vpow)
#define vec_loop VFN(vec_loop)
#define vec_simulate VFN(vec_simulate)
#define vec_vmath VFN(vec_vmath)
/* VSEL(m, a, b): a where m, else b (m from a comparison: all bits set or none); VMASK: the lanes of m as
 * bits; VFLOOR: floor per lane. */
#define VABS(a) ((vd_t)((vm_t)(a) & ~((vm_t){0} + INT64_MIN)))
#define VCLAMP(u, lim) VSEL((u) > (lim), (lim), VSEL((u) < -(lim), -(lim), (u)))
/* Input q of sample k0 + b of a block in vec_loop. */
#define VIN(q) (packed[q] ? in[b][q] : shared[q] ? (vd_t){0.0} + shared[q][k0 + b] : zero)

/* Whether the lanes qualify for the vector loop (see above). */
static int vec_lanes_ok(const lane_t *lanes, int count)
{
    if ((count != VEC_W && count != VEC_WIDE) || !__builtin_cpu_supports("avx2")) {
        return 0;
    }
    if (count == VEC_WIDE && !(__builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512dq"))) {
        return 0;
    }
    const ident_run_t *a0 = &lanes[0].a;
    if ((a0->fk != GMS && a0->fk != STATIC) || (a0->ck != PID && a0->ck != SMC)) {
        return 0;
    }
    if (a0->fk == GMS && !((int)a0->fp[11] >= 1 && (int)a0->fp[11] <= VEC_MAX_ELEMENTS)) {
        return 0;
    }
    for (int l = 0; l < count; l++) {
        const lane_t *L = &lanes[l];
        const ident_run_t *a = &L->a;
        if (L->looped || L->observer || L->exact_static || (a->rp && a->rs) || a->fk != a0->fk || a->ck != a0->ck
            || a->substeps != a0->substeps || a->n != a0->n || a->n < 2) {
            return 0;
        }
        if ((a->ck == SMC && a->cp[0] != a0->cp[0]) || (a->fk == GMS && (int)a->fp[11] != (int)a0->fp[11])) {
            return 0;
        }
    }
    return 1;
}

#define VEC_SECTION                                                                                                  \
VEC_TARGET static inline vd_t vrow(const double *a)                                                                  \
{                                                                                                                    \
    vd_t r;                                                                                                          \
    memcpy(&r, a, sizeof r);                                                                                         \
    return r;                                                                                                        \
}                                                                                                                    \
                                                                                                                     \
/* The mask of the lanes whose bit is set. */                                                                        \
VEC_TARGET static inline vm_t vbits(int bits)                                                                        \
{                                                                                                                    \
    int64_t m[VW];                                                                                                   \
    for (int l = 0; l < VW; l++) {                                                                                   \
        m[l] = -(int64_t)(bits >> l & 1);                                                                            \
    }                                                                                                                \
    vm_t r;                                                                                                          \
    memcpy(&r, m, sizeof r);                                                                                         \
    return r;                                                                                                        \
}                                                                                                                    \
                                                                                                                     \
IDENT_VMATH_ARITH(vd_t, VEC_INLINE, vexp_core, vexp_small, vlog_tail)                                                \
                                                                                                                     \
/* vexp beyond |x| = 708 in a lane: the two-factor scaling of ident_exp_wide for all lanes (the same bits            \
 * where one factor is exact). */                                                                                    \
VEC_TARGET __attribute__((noinline)) static vd_t vexp_wide(vd_t x)                                                   \
{                                                                                                                    \
    const vd_t lim = (vd_t){0.0} + 1000.0;                                                                           \
    vd_t t;                                                                                                          \
    const vd_t p = vexp_core(VSEL(x > 1000.0, lim, VSEL(x < -1000.0, -lim, x)), &t);                                 \
    const vm_t k = (vm_t)t - IDENT_EXP_MAGIC_BITS, k1 = k >> 1;                                                      \
    return p * (vd_t)((k1 + 1023) << 52) * (vd_t)((k - k1 + 1023) << 52);                                            \
}                                                                                                                    \
                                                                                                                     \
/* ident_exp per lane: the same operations. */                                                                       \
VEC_INLINE vd_t vexp(vd_t x)                                                                                         \
{                                                                                                                    \
    if (VMASK(~(VABS(x) <= 708.0))) {                                                                                \
        return vexp_wide(x);                                                                                         \
    }                                                                                                                \
    vd_t t;                                                                                                          \
    const vd_t p = vexp_core(x, &t);                                                                                 \
    return p * (vd_t)(((vm_t)t - IDENT_EXP_MAGIC_BITS + 1023) << 52);                                                \
}                                                                                                                    \
                                                                                                                     \
/* ident_exp_near0 per lane. */                                                                                      \
VEC_INLINE vd_t vexp_near0(vd_t x)                                                                                   \
{                                                                                                                    \
    const vm_t small = VABS(x) <= 0x1p-4;                                                                            \
    const int sm = VMASK(small);                                                                                     \
    if (sm == (1 << VW) - 1) {                                                                                       \
        return vexp_small(x);                                                                                        \
    }                                                                                                                \
    const vd_t g = vexp(x);                                                                                          \
    return sm ? VSEL(small, vexp_small(x), g) : g;                                                                   \
}                                                                                                                    \
                                                                                                                     \
/* ident_log per lane; lanes outside the positive normal numbers by ident_log itself. */                             \
VEC_INLINE vd_t vlog(vd_t x)                                                                                         \
{                                                                                                                    \
    const vm_t b = (vm_t)x - IDENT_SQRT_HALF_BITS, k = b >> 52;                                                      \
    const vd_t m = (vd_t)((b & ((1LL << 52) - 1)) + IDENT_SQRT_HALF_BITS);                                           \
    const vd_t kd = (vd_t)(k + IDENT_EXP_MAGIC_BITS) - IDENT_EXP_MAGIC; /* (double)k, exactly */                     \
    vd_t r = vlog_tail(m, kd);                                                                                       \
    const int bad = VMASK(~((x >= 0x1p-1022) & (x < INFINITY)));                                                     \
    if (bad) {                                                                                                       \
        for (int l = 0; l < VW; l++) {                                                                               \
            if (bad >> l & 1) {                                                                                      \
                r[l] = ident_log(x[l]);                                                                              \
            }                                                                                                        \
        }                                                                                                            \
    }                                                                                                                \
    return r;                                                                                                        \
}                                                                                                                    \
                                                                                                                     \
/* ident_pow per lane. */                                                                                            \
VEC_INLINE vd_t vpow(vd_t u, vd_t dl)                                                                                \
{                                                                                                                    \
    const vd_t lg = vlog(u);                                                                                         \
    const vm_t near = (dl >= 1.5) & (dl <= 2.5) & (u >= 0x1p-500) & (u <= 0x1p500);                                  \
    const int nm = VMASK(near);                                                                                      \
    if (nm == (1 << VW) - 1) {                                                                                       \
        return u * u * vexp_near0((dl - 2.0) * lg);                                                                  \
    }                                                                                                                \
    const vd_t g = vexp(dl * lg);                                                                                    \
    return nm ? VSEL(near, u * u * vexp_near0((dl - 2.0) * lg), g) : g;                                              \
}                                                                                                                    \
                                                                                                                     \
/* e of the Stribeck level per lane (stribeck_level: exp(-stribeck_power(|v| / v_s, delta)) of the                   \
 * direction's v_s and delta), 0 in the lanes not in `need` (where the level is F_c exactly);                        \
 * `powers`: some lane's delta is neither 1 nor 2 (a power by exp and log). */                                       \
VEC_INLINE vd_t vec_stribeck_exp(vd_t v, vm_t pos, vm_t need, vd_t vs_pos, vd_t vs_neg, vd_t dl_pos, vd_t dl_neg,    \
                                 int powers)                                                                         \
{                                                                                                                    \
    const vd_t one = (vd_t){0.0} + 1.0, dl = VSEL(pos, dl_pos, dl_neg);                                              \
    const vd_t u = VSEL(need, VABS(v) / VSEL(pos, vs_pos, vs_neg), one);                                             \
    const vm_t square = dl == 2.0;                                                                                   \
    vd_t w = VSEL(square, u * u, u);                                                                                 \
    if (powers) {                                                                                                    \
        w = VSEL(square | (dl == 1.0), w, vpow(u, dl));                                                              \
    }                                                                                                                \
    return VSEL(need, vexp(-w), (vd_t){0.0});                                                                        \
}                                                                                                                    \
                                                                                                                     \
/* The GMS relaxation factors exp(-C dt / |s|) of the lanes in mask `need` (gms_decay), the others                   \
 * kept. */                                                                                                          \
VEC_INLINE vd_t vec_decay(vd_t old, vd_t cdt, vd_t s, vm_t need)                                                     \
{                                                                                                                    \
    return VSEL(need, vexp_near0(VSEL(need, cdt / VABS(s), (vd_t){0.0})), old);                                      \
}                                                                                                                    \
                                                                                                                     \
                                                                                                                     \
/* The vector loop; ne is the GMS element count (0: a static map), a constant in the common cases so that            \
 * the elements' vectors live in registers. */                                                                       \
VEC_TARGET static inline __attribute__((always_inline)) int vec_loop(lane_t *lanes, model_t *models, const int ne)   \
{                                                                                                                    \
    enum { W = VW };                                                                                                 \
    const ident_run_t *a0 = &lanes[0].a;                                                                             \
    const int ck = a0->ck, substeps = a0->substeps, gms = ne > 0;                                                    \
    const int64_t n = a0->n;                                                                                         \
    const double law = ck == SMC ? a0->cp[0] : 0.0;                                                                  \
    /* Sample 0 on the scalar path: the controllers' first-sample set-up. */                                         \
    for (int l = 0; l < W; l++) {                                                                                    \
        lane_control(&lanes[l], 0);                                                                                  \
        lane_plant(&lanes[l], &models[l], 0);                                                                        \
    }                                                                                                                \
    /* Per lane: the Stribeck constants (F_c+, F_s+ - F_c+, F_c-, F_s- - F_c-, the viscous slopes, the               \
     * exact-level speeds), the plant's and the force limit, then the plant's state. */                              \
    double row_[20][W];                                                                                              \
    int powers = 0; /* some lane's Stribeck exponent is neither 1 nor 2 */                                           \
    for (int l = 0; l < W; l++) {                                                                                    \
        const lane_t *L = &lanes[l];                                                                                 \
        const double *p = L->a.fp;                                                                                   \
        const double row[20] = {p[0], p[1] - p[0], p[5], p[6] - p[5], p[4], p[9], models[l].v_pos, models[l].v_neg,  \
                                L->h, L->inv_m, L->a.damping, L->a.u_max, L->a.quantum, L->x, L->v, L->F, p[2],      \
                                p[7], p[3], p[8]};                                                                   \
        powers |= (p[3] != 1.0 && p[3] != 2.0) || (p[8] != 1.0 && p[8] != 2.0);                                      \
        for (int i = 0; i < 20; i++) {                                                                               \
            row_[i][l] = row[i];                                                                                     \
        }                                                                                                            \
    }                                                                                                                \
    const vd_t p0 = vrow(row_[0]), dpos = vrow(row_[1]), p5 = vrow(row_[2]), dneg = vrow(row_[3]),                   \
               p4 = vrow(row_[4]), p9 = vrow(row_[5]), v_pos = vrow(row_[6]), v_neg = vrow(row_[7]);                 \
    const vd_t h = vrow(row_[8]), inv_m = vrow(row_[9]), damping = vrow(row_[10]), u_max = vrow(row_[11]),           \
               quantum = vrow(row_[12]);                                                                             \
    vd_t x = vrow(row_[13]), v = vrow(row_[14]), F = vrow(row_[15]);                                                 \
    const vd_t vs_pos = vrow(row_[16]), vs_neg = vrow(row_[17]), dl_pos = vrow(row_[18]), dl_neg = vrow(row_[19]);   \
    /* Controller constants and state. PID: c = [kp, ki Ts, kd, tf, u_max, Ts / tt, m_ff, d_ff], den = tf + Ts,      \
     * s = cs[0..2]; SMC: c = [lam, K, width, mass, damping, tf, u_max], den = tf + Ts, s = cs[0..1]. */             \
    double c[8][W], cden[W], cst[3][W];                                                                              \
    for (int l = 0; l < W; l++) {                                                                                    \
        const double *p = lanes[l].a.cp, *cs = lanes[l].a.cs, Ts = lanes[l].a.Ts;                                    \
        if (ck == PID) {                                                                                             \
            const double row[8] = {p[0], p[1] * Ts, p[2], p[3], p[4], Ts / p[5], p[6], p[7]};                        \
            for (int i = 0; i < 8; i++) {                                                                            \
                c[i][l] = row[i];                                                                                    \
            }                                                                                                        \
            cden[l] = p[3] + Ts;                                                                                     \
            cst[2][l] = cs[2];                                                                                       \
        } else {                                                                                                     \
            const double row[8] = {p[1], p[2], p[3], p[4], p[5], p[6], p[7], 0.0};                                   \
            for (int i = 0; i < 8; i++) {                                                                            \
                c[i][l] = row[i];                                                                                    \
            }                                                                                                        \
            cden[l] = p[6] + Ts;                                                                                     \
            cst[2][l] = 0.0;                                                                                         \
        }                                                                                                            \
        cst[0][l] = cs[0];                                                                                           \
        cst[1][l] = cs[1];                                                                                           \
    }                                                                                                                \
    const vd_t c0 = vrow(c[0]), c1 = vrow(c[1]), c2 = vrow(c[2]), c3 = vrow(c[3]), c4 = vrow(c[4]), c5 = vrow(c[5]), \
               c6 = vrow(c[6]), c7 = vrow(c[7]), den = vrow(cden);                                                   \
    vd_t s0 = vrow(cst[0]), s1 = vrow(cst[1]), s2 = vrow(cst[2]);                                                    \
    /* GMS constants and state; the relaxation factor cached per lane with its (s, dt), as gms_decay. */             \
    vd_t ka[VEC_MAX_ELEMENTS], kw[VEC_MAX_ELEMENTS], Fi[VEC_MAX_ELEMENTS], fl[VEC_MAX_ELEMENTS];                     \
    double g[4][VEC_MAX_ELEMENTS][W], dir_[W], cdt_[W], ds_[W], dd_[W], dc_[W];                                      \
    for (int l = 0; l < W; l++) {                                                                                    \
        ds_[l] = models[l].decay_s, dd_[l] = models[l].decay_dt, dc_[l] = models[l].decay;                           \
        dir_[l] = 0.0, cdt_[l] = 0.0;                                                                                \
        if (gms) {                                                                                                   \
            const double *p = lanes[l].a.fp, *st = lanes[l].a.fs;                                                    \
            dir_[l] = st[0];                                                                                         \
            cdt_[l] = -p[10] * lanes[l].h; /* -C dt of gms_decay, the same product */                                \
            for (int i = 0; i < ne; i++) {                                                                           \
                g[0][i][l] = p[12 + i], g[1][i][l] = p[12 + ne + i], g[2][i][l] = st[1 + i];                         \
                g[3][i][l] = st[1 + ne + i];                                                                         \
            }                                                                                                        \
        }                                                                                                            \
    }                                                                                                                \
    for (int i = 0; i < ne; i++) {                                                                                   \
        ka[i] = vrow(g[0][i]), kw[i] = vrow(g[1][i]), Fi[i] = vrow(g[2][i]), fl[i] = vrow(g[3][i]);                  \
    }                                                                                                                \
    vd_t dir = vrow(dir_), dec_s = vrow(ds_), dec_dt = vrow(dd_), dec = vrow(dc_);                                   \
    const vd_t cdt = vrow(cdt_);                                                                                     \
    int noisy = 0, quant = 0;                                                                                        \
    for (int l = 0; l < W; l++) {                                                                                    \
        noisy |= lanes[l].a.y_noise ? 1 << l : 0;                                                                    \
        quant |= lanes[l].a.quantum > 0.0 ? 1 << l : 0;                                                              \
    }                                                                                                                \
    const vm_t noisy_m = vbits(noisy), quant_m = vbits(quant);                                                       \
    const vd_t one = (vd_t){0.0} + 1.0, zero = (vd_t){0.0};                                                          \
    /* Inputs r, v_ref, a_ref, u_ff, f_ext, noise: none given (zeros, as the scalar path's 0.0), one array           \
     * of all lanes (a sweep's reference: loaded once), or packed lane by lane for a block of samples. */            \
    const double *shared[6];                                                                                         \
    int packed[6];                                                                                                   \
    for (int q = 0; q < 6; q++) {                                                                                    \
        const double *first = NULL;                                                                                  \
        int same = 1, given = 0;                                                                                     \
        for (int l = 0; l < W; l++) {                                                                                \
            const ident_run_t *a = &lanes[l].a;                                                                      \
            const double *src[6] = {a->r, a->v_ref, a->a_ref, a->u_ff, a->f_ext, a->y_noise};                        \
            first = l == 0 ? src[q] : first;                                                                         \
            same &= src[q] == first;                                                                                 \
            given |= src[q] != NULL;                                                                                 \
        }                                                                                                            \
        shared[q] = same ? first : NULL;                                                                             \
        packed[q] = given && !same;                                                                                  \
    }                                                                                                                \
    vd_t in[VEC_BLOCK][6];                                                                                           \
    /* Outputs of a block, lane by lane: x, y, v, u, F. */                                                           \
    vd_t out[VEC_BLOCK][5];                                                                                          \
    for (int64_t k0 = 1; k0 < n; k0 += VEC_BLOCK) {                                                                  \
        const int nb = (int)(n - k0 < VEC_BLOCK ? n - k0 : VEC_BLOCK);                                               \
        for (int l = 0; l < W; l++) {                                                                                \
            const ident_run_t *a = &lanes[l].a;                                                                      \
            const double *src[6] = {a->r, a->v_ref, a->a_ref, a->u_ff, a->f_ext, a->y_noise};                        \
            for (int q = 0; q < 6; q++) {                                                                            \
                if (packed[q]) {                                                                                     \
                    for (int b = 0; b < nb; b++) {                                                                   \
                        in[b][q][l] = src[q] ? src[q][k0 + b] : 0.0;                                                 \
                    }                                                                                                \
                }                                                                                                    \
            }                                                                                                        \
        }                                                                                                            \
        for (int b = 0; b < nb; b++) {                                                                               \
            const vd_t r = VIN(0), vref = VIN(1), aref = VIN(2), uff = VIN(3), fext = VIN(4);                        \
            vd_t y = x;                                                                                              \
            if (noisy) {                                                                                             \
                y = VSEL(noisy_m, x + VIN(5), x);                                                                    \
            }                                                                                                        \
            if (quant) {                                                                                             \
                const vd_t t = VFLOOR(y / quantum + 0.5);                                                            \
                y = VSEL(quant_m, quantum * t, y);                                                                   \
            }                                                                                                        \
            vd_t u;                                                                                                  \
            if (ck == PID) {                                                                                         \
                const vd_t e = r - y;                                                                                \
                const vd_t D = (c3 * s1 + c2 * (e - s2)) / den;                                                      \
                const vd_t uu = uff + c6 * aref + c7 * vref + c0 * e + s0 + D;                                       \
                const vd_t u_sat = VCLAMP(uu, c4);                                                                   \
                s0 += c1 * e + c5 * (u_sat - uu);                                                                    \
                s1 = D;                                                                                              \
                s2 = e;                                                                                              \
                u = u_sat;                                                                                           \
            } else {                                                                                                 \
                const vd_t v_hat = (c5 * s1 + (y - s0)) / den;                                                       \
                s0 = y;                                                                                              \
                s1 = v_hat;                                                                                          \
                const vd_t e = r - y;                                                                                \
                const vd_t de = vref - v_hat;                                                                        \
                const vd_t sv = c0 * e + de;                                                                         \
                vd_t sw;                                                                                             \
                if (law == 0.0) {                                                                                    \
                    sw = VSEL(sv > 0.0, one, VSEL(sv < 0.0, -one, zero));                                            \
                } else if (law == 1.0) {                                                                             \
                    sw = sv / (VABS(sv) + c2);                                                                       \
                } else {                                                                                             \
                    sw = sv / c2;                                                                                    \
                    sw = VSEL(sw > 1.0, one, VSEL(sw < -1.0, -one, sw));                                             \
                }                                                                                                    \
                const vd_t uu = c3 * (aref + c0 * de) + c4 * vref + uff + c1 * sw;                                   \
                u = VCLAMP(uu, c6);                                                                                  \
            }                                                                                                        \
            u = VCLAMP(u, u_max);                                                                                    \
            out[b][0] = x, out[b][1] = y, out[b][2] = v, out[b][3] = u, out[b][4] = F;                               \
            const vd_t force = u + fext;                                                                             \
            for (int j = 0; j < substeps; j++) {                                                                     \
                v += h * (force - damping * v - F) * inv_m;                                                          \
                x += h * v;                                                                                          \
                const vm_t pos = v > 0.0, neg = v < 0.0;                                                             \
                const vm_t need = (pos & ~(v > v_pos)) | (neg & ~(-v > v_neg));                                      \
                const vd_t ex = VMASK(need) ? vec_stribeck_exp(v, pos, need, vs_pos, vs_neg, dl_pos, dl_neg, powers) \
                                            : zero;                                                                  \
                const vd_t s = VSEL(pos, p0 + dpos * ex, VSEL(neg, -(p5 + dneg * ex), zero));                        \
                const vd_t visc = VSEL(v >= 0.0, p4 * v, p9 * v);                                                    \
                if (!gms) {                                                                                          \
                    F = s + visc;                                                                                    \
                    continue;                                                                                        \
                }                                                                                                    \
                const vm_t moving = v != 0.0;                                                                        \
                const vd_t d = VSEL(pos, one, -one);                                                                 \
                const vm_t rev = moving & (d != dir);                                                                \
                dir = VSEL(moving, d, dir);                                                                          \
                vm_t slip = (vm_t){0};                                                                               \
                vm_t stick[VEC_MAX_ELEMENTS];                                                                        \
                vd_t target[VEC_MAX_ELEMENTS];                                                                       \
_Pragma("GCC unroll 4")                                                                                              \
                for (int i = 0; i < ne; i++) {                                                                       \
                    fl[i] = VSEL(rev, zero, fl[i]);                                                                  \
                    target[i] = kw[i] * s;                                                                           \
                    stick[i] = (fl[i] == 0.0) & (d * Fi[i] < d * target[i]);                                         \
                    slip |= ~stick[i];                                                                               \
                }                                                                                                    \
                const int renew = VMASK(slip & moving & ((s != dec_s) | (h != dec_dt)));                             \
                if (renew) {                                                                                         \
                    const vm_t rm = vbits(renew);                                                                    \
                    dec = vec_decay(dec, cdt, s, rm);                                                                \
                    dec_s = VSEL(rm, s, dec_s);                                                                      \
                    dec_dt = VSEL(rm, h, dec_dt);                                                                    \
                }                                                                                                    \
                vd_t total = zero;                                                                                   \
_Pragma("GCC unroll 4")                                                                                              \
                for (int i = 0; i < ne; i++) {                                                                       \
                    const vd_t Fo = Fi[i];                                                                           \
                    const vd_t Fs = Fo + ka[i] * v * h;                                                              \
                    const vm_t reach = d * Fs >= d * target[i];                                                      \
                    const vd_t Fn = VSEL(stick[i], VSEL(reach, target[i], Fs), target[i] + (Fo - target[i]) * dec);  \
                    const vd_t fn = VSEL(stick[i], VSEL(reach, one, zero), one);                                     \
                    Fi[i] = VSEL(moving, Fn, Fo);                                                                    \
                    fl[i] = VSEL(moving, fn, fl[i]);                                                                 \
                    total += Fi[i];                                                                                  \
                }                                                                                                    \
                F = VSEL(moving, total + visc, total);                                                               \
            }                                                                                                        \
        }                                                                                                            \
        /* The block's outputs to each run's rows (4 x 4 transposes in registers were not faster). */                \
        for (int l = 0; l < W; l++) {                                                                                \
            const ident_run_t *a = &lanes[l].a;                                                                      \
            double *dst[5] = {a->out_x, a->out_y, a->out_v, a->out_u, a->out_f};                                     \
            for (int q = 0; q < 5; q++) {                                                                            \
                if (dst[q]) {                                                                                        \
                    for (int b = 0; b < nb; b++) {                                                                   \
                        dst[q][k0 + b] = out[b][q][l];                                                               \
                    }                                                                                                \
                }                                                                                                    \
            }                                                                                                        \
        }                                                                                                            \
    }                                                                                                                \
    for (int l = 0; l < W; l++) {                                                                                    \
        double *cs = lanes[l].a.cs;                                                                                  \
        cs[0] = s0[l], cs[1] = s1[l];                                                                                \
        if (ck == PID) {                                                                                             \
            cs[2] = s2[l];                                                                                           \
        }                                                                                                            \
        if (gms) {                                                                                                   \
            double *st = lanes[l].a.fs;                                                                              \
            st[0] = dir[l];                                                                                          \
            for (int i = 0; i < ne; i++) {                                                                           \
                st[1 + i] = Fi[i][l];                                                                                \
                st[1 + ne + i] = fl[i][l];                                                                           \
            }                                                                                                        \
        }                                                                                                            \
    }                                                                                                                \
    return 0;                                                                                                        \
}                                                                                                                    \
                                                                                                                     \
/* The own functions of n values in vectors of this width (ident_vmath); the tail padded with 1. */                  \
VEC_TARGET static void vec_vmath(int fn, const double *x, const double *y, int64_t n, double *out)                   \
{                                                                                                                    \
    for (int64_t i = 0; i < n; i += VW) {                                                                            \
        double a[VW], b[VW], r[VW];                                                                                  \
        for (int l = 0; l < VW; l++) {                                                                               \
            a[l] = i + l < n ? x[i + l] : 1.0;                                                                       \
            b[l] = i + l < n ? y[i + l] : 1.0;                                                                       \
        }                                                                                                            \
        const vd_t va = vrow(a), vb = vrow(b);                                                                       \
        const vd_t vr = fn == 0 ? vexp(va) : fn == 1 ? vexp_near0(va) : fn == 2 ? vlog(va) : vpow(va, vb);    \
        memcpy(r, &vr, sizeof r);                                                                                    \
        for (int l = 0; l < VW && i + l < n; l++) {                                                                  \
            out[i + l] = r[l];                                                                                       \
        }                                                                                                            \
    }                                                                                                                \
}                                                                                                                    \
                                                                                                                     \
VEC_TARGET static int vec_simulate(lane_t *lanes, model_t *models)                                                   \
{                                                                                                                    \
    const int ne = lanes[0].a.fk == GMS ? (int)lanes[0].a.fp[11] : 0;                                                \
    switch (ne) {                                                                                                    \
    case 0:                                                                                                          \
        return vec_loop(lanes, models, 0);                                                                           \
    case 4:                                                                                                          \
        return vec_loop(lanes, models, 4);                                                                           \
    default:                                                                                                         \
        return vec_loop(lanes, models, ne);                                                                          \
    }                                                                                                                \
}

/* Four lanes in 256-bit vectors (AVX2). */
#define VW 4
#define vd_t vd4_t
#define vm_t vm4_t
#define VEC_TARGET __attribute__((target("avx2")))
#define VEC_INLINE VEC_TARGET static inline __attribute__((always_inline))
#define VSEL(m, a, b) ((vd_t)_mm256_blendv_pd((__m256d)(b), (__m256d)(a), (__m256d)(m)))
#define VMASK(m) _mm256_movemask_pd((__m256d)(m))
#define VFLOOR(a) ((vd_t)_mm256_floor_pd((__m256d)(a)))
VEC_SECTION
#undef VW
#undef vd_t
#undef vm_t
#undef VEC_TARGET
#undef VEC_INLINE
#undef VSEL
#undef VMASK
#undef VFLOOR

/* Eight lanes in 512-bit vectors (AVX-512F and DQ): the same chain of operations as four lanes, so
 * about twice the runs per unit of time where the core executes 512-bit operations at full width. */
#define VW 8
#define vd_t vd8_t
#define vm_t vm8_t
#define VEC_TARGET __attribute__((target("avx2,avx512f,avx512dq")))
#define VEC_INLINE VEC_TARGET static inline __attribute__((always_inline))
#define VSEL(m, a, b) ((vd_t)_mm512_mask_blend_pd(_mm512_movepi64_mask((__m512i)(m)), (__m512d)(b), (__m512d)(a)))
#define VMASK(m) ((int)_mm512_movepi64_mask((__m512i)(m)))
#define VFLOOR(a) ((vd_t)_mm512_roundscale_pd((__m512d)(a), _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC))
VEC_SECTION
#undef VW
#undef vd_t
#undef vm_t
#undef VEC_TARGET
#undef VEC_INLINE
#undef VSEL
#undef VMASK
#undef VFLOOR
#endif

/* Runs of one structure ident_simulate_many steps as vector lanes on this machine (0: none). */
int ident_vector_lanes(void)
{
#ifdef IDENT_VECTOR_LANES
    return __builtin_cpu_supports("avx2") ? VEC_W : 0;
#else
    return 0;
#endif
}

/* Runs of one structure ident_simulate_many steps as the lanes of one wider vector loop on this machine
 * (8 with AVX-512F and DQ; 0: none): passing that many such runs together steps them at once. */
int ident_wide_lanes(void)
{
#ifdef IDENT_VECTOR_LANES
    return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512dq")
               ? VEC_WIDE
               : 0;
#else
    return 0;
#endif
}

/* The kernel's own exp (fn 0), exp near 0 of the relaxation factor (1), log (2) and pow (3: x^y) of the
 * n values x (and y), by the scalar functions (lanes 1) or the vector lanes' (lanes 4 or 8 where this
 * machine steps that many): the check of their accuracy and of equal bits in a lane and alone.
 * Returns 0, or -1 for an unknown function or lane count. */
int ident_vmath(int fn, int lanes, const double *x, const double *y, int64_t n, double *out)
{
    if (fn < 0 || fn > 3) {
        return -1;
    }
    if (lanes == 1) {
        for (int64_t i = 0; i < n; i++) {
            out[i] = fn == 0 ? ident_exp(x[i]) : fn == 1 ? ident_exp_near0(x[i]) : fn == 2 ? ident_log(x[i])
                                                                                         : ident_pow(x[i], y[i]);
        }
        return 0;
    }
#ifdef IDENT_VECTOR_LANES
    if (lanes == VEC_W && ident_vector_lanes() == VEC_W) {
        vec_vmath4(fn, x, y, n, out);
        return 0;
    }
    if (lanes == VEC_WIDE && ident_wide_lanes() == VEC_WIDE) {
        vec_vmath8(fn, x, y, n, out);
        return 0;
    }
#endif
    return -1;
}

#ifdef IDENT_VECTOR_LANES
/* The first `real` runs of lanes (of one structure) padded to `width` vector lanes (VEC_W or VEC_WIDE) with
 * copies of the last one, stepped as one vector loop; 1 if they qualify (and ran), else 0 (nothing run). A
 * padding lane has its own copies of the friction and controller states (GMS: 1 + 2 N, PID 4, SMC 3 values)
 * and stores no row (NULL rows, as an output not selected), so the real runs' numbers and states are
 * exactly theirs alone; it costs what a real lane costs. */
static int vec_padded(const lane_t *lanes, const model_t *models, int real, int width)
{
    lane_t group[VEC_WIDE];
    model_t group_models[VEC_WIDE];
    double fs_pad[VEC_WIDE][1 + 2 * VEC_MAX_ELEMENTS];
    double cs_pad[VEC_WIDE][4];
    for (int l = 0; l < width; l++) {
        group[l] = lanes[l < real ? l : real - 1];
        group_models[l] = models[l < real ? l : real - 1];
    }
    if (!vec_lanes_ok(group, width)) {
        return 0;
    }
    for (int l = real; l < width; l++) {
        ident_run_t *a = &group[l].a;
        const size_t fs_n = a->fk == GMS ? (size_t)(1 + 2 * (int)a->fp[11]) : 0;
        const size_t cs_n = a->ck == PID ? 4 : 3;
        if (fs_n > 0) {
            memcpy(fs_pad[l], a->fs, fs_n * sizeof(double));
            a->fs = fs_pad[l];
        }
        memcpy(cs_pad[l], a->cs, cs_n * sizeof(double));
        a->cs = cs_pad[l];
        a->out_x = a->out_y = a->out_v = a->out_u = a->out_f = NULL;
    }
    if (width == VEC_WIDE) {
        vec_simulate8(group, group_models);
    } else {
        vec_simulate4(group, group_models);
    }
    return 1;
}
#endif

/* ident_simulate of count independent runs stepped together: each VEC_WIDE consecutive runs of one
 * structure as the lanes of one 512-bit vector loop where the CPU has AVX-512 (ident_wide_lanes), else
 * each VEC_W as 256-bit lanes (vec_simulate4, ident_vector_lanes); 5 to 7 such runs padded to VEC_WIDE lanes where
 * the CPU has AVX-512, 3 padded to VEC_W (vec_padded); the others in pairs, one sample of each in turn, so that
 * the core overlaps their serial chains (controller -> plant -> friction -> next sample). runs[i] holds the arguments of run i (its out_* and per_substep ignored;
 * exact: a static map stepped by static_exact_step, in pairs or alone, not as vector lanes), outs[i] its buffer: the rows of its outputs mask in the order
 * t, x, y, v, u, f (IDENT_OUT_ALL: the IDENT_MANY_ROWS rows; the others are not stored), of n
 * values each, plus one for each of v_ref and a_ref that is NULL: a given v_ref or a_ref is not copied. The
 * runs may differ in every argument, their lengths included. Each run computes exactly
 * the numbers it computes alone. Returns the number of runs stepped as vector lanes (0 or
 * more; padding lanes are not counted), -1 for an unknown kind or n < 2 (nothing run), -2 for a count out of [1, IDENT_MAX_LANES]. */
int ident_simulate_many(int count, const ident_run_t *runs, double *const *outs)
{
    if (count < 1 || count > IDENT_MAX_LANES) {
        return -2;
    }
    for (int i = 0; i < count; i++) {
        const ident_run_t *a = &runs[i];
        if (a->n < 2 || a->fk < STATIC || a->fk > IDENT_KIND_FRICTION_MAX || !control_known(a->ck)
            || a->substeps < 1 || a->outputs < 0 || a->outputs > IDENT_OUT_ALL) {
            return -1;
        }
    }
    lane_t lanes[IDENT_MAX_LANES];
    model_t models[IDENT_MAX_LANES];
    for (int i = 0; i < count; i++) {
        ident_run_t b = runs[i];
        const int64_t n = b.n;
        double *out = outs[i];
        double *rows[IDENT_MANY_ROWS];
        for (int j = 0; j < IDENT_MANY_ROWS; j++) {
            rows[j] = (b.outputs >> j) & 1 ? out : NULL;
            out += (b.outputs >> j) & 1 ? n : 0;
        }
        if (rows[0]) {
            for (int64_t k = 0; k < n; k++) {
                rows[0][k] = (double)k * b.Ts; /* numpy.arange(n) * Ts */
            }
        }
        double *extra = out;
        /* A run with the reference, sample time and length of an earlier one (a sweep) copies that
         * run's gradients (the same numbers) and then reads them from there, as all lanes do. */
        const lane_t *twin = NULL;
        for (int j = 0; j < i && !twin; j++) {
            const ident_run_t *o = &runs[j];
            twin = o->r == b.r && o->n == n && o->Ts == b.Ts && !o->v_ref && !o->a_ref ? &lanes[j] : NULL;
        }
        if (!b.v_ref) {
            if (twin && !b.a_ref) {
                memcpy(extra, twin->a.v_ref, (size_t)n * sizeof(double));
                memcpy(extra + n, twin->a.a_ref, (size_t)n * sizeof(double));
                b.v_ref = twin->a.v_ref;
                b.a_ref = twin->a.a_ref;
            } else {
                ident_gradient(b.r, n, b.Ts, extra);
                b.v_ref = extra;
            }
            extra += n;
        }
        if (!b.a_ref) {
            ident_gradient(b.v_ref, n, b.Ts, extra);
            b.a_ref = extra;
        }
        b.out_x = rows[1];
        b.out_y = rows[2];
        b.out_v = rows[3];
        b.out_u = rows[4];
        b.out_f = rows[5];
        b.per_substep = 0;
        b.exact = b.exact != 0;
        lane_start(&lanes[i], &models[i], &b);
    }
    /* Eights (with AVX-512) and quads of runs of one structure in vector lanes, 5 to 7 (with AVX-512) and 3
     * padded to those (an eight costs about 1.55 quads, a quad 1.75 runs alone: kernel section of
     * benchmarks/RESULTS.md); the others in pairs of local lanes, whose states live in registers, the
     * last one alone. */
    int vector_runs = 0;
#ifdef IDENT_VECTOR_LANES
    const int wide = ident_wide_lanes() == VEC_WIDE;
#endif
    for (int i = 0; i < count;) {
#ifdef IDENT_VECTOR_LANES
        if (count - i >= VEC_WIDE && vec_lanes_ok(lanes + i, VEC_WIDE)) {
            vec_simulate8(lanes + i, models + i);
            i += VEC_WIDE;
            vector_runs += VEC_WIDE;
            continue;
        }
        int padded = 0;
        for (int k = count - i < VEC_WIDE - 1 ? count - i : VEC_WIDE - 1; wide && k > VEC_W && !padded; k--) {
            padded = vec_padded(lanes + i, models + i, k, VEC_WIDE) ? k : 0;
        }
        if (!padded && count - i >= VEC_W && vec_lanes_ok(lanes + i, VEC_W)) {
            vec_simulate4(lanes + i, models + i);
            padded = VEC_W;
        }
        if (!padded && count - i >= VEC_W - 1 && vec_padded(lanes + i, models + i, VEC_W - 1, VEC_W)) {
            padded = VEC_W - 1;
        }
        if (padded) {
            i += padded;
            vector_runs += padded;
            continue;
        }
#endif
        if (count - i >= 2) {
            lane_t l0 = lanes[i], l1 = lanes[i + 1];
            const int64_t longest = l0.a.n > l1.a.n ? l0.a.n : l1.a.n;
            for (int64_t k = 0; k < longest; k++) {
                if (k < l0.a.n) {
                    lane_control(&l0, k);
                    lane_plant(&l0, &models[i], k);
                }
                if (k < l1.a.n) {
                    lane_control(&l1, k);
                    lane_plant(&l1, &models[i + 1], k);
                }
            }
            i += 2;
        } else {
            lane_t lane = lanes[i];
            for (int64_t k = 0; k < lane.a.n; k++) {
                lane_control(&lane, k);
                lane_plant(&lane, &models[i], k);
            }
            i += 1;
        }
    }
    return vector_runs;
}

/* ---- filters: zero-phase cascades of second-order sections, several rows at once ---- */

/* ident_sos_filtfilt: scipy.signal.sosfiltfilt(sos, x, padlen=padlen) of count rows of width
 * samples, with the start states given (steady: the sections' delays at a unit constant input,
 * ident.data.filters._steady_state): the odd extension by padlen samples at each end, a forward
 * pass from steady * its first sample, a backward pass from steady * the forward pass' last output.
 * Each sample goes through the sections in scipy.signal.sosfilt's own operation order (direct form
 * II transposed; IEEE double, no fused multiply-add), so each row is scipy's recursion bit for bit.
 * The recursion is one serial chain per row: with AVX2 (x86-64, checked at run time) four rows step
 * together as the lanes of a vector (a lane computes exactly its row alone; a short last group
 * repeats its last row), else one row after the other. sos: rows [b0, b1, b2, 1, a1, a2]; in[r],
 * out[r]: row r's input and output (width samples each; an output may not overlap an input: the
 * forward pass is kept in out); scratch: 4 * padlen doubles (the forward pass over the right
 * extension). Returns 0, or -1 (nothing done) for sections out of [1, SOS_MAX_SECTIONS],
 * count < 1 or padlen out of [0, width). */

#define SOS_MAX_SECTIONS 16

/* one sample x (a variable of type V: a double, or a vector of lanes) through the sections, as
 * scipy.signal.sosfilt computes it */
#define SOS_STEP(V, ns, sos, z, x)                                                                                \
    do {                                                                                                             \
        for (int s_ = 0; s_ < (ns); s_++) {                                                                          \
            const double *c_ = (sos) + 6 * s_;                                                                       \
            const V y_ = c_[0] * (x) + (z)[2 * s_];                                                                  \
            (z)[2 * s_] = c_[1] * (x) - c_[4] * y_ + (z)[2 * s_ + 1];                                                \
            (z)[2 * s_ + 1] = c_[2] * (x) - c_[5] * y_;                                                              \
            (x) = y_;                                                                                                \
        }                                                                                                            \
    } while (0)

/* one sample x through the sections (its output in x) */
static inline __attribute__((always_inline)) void sos_step(int ns, const double *sos, double *z, double *x)
{
    double in = *x;
    SOS_STEP(double, ns, sos, z, in);
    *x = in;
}

/* one row: the forward pass over the left extension only sets the state (the backward pass ends
 * before it), over the signal it goes to out, over the right extension to right; backwards, the
 * right extension only sets the state and each output overwrites its input */
static inline __attribute__((always_inline)) void sos_row(int ns, const double *sos, const double *steady,
                                                           const double *in, double *out, int64_t width,
                                                           int64_t padlen, double *right)
{
    double z[2 * SOS_MAX_SECTIONS], x;
    double first = 2.0 * in[0], last = 2.0 * in[width - 1]; /* numpy's 2 * x[0] - x[k] */
    double start = padlen ? first - in[padlen] : in[0];
    for (int j = 0; j < 2 * ns; j++) {
        z[j] = steady[j] * start;
    }
    for (int64_t j = 0; j < padlen; j++) {
        x = first - in[padlen - j];
        sos_step(ns, sos, z, &x);
    }
    for (int64_t j = 0; j < width; j++) {
        x = in[j];
        sos_step(ns, sos, z, &x);
        out[j] = x;
    }
    for (int64_t j = 0; j < padlen; j++) {
        x = last - in[width - 2 - j];
        sos_step(ns, sos, z, &x);
        right[j] = x;
    }
    start = padlen ? right[padlen - 1] : out[width - 1];
    for (int j = 0; j < 2 * ns; j++) {
        z[j] = steady[j] * start;
    }
    for (int64_t j = padlen - 1; j >= 0; j--) {
        x = right[j];
        sos_step(ns, sos, z, &x);
    }
    for (int64_t j = width - 1; j >= 0; j--) {
        x = out[j];
        sos_step(ns, sos, z, &x);
        out[j] = x;
    }
}

/* F(ns, ...) with the section count a constant where it is a common one (the state in registers) */
#define SOS_BY_SECTIONS(F, ns, ...)                                                                                  \
    do {                                                                                                             \
        switch (ns) {                                                                                                \
        case 1: F(1, __VA_ARGS__); break;                                                                            \
        case 2: F(2, __VA_ARGS__); break;                                                                            \
        case 4: F(4, __VA_ARGS__); break;                                                                            \
        default: F(ns, __VA_ARGS__);                                                                                 \
        }                                                                                                            \
    } while (0)

static void sos_row_any(int ns, const double *sos, const double *steady, const double *in, double *out,
                        int64_t width, int64_t padlen, double *right)
{
    SOS_BY_SECTIONS(sos_row, ns, sos, steady, in, out, width, padlen, right);
}

#if defined(__GNUC__) && defined(__x86_64__)
#define SOS_LANES 4
#define SOS_TARGET __attribute__((target("avx2")))
typedef double sos_v __attribute__((vector_size(SOS_LANES * sizeof(double))));

/* sample i of the rows of a lane group, and back */
#define SOS_GATHER(row, i) ((sos_v){(row)[0][i], (row)[1][i], (row)[2][i], (row)[3][i]})
#define SOS_SCATTER(row, i, v) ((row)[0][i] = (v)[0], (row)[1][i] = (v)[1], (row)[2][i] = (v)[2], (row)[3][i] = (v)[3])

/* sos_step in the lanes of a vector (the same IEEE operations in each lane) */
SOS_TARGET static inline __attribute__((always_inline)) void sos_step_lanes(int ns, const double *sos, sos_v *z,
                                                                            sos_v *x)
{
    sos_v in = *x;
    SOS_STEP(sos_v, ns, sos, z, in);
    *x = in;
}

/* sos_row of four rows as the lanes of a vector */
SOS_TARGET static inline __attribute__((always_inline)) void sos_lanes(int ns, const double *sos,
                                                                       const double *steady,
                                                                       const double *const *in, double *const *out,
                                                                       int64_t width, int64_t padlen, double *right)
{
    sos_v z[2 * SOS_MAX_SECTIONS], x;
    sos_v first = 2.0 * SOS_GATHER(in, 0), last = 2.0 * SOS_GATHER(in, width - 1);
    sos_v start = padlen ? first - SOS_GATHER(in, padlen) : SOS_GATHER(in, 0);
    for (int j = 0; j < 2 * ns; j++) {
        z[j] = steady[j] * start;
    }
    for (int64_t j = 0; j < padlen; j++) {
        x = first - SOS_GATHER(in, padlen - j);
        sos_step_lanes(ns, sos, z, &x);
    }
    for (int64_t j = 0; j < width; j++) {
        x = SOS_GATHER(in, j);
        sos_step_lanes(ns, sos, z, &x);
        SOS_SCATTER(out, j, x);
    }
    for (int64_t j = 0; j < padlen; j++) {
        x = last - SOS_GATHER(in, width - 2 - j);
        sos_step_lanes(ns, sos, z, &x);
        memcpy(right + SOS_LANES * j, &x, sizeof x); /* scratch need not be aligned for a vector */
    }
    if (padlen) {
        memcpy(&start, right + SOS_LANES * (padlen - 1), sizeof start);
    } else {
        start = SOS_GATHER(out, width - 1);
    }
    for (int j = 0; j < 2 * ns; j++) {
        z[j] = steady[j] * start;
    }
    for (int64_t j = padlen - 1; j >= 0; j--) {
        memcpy(&x, right + SOS_LANES * j, sizeof x);
        sos_step_lanes(ns, sos, z, &x);
    }
    for (int64_t j = width - 1; j >= 0; j--) {
        x = SOS_GATHER(out, j);
        sos_step_lanes(ns, sos, z, &x);
        SOS_SCATTER(out, j, x);
    }
}

SOS_TARGET static void sos_lanes_any(int ns, const double *sos, const double *steady, const double *const *in,
                                     double *const *out, int64_t width, int64_t padlen, double *right)
{
    SOS_BY_SECTIONS(sos_lanes, ns, sos, steady, in, out, width, padlen, right);
}
#endif

int ident_sos_filtfilt(int sections, const double *sos, const double *steady, int count, const double *const *in,
                       double *const *out, int64_t width, int64_t padlen, double *scratch)
{
    if (sections < 1 || sections > SOS_MAX_SECTIONS || count < 1 || padlen < 0 || padlen >= width) {
        return -1;
    }
    int r = 0;
#if defined(__GNUC__) && defined(__x86_64__)
    if (count > 1 && __builtin_cpu_supports("avx2")) {
        for (; r < count; r += SOS_LANES) {
            const double *gi[SOS_LANES];
            double *go[SOS_LANES];
            for (int l = 0; l < SOS_LANES; l++) {
                int q = r + l < count ? r + l : count - 1; /* a repeated row writes its own numbers again */
                gi[l] = in[q];
                go[l] = out[q];
            }
            sos_lanes_any(sections, sos, steady, gi, go, width, padlen, scratch);
        }
    }
#endif
    for (; r < count; r++) {
        sos_row_any(sections, sos, steady, in[r], out[r], width, padlen, scratch);
    }
    return 0;
}

/* ---- the mean square of a signal's part above a zero-phase low-pass, and of differences ---- */

/* numpy's pairwise summation of n values stride apart (np.add.reduce of an array: 0.0 plus this
 * sum): fewer than 8 values added in turn; up to 128 in eight accumulators, combined
 * ((0 + 1) + (2 + 3)) + ((4 + 5) + (6 + 7)), the rest then added in turn; more split in two at half
 * the count rounded down to a multiple of 8, and the halves' sums added. The value of index i is
 * VALUE(i), so that a sum of squares needs no array of the squares. */
#define PAIRWISE_BODY(VALUE, T, ZERO)                                                                                         \
    if (n < 8) {                                                                                                     \
        T res = ZERO;                                                                                                \
        for (int64_t i = 0; i < n; i++) {                                                                            \
            res += VALUE(i);                                                                                         \
        }                                                                                                            \
        return res;                                                                                                  \
    }                                                                                                                \
    if (n <= 128) {                                                                                                  \
        T r[8];                                                                                                      \
        for (int j = 0; j < 8; j++) {                                                                                \
            r[j] = VALUE(j);                                                                                         \
        }                                                                                                            \
        int64_t i = 8;                                                                                               \
        for (; i < n - (n % 8); i += 8) {                                                                            \
            for (int j = 0; j < 8; j++) {                                                                            \
                r[j] += VALUE(i + j);                                                                                \
            }                                                                                                        \
        }                                                                                                            \
        T res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));                                   \
        for (; i < n; i++) {                                                                                         \
            res += VALUE(i);                                                                                         \
        }                                                                                                            \
        return res;                                                                                                  \
    }                                                                                                                \
    int64_t n2 = n / 2;                                                                                              \
    n2 -= n2 % 8;

#define STRIDED(i) a[(i) * stride]
static double pairwise_sum(const double *a, int64_t n, int64_t stride)
{
    PAIRWISE_BODY(STRIDED, double, 0.0)
    return pairwise_sum(a, n2, stride) + pairwise_sum(a + n2 * stride, n - n2, stride);
}
#undef STRIDED

/* (a[i] - b[i])^2 as numpy's subtract and then square round it */
#define SQ_DIFF(i) ((a[i] - b[i]) * (a[i] - b[i]))
static double pairwise_sq_diff(const double *a, const double *b, int64_t n)
{
    PAIRWISE_BODY(SQ_DIFF, double, 0.0)
    return pairwise_sq_diff(a, b, n2) + pairwise_sq_diff(a + n2, b + n2, n - n2);
}
#undef SQ_DIFF

/* ident_sq_diff_sums: out[r] = the sum of (a[r][i] - b[r][i])^2 over n samples, bit for bit numpy's
 * np.add.reduce(np.square(a[r] - b[r])) (pairwise), without the arrays of the differences. */
void ident_sq_diff_sums(int count, const double *const *a, const double *const *b, int64_t n, double *out)
{
    for (int r = 0; r < count; r++) {
        out[r] = pairwise_sq_diff(a[r], b[r], n);
    }
}

/* ident_sos_highpass_ms: for each of count rows x of width samples, the mean square of
 * x - scipy.signal.sosfiltfilt(sos, x, padlen=padlen) (the part above the low-pass), bit for bit
 * np.mean(np.square(x - y)) of ident_sos_filtfilt's y: the same recursion in the same lanes, the
 * forward pass kept lane by lane in scratch (so the backward pass reads whole vectors), the squared
 * differences written over it, then numpy's pairwise sum of each lane's. With AVX-512F eight rows
 * step together, with AVX2 four (x86-64, checked at run time), else one at a time; a short last
 * group repeats its last row. scratch: ident_highpass_lanes(count) * (2 * width + padlen) doubles. Returns 0, or -1 (nothing done)
 * for sections out of [1, SOS_MAX_SECTIONS], count < 1 or padlen out of [0, width). */
#define SOS_MS_BODY(V, L, GATHER, LOAD, STORE, PAIRWISE)                                                             \
    V z[2 * SOS_MAX_SECTIONS], x;                                                                                    \
    const V first = 2.0 * GATHER(in, 0), last = 2.0 * GATHER(in, width - 1);                                        \
    V start = padlen ? first - GATHER(in, padlen) : GATHER(in, 0);                                                   \
    double *ext = buf + 2 * (L) * width; /* the right extension's forward pass */                                    \
    for (int j = 0; j < 2 * ns; j++) {                                                                               \
        z[j] = steady[j] * start;                                                                                    \
    }                                                                                                                \
    for (int64_t j = 0; j < padlen; j++) {                                                                           \
        x = first - GATHER(in, padlen - j);                                                                          \
        SOS_STEP(V, ns, sos, z, x);                                                                               \
    }                                                                                                                \
    for (int64_t j = 0; j < width; j++) {                                                                            \
        const V xin = GATHER(in, j);                                                                                 \
        x = xin;                                                                                                     \
        SOS_STEP(V, ns, sos, z, x);                                                                               \
        STORE(buf + 2 * (L) * j, xin);                                                                               \
        STORE(buf + 2 * (L) * j + (L), x);                                                                           \
    }                                                                                                                \
    for (int64_t j = 0; j < padlen; j++) {                                                                           \
        x = last - GATHER(in, width - 2 - j);                                                                        \
        SOS_STEP(V, ns, sos, z, x);                                                                               \
        STORE(ext + (L) * j, x);                                                                                     \
    }                                                                                                                \
    start = padlen ? LOAD(ext + (L) * (padlen - 1)) : LOAD(buf + 2 * (L) * (width - 1) + (L));                       \
    for (int j = 0; j < 2 * ns; j++) {                                                                               \
        z[j] = steady[j] * start;                                                                                    \
    }                                                                                                                \
    for (int64_t j = padlen - 1; j >= 0; j--) {                                                                      \
        x = LOAD(ext + (L) * j);                                                                                     \
        SOS_STEP(V, ns, sos, z, x);                                                                               \
    }                                                                                                                \
    for (int64_t j = width - 1; j >= 0; j--) {                                                                       \
        x = LOAD(buf + 2 * (L) * j + (L));                                                                           \
        SOS_STEP(V, ns, sos, z, x);                                                                               \
        const V d = LOAD(buf + 2 * (L) * j) - x;                                                                     \
        STORE(buf + 2 * (L) * j + (L), d * d); /* over the forward pass just read */                                 \
    }                                                                                                                \
    const V sum = PAIRWISE(buf + (L), width);                                                                        \
    for (int l = 0; l < (L); l++) {                                                                                  \
        ms[l] = SOS_LANE(sum, l) / (double)width;                                                                    \
    }


#define SOS_ROW_GATHER(row, i) ((row)[0][i])
#define SOS_ROW_LOAD(p) (*(p))
#define SOS_ROW_STORE(p, v) (*(p) = (v))
#define SOS_ROW_PAIRWISE(a, n) pairwise_sum((a), (n), 2)
#define SOS_LANE(v, l) (((const double *)&(v))[l])
static inline __attribute__((always_inline)) void sos_ms_row(int ns, const double *sos, const double *steady,
                                                              const double *const *in, int64_t width,
                                                              int64_t padlen, double *buf, double *ms)
{
    SOS_MS_BODY(double, 1, SOS_ROW_GATHER, SOS_ROW_LOAD, SOS_ROW_STORE, SOS_ROW_PAIRWISE)
}

static void sos_ms_row_any(int ns, const double *sos, const double *steady, const double *const *in, int64_t width,
                           int64_t padlen, double *buf, double *ms)
{
    SOS_BY_SECTIONS(sos_ms_row, ns, sos, steady, in, width, padlen, buf, ms);
}

#if defined(__GNUC__) && defined(__x86_64__)
/* The lanes of one row group: GATHER reads sample i of each row, LOAD and STORE a vector at an
 * address of scratch (not aligned for a vector: memcpy). */
#define SOS_MS_LANES(L, V, TARGET)                                                                                   \
    typedef double V __attribute__((vector_size((L) * sizeof(double))));                                            \
    TARGET static inline __attribute__((always_inline)) V sos_gather##L(const double *const *row, int64_t i)  \
    {                                                                                                                \
        V v;                                                                                                         \
        for (int l = 0; l < (L); l++) {                                                                              \
            v[l] = row[l][i];                                                                                        \
        }                                                                                                            \
        return v;                                                                                                    \
    }                                                                                                                \
    TARGET static inline __attribute__((always_inline)) V sos_load##L(const double *p)                        \
    {                                                                                                                \
        V v;                                                                                                         \
        memcpy(&v, p, sizeof v);                                                                                     \
        return v;                                                                                                    \
    }                                                                                                                \
    /* pairwise_sum of each lane of n vectors at a (2 L doubles apart): the same tree in every lane */         \
    TARGET static V sos_pairwise##L(const double *a, int64_t n)                                                     \
    {                                                                                                                \
        PAIRWISE_BODY(SOS_AT##L, V, ((V){0}))                                                                        \
        return sos_pairwise##L(a, n2) + sos_pairwise##L(a + 2 * (L) * n2, n - n2);                                  \
    }                                                                                                                \
    TARGET static inline __attribute__((always_inline)) void sos_ms_lanes##L(                                 \
        int ns, const double *sos, const double *steady, const double *const *in, int64_t width, int64_t padlen,   \
        double *buf, double *ms)                                                                                     \
    {                                                                                                                \
        SOS_MS_BODY(V, L, sos_gather##L, sos_load##L, SOS_VEC_STORE, sos_pairwise##L)                  \
    }                                                                                                                \
    TARGET static void sos_ms_lanes_any##L(int ns, const double *sos, const double *steady,                  \
                                                 const double *const *in, int64_t width, int64_t padlen,           \
                                                 double *buf, double *ms)                                          \
    {                                                                                                                \
        SOS_BY_SECTIONS(sos_ms_lanes##L, ns, sos, steady, in, width, padlen, buf, ms);                         \
    }
#define SOS_AT4(i) sos_load4(a + 8 * (i))
#define SOS_AT8(i) sos_load8(a + 16 * (i))
#define SOS_VEC_STORE(p, v)                                                                                          \
    do {                                                                                                             \
        const __typeof__(v) v_ = (v);                                                                                \
        memcpy((p), &v_, sizeof v_);                                                                                 \
    } while (0)
SOS_MS_LANES(4, sos_ms_v4, __attribute__((target("avx2"))))
SOS_MS_LANES(8, sos_ms_v8, __attribute__((target("avx2,avx512f"))))
#endif

/* ident_highpass_lanes: the rows of count that ident_sos_highpass_ms steps together (its scratch
 * holds that many lanes: lanes * (2 * width + padlen) doubles) */
int ident_highpass_lanes(int count)
{
#if defined(__GNUC__) && defined(__x86_64__)
    return count > 4 && __builtin_cpu_supports("avx512f") ? 8 : count > 1 && __builtin_cpu_supports("avx2") ? 4 : 1;
#else
    (void)count;
    return 1;
#endif
}

int ident_sos_highpass_ms(int sections, const double *sos, const double *steady, int count,
                          const double *const *in, int64_t width, int64_t padlen, double *scratch, double *ms)
{
    if (sections < 1 || sections > SOS_MAX_SECTIONS || count < 1 || padlen < 0 || padlen >= width) {
        return -1;
    }
    int r = 0;
#if defined(__GNUC__) && defined(__x86_64__)
    const int lanes = ident_highpass_lanes(count);
    for (; lanes > 1 && r < count; r += lanes) {
        const double *group[8];
        double found[8];
        for (int l = 0; l < lanes; l++) {
            group[l] = in[r + l < count ? r + l : count - 1]; /* a repeated row gives its own number again */
        }
        if (lanes == 8) {
            sos_ms_lanes_any8(sections, sos, steady, group, width, padlen, scratch, found);
        } else {
            sos_ms_lanes_any4(sections, sos, steady, group, width, padlen, scratch, found);
        }
        for (int l = 0; l < lanes && r + l < count; l++) {
            ms[r + l] = found[l];
        }
    }
#endif
    for (; r < count; r++) {
        sos_ms_row_any(sections, sos, steady, in + r, width, padlen, scratch, ms + r);
    }
    return 0;
}
