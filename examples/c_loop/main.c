/*
 * The exported controller closing the loop around a simple plant, in C alone.
 *
 * The plant is the paper's two-wheel robot (nonholo.models.wheeled, the true parameters of the paper case:
 * m = 0.5 kg, I0 = 0.5 kg m^2, wheel radius r = 0.05 m, half axle L = 0.2 m) in its reduced form: the wheels
 * roll without slipping, so q = (x, y, theta) moves along the heading (-sin theta, cos theta) with speed v and
 * turns with rate w,
 *     m v' = (tau1 + tau2) / r,   I0 w' = L (tau1 - tau2) / r,
 * integrated by classical RK4 with tau held over each 1 ms sample.  The reference is the paper's circle
 * q_d(t) = (2 cos t, 2 sin t, t); the robot starts at q = (3, 0, 0.5) at rest.
 *
 * Build and run (from a folder holding the export of the paper case: nonholo export-c paper --out DIR):
 *     cc -std=c99 -O2 -I DIR -o c_loop examples/c_loop/main.c DIR/nonholo_controller.c -lm && ./c_loop
 * It prints the final position error |(x, y) - (x_d, y_d)| at t = 20 s.
 */
#include <math.h>
#include <stdio.h>

#include "nonholo_controller.h"

#define M_ROBOT 0.5
#define I_ROBOT 0.5
#define R_WHEEL 0.05
#define L_HALF 0.2

/* s = (x, y, theta, v, w): its rate under the held torques */
static void plant_rate(const double *s, const nh_real *tau, double *ds)
{
    ds[0] = -s[3] * sin(s[2]);
    ds[1] = s[3] * cos(s[2]);
    ds[2] = s[4];
    ds[3] = ((double)tau[0] + (double)tau[1]) / (R_WHEEL * M_ROBOT);
    ds[4] = L_HALF * ((double)tau[0] - (double)tau[1]) / (R_WHEEL * I_ROBOT);
}

static void rk4(double *s, const nh_real *tau, double h)
{
    double k[4][5], tmp[5];
    int i, j;
    plant_rate(s, tau, k[0]);
    for (j = 1; j < 4; j++) {
        double c = (j == 3) ? h : 0.5 * h;
        for (i = 0; i < 5; i++) tmp[i] = s[i] + c * k[j - 1][i];
        plant_rate(tmp, tau, k[j]);
    }
    for (i = 0; i < 5; i++) s[i] += h / 6.0 * (k[0][i] + 2.0 * k[1][i] + 2.0 * k[2][i] + k[3][i]);
}

int main(void)
{
    static nh_state state;
    double s[5] = {3.0, 0.0, 0.5, 0.0, 0.0};
    const double h = 1e-3, t_final = 20.0;
    nh_real q[NH_NQ], dq[NH_NQ], tau[NH_NU], beta[NH_NBETA];
    long step, steps = (long)(t_final / h + 0.5);
    int code;
    if (NH_NQ != 3 || NH_NU != 2 || NH_ELECTRIC) {
        fprintf(stderr, "this example drives the paper's torque-driven two-wheel robot (NH_NQ 3, NH_NU 2)\n");
        return 2;
    }
    if (nh_state_size() != sizeof state || nh_init(&state) != NH_OK) return 1;
    for (step = 0; step <= steps; step++) {
        double t = step * h;
        q[0] = (nh_real)s[0];
        q[1] = (nh_real)s[1];
        q[2] = (nh_real)s[2];
        dq[0] = (nh_real)(-s[3] * sin(s[2]));
        dq[1] = (nh_real)(s[3] * cos(s[2]));
        dq[2] = (nh_real)s[4];
        code = nh_update(&state, t, q, dq, tau);
        if (code != NH_OK) {
            fprintf(stderr, "nh_update returned %d at t = %g s\n", code, t);
            return 1;
        }
        if (step < steps) rk4(s, tau, h);
    }
    nh_estimates(&state, beta);
    printf("final position error %.6e m at t = %g s\n", hypot(s[0] - 2.0 * cos(t_final), s[1] - 2.0 * sin(t_final)), t_final);
    printf("estimates beta_hat = (%.6f, %.6f) (true 0.5, 0.5)\n", (double)beta[0], (double)beta[1]);
    return 0;
}
