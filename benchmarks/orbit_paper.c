/* Plain C stroboscopic orbit diagram of the heavyhaul `paper` preset (model in
 * paper_model.h): the baseline of `make bench` for heavyhaul's orbit diagram. For
 * each omega in [LO, HI]: RK4 with NPER steps per forcing period from x0 (the envelope
 * gear's state set from x0, committed after every step), TRANS periods discarded, REC
 * periods recorded (the state at each period's end). One core. Prints the loop's time
 * and a checksum of the recorded points. Plain RK4 only: it is the baseline of
 * heavyhaul's `rk4` and `rk4_event` runs alike.
 *
 * usage: orbit_paper GEAR(0 sharp|1 smooth|2 envelope) LO HI NOMEGA NPER TRANS REC
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "paper_model.h"

int main(int argc, char **argv) {
    if (argc < 8) {
        fprintf(stderr, "usage: %s GEAR(0 sharp|1 smooth|2 envelope) LO HI NOMEGA NPER TRANS REC\n",
                argv[0]);
        return 2;
    }
    PAPER_MODEL(m);
    set_config(&m, atoi(argv[1]));
    double lo = atof(argv[2]), hi = atof(argv[3]);
    int nom = atoi(argv[4]), nper = atoi(argv[5]), trans = atoi(argv[6]), rec = atoi(argv[7]);
    m.Kn = 1.0e8 / m.cosp;
    m.musin = 0.2 * sqrt(1 - m.cosp * m.cosp);
    double *strobe = malloc(sizeof(double) * 4 * rec * nom), sum = 0;
    struct timespec a, b;
    clock_gettime(CLOCK_MONOTONIC, &a);
    for (int w = 0; w < nom; w++) {
        m.om = nom > 1 ? lo + (hi - lo) * w / (nom - 1) : lo;
        double h = 2 * M_PI / m.om / nper, y[4] = {0.05, -0.05, 0.01, 0.05}, st[4] = {0, 0, 0, 0};
        long i = 0;
        if (m.envelope) env_init(&m, y, st);
        for (int k = 0; k < trans + rec; k++) {
            if (m.envelope) {
                for (int s = 0; s < nper; s++, i++) {
                    rk4_env(&m, i * h, h, y, st);
                    if (!(fabs(y[0] - y[1]) <= 1.0)) { fprintf(stderr, "diverged\n"); return 1; }
                }
            } else {
                for (int s = 0; s < nper; s++, i++) {
                    rk4_eq8(&m, i * h, h, y);
                    if (!(fabs(y[0] - y[1]) <= 1.0)) { fprintf(stderr, "diverged\n"); return 1; }
                }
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
