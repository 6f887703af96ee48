/* Condensed dense QP of the RTI step and its primal-dual interior-point solver (C99, no heap).
 *
 * Part of the C controller exported by tracopt (tracopt.mpc.export_c). The QP of one RTI
 * step, in the scaled step z of tracopt.mpc.rti (the form of its persistent OSQP back end):
 *
 *     minimise 1/2 z'Pz + q'z   subject to   l <= M z <= u,
 *
 * P upper triangle, rows 0 .. TRACOPT_MPC_NB-1 of M equalities (l = u), z = (states X,
 * torques U, slacks E) as laid out by tracopt_mpc_x_index, _u_index, _e_index.
 *
 * Condensing. The equality rows (initial state, gaps) define the states: row r has the
 * state of position r on its diagonal and earlier states and torques otherwise, so that
 * z_X = s + T z_U by forward substitution (T lower block triangular). Substituted, with
 * E = [T; I]:
 *
 *     minimise 1/2 z_U'H z_U + g'z_U + sum_j (1/2 He_j z_Ej^2 + ge_j z_Ej),
 *     H = E'PE, g = E'(P [s; 0] + q),
 *     subject to  cl_r <= C_r z_U + ce_r z_E[j(r)] <= cu_r      (the inequality rows of M)
 *
 * with C_r = M_rX T + M_rU and the bounds shifted by M_rX s; a row has at most one slack.
 * The rows are of three kinds: dense (a part in the states, or more than two torques:
 * the sinkage and slip rows), short (at most two torques, no slack: torque and torque
 * rate bounds) and slack bounds (no C). Dense rows with the same slack (slip above and
 * below) must have the same C up to the sign: they form one group, and C is stored once
 * per group, by columns (CT[j][g]).
 *
 * Interior point. Mehrotra's predictor-corrector method on the condensed QP: each side
 * (upper, lower) of a row gets a slack s >= 0 and a multiplier lambda >= 0; cold start
 * at z_U = z_E = 0 (the linearisation point), s = max(0.5, bound gap), lambda = 1, or
 * a warm start (settings.warm, after a solved QP): z = 0 and the last solution's s and
 * lambda, each at least 0.01 (the QP of the next RTI step is close to the last); one
 * common step length with fraction to the boundary 0.9995. Each iteration eliminates the
 * QP's slack variables z_E (their block of the Newton matrix is diagonal; the rows of a
 * group enter the Schur complement as one rank-one term whose coefficient is formed
 * without cancellation), factors the TRACOPT_MPC_N x TRACOPT_MPC_N Schur complement by
 * Cholesky once an iteration (the factor serves the predictor and the corrector solve).
 * It stops when the dual and primal residuals (infinity norms) and the complementarity
 * mu are all <= tol, in the scaled units of z. The iteration cap max_iter is
 * deterministic.
 *
 * The structure (which variables are states, the patterns of P and M) is checked once
 * by tracopt_dqp_init; the numbers change every step. The caller owns the tracopt_dqp
 * object (static or on its own stack): nothing is allocated.
 */
#ifndef TRACOPT_DQP_H
#define TRACOPT_DQP_H

#include "tracopt_mpc_data.h"

#define TRACOPT_DQP_NX TRACOPT_MPC_NXALL              /* states in z */
#define TRACOPT_DQP_NU TRACOPT_MPC_N                  /* torques in z */
#define TRACOPT_DQP_NE TRACOPT_MPC_NE                 /* slacks in z */
#define TRACOPT_DQP_NI (TRACOPT_MPC_NM - TRACOPT_MPC_NB)  /* inequality rows of M */

/* status codes */
#define TRACOPT_DQP_SOLVED 0        /* residuals and mu <= tol */
#define TRACOPT_DQP_MAX_ITER 1      /* max_iter iterations without reaching tol */
#define TRACOPT_DQP_NUMERICAL 2     /* a Cholesky pivot <= 0, a zero pivot, or a NaN */
#define TRACOPT_DQP_BAD_STRUCTURE 3 /* the QP is not of the structure above */

/* bounds with |value| >= TRACOPT_DQP_INFINITY are absent */
#define TRACOPT_DQP_INFINITY 1e20

