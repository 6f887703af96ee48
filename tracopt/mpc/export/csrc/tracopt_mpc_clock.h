/* Timing around the controller's calls (POSIX clock_gettime; not part of the controller
 * library libtracopt_mpc.a, which is plain C99: link tracopt_mpc_clock.o where a POSIX
 * clock exists). Used by the demo and by the Python wrapper tracopt.mpc.CController. */
#ifndef TRACOPT_MPC_CLOCK_H
#define TRACOPT_MPC_CLOCK_H

#include "tracopt_mpc.h"

/* CLOCK_MONOTONIC and this thread's CPU time (CLOCK_THREAD_CPUTIME_ID) [us]. */
double tracopt_mpc_wall_us(void);
double tracopt_mpc_cpu_us(void);

/* tracopt_mpc_step, and its wall time [us] (clock_gettime around the call) in *us. */
int tracopt_mpc_step_timed(tracopt_mpc_mem *mem, const double x[3], double u_prev,
                           const tracopt_mpc_params *par, double *u, tracopt_mpc_info *info,
                           double *us);

/* tracopt_mpc_set_soil, and its wall time [us] in *us. */
int tracopt_mpc_set_soil_timed(tracopt_mpc_mem *mem, const double *soil, double *us);

/* sizeof(tracopt_mpc_mem) [bytes] (for a caller without the header, e.g. Python). */
unsigned long tracopt_mpc_mem_size(void);

#endif
