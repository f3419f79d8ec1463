/* Plain C RK4 of the heavyhaul `paper` preset: the baseline of `make bench`.
 *
 * Same model as src/heavyhaul (docs/model.md): printed contact law,
 * Eq. 8 draft gear with the sharp or smooth branch switch, F_p on the right
 * coupler. Parameters are read at run time (paper_defaults in paper_model.h; the
 * switch, omega and step from argv), as heavyhaul reads them, so the compiler cannot
 * fold them. Output: only the final state and the time.
 *
 * usage: rk4_paper SWITCH(0 sharp|1 smooth) OMEGA DT NSTEPS [NSTRIDE]
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "paper_model.h"

int main(int argc, char **argv) {
    if (argc < 5) {
        fprintf(stderr, "usage: %s SWITCH OMEGA DT NSTEPS\n", argv[0]);
        return 2;
    }
    PAPER_MODEL(m);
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
