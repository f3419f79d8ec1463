/* The heavyhaul `paper` preset in plain C (docs/model.md): printed contact
 * law, Eq. 8 draft gear with the sharp or smooth branch switch, or the envelope gear
 * (gear_model = "envelope": a force state clipped between the Eq. 8 envelopes), F_p on
 * the right coupler. Included by the C baselines of `make bench`. */
#include <math.h>

/* Everything the step calls is inlined into it and the pointers do not alias, as
 * heavyhaul's generated kernel inlines its force laws into scalar locals; without
 * this GCC keeps gear() and branch() as calls and the baseline is 1.3-1.5x slower. */
#define HOT static inline __attribute__((always_inline))

typedef struct {
    double F0, F1, F2, F3, F4, g1, g2, xmax, p;
} Branch;

typedef struct {
    double ML, MR, Kn, Cc, d, cosp, musin;
    Branch ld, ul;
    double g3, vmax, r, veps;
    int smooth;
    double Ft, om, phi;
    /* envelope gear only (heavyhaul packs travel = inf, K_solid = 0 for gear_model = "eq8",
     * whose C gear() below has no solid stop): stroke, solid and locked stiffness */
    double travel, Ksolid, Klock;
    int envelope;
} Model;

/* The paper preset's parameters (heavyhaul's defaults). Each program copies them into a
 * local and hides that copy from the optimiser (PAPER_MODEL below), so the compiler must
 * read every field at run time and can fold none (r = 1 into pow(x, 1) = x, say), as
 * heavyhaul reads its parameter array. */
#define PAPER_MODEL(m) Model m = paper_defaults; __asm__ volatile("" : "+m"(m))
static const Model paper_defaults = {415, 415, 0, 2.0e4, 0.010, 0.9775, 0,
                                     {-3.6e4, 3.6e4, 0.0103, 0, 1.5e4, 16.0, 0, 0.20, 1.12},
                                     {-2.699e4, 2.699e4, -0.2033, 0, 1.2e4, 0.03279, 0, 0.20, 1.45},
                                     1.0, 7 / 3.6, 1.0, 0.01, 0, 5.0e5, 5.0, 0.0,
                                     0.083, 5.0e8, 1.0e9, 0};

/* as heavyhaul's _spow: e = 1 (the rate exponent r) skips the call, pow(x, 1) = x */
/* branch(): as heavyhaul's lanemath.fexp_rate0, g2 = 0 (both presets) skips the second exp */
HOT double spow(double x, double e) {
    if (e == 1.0) return x;
    return x >= 0 ? pow(x, e) : -pow(-x, e);
}

HOT double branch(const Branch *b, double s, double dyn) {
    return b->F0 + b->F1 * exp(b->g1 * s) + b->F2 * (b->g2 == 0.0 ? 1.0 : exp(b->g2 * s)) + b->F3 +
           b->F4 * spow(s / b->xmax, b->p) * dyn;
}

HOT double gear(const Model *m, double X, double V) {
    double sx = X >= 0 ? 1.0 : -1.0, sv = V >= 0 ? 1.0 : -1.0;
    double s = sx * X;
    double dyn = exp(-m->g3 * spow(sv * V / m->vmax, m->r));
    if (!m->smooth) return sx * branch(sx == sv ? &m->ld : &m->ul, s, dyn);
    double bl = branch(&m->ld, s, dyn), bu = branch(&m->ul, s, dyn);
    double w = 0.5 * (1.0 + tanh(sx * V / m->veps));
    return sx * (bu + (bl - bu) * w);
}

HOT double contact(const Model *m, double Y, double Yd) {
    double n;
    if (Y >= m->d) n = m->Kn * (Y - m->d) + m->Cc * Yd;
    else if (Y <= -m->d) n = m->Kn * (Y + m->d) + m->Cc * Yd;
    else return 0.0;
    return (m->cosp + m->musin) * n;
}

HOT void rhs(const Model *restrict m, double t, const double *restrict y, double *restrict dy) {
    double feq = contact(m, y[0] - y[1], y[2] - y[3]);
    double fl = gear(m, y[0], y[2]), fr = gear(m, y[1], y[3]);
    double fp = m->Ft * sin(m->om * t + m->phi);
    dy[0] = y[2];
    dy[1] = y[3];
    dy[2] = (-feq - fl) / m->ML;
    dy[3] = (feq - fr + fp) / m->MR;
}


