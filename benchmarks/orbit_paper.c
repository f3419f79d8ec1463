/* Plain C stroboscopic orbit diagram of the heavyhaul `paper` preset: the baseline of
 * `make bench` for heavyhaul's orbit diagram. The model is rk4_paper.c's, copied so
 * that each baseline is one self-contained file. For each omega in [LO, HI]: RK4
 * with NPER steps per forcing period from x0, TRANS periods discarded, REC periods
 * recorded (the state at each period's end). One core. Prints the loop's time and
 * a checksum of the recorded points.
 *
 * usage: orbit_paper SWITCH LO HI NOMEGA NPER TRANS REC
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
    if (argc < 8) {
        fprintf(stderr, "usage: %s SWITCH LO HI NOMEGA NPER TRANS REC\n", argv[0]);
        return 2;
    }
    Model m = {415, 415, 0, 2.0e4, 0.010, 0.9775, 0,
               {-3.6e4, 3.6e4, 0.0103, 0, 1.5e4, 16.0, 0, 0.20, 1.12},
               {-2.699e4, 2.699e4, -0.2033, 0, 1.2e4, 0.03279, 0, 0.20, 1.45},
               1.0, 7 / 3.6, 1.0, 0.01, 0, 5.0e5, 5.0, 0.0};
    m.smooth = atoi(argv[1]);
    double lo = atof(argv[2]), hi = atof(argv[3]);
    int nom = atoi(argv[4]), nper = atoi(argv[5]), trans = atoi(argv[6]), rec = atoi(argv[7]);
    m.Kn = 1.0e8 / m.cosp;
    m.musin = 0.2 * sqrt(1 - m.cosp * m.cosp);
    double *strobe = malloc(sizeof(double) * 4 * rec * nom), sum = 0;
    double k1[4], k2[4], k3[4], k4[4], tmp[4];
    struct timespec a, b;
    clock_gettime(CLOCK_MONOTONIC, &a);
    for (int w = 0; w < nom; w++) {
        m.om = nom > 1 ? lo + (hi - lo) * w / (nom - 1) : lo;
        double h = 2 * M_PI / m.om / nper, y[4] = {0.05, -0.05, 0.01, 0.05};
        long i = 0;
        for (int k = 0; k < trans + rec; k++) {
            for (int s = 0; s < nper; s++, i++) {
                double t = i * h;
                rhs(&m, t, y, k1);
                for (int j = 0; j < 4; j++) tmp[j] = y[j] + 0.5 * h * k1[j];
                rhs(&m, t + 0.5 * h, tmp, k2);
                for (int j = 0; j < 4; j++) tmp[j] = y[j] + 0.5 * h * k2[j];
                rhs(&m, t + 0.5 * h, tmp, k3);
                for (int j = 0; j < 4; j++) tmp[j] = y[j] + h * k3[j];
                rhs(&m, t + h, tmp, k4);
                for (int j = 0; j < 4; j++) y[j] += h / 6.0 * (k1[j] + 2.0 * (k2[j] + k3[j]) + k4[j]);
                if (!(fabs(y[0] - y[1]) <= 1.0)) { fprintf(stderr, "diverged\n"); return 1; }
            }
            if (k >= trans)
                for (int j = 0; j < 4; j++) strobe[(w * rec + k - trans) * 4 + j] = y[j];
        }
    }
    clock_gettime(CLOCK_MONOTONIC, &b);
    for (long i = 0; i < 4L * rec * nom; i++) sum += strobe[i];
    printf("%.9f %.17g\n", (b.tv_sec - a.tv_sec) + 1e-9 * (b.tv_nsec - a.tv_nsec), sum);
    free(strobe);
    return 0;
}
