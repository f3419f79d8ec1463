/* The heavyhaul `paper` preset in plain C (docs/model.md): printed contact
 * law, Eq. 8 draft gear with the sharp or smooth branch switch, F_p on the right
 * coupler. Included by the C baselines of `make bench`. */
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
} Model;

/* The paper preset's parameters (heavyhaul's defaults). Each program copies them into a
 * local and hides that copy from the optimiser (PAPER_MODEL below), so the compiler must
 * read every field at run time and can fold none (r = 1 into pow(x, 1) = x, say), as
 * heavyhaul reads its parameter array. */
#define PAPER_MODEL(m) Model m = paper_defaults; __asm__ volatile("" : "+m"(m))
static const Model paper_defaults = {415, 415, 0, 2.0e4, 0.010, 0.9775, 0,
                                     {-3.6e4, 3.6e4, 0.0103, 0, 1.5e4, 16.0, 0, 0.20, 1.12},
                                     {-2.699e4, 2.699e4, -0.2033, 0, 1.2e4, 0.03279, 0, 0.20, 1.45},
                                     1.0, 7 / 3.6, 1.0, 0.01, 0, 5.0e5, 5.0, 0.0};

/* as heavyhaul's _spow: e = 1 (the rate exponent r) skips the call, pow(x, 1) = x */
HOT double spow(double x, double e) {
    if (e == 1.0) return x;
    return x >= 0 ? pow(x, e) : -pow(-x, e);
}

HOT double branch(const Branch *b, double s, double dyn) {
    return b->F0 + b->F1 * exp(b->g1 * s) + b->F2 * exp(b->g2 * s) + b->F3 +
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

