/* The QP data of a step with the tabulated forces (see tracopt_mpc_qpdata.h). C99, no heap,
 * no static state.
 *
 * The same function as tracopt.mpc.codegen.qp_nonzeros_function(settings) of the Python
 * RTI (table mode), computed in a cheaper order (tracopt.mpc.export.qpdata): per interval
 * k and RK4 stage i, the forces and their derivatives in the table's node units from the
 * table (table_eval below: the bicubic Hermite form of tracopt.mpc.forcetable, direct
 * indexing), then the generated SX stage (rates, Jacobian by the chain rule, sensitivity
 * product, the node units of the next stage's argument); at the end the generated
 * assembly of the QP from the interval ends xf and their Jacobians Jx = [A_0 ...],
 * Ju = [B_0 ...].
 */
#include "tracopt_mpc_qpdata.h"

#include <math.h>

#include "tracopt_mpc_data.h"

#define N TRACOPT_QPD_N
#define NST TRACOPT_QPD_NST
#define NF TRACOPT_QPD_NF
#define NA TRACOPT_QPD_NA
#define NS TRACOPT_QPD_NS
#define BLOCK (NA * NS)
#define NK (3 * (3 + 2))  /* entries of one stage's rates k_i = (f, J [S; du]) */

void tracopt_mpc_qpdata_layout(const double *tab, double *out) {
  int m, kind, node;
  for (m = 0; m < NF; ++m)
    for (kind = 0; kind < 4; ++kind)
      for (node = 0; node < BLOCK; ++node)
        out[(4 * node + kind) * NF + m] = tab[(4 * m + kind) * BLOCK + node];
}

/* ff = (F_m, dF_m/dX, dF_m/dY for the forces m), at the node units (X, Y) of the table
 * (X = (theta_f - theta_0) / dtheta, Y = (s - s_0) / ds, clamped to the table by the
 * generated code), from the table in the driver's order (tracopt_mpc_qpdata_layout:
 * the 4 NF numbers of a node together; the loops over the forces vectorise). In the
 * cell (i, j) = (min(floor X, NA - 2), min(floor Y, NS - 2)), with t = X - i,
 * v = Y - j: F = sum over the corners (a, b) of
 * V h_a(t) h_b(v) + V_theta g_a(t) h_b(v) + V_s h_a(t) g_b(v) + V_theta,s g_a(t) g_b(v),
 * h_0 = 2t^3 - 3t^2 + 1, h_1 = 3t^2 - 2t^3, g_0 = (t^3 - 2t^2 + t) dtheta,
 * g_1 = (t^3 - t^2) dtheta (ds in v): tracopt.mpc.forcetable._interpolate. Outside the
 * table, or a NaN: NaN (as CasADi's checked gather). */