/* One plain RK4 step of the Eq. 8 gear (sharp or smooth switch) from (t, y), in place. */
HOT void rk4_eq8(const Model *restrict m, double t, double h, double *restrict y) {
    double k1[4], k2[4], k3[4], k4[4], tmp[4];
    rhs(m, t, y, k1);
    for (int j = 0; j < 4; j++) tmp[j] = y[j] + 0.5 * h * k1[j];
    rhs(m, t + 0.5 * h, tmp, k2);
    for (int j = 0; j < 4; j++) tmp[j] = y[j] + 0.5 * h * k2[j];
    rhs(m, t + 0.5 * h, tmp, k3);
    for (int j = 0; j < 4; j++) tmp[j] = y[j] + h * k3[j];
    rhs(m, t + h, tmp, k4);
    for (int j = 0; j < 4; j++) y[j] += h / 6.0 * (k1[j] + 2.0 * (k2[j] + k3[j]) + k4[j]);
}

/* The envelope gear, as heavyhaul's elements.envelope_bounds / envelope_force /
 * envelope_init / envelope_commit. Its state st = (F, u) per gear: the force and the
 * elongation after the last step, fixed over the four RK4 stages, committed after it. */
HOT double solid(const Model *m, double s) {
    double over = s - m->travel;
    return over > 0.0 ? m->Ksolid * over : 0.0;
}

HOT double env_force(const Model *m, const double *st, double u, double w) {
    double s = fabs(u);
    double dyn = exp(-m->g3 * spow(fabs(w) / m->vmax, m->r));
    double sol = solid(m, s);
    double bl = branch(&m->ld, s, dyn) + sol, bu = branch(&m->ul, s, dyn) + sol;
    double lo = u >= 0.0 ? bu : -bl, hi = u >= 0.0 ? bl : -bu;
    double f = st[0] + m->Klock * (u - st[1]);
    if (f > hi) return hi;
    if (f < lo) return lo;
    return f;
}

/* st = [F_L, u_L, F_R, u_R]; the left gear is (x_L, v_L) = (y[0], y[2]), the right (y[1], y[3]) */
HOT void rhs_env(const Model *restrict m, double t, const double *restrict y,
                 const double *restrict st, double *restrict dy) {
    double feq = contact(m, y[0] - y[1], y[2] - y[3]);
    double fl = env_force(m, st, y[0], y[2]), fr = env_force(m, st + 2, y[1], y[3]);
    double fp = m->Ft * sin(m->om * t + m->phi);
    dy[0] = y[2];
    dy[1] = y[3];
    dy[2] = (-feq - fl) / m->ML;
    dy[3] = (feq - fr + fp) / m->MR;
}

/* commit: each gear's force at the new state, and that elongation */
HOT void env_commit(const Model *restrict m, const double *restrict y, double *restrict st) {
    double fl = env_force(m, st, y[0], y[2]), fr = env_force(m, st + 2, y[1], y[3]);
    st[0] = fl;
    st[1] = y[0];
    st[2] = fr;
    st[3] = y[1];
}

/* initial state: as if locked from zero force at u = 0 (heavyhaul's envelope_init) */
HOT void env_init(const Model *restrict m, const double *restrict y, double *restrict st) {
    for (int j = 0; j < 4; j++) st[j] = 0.0;
    env_commit(m, y, st);
}

/* One plain RK4 step of the envelope gear, then its state committed (heavyhaul's `rk4`). */
HOT void rk4_env(const Model *restrict m, double t, double h, double *restrict y,
                 double *restrict st) {
    double k1[4], k2[4], k3[4], k4[4], tmp[4];
    rhs_env(m, t, y, st, k1);
    for (int j = 0; j < 4; j++) tmp[j] = y[j] + 0.5 * h * k1[j];
    rhs_env(m, t + 0.5 * h, tmp, st, k2);
    for (int j = 0; j < 4; j++) tmp[j] = y[j] + 0.5 * h * k2[j];
    rhs_env(m, t + 0.5 * h, tmp, st, k3);
    for (int j = 0; j < 4; j++) tmp[j] = y[j] + h * k3[j];
    rhs_env(m, t + h, tmp, st, k4);
    for (int j = 0; j < 4; j++) y[j] += h / 6.0 * (k1[j] + 2.0 * (k2[j] + k3[j]) + k4[j]);
    env_commit(m, y, st);
}

/* The gear configuration of the programs' first argument: 0 sharp, 1 smooth (Eq. 8),
 * 2 envelope. */
static void set_config(Model *m, int config) {
    m->smooth = config == 1;
    m->envelope = config == 2;
}
