/*
 * A firmware-style loop around the generated controller of the built-in rectangular mirror:
 * each sample reads the sensors (here, a simulated plant), computes u and holds it until the
 * next sample. Build with `make` (it generates build/rectangular.{h,c} with the release
 * `mirror` first). The plant is integrated with one explicit Euler step per microsecond,
 * only to have something to control; on a chip the ADC gives θ, ω and V_ap.
 */
#include <math.h>
#include <stdio.h>

#include "rectangular.h"

int main(void)
{
    const double dt = 1e-6;       /* 1 MHz control loop */
    const double target = 0.01;   /* rad, a step of 0.57° with a smooth reference */
    double x[3] = { 0.0, 0.0, RECTANGULAR_V_B };
    double worst = 0.0;
    int i;
    for (i = 0; i < 2000; i++) {
        const double t = i * dt;
        /* a degree-5 move over 1 ms, then a hold */
        const double s = t < 1e-3 ? t / 1e-3 : 1.0;
        const double s2 = s * s, s3 = s2 * s;
        const double yd = target * s3 * (10.0 - 15.0 * s + 6.0 * s2);
        const double yd1 = t < 1e-3 ? target * 30.0 * s2 * (1.0 - s) * (1.0 - s) / 1e-3 : 0.0;
        const double yd2 = t < 1e-3 ? target * 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s) / 1e-6 : 0.0;
        const double yd3 = t < 1e-3 ? target * 60.0 * (1.0 - 6.0 * s + 6.0 * s2) / 1e-9 : 0.0;
        double u[5];
        double dx[3];
        int k;
        rectangular_controller(x[0], x[1], x[2], yd, yd1, yd2, yd3, u);
        rectangular_plant_rhs(x[0], x[1], x[2], u[0] + RECTANGULAR_V_B, dx);
        for (k = 0; k < 3; k++) {
            x[k] += dt * dx[k];
        }
        if (fabs(x[0] - yd) > worst) {
            worst = fabs(x[0] - yd);
        }
    }
    printf("theta(2 ms) = %.6e rad (target %.6e), max |theta - y_d| = %.3e rad\n", x[0], target,
           worst);
    return fabs(x[0] - target) < 1e-4 ? 0 : 1;
}
