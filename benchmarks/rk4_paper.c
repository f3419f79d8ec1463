/* Plain C RK4 of the heavyhaul `paper` preset: the baseline of `make bench`.
 *
 * Same model as src/heavyhaul (model-spec.md sections 2-4): printed contact law,
 * Eq. 8 draft gear with the sharp or smooth branch switch, F_p on the right
 * coupler. Parameters are read at run time (argv), as heavyhaul reads them, so
 * the compiler cannot fold them. Output: only the final state and the time.
 *
 * usage: rk4_paper SWITCH(0 sharp|1 smooth) OMEGA DT NSTEPS [NSTRIDE]
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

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

int main(int argc, char **argv) {
    if (argc < 5) {
        fprintf(stderr, "usage: %s SWITCH OMEGA DT NSTEPS\n", argv[0]);
        return 2;
    }
    Model m = {415, 415, 0, 2.0e4, 0.010, 0.9775, 0,
               {-3.6e4, 3.6e4, 0.0103, 0, 1.5e4, 16.0, 0, 0.20, 1.12},
               {-2.699e4, 2.699e4, -0.2033, 0, 1.2e4, 0.03279, 0, 0.20, 1.45},
               1.0, 7 / 3.6, 1.0, 0.01, 0, 5.0e5, 5.0, 0.0};
    m.smooth = atoi(argv[1]);
    m.om = atof(argv[2]);
    double h = atof(argv[3]);
    long nsteps = atol(argv[4]);
    m.Kn = 1.0e8 / m.cosp;
    m.musin = 0.2 * sqrt(1 - m.cosp * m.cosp);
    double y[4] = {0.05, -0.05, 0.01, 0.05}, k1[4], k2[4], k3[4], k4[4], tmp[4];
    struct timespec a, b;
    clock_gettime(CLOCK_MONOTONIC, &a);
    for (long i = 0; i < nsteps; i++) {
        double t = i * h;
        rhs(&m, t, y, k1);
        for (int j = 0; j < 4; j++) tmp[j] = y[j] + 0.5 * h * k1[j];
        rhs(&m, t + 0.5 * h, tmp, k2);
        for (int j = 0; j < 4; j++) tmp[j] = y[j] + 0.5 * h * k2[j];
        rhs(&m, t + 0.5 * h, tmp, k3);
        for (int j = 0; j < 4; j++) tmp[j] = y[j] + h * k3[j];
        rhs(&m, t + h, tmp, k4);
        for (int j = 0; j < 4; j++) y[j] += h / 6.0 * (k1[j] + 2.0 * (k2[j] + k3[j]) + k4[j]);
        if (!(fabs(y[0] - y[1]) <= 1.0)) { fprintf(stderr, "diverged at step %ld\n", i); return 1; }
    }
    clock_gettime(CLOCK_MONOTONIC, &b);
    double el = (b.tv_sec - a.tv_sec) + 1e-9 * (b.tv_nsec - a.tv_nsec);
    printf("%.9f %.17g %.17g %.17g %.17g\n", el, y[0], y[1], y[2], y[3]);
    return 0;
}
