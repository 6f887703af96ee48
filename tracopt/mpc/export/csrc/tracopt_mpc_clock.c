/* See tracopt_mpc_clock.h. */
#define _POSIX_C_SOURCE 199309L
#include "tracopt_mpc_clock.h"

#include <time.h>

static double microseconds(clockid_t clock) {
  struct timespec t;
  clock_gettime(clock, &t);
  return (double)t.tv_sec * 1e6 + (double)t.tv_nsec * 1e-3;
}

double tracopt_mpc_wall_us(void) { return microseconds(CLOCK_MONOTONIC); }

double tracopt_mpc_cpu_us(void) { return microseconds(CLOCK_THREAD_CPUTIME_ID); }

int tracopt_mpc_step_timed(tracopt_mpc_mem *mem, const double x[3], double u_prev,
                           const tracopt_mpc_params *par, double *u, tracopt_mpc_info *info,
                           double *us) {
  double t0 = tracopt_mpc_wall_us();
  int status = tracopt_mpc_step(mem, x, u_prev, par, u, info);
  *us = tracopt_mpc_wall_us() - t0;
  return status;
}

int tracopt_mpc_set_soil_timed(tracopt_mpc_mem *mem, const double *soil, double *us) {
  double t0 = tracopt_mpc_wall_us();
  int status = tracopt_mpc_set_soil(mem, soil);
  *us = tracopt_mpc_wall_us() - t0;
  return status;
}

unsigned long tracopt_mpc_mem_size(void) { return (unsigned long)sizeof(tracopt_mpc_mem); }
