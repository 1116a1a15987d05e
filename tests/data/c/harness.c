/* Drives an exported controller (kinoreach.io.export_c) for tests: "eval" reads
   (s, sd) pairs of doubles on stdin and writes inside, lambda, sdd, status, q, qd,
   qdd for each; "loop s0 sd0 dt t_max" integrates the closed loop s'' = sdd(s, s')
   by RK4 in time and writes (t, s, sd, sdd, q, qd, qdd) at every step. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include CONTROLLER

static void command(double s, double sd, double *row) {
    double q[kr_NV], qd[kr_NV], qdd[kr_NV];
    int i, st = kr_joint_command(s, sd, q, qd, qdd);
    row[0] = (double)kr_inside(s, sd);
    row[1] = kr_lambda(s, sd);
    row[2] = kr_sdd(s, sd);
    row[3] = (double)st;
    for (i = 0; i < kr_NV; ++i) {
        row[4 + i] = q[i];
        row[4 + kr_NV + i] = qd[i];
        row[4 + 2 * kr_NV + i] = qdd[i];
    }
}

int main(int argc, char **argv) {
    double row[4 + 3 * kr_NV];
    if (argc > 1 && strcmp(argv[1], "loop") == 0 && argc == 6) {
        double s = atof(argv[2]), sd = atof(argv[3]), dt = atof(argv[4]), t_max = atof(argv[5]);
        double t = 0.0;
        while (t <= t_max && s < kr_S_MAX) {
            double k1s = sd, k1v = kr_sdd(s, sd);
            double k2s = sd + 0.5 * dt * k1v, k2v = kr_sdd(s + 0.5 * dt * k1s, sd + 0.5 * dt * k1v);
            double k3s = sd + 0.5 * dt * k2v, k3v = kr_sdd(s + 0.5 * dt * k2s, sd + 0.5 * dt * k2v);
            double k4s = sd + dt * k3v, k4v = kr_sdd(s + dt * k3s, sd + dt * k3v);
            double out[1 + 3];
            command(s, sd, row);
            out[0] = t; out[1] = s; out[2] = sd; out[3] = row[2];
            fwrite(out, sizeof(double), 4, stdout);
            fwrite(row + 4, sizeof(double), 3 * kr_NV, stdout);
            s += dt / 6.0 * (k1s + 2.0 * k2s + 2.0 * k3s + k4s);
            sd += dt / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
            if (sd < 0.0) sd = 0.0;
            t += dt;
        }
        fprintf(stderr, "end %.17g %.17g %.17g\n", t, s, sd);
        return 0;
    }
    {
        double x[2];
        while (fread(x, sizeof(double), 2, stdin) == 2) {
            command(x[0], x[1], row);
            fwrite(row, sizeof(double), 4 + 3 * kr_NV, stdout);
        }
    }
    return 0;
}
