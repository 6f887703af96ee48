/* Closed-loop demo of the exported controller: the scenario of demo_scenario.h against
 * the C plant (CasADi-generated from tracopt.mpc.dynamics.plant_step_function: the
 * accurate quadrature, the general force model, RK4 substeps), as tracopt.mpc.simulate.
 *
 *   ./demo [trace.csv]
 *
 * Prints the metrics table of `tracopt run` (stuck, max h/r, limit, violations,
 * distance, step time median and max [ms], failures) and the step time in
 * microseconds (clock_gettime around tracopt_mpc_step: wall clock and this thread's CPU
 * time), and with a file name writes the trajectory (t, v, omega, h/r, u, status,
 * iterations, us). Built with -DTRACOPT_MPC_COUNT_HEAP and
 * -Wl,--wrap=malloc,--wrap=calloc,--wrap=realloc,--wrap=free (the Makefile's default on
 * GNU ld) it counts the heap calls after tracopt_mpc_init and exits with status 1 unless
 * there are none.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "demo_scenario.h"
#include "tracopt_mpc.h"
#include "tracopt_mpc_clock.h"
#include "tracopt_mpc_plant.h"

#ifdef TRACOPT_MPC_COUNT_HEAP
void *__real_malloc(size_t n);
void *__real_calloc(size_t n, size_t m);
void *__real_realloc(void *p, size_t n);
void __real_free(void *p);
static long heap_calls = 0;
static int counting = 0;
void *__wrap_malloc(size_t n) { if (counting) ++heap_calls; return __real_malloc(n); }
void *__wrap_calloc(size_t n, size_t m) { if (counting) ++heap_calls; return __real_calloc(n, m); }
void *__wrap_realloc(void *p, size_t n) { if (counting) ++heap_calls; return __real_realloc(p, n); }
void __wrap_free(void *p) { if (counting) ++heap_calls; __real_free(p); }
#endif

static tracopt_mpc_mem mem;
static double plant_w[tracopt_mpc_plant_SZ_W + 1];
static int plant_iw[tracopt_mpc_plant_SZ_IW + 1];
static const double *plant_arg[tracopt_mpc_plant_SZ_ARG];
static double *plant_res[tracopt_mpc_plant_SZ_RES];
static double wall[DEMO_STEPS], cpu[DEMO_STEPS], tmp[DEMO_STEPS];
static double v[DEMO_STEPS + 1], om[DEMO_STEPS + 1], hr[DEMO_STEPS + 1], torque[DEMO_STEPS];
static double limit[DEMO_STEPS];
static int status[DEMO_STEPS], iterations[DEMO_STEPS];

static int index_at(const double *times, int n, double t) {
  int i, k = 0;
  for (i = 0; i < n; ++i)
    if (times[i] <= t + 1e-12) k = i;
  return k;
}

static int cmp_double(const void *a, const void *b) {
  const double x = *(const double *)a, y = *(const double *)b;
  return (x > y) - (x < y);
}

/* median and max of v[0..n) (sorted in place) */
static void med_max(double *x, int n, double *med, double *mx) {
  qsort(x, (size_t)n, sizeof(double), cmp_double);
  *med = (n % 2) ? x[n / 2] : 0.5 * (x[n / 2 - 1] + x[n / 2]);
  *mx = x[n - 1];
}

