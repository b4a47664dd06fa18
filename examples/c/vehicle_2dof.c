/*
 * The seed's 2-DOF vehicle in plain C11 against librailtrack: the same program runs on an
 * embedded track or as a client of `railtrack serve`, switched by the one line that opens the
 * handle.
 *
 *   cc -std=c11 -O2 -I interfaces examples/c/vehicle_2dof.c -L target/release -lrailtrack -lm \
 *      -Wl,-rpath,$PWD/target/release -o vehicle_2dof
 *   ./vehicle_2dof embedded out.csv 300
 *   railtrack serve --instance c & ./vehicle_2dof client:c out.csv 300 --shutdown
 *
 * It integrates the vehicle with the track's scheme (Wilson-θ for θ > 1, Newmark's average
 * acceleration for θ = 1), couples exactly with two exchanges per step (a tentative step gives
 * w_free and the compliance, the contact is solved here, the step is committed with the force)
 * and writes the columns t_s, wheel_x_m, contact_force_n, wheel_disp_m, rail_disp_contact_m of
 * `railtrack run`, at t + Δt with the contact law applied to the reported displacements.
 * The vehicle, contact and flat data are those of the embedded scenario paper2016.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "railtrack.h"

static const double G = 9.81;
/* paper2016: per wheel on one rail */
static const double MS = 6687.5, MU = 1900.0, KS = 3.8e6, CS = 9.0e4;
static const double K_H = 1.0e9;            /* linear contact spring, N/m */
static const double R = 0.458, FLAT = 0.1;  /* wheel radius, flat length, m */
static const double IMPACT = 90.0, X0 = 6.0; /* flat impact position (the probe), start, m */
static const double DURATION = 2.0;

static double flat_depth(double x) {
    const double pi = 3.14159265358979323846;
    double d = FLAT * FLAT / (16.0 * R), c = 2.0 * pi * R;
    double s = fmod(x - IMPACT + 0.5 * c, c);
    if (s < 0) s += c;
    s -= 0.5 * c;
    double y = s + 0.5 * FLAT;
    return (y >= 0.0 && y <= FLAT) ? 0.5 * d * (1.0 - cos(2.0 * pi * y / FLAT)) : 0.0;
}

static double law(double delta) { return delta > 0.0 ? K_H * delta : 0.0; }

/* Step constants u_c = K̂⁻¹(...), then the update (the track's scheme). */
typedef struct { double km, kc, p[3], q[3], b[3], c[2], e0, d[3]; } coeffs;

static coeffs scheme(double dt, double theta) {
    coeffs k;
    if (theta > 1.0) { /* Wilson-θ */
        double tau = theta * dt, a0 = 6.0 / (tau * tau), a1 = 3.0 / tau, a2 = 2.0 * a1;
        k = (coeffs){a0, a1, {a0, a2, 2.0}, {a1, 2.0, tau / 2.0},
                     {a0 / theta, -a2 / theta, 1.0 - 3.0 / theta}, {dt / 2.0, dt / 2.0}, 0.0,
                     {dt, dt * dt / 3.0, dt * dt / 6.0}};
    } else { /* Newmark, β = 1/4, γ = 1/2 */
        double b = 0.25, g = 0.5, a0 = 1.0 / (b * dt * dt), a1 = g / (b * dt), a2 = 1.0 / (b * dt);
        double a3 = 1.0 / (2.0 * b) - 1.0, a4 = g / b - 1.0, a5 = dt / 2.0 * (g / b - 2.0);
        k = (coeffs){a0, a1, {a0, a2, a3}, {a1, a4, a5}, {a0, -a2, -a3},
                     {dt * (1.0 - g), dt * g}, 1.0, {0.0, 0.0, 0.0}};
    }
    return k;
}

static int fail(const char *what) {
    char msg[512];
    railtrack_last_error(msg, sizeof msg);
    fprintf(stderr, "vehicle_2dof: %s: %s\n", what, msg);
    return 1;
}