typedef struct {
  double tol;    /* residuals and mu below tol (scaled units of z) */
  int max_iter;  /* deterministic cap on the iterations */
  int warm;      /* 1: start from the last solved QP's slacks and multipliers (if the
                    last solve succeeded; each at least 0.01), 0: the cold start */
} tracopt_dqp_settings;

typedef struct {
  /* structure, from tracopt_dqp_init */
  int kind[TRACOPT_MPC_NW];               /* 0 state, 1 torque, 2 slack */
  int pos[TRACOPT_MPC_NW];                /* index within its kind */
  int rowptr[TRACOPT_MPC_NM + 1];         /* M by rows: column, position in Mx */
  int rcol[TRACOPT_MPC_NNZ_M], ridx[TRACOPT_MPC_NNZ_M];
  int pivot[TRACOPT_MPC_NB];              /* position in Mx of row r's own state */
  int prow[TRACOPT_MPC_NW + 1];           /* P symmetric, by rows of X and U variables */
  int pcol[2 * TRACOPT_MPC_NNZ_P], pidx[2 * TRACOPT_MPC_NNZ_P];
  int hi_x[TRACOPT_DQP_NX];               /* T[i][j] = 0 for j >= hi_x[i] */
  int xorder[TRACOPT_DQP_NX];             /* the states by increasing hi_x */
  int xrank[TRACOPT_DQP_NX];              /* xorder[xrank[p]] = p */
  int xstart[TRACOPT_DQP_NU];             /* hi_x[xorder[k]] > j for k >= xstart[j] */
  int he_idx[TRACOPT_DQP_NE];             /* position in Px of a slack's diagonal, -1 */
  int xdiag[TRACOPT_DQP_NX];              /* position in Px of a state's diagonal if its row
                                             of P (X, U part) is only that, else -1 */
  /* rows (of M, minus NB): kind 0 dense (member of group row_group, C = +- C_g),
   * 1 short (C = sc0 e_sj0 + sc1 e_sj1), 2 slack bound; a slack coefficient ce */
  int row_kind[TRACOPT_DQP_NI], row_group[TRACOPT_DQP_NI], row_slack[TRACOPT_DQP_NI];
  int sj[TRACOPT_DQP_NI][2];
  int ng;                                 /* groups of dense rows, by increasing hi */
  int g_hi[TRACOPT_DQP_NI], g_row[TRACOPT_DQP_NI][2], g_slack[TRACOPT_DQP_NI];
  int gstart[TRACOPT_DQP_NU];             /* g_hi[g] > j for g >= gstart[j] */
  int g_same[TRACOPT_DQP_NI];             /* 1: the group's two rows have the same columns
                                             (slacks aside; the second row's C is then
                                             checked on its entries of M) */
  /* The rows as the interior point stores them, in blocks by kind (no index lists in
   * its loops): [0, ng) the first row of each group, [ng, 2 ng) its second row (a
   * padding row where a group has one: no sides, C = 0), then the short rows
   * [s0, s0 + n_short) and the slack bounds [b0, nr). rin[ri]: a row's place; slacks
   * are indexed 0 .. NE-1, and NE is a spare slot for rows and groups without one
   * (its D is 1, its coupling 0). */
  int nr, s0, b0, n_short, n_bound, rin[TRACOPT_DQP_NI];
  int gs[TRACOPT_DQP_NI];                 /* the slack of group g (NE: none) */
  int bs[TRACOPT_DQP_NI];                 /* the slack of bound row b0 + k */
  int regular;                            /* 1: gs[g] = g, bs[k] = k for all NE slacks */
  /* condensed QP, per step */
  double T[TRACOPT_DQP_NX][TRACOPT_DQP_NU], s[TRACOPT_DQP_NX];
  double Y[TRACOPT_DQP_NX][TRACOPT_DQP_NU];  /* (P E) by rows of the states (xdiag < 0) */
  double xw[TRACOPT_DQP_NX];              /* P_pp of the states with xdiag >= 0 */
  double H[TRACOPT_DQP_NU][TRACOPT_DQP_NU], g[TRACOPT_DQP_NU];  /* H: both triangles */
  double He[TRACOPT_DQP_NE + 1], ge[TRACOPT_DQP_NE + 1];
  double CT[TRACOPT_DQP_NU][TRACOPT_DQP_NI];  /* C of the groups, by columns */
  double Cg[TRACOPT_DQP_NI][TRACOPT_DQP_NU];  /* the same by rows (Cg[g][j] = CT[j][g]) */
  double sgn2[TRACOPT_DQP_NI];            /* C of row ng + g = sgn2[g] C_g (0: padding) */
  double sc[TRACOPT_DQP_NI][2];           /* the short rows' coefficients (by k) */
  /* both sides of every row (by place i): C_i y + su = bu (upper side, mask hu) and
   * -C_i y + sl = bl (lower side, mask hl); a missing side (mask 0) stays at slack 0.5,
   * multiplier 0; ce the row's slack coefficient (0 without a slack) */
  int n_sides, l0, l1;                   /* the lower sides are in [l0, l1) */
  double hu[2 * TRACOPT_DQP_NI], bu[2 * TRACOPT_DQP_NI], hl[2 * TRACOPT_DQP_NI];
  double bl[2 * TRACOPT_DQP_NI], ce[2 * TRACOPT_DQP_NI];
  /* iterates and work (by place) */
  double zu[TRACOPT_DQP_NU], ze[TRACOPT_DQP_NE + 1];
#define TRACOPT_DQP_ROWS_ (2 * TRACOPT_DQP_NI)
  double su[TRACOPT_DQP_ROWS_], sl[TRACOPT_DQP_ROWS_], lu[TRACOPT_DQP_ROWS_];
  double ll[TRACOPT_DQP_ROWS_], dsu[TRACOPT_DQP_ROWS_], dsl[TRACOPT_DQP_ROWS_];
  double dlu[TRACOPT_DQP_ROWS_], dll[TRACOPT_DQP_ROWS_], rpu[TRACOPT_DQP_ROWS_];
  double rpl[TRACOPT_DQP_ROWS_], rcu[TRACOPT_DQP_ROWS_], rcl[TRACOPT_DQP_ROWS_];
  double isu[TRACOPT_DQP_ROWS_], isl[TRACOPT_DQP_ROWS_], ilu[TRACOPT_DQP_ROWS_];
  double ill[TRACOPT_DQP_ROWS_], wr[TRACOPT_DQP_ROWS_], wr2[TRACOPT_DQP_ROWS_];
  double cy[TRACOPT_DQP_ROWS_], cdy[TRACOPT_DQP_ROWS_], psi[TRACOPT_DQP_ROWS_];
  double gv[TRACOPT_DQP_NI], gcoef[TRACOPT_DQP_NI], ga12[TRACOPT_DQP_NI];
  /* the Newton matrix, then its Cholesky factor R (R'R, R[i][j] for j >= i) */
  double L[TRACOPT_DQP_NU][TRACOPT_DQP_NU], Ldiag_inv[TRACOPT_DQP_NU];
  double D[TRACOPT_DQP_NE + 1], Dinv[TRACOPT_DQP_NE + 1], rd_u[TRACOPT_DQP_NU];
  double rd_e[TRACOPT_DQP_NE + 1];
  double dzu[TRACOPT_DQP_NU], dze[TRACOPT_DQP_NE + 1], be[TRACOPT_DQP_NE + 1];
  /* result */
  double z[TRACOPT_MPC_NW];               /* the solution of the sparse QP */
  int iter, status;
  int warm;                               /* the last solve succeeded (a warm start) */
  double res_d, res_p, mu;
} tracopt_dqp;

/* Check the structure and build the row maps. TRACOPT_DQP_SOLVED or _BAD_STRUCTURE. */
int tracopt_dqp_init(tracopt_dqp *q);
/* Condense one QP: Px (P's upper triangle, pattern tracopt_mpc_p_colptr/rowind), qv,
 * Mx (pattern tracopt_mpc_m_colptr/rowind), l, u. TRACOPT_DQP_SOLVED, or
 * _BAD_STRUCTURE if the rows of a group are not +- equal, or _NUMERICAL for a zero
 * pivot. */
int tracopt_dqp_condense(tracopt_dqp *q, const double *Px, const double *qv, const double *Mx,
                         const double *l, const double *u);
/* Solve the condensed QP and expand to q->z. Returns (and stores in q->status) the status. */
int tracopt_dqp_solve(tracopt_dqp *q, const tracopt_dqp_settings *set);

#endif
