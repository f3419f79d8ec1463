/* The heavyhaul `paper` preset in plain C (model-spec.md sections 2-4): printed contact
 * law, Eq. 8 draft gear with the sharp or smooth branch switch, F_p on the right
 * coupler. Included by the C baselines of `make bench`. */
#include <math.h>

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

static double spow(double x, double e) { return x >= 0 ? pow(x, e) : -pow(-x, e); }

static double branch(const Branch *b, double s, double dyn) {
    return b->F0 + b->F1 * exp(b->g1 * s) + b->F2 * exp(b->g2 * s) + b->F3 +
           b->F4 * spow(s / b->xmax, b->p) * dyn;
}

static double gear(const Model *m, double X, double V) {
    double sx = X >= 0 ? 1.0 : -1.0, sv = V >= 0 ? 1.0 : -1.0;
    double s = sx * X;
    double dyn = exp(-m->g3 * spow(sv * V / m->vmax, m->r));
    if (!m->smooth) return sx * branch(sx == sv ? &m->ld : &m->ul, s, dyn);
    double bl = branch(&m->ld, s, dyn), bu = branch(&m->ul, s, dyn);
    double w = 0.5 * (1.0 + tanh(sx * V / m->veps));
    return sx * (bu + (bl - bu) * w);
}

static double contact(const Model *m, double Y, double Yd) {
    double n;
    if (Y >= m->d) n = m->Kn * (Y - m->d) + m->Cc * Yd;
    else if (Y <= -m->d) n = m->Kn * (Y + m->d) + m->Cc * Yd;
    else return 0.0;
    return (m->cosp + m->musin) * n;
}

static void rhs(const Model *m, double t, const double *y, double *dy) {
    double feq = contact(m, y[0] - y[1], y[2] - y[3]);
    double fl = gear(m, y[0], y[2]), fr = gear(m, y[1], y[3]);
    double fp = m->Ft * sin(m->om * t + m->phi);
    dy[0] = y[2];
    dy[1] = y[3];
    dy[2] = (-feq - fl) / m->ML;
    dy[3] = (feq - fr + fp) / m->MR;
}