int main(int argc, char **argv) {
    if (argc < 4) {
        fprintf(stderr, "usage: %s embedded|client:INSTANCE OUT.csv SPEED_KMH [--shutdown]\n", argv[0]);
        return 2;
    }
    railtrack_t *h = NULL;
    int rc = strncmp(argv[1], "client:", 7) == 0
                 ? railtrack_open_client(argv[1] + 7, 10.0, &h) /* <- the one line */
                 : railtrack_open_embedded(NULL, &h);
    if (rc != RAILTRACK_OK) return fail("open");
    double v = atof(argv[3]) / 3.6, dt = 1e-4, theta = 0.0, len = 0.0;
    double p = (MS + MU) * G, x0 = X0, w0 = 0.0;
    if (railtrack_handshake(h, 1, RAILTRACK_COUPLING_FORCE, dt, &x0, &p, R, &w0) != RAILTRACK_OK)
        return fail("handshake");
    railtrack_info(h, &dt, &theta, &len);
    coeffs k = scheme(dt, theta);
    /* K̂_v⁻¹ of [[kd + km ms, −kd], [−kd, kd + km mu]], kd = ks + kc cs */
    double kd = KS + k.kc * CS;
    double h00 = kd + k.km * MS, h11 = kd + k.km * MU, h01 = -kd, det = h00 * h11 - h01 * h01;
    double i00 = h11 / det, i11 = h00 / det, i01 = -h01 / det;
    /* static start: wheel on the deflected rail with the flat and the static penetration */
    double zu = w0 + flat_depth(X0) + p / K_H;
    double u[2] = {zu + MS * G / KS, zu}, vv[2] = {0, 0}, a[2] = {0, 0};
    FILE *out = fopen(argv[2], "w");
    if (!out) { perror(argv[2]); return 1; }
    fprintf(out, "t_s,wheel_x_m,contact_force_n,wheel_disp_m,rail_disp_contact_m\n");
    fprintf(out, "0,%.17g,%.17g,%.17g,%.17g\n", X0, law(zu - w0 - flat_depth(X0)), zu, w0);
    long steps = lround(DURATION / dt);
    double q = p;
    for (long s = 0; s < steps; s++) {
        double t = s * dt, t1 = (s + 1) * dt;
        double xc = X0 + v * (t + theta * dt), xe = X0 + v * t1;
        if (xc > len || xe > len) break;
        /* vehicle: contact-free wheel displacement at the collocation time and its compliance */
        double pp[2], qq[2];
        for (int i = 0; i < 2; i++) {
            pp[i] = k.p[0] * u[i] + k.p[1] * vv[i] + k.p[2] * a[i];
            qq[i] = k.q[0] * u[i] + k.q[1] * vv[i] + k.q[2] * a[i];
        }
        double r0 = MS * G + MS * pp[0] + CS * (qq[0] - qq[1]);
        double r1 = MU * G + MU * pp[1] + CS * (qq[1] - qq[0]);
        double f0 = i00 * r0 + i01 * r1, f1 = i01 * r0 + i11 * r1;
        /* track: a tentative step without force gives w = w_free + H Q */
        double zero = 0.0, wf = 0.0, hh = 0.0;
        railtrack_step_outputs o = {0};
        o.w_free_m = &wf;
        o.compliance = &hh;
        if (railtrack_step(h, RAILTRACK_TENTATIVE, &xc, &xe, &zero, NULL, NULL, &o) != RAILTRACK_OK)
            return fail("tentative step");
        /* contact: Q = f(d − A Q), d = z_free − w_free − r, A = H + V (linear law: closed form) */
        double d = f1 - wf - flat_depth(xc), A = hh + i11;
        q = d > 0.0 ? K_H * d / (1.0 + K_H * A) : 0.0;
        double wr = 0.0;
        railtrack_step_outputs c = {0};
        c.rail_disp_m = &wr;
        if (railtrack_step(h, 0, &xc, &xe, &q, NULL, NULL, &c) != RAILTRACK_OK)
            return fail("step");
        double uc[2] = {f0 - i01 * q, f1 - i11 * q};
        for (int i = 0; i < 2; i++) {
            double du = uc[i] - u[i];
            double a1 = k.b[0] * du + k.b[1] * vv[i] + k.b[2] * a[i];
            double v1 = vv[i] + k.c[0] * a[i] + k.c[1] * a1;
            double u1 = u[i] + k.e0 * du + k.d[0] * vv[i] + k.d[1] * a[i] + k.d[2] * a1;
            u[i] = u1;
            vv[i] = v1;
            a[i] = a1;
        }
        fprintf(out, "%.17g,%.17g,%.17g,%.17g,%.17g\n", t1, xe, law(u[1] - wr - flat_depth(xe)),
                u[1], wr);
    }
    fclose(out);
    if (argc > 4 && strcmp(argv[4], "--shutdown") == 0) railtrack_shutdown(h);
    railtrack_close(h);
    return 0;
}
