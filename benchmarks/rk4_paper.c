/* Plain C RK4 of the heavyhaul `paper` preset: the baseline of `make bench`.
 *
 * Same model as src/heavyhaul (docs/model.md): printed contact law,
 * Eq. 8 draft gear with the sharp or smooth branch switch or the envelope gear,
 * F_p on the right coupler. Parameters are read at run time (paper_defaults in paper_model.h; the
 * switch, omega and step from argv), as heavyhaul reads them, so the compiler cannot
 * fold them. Output: only the final state and the time.
 *
 * usage: rk4_paper GEAR(0 sharp|1 smooth|2 envelope) OMEGA DT NSTEPS
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "paper_model.h"

int main(int argc, char **argv) {
    if (argc < 5) {
        fprintf(stderr, "usage: %s GEAR(0 sharp|1 smooth|2 envelope) OMEGA DT NSTEPS\n", argv[0]);
        return 2;
    }
    PAPER_MODEL(m);
    set_config(&m, atoi(argv[1]));
    m.om = atof(argv[2]);
    double h = atof(argv[3]);
    long nsteps = atol(argv[4]);
    m.Kn = 1.0e8 / m.cosp;
    m.musin = 0.2 * sqrt(1 - m.cosp * m.cosp);
    double y[4] = {0.05, -0.05, 0.01, 0.05}, st[4] = {0, 0, 0, 0};
    struct timespec a, b;
    clock_gettime(CLOCK_MONOTONIC, &a);
    if (m.envelope) {
        env_init(&m, y, st);
        for (long i = 0; i < nsteps; i++) {
            rk4_env(&m, i * h, h, y, st);
            if (!(fabs(y[0] - y[1]) <= 1.0)) {
                fprintf(stderr, "diverged at step %ld\n", i);
                return 1;
            }
        }
    } else {
        for (long i = 0; i < nsteps; i++) {
            rk4_eq8(&m, i * h, h, y);
            if (!(fabs(y[0] - y[1]) <= 1.0)) {
                fprintf(stderr, "diverged at step %ld\n", i);
                return 1;
            }
        }
    }
    clock_gettime(CLOCK_MONOTONIC, &b);
    double el = (b.tv_sec - a.tv_sec) + 1e-9 * (b.tv_nsec - a.tv_nsec);
    printf("%.9f %.17g %.17g %.17g %.17g\n", el, y[0], y[1], y[2], y[3]);
    return 0;
}