static void table_eval(const double *restrict tab, double X, double Y, double *restrict ff) {
  int m, i, j;
  double fi, fj, t, t2, t3, v, v2, v3;
  double a0, a1, b0, b1, da0, db0, db1, c0, c1, e0, e1, dc0, de0, de1;
  double p0[NF], p1[NF], q0[NF], q1[NF], dp0[NF], dp1[NF], dq0[NF], dq1[NF];
  const double *n00, *n10, *n01, *n11;
  if (!(X >= 0 && X <= NA - 1 && Y >= 0 && Y <= NS - 1)) {
    for (m = 0; m < 3 * NF; ++m) ff[m] = NAN;
    return;
  }
  fi = floor(X);
  fj = floor(Y);
  if (fi > NA - 2) fi = NA - 2;
  if (fj > NS - 2) fj = NS - 2;
  i = (int)fi;
  j = (int)fj;
  t = X - fi;
  v = Y - fj;
  t2 = t * t;
  t3 = t2 * t;
  v2 = v * v;
  v3 = v2 * v;
  a0 = 2 * t3 - 3 * t2 + 1;  /* value at t = 0 */
  a1 = -2 * t3 + 3 * t2;     /* value at t = 1 */
  b0 = (t3 - 2 * t2 + t) * TRACOPT_QPD_DTH;
  b1 = (t3 - t2) * TRACOPT_QPD_DTH;
  da0 = 6 * t2 - 6 * t;      /* d/dt (da1 = -da0) */
  db0 = (3 * t2 - 4 * t + 1) * TRACOPT_QPD_DTH;
  db1 = (3 * t2 - 2 * t) * TRACOPT_QPD_DTH;
  c0 = 2 * v3 - 3 * v2 + 1;
  c1 = -2 * v3 + 3 * v2;
  e0 = (v3 - 2 * v2 + v) * TRACOPT_QPD_DS;
  e1 = (v3 - v2) * TRACOPT_QPD_DS;
  dc0 = 6 * v2 - 6 * v;
  de0 = (3 * v2 - 4 * v + 1) * TRACOPT_QPD_DS;
  de1 = (3 * v2 - 2 * v) * TRACOPT_QPD_DS;
  /* the cell's corners (a, b): the node i + a + NA (j + b), its value, d/dtheta, d/ds,
   * d2/dtheta ds of each force (tracopt.mpc.forcetable.TableLayout) */
  n00 = tab + 4 * NF * (i + NA * j);
  n10 = n00 + 4 * NF;
  n01 = n00 + 4 * NF * NA;
  n11 = n01 + 4 * NF;
  for (m = 0; m < NF; ++m) {
    /* along t at the slip rows b = 0, 1: the value part (p) and the slope part (q) in v,
     * and their t-derivatives */
    const int V = m, Vt = NF + m, Vs = 2 * NF + m, Vts = 3 * NF + m;
    p0[m] = a0 * n00[V] + a1 * n10[V] + b0 * n00[Vt] + b1 * n10[Vt];
    p1[m] = a0 * n01[V] + a1 * n11[V] + b0 * n01[Vt] + b1 * n11[Vt];
    q0[m] = a0 * n00[Vs] + a1 * n10[Vs] + b0 * n00[Vts] + b1 * n10[Vts];
    q1[m] = a0 * n01[Vs] + a1 * n11[Vs] + b0 * n01[Vts] + b1 * n11[Vts];
    dp0[m] = da0 * (n00[V] - n10[V]) + db0 * n00[Vt] + db1 * n10[Vt];
    dp1[m] = da0 * (n01[V] - n11[V]) + db0 * n01[Vt] + db1 * n11[Vt];
    dq0[m] = da0 * (n00[Vs] - n10[Vs]) + db0 * n00[Vts] + db1 * n10[Vts];
    dq1[m] = da0 * (n01[Vs] - n11[Vs]) + db0 * n01[Vts] + db1 * n11[Vts];
  }
  for (m = 0; m < NF; ++m) {
    ff[m] = c0 * p0[m] + c1 * p1[m] + e0 * q0[m] + e1 * q1[m];
    ff[NF + m] = c0 * dp0[m] + c1 * dp1[m] + e0 * dq0[m] + e1 * dq1[m];
    ff[2 * NF + m] = dc0 * (p0[m] - p1[m]) + de0 * q0[m] + de1 * q1[m];
  }
}

int tracopt_mpc_qpdata(const double **arg, double **res, int *iw, double *w, int mem) {
  const double *wv = arg[0], *p = arg[1], *tab = arg[2];
  const double *a[TRACOPT_QPD_SZ_ARG];
  double *r[TRACOPT_QPD_SZ_RES];
  double *xf = w, *jx = xf + 3 * N, *ju = jx + 9 * N, *K = ju + 3 * N;
  double *ff = K + NK * NST, *xy = ff + 3 * NF, *xk = xy + 2, *work = xk + 3;
  double u, fe = p[TRACOPT_QPD_P_FEXT];
  int k, i;
  (void)mem;
  for (k = 0; k < N; ++k) {
    for (i = 0; i < 3; ++i) xk[i] = wv[tracopt_mpc_x_index[3 * k + i]];
    u = wv[tracopt_mpc_u_index[k]];
    a[0] = xk;
    r[0] = xy;
    if (TRACOPT_QPD_LOCATE(a, r, iw, work, 0)) return 1;
    a[1] = K;
    a[2] = &u;
    a[3] = &fe;
    a[4] = ff;
    for (i = 0; i < NST - 1; ++i) {
      table_eval(tab, xy[0], xy[1], ff);
      r[0] = K + NK * i;
      r[1] = xy;
      if (TRACOPT_QPD_STAGE(i, a, r, iw, work)) return 1;
    }
    table_eval(tab, xy[0], xy[1], ff);
    r[0] = xf + 3 * k;
    r[1] = jx + 9 * k;
    r[2] = ju + 3 * k;
    if (TRACOPT_QPD_LAST(a, r, iw, work, 0)) return 1;
  }
  a[0] = wv;
  a[1] = p;
  a[2] = xf;
  a[3] = jx;
  a[4] = ju;
  for (i = 0; i < 6; ++i) r[i] = res[i];
  return TRACOPT_QPD_ASSEMBLE(a, r, iw, work, 0);
}