int main(int argc, char **argv) {
  double x[3], u = DEMO_U0, med, mx, cmed, cmx, imed, imx, dist = 0, maxhr = 0, minlim = 1e300;
  int k, fails = 0, viol = 0, soil_at = -1, rc = 0;
  long heap_after = 0;
  FILE *csv = NULL;
  if (tracopt_mpc_init(&mem, NULL) != TRACOPT_MPC_OK) {
    fprintf(stderr, "tracopt_mpc_init failed\n");
    return 2;
  }
#ifdef TRACOPT_MPC_COUNT_HEAP
  counting = 1; /* from here on: no heap */
#endif
  memcpy(x, demo_x0, sizeof x);
  v[0] = x[0];
  om[0] = x[1];
  hr[0] = x[2] / TRACOPT_MPC_RADIUS;
  for (k = 0; k < DEMO_STEPS; ++k) {
    const double t = k * TRACOPT_MPC_DT;
    const int seg = index_at(demo_soil_time, DEMO_N_SOILS, t);
    const int model = DEMO_INFORMED ? seg : 0;
    double f_ext = demo_force[index_at(demo_force_time, DEMO_N_FORCES, t)], xn[3], c0;
    tracopt_mpc_params par;
    tracopt_mpc_info info;
    if (model != soil_at) { /* a soil change: the table is rebuilt here, not in the step */
      double us;
      if (tracopt_mpc_set_soil_timed(&mem, demo_model_soil[model], &us) != TRACOPT_MPC_OK) {
        fprintf(stderr, "tracopt_mpc_set_soil failed at t = %g s\n", t);
        return 2;
      }
      if (soil_at >= 0) printf("  t = %.2f s: soil change, tracopt_mpc_set_soil %.1f us\n", t, us);
      soil_at = model;
    }
    par.speed_reference = DEMO_SPEED_REFERENCE;
    par.external_force = f_ext;
    par.bound = demo_bound[model];
    c0 = tracopt_mpc_cpu_us();
    status[k] = tracopt_mpc_step_timed(&mem, x, u, &par, &u, &info, &wall[k]);
    cpu[k] = tracopt_mpc_cpu_us() - c0;
    iterations[k] = info.iterations;
    if (status[k] != TRACOPT_MPC_OK) ++fails;
    plant_arg[0] = x;
    plant_arg[1] = &u;
    plant_arg[2] = &f_ext;
    plant_arg[3] = demo_plant_soil[seg];
    plant_res[0] = xn;
    tracopt_mpc_plant(plant_arg, plant_res, plant_iw, plant_w, 0);
    memcpy(x, xn, sizeof x);
    torque[k] = u;
    limit[k] = demo_limit[seg];
    v[k + 1] = x[0];
    om[k + 1] = x[1];
    hr[k + 1] = x[2] / TRACOPT_MPC_RADIUS;
  }
#ifdef TRACOPT_MPC_COUNT_HEAP
  heap_after = heap_calls;
  counting = 0;
#endif
  for (k = 0; k <= DEMO_STEPS; ++k)
    if (hr[k] > maxhr) maxhr = hr[k];
  for (k = 0; k < DEMO_STEPS; ++k) {
    if (limit[k] < minlim) minlim = limit[k];
    if (hr[k + 1] > limit[k]) ++viol;
    dist += 0.5 * TRACOPT_MPC_DT * (v[k] + v[k + 1]);
  }
  printf("%s\n", DEMO_TITLE);
  memcpy(tmp, wall, sizeof wall);
  med_max(tmp, DEMO_STEPS, &med, &mx);
  printf("  %-10s %5s %8s %7s %5s %8s %9s %8s %4s\n", "controller", "stuck", "max h/r", "limit",
         "viol.", "dist. m", "median ms", "max ms", "fail");
  printf("  %-10s %5s %8.4f %7.4f %5d %8.3f %9.3f %8.3f %4d\n", "rti-c",
         v[DEMO_STEPS] < DEMO_STUCK_SPEED ? "True" : "False", maxhr, minlim, viol, dist,
         med * 1e-3, mx * 1e-3, fails);
  memcpy(tmp, cpu, sizeof cpu);
  med_max(tmp, DEMO_STEPS, &cmed, &cmx);
  for (k = 0; k < DEMO_STEPS; ++k) tmp[k] = iterations[k];
  med_max(tmp, DEMO_STEPS, &imed, &imx);
  printf("  step [us]: wall median %.1f max %.1f; thread CPU median %.1f max %.1f; "
         "iterations median %.0f max %.0f\n", med, mx, cmed, cmx, imed, imx);
#ifdef TRACOPT_MPC_COUNT_HEAP
  printf("  heap calls after tracopt_mpc_init: %ld\n", heap_after);
  if (heap_after != 0) rc = 1;
#endif
  printf("  controller memory sizeof(tracopt_mpc_mem): %lu bytes\n",
         (unsigned long)sizeof(tracopt_mpc_mem));
  if (argc > 1 && (csv = fopen(argv[1], "w")) != NULL) {
    fprintf(csv, "t,v,omega,h_r,u,status,iterations,us\n");
    for (k = 0; k < DEMO_STEPS; ++k)
      fprintf(csv, "%.17g,%.17g,%.17g,%.17g,%.17g,%d,%d,%.3f\n", k * TRACOPT_MPC_DT, v[k], om[k],
              hr[k], torque[k], status[k], iterations[k], wall[k]);
    fprintf(csv, "%.17g,%.17g,%.17g,%.17g,,,,\n", DEMO_STEPS * TRACOPT_MPC_DT, v[DEMO_STEPS],
            om[DEMO_STEPS], hr[DEMO_STEPS]);
    fclose(csv);
  }
  return rc;
}
