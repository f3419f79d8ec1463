/* Plain C stroboscopic orbit diagram of the heavyhaul `paper` preset (model in
 * paper_model.h): the baseline of `make bench` for heavyhaul's orbit diagram. For
 * each omega in [LO, HI]: RK4 with NPER steps per forcing period from x0, TRANS
 * periods discarded, REC periods recorded (the state at each period's end). One
 * core. Prints the loop's time and a checksum of the recorded points.
 *
 * usage: orbit_paper SWITCH LO HI NOMEGA NPER TRANS REC
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "paper_model.h"

int main(int argc, char **argv) {
    if (argc < 8) {
        fprintf(stderr, "usage: %s SWITCH LO HI NOMEGA NPER TRANS REC\n", argv[0]);
        return 2;
    }
    PAPER_MODEL(m);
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
