/* Condensed dense QP and Mehrotra predictor-corrector interior point; see tracopt_dqp.h.
 * C99, no heap, no static state. */
#include "tracopt_dqp.h"

#include <math.h>
#include <string.h>

#define NU TRACOPT_DQP_NU
#define NX TRACOPT_DQP_NX
#define NE TRACOPT_DQP_NE
#define NI TRACOPT_DQP_NI
#define NB TRACOPT_MPC_NB
#define NM TRACOPT_MPC_NM
#define NW TRACOPT_MPC_NW
#define BIG TRACOPT_DQP_INFINITY
#define MAXN (NM > NW ? NM : NW)
/* the interior point's cold start (slacks at least SLACK0, multipliers 1) and fraction to
 * the boundary: 5 iterations a step in the stuck-risk and force-step loops, 6 (14 at
 * the soil switch) in soil-change, against 6, 6, 7 (18) with 1 and 0.995 (tol 1e-6) */
#define SLACK0 0.5
#define FRACTION 0.9995
/* the warm start (tracopt_dqp_settings.warm): the slacks and multipliers of the last
 * solved QP, each at least WARM_MIN; 2 iterations a step (a few 3-6) instead of 5 in the
 * three closed loops (table and quadrature forces) */
#define WARM_MIN 0.01
/* a warm-started solve not converged after WARM_ITER iterations restarts cold (the
 * iterations count on, against max_iter): 4 + 14 iterations at worst after the soil
 * switch of mpc-soil-change, against 14 cold and 29 warm without the restart */
#define WARM_ITER 4

enum { STATE = 0, TORQUE = 1, SLACK = 2 };
enum { DENSE = 0, SHORT = 1, BOUND = 2 };

/* the slack of group g and of bound row b0 + k; in the regular structure (q->regular:
 * slack g is group g's and bound row k's, tracopt_dqp_init) the index itself, a
 * test the compiler takes out of the loops (their contiguous versions vectorise) */
#define GS(g) (q->regular ? (g) : q->gs[g])
#define BS(k) (q->regular ? (k) : q->bs[k])

/* sum_{k0 <= k < n} a[k] b[k], in two partial sums (lanes of one vector: the
 * compiler vectorises it without reassociating) */
static double dot(const double *a, const double *b, int k0, int n) {
  double s[2] = {0, 0};
  int k;
  for (k = k0; k + 1 < n; k += 2) {
    s[0] += a[k] * b[k];
    s[1] += a[k + 1] * b[k + 1];
  }
  if (k < n) s[0] += a[k] * b[k];
  return s[0] + s[1];
}

/* max(0, max_k a[k]), k < n, in two lanes */
static double max_of(const double *a, int n) {
  double m[2] = {0, 0};
  int k;
  for (k = 0; k + 1 < n; k += 2) {
    m[0] = a[k] > m[0] ? a[k] : m[0];
    m[1] = a[k + 1] > m[1] ? a[k + 1] : m[1];
  }
  if (k < n && a[k] > m[0]) m[0] = a[k];
  return m[0] > m[1] ? m[0] : m[1];
}

/* sum_k a[k], k < n, in two lanes */
static double sum_of(const double *a, int n) {
  double s[2] = {0, 0};
  int k;
  for (k = 0; k + 1 < n; k += 2) {
    s[0] += a[k];
    s[1] += a[k + 1];
  }
  if (k < n) s[0] += a[k];
  return s[0] + s[1];
}

static int kinds_and_rows(tracopt_dqp *q) {
  int i, r, k, c, cnt[MAXN];
  for (i = 0; i < NW; ++i) q->kind[i] = -1;
  for (i = 0; i < NX; ++i) { q->kind[tracopt_mpc_x_index[i]] = STATE; q->pos[tracopt_mpc_x_index[i]] = i; }
  for (i = 0; i < NU; ++i) { q->kind[tracopt_mpc_u_index[i]] = TORQUE; q->pos[tracopt_mpc_u_index[i]] = i; }
  for (i = 0; i < NE; ++i) { q->kind[tracopt_mpc_e_index[i]] = SLACK; q->pos[tracopt_mpc_e_index[i]] = i; }
  for (i = 0; i < NW; ++i)
    if (q->kind[i] < 0) return 1;
  if (NB != NX) return 1;
  memset(cnt, 0, sizeof cnt);
  for (k = 0; k < TRACOPT_MPC_NNZ_M; ++k) cnt[tracopt_mpc_m_rowind[k]]++;
  q->rowptr[0] = 0;
  for (r = 0; r < NM; ++r) q->rowptr[r + 1] = q->rowptr[r] + cnt[r];
  memset(cnt, 0, sizeof cnt);
  for (c = 0; c < NW; ++c)
    for (k = tracopt_mpc_m_colptr[c]; k < tracopt_mpc_m_colptr[c + 1]; ++k) {
      r = tracopt_mpc_m_rowind[k];
      q->rcol[q->rowptr[r] + cnt[r]] = c;
      q->ridx[q->rowptr[r] + cnt[r]] = k;
      cnt[r]++;
    }
  return 0;
}

/* equalities: row r defines the state of position r from earlier states and torques */
static int equalities(tracopt_dqp *q) {
  int r, k, c, i, j;
  for (r = 0; r < NB; ++r) {
    int hi = 0;
    q->pivot[r] = -1;
    for (k = q->rowptr[r]; k < q->rowptr[r + 1]; ++k) {
      c = q->rcol[k];
      if (q->kind[c] == STATE && q->pos[c] == r) {
        q->pivot[r] = q->ridx[k];
      } else if (q->kind[c] == STATE) {
        if (q->pos[c] > r) return 1;
        if (q->hi_x[q->pos[c]] > hi) hi = q->hi_x[q->pos[c]];
      } else if (q->kind[c] == TORQUE) {
        if (q->pos[c] + 1 > hi) hi = q->pos[c] + 1;
      } else {
        return 1;
      }
    }
    if (q->pivot[r] < 0) return 1;
    q->hi_x[r] = hi;
  }
  for (i = 0; i < NX; ++i) {  /* the states by increasing hi_x (insertion, stable) */
    j = i;
    while (j > 0 && q->hi_x[q->xorder[j - 1]] > q->hi_x[i]) { q->xorder[j] = q->xorder[j - 1]; --j; }
    q->xorder[j] = i;
  }
  for (k = 0; k < NX; ++k) q->xrank[q->xorder[k]] = k;
  for (j = 0, k = 0; j < NU; ++j) {
    while (k < NX && q->hi_x[q->xorder[k]] <= j) ++k;
    q->xstart[j] = k;
  }
  return 0;
}

/* inequalities: kinds, the groups of dense rows (by increasing hi) */
static int inequalities(tracopt_dqp *q) {
  int r, k, c, j, g, ri, first[NE], order[NI], hi_of[NI];
  for (j = 0; j < NE; ++j) first[j] = -1;
  q->ng = 0;
  for (r = NB; r < NM; ++r) {
    int hi = 0, torques = 0, states = 0;
    ri = r - NB;
    q->row_slack[ri] = -1;
    q->row_group[ri] = -1;
    q->sj[ri][0] = q->sj[ri][1] = -1;
    for (k = q->rowptr[r]; k < q->rowptr[r + 1]; ++k) {
      c = q->rcol[k];
      if (q->kind[c] == STATE) {
        states++;
        if (q->hi_x[q->pos[c]] > hi) hi = q->hi_x[q->pos[c]];
      } else if (q->kind[c] == TORQUE) {
        if (torques < 2) q->sj[ri][torques] = q->pos[c];
        torques++;
        if (q->pos[c] + 1 > hi) hi = q->pos[c] + 1;
      } else {
        if (q->row_slack[ri] >= 0) return 1;  /* two slacks in a row */
        q->row_slack[ri] = q->pos[c];
      }
    }
    hi_of[ri] = hi;
    if (states == 0 && torques == 0) {
      if (q->row_slack[ri] < 0) return 1;  /* a row without variables */
      q->row_kind[ri] = BOUND;
    } else if (states == 0 && torques <= 2 && q->row_slack[ri] < 0) {
      q->row_kind[ri] = SHORT;
      if (q->sj[ri][1] < 0) q->sj[ri][1] = q->sj[ri][0];  /* coefficient 0 (condense) */
    } else {
      q->row_kind[ri] = DENSE;
      j = q->row_slack[ri];
      if (j >= 0 && first[j] >= 0) {  /* the second row of the slack's group */
        g = first[j];
        if (q->g_row[g][1] >= 0 || hi_of[q->g_row[g][0]] != hi) return 1;
        q->g_row[g][1] = ri;
      } else {
        g = q->ng++;
        q->g_row[g][0] = ri;
        q->g_row[g][1] = -1;
        q->g_slack[g] = j;
        q->g_hi[g] = hi;
        if (j >= 0) first[j] = g;
      }
    }
  }
  /* the groups by increasing hi (insertion, stable), then the maps */
  for (g = 0; g < q->ng; ++g) {
    j = g;
    while (j > 0 && q->g_hi[order[j - 1]] > q->g_hi[g]) { order[j] = order[j - 1]; --j; }
    order[j] = g;
  }
  {
    int hi[NI], rows[NI][2], slack[NI];
    for (g = 0; g < q->ng; ++g) {
      hi[g] = q->g_hi[order[g]];
      rows[g][0] = q->g_row[order[g]][0];
      rows[g][1] = q->g_row[order[g]][1];
      slack[g] = q->g_slack[order[g]];
    }
    for (g = 0; g < q->ng; ++g) {
      q->g_hi[g] = hi[g];
      q->g_row[g][0] = rows[g][0];
      q->g_row[g][1] = rows[g][1];
      q->g_slack[g] = slack[g];
      q->row_group[rows[g][0]] = g;
      if (rows[g][1] >= 0) q->row_group[rows[g][1]] = g;
    }
  }
  for (j = 0, g = 0; j < NU; ++j) {
    while (g < q->ng && q->g_hi[g] <= j) ++g;
    q->gstart[j] = g;
  }
  for (g = 0; g < q->ng; ++g) {  /* two rows with the same columns (slacks aside) */
    const int r0 = q->g_row[g][0] + NB, r1 = q->g_row[g][1] + NB;
    int k0, k1, same = q->g_row[g][1] >= 0;
    for (k0 = q->rowptr[r0], k1 = q->rowptr[r1]; same; ++k0, ++k1) {
      while (k0 < q->rowptr[r0 + 1] && q->kind[q->rcol[k0]] == SLACK) ++k0;
      while (k1 < q->rowptr[r1 + 1] && q->kind[q->rcol[k1]] == SLACK) ++k1;
      if (k0 == q->rowptr[r0 + 1] || k1 == q->rowptr[r1 + 1]) {
        same = k0 == q->rowptr[r0 + 1] && k1 == q->rowptr[r1 + 1];
        break;
      }
      same = q->rcol[k0] == q->rcol[k1];
    }
    q->g_same[g] = same;
  }
  {  /* the places of the rows (tracopt_dqp.h), the short rows' torques by place */
    int sj[NI][2], ns = 0, nb = 0;
    for (g = 0; g < q->ng; ++g) {
      q->rin[q->g_row[g][0]] = g;
      if (q->g_row[g][1] >= 0) q->rin[q->g_row[g][1]] = q->ng + g;
      q->gs[g] = q->g_slack[g] >= 0 ? q->g_slack[g] : NE;
    }
    for (ri = 0; ri < NI; ++ri)
      if (q->row_kind[ri] == SHORT) {
        sj[ns][0] = q->sj[ri][0];
        sj[ns][1] = q->sj[ri][1];
        q->rin[ri] = 2 * q->ng + ns++;
      }
    for (ri = 0; ri < NI; ++ri)
      if (q->row_kind[ri] == BOUND) {
        q->bs[nb] = q->row_slack[ri];
        q->rin[ri] = 2 * q->ng + ns + nb++;
      }
    memcpy(q->sj, sj, sizeof sj);
    q->n_short = ns;
    q->n_bound = nb;
    q->s0 = 2 * q->ng;
    q->b0 = q->s0 + ns;
    q->nr = q->b0 + nb;
  }
  return 0;
}

/* P by rows of the X, U variables (both triangles); slacks on the diagonal only */
static int hessian_rows(tracopt_dqp *q) {
  int j, k, c, r, a, cnt[NW];
  for (j = 0; j < NE; ++j) q->he_idx[j] = -1;
  memset(cnt, 0, sizeof cnt);
  for (c = 0; c < NW; ++c)
    for (k = tracopt_mpc_p_colptr[c]; k < tracopt_mpc_p_colptr[c + 1]; ++k) {
      r = tracopt_mpc_p_rowind[k];
      if (r > c) return 1;  /* not the upper triangle */
      if (q->kind[r] == SLACK || q->kind[c] == SLACK) {
        if (r != c) return 1;
        q->he_idx[q->pos[c]] = k;
        continue;
      }
      cnt[r]++;
      if (r != c) cnt[c]++;
    }
  q->prow[0] = 0;
  for (a = 0; a < NW; ++a) q->prow[a + 1] = q->prow[a] + cnt[a];
  memset(cnt, 0, sizeof cnt);
  for (c = 0; c < NW; ++c)
    for (k = tracopt_mpc_p_colptr[c]; k < tracopt_mpc_p_colptr[c + 1]; ++k) {
      r = tracopt_mpc_p_rowind[k];
      if (q->kind[r] == SLACK || q->kind[c] == SLACK) continue;
      q->pcol[q->prow[r] + cnt[r]] = c;
      q->pidx[q->prow[r] + cnt[r]++] = k;
      if (r != c) {
        q->pcol[q->prow[c] + cnt[c]] = r;
        q->pidx[q->prow[c] + cnt[c]++] = k;
      }
    }
  for (a = 0; a < NW; ++a)  /* the states whose row of P is their diagonal only */
    if (q->kind[a] == STATE) {
      const int only = q->prow[a + 1] - q->prow[a] == 1 && q->pcol[q->prow[a]] == a;
      q->xdiag[q->pos[a]] = only ? q->pidx[q->prow[a]] : -1;
    }
  return 0;
}

int tracopt_dqp_init(tracopt_dqp *q) {
  int k;
  memset(q, 0, sizeof *q);
  if (kinds_and_rows(q) || equalities(q) || inequalities(q) || hessian_rows(q))
    return TRACOPT_DQP_BAD_STRUCTURE;
  q->regular = q->ng == NE && q->n_bound == NE;
  for (k = 0; k < q->ng && q->regular; ++k) q->regular = q->gs[k] == k;
  for (k = 0; k < q->n_bound && q->regular; ++k) q->regular = q->bs[k] == k;
#ifdef TRACOPT_DQP_GENERIC
  q->regular = 0;  /* the index lists always (tests: the same results) */
#endif
  return TRACOPT_DQP_SOLVED;
}

int tracopt_dqp_condense(tracopt_dqp *q, const double *Px, const double *qv, const double *Mx,
                         const double *l, const double *u) {
  int r, k, c, i, j, a;
  double y[NU], tx[NX];
  /* 1. states: z_X = s + T z_U by forward substitution on the equality rows */
  for (r = 0; r < NB; ++r) {
    double piv = Mx[q->pivot[r]], acc = l[r], inv;
    double *restrict Tr = q->T[r];
    const int hr = q->hi_x[r];
    const double *Ts[3];
    double vs[3];
    int ns = 0;
    if (!(fabs(piv) > 0)) return TRACOPT_DQP_NUMERICAL;
    for (j = 0; j < hr; ++j) Tr[j] = 0;
    /* the states' part by three at a time (one pass over Tr; T_p[j] = 0 for j >= hi_x[p]
     * and hi_x[p] <= hr: zeros from init) */
    for (k = q->rowptr[r]; k < q->rowptr[r + 1]; ++k) {
      const double v = Mx[q->ridx[k]];
      if (q->ridx[k] == q->pivot[r]) continue;
      c = q->rcol[k];
      if (q->kind[c] == STATE) {
        const int p = q->pos[c];
        acc -= v * q->s[p];
        Ts[ns] = q->T[p];
        vs[ns++] = v;
        if (ns == 3) {
          const double *restrict T0 = Ts[0], *restrict T1 = Ts[1], *restrict T2 = Ts[2];
          for (j = 0; j < hr; ++j) Tr[j] -= (vs[0] * T0[j] + vs[1] * T1[j]) + vs[2] * T2[j];
          ns = 0;
        }
      } else {
        Tr[q->pos[c]] -= v;
      }
    }
    for (i = 0; i < ns; ++i) {
      const double *restrict T0 = Ts[i];
      for (j = 0; j < hr; ++j) Tr[j] -= vs[i] * T0[j];
    }
    inv = 1.0 / piv;
    q->s[r] = acc * inv;
    for (j = 0; j < hr; ++j) Tr[j] *= inv;
  }
  /* 2. cost: H = E'PE (lower triangle), g = E't with t = P [s; 0] + q. The torque rows
   * of E'PE directly; the state rows Y = (P E) by rows of the states, then
   * H += T_p' Y_p, g += t_p T_p by runs of states with the same hi_x (rank-three
   * updates along the rows of H; T_p[j] = 0 for j >= hi_x[p]) */
  memset(q->H, 0, sizeof q->H);
  memset(q->g, 0, sizeof q->g);
  for (a = 0; a < NW; ++a) {
    int len = 0;
    double ta;
    if (q->kind[a] == SLACK) continue;
    ta = qv[a];
    if (q->kind[a] == STATE && q->xdiag[q->pos[a]] >= 0) {  /* (P E)_a = P_aa T_a */
      const int p = q->pos[a];
      const double v = Px[q->xdiag[p]];
      q->xw[p] = v;
      tx[p] = ta + v * q->s[p];
      continue;
    }
    memset(y, 0, sizeof y);
    for (k = q->prow[a]; k < q->prow[a + 1]; ++k) {  /* y = (P E)_a, ta = t_a */
      const double v = Px[q->pidx[k]];
      c = q->pcol[k];
      if (q->kind[c] == STATE) {
        const int p = q->pos[c], hp = q->hi_x[p];
        const double *Tp = q->T[p];
        ta += v * q->s[p];
        for (j = 0; j < hp; ++j) y[j] += v * Tp[j];
        if (hp > len) len = hp;
      } else {
        y[q->pos[c]] += v;
        if (q->pos[c] + 1 > len) len = q->pos[c] + 1;
      }
    }
    if (q->kind[a] == STATE) {
      const int p = q->pos[a];
      memcpy(q->Y[p], y, sizeof y);
      tx[p] = ta;
    } else {
      const int p = q->pos[a];
      const int m = p < len - 1 ? p : len - 1;
      q->g[p] += ta;
      for (j = 0; j <= m; ++j) q->H[p][j] += y[j];
    }
  }
  /* (Y_p = P_pp T_p for the states with xdiag >= 0: T_p, weight P_pp) */
#define Y_OF(p) (q->xdiag[p] >= 0 ? q->T[p] : q->Y[p])
#define W_OF(p) (q->xdiag[p] >= 0 ? q->xw[p] : 1.0)
  for (k = 0; k < NX;) {
    const int p0 = q->xorder[k], hp = q->hi_x[p0];
    const double *T0 = q->T[p0], *Y0 = Y_OF(p0), w0 = W_OF(p0);
    if (k + 2 < NX && q->hi_x[q->xorder[k + 2]] == hp) {  /* three states */
      const int p1 = q->xorder[k + 1], p2 = q->xorder[k + 2];
      const double *T1 = q->T[p1], *T2 = q->T[p2], *Y1 = Y_OF(p1), *Y2 = Y_OF(p2);
      const double t0 = tx[p0], t1 = tx[p1], t2 = tx[p2], w1 = W_OF(p1), w2 = W_OF(p2);
      for (i = 0; i < hp; ++i) {
        double *restrict Hi = q->H[i];
        const double a0 = T0[i], a1 = T1[i], a2 = T2[i];
        const double b0 = a0 * w0, b1 = a1 * w1, b2 = a2 * w2;
        for (j = 0; j <= i; ++j) Hi[j] += (b0 * Y0[j] + b1 * Y1[j]) + b2 * Y2[j];
        q->g[i] += (t0 * a0 + t1 * a1) + t2 * a2;
      }
      k += 3;
    } else {
      const double t0 = tx[p0];
      for (i = 0; i < hp; ++i) {
        double *restrict Hi = q->H[i];
        const double a0 = T0[i], b0 = a0 * w0;
        for (j = 0; j <= i; ++j) Hi[j] += b0 * Y0[j];
        q->g[i] += t0 * a0;
      }
      k += 1;
    }
  }
#undef Y_OF
#undef W_OF
  for (i = 0; i < NU; ++i)  /* the upper triangle of H */
    for (j = i + 1; j < NU; ++j) q->H[i][j] = q->H[j][i];
  for (j = 0; j < NE; ++j) {
    q->He[j] = q->he_idx[j] >= 0 ? Px[q->he_idx[j]] : 0;
    q->ge[j] = qv[tracopt_mpc_e_index[j]];
  }
  q->He[NE] = 1;  /* the spare slot: D = 1 */
  q->ge[NE] = 0;
  /* 3. inequality rows: C_r = M_rX T + M_rU, bounds shifted by M_rX s; the sides */
  q->n_sides = 0;
  q->l0 = q->nr;
  q->l1 = 0;
  for (r = NB; r < NM; ++r) {
    const int ri = r - NB, kind = q->row_kind[ri], gr = q->row_group[ri], pl = q->rin[ri];
    double off = 0;
    q->ce[pl] = 0;
    if (kind == DENSE && q->g_row[gr][0] != ri && q->g_same[gr]) {
      /* a second row with the first's pattern (init): C = +- the first's C exactly if
       * its entries are +- the first's (C = M_X T + M_U is linear in them) */
      const int r1 = q->g_row[gr][0] + NB;
      int k1;
      double sg = 0, scale = 0;
      for (k = q->rowptr[r], k1 = q->rowptr[r1]; k < q->rowptr[r + 1]; ++k) {
        const double v = Mx[q->ridx[k]];
        c = q->rcol[k];
        if (q->kind[c] == SLACK) { q->ce[pl] = v; continue; }
        if (q->kind[c] == STATE) off += v * q->s[q->pos[c]];
        while (q->kind[q->rcol[k1]] == SLACK) ++k1;
        if (fabs(Mx[q->ridx[k1]]) > scale) { scale = fabs(Mx[q->ridx[k1]]); sg = v / Mx[q->ridx[k1]]; }
        ++k1;
      }
      sg = sg < 0 ? -1.0 : 1.0;
      for (k = q->rowptr[r], k1 = q->rowptr[r1]; k < q->rowptr[r + 1]; ++k) {
        if (q->kind[q->rcol[k]] == SLACK) continue;
        while (q->kind[q->rcol[k1]] == SLACK) ++k1;
        if (fabs(Mx[q->ridx[k]] - sg * Mx[q->ridx[k1]]) > 1e-12 * scale)
          return TRACOPT_DQP_BAD_STRUCTURE;
        ++k1;
      }
      q->sgn2[gr] = sg;
    } else if (kind == DENSE) {
      const int hi = q->g_hi[gr];
      for (j = 0; j < hi; ++j) y[j] = 0;
      for (k = q->rowptr[r]; k < q->rowptr[r + 1]; ++k) {
        const double v = Mx[q->ridx[k]];
        c = q->rcol[k];
        if (q->kind[c] == STATE) {
          const int p = q->pos[c], hp = q->hi_x[p];
          const double *Tp = q->T[p];
          off += v * q->s[p];
          for (j = 0; j < hp; ++j) y[j] += v * Tp[j];
        } else if (q->kind[c] == TORQUE) {
          y[q->pos[c]] += v;
        } else {
          q->ce[pl] = v;
        }
      }
      if (q->g_row[gr][0] == ri) {  /* the group's C */
        for (j = 0; j < hi; ++j) q->CT[j][gr] = q->Cg[gr][j] = y[j];
      } else {  /* a second row: the same C up to the sign */
        double sg = 0, scale = 0;
        const double *Cg = q->Cg[gr];
        for (j = 0; j < hi; ++j)
          if (fabs(Cg[j]) > scale) { scale = fabs(Cg[j]); sg = y[j] / Cg[j]; }
        sg = sg < 0 ? -1.0 : 1.0;
        for (j = 0; j < hi; ++j)
          if (fabs(y[j] - sg * Cg[j]) > 1e-12 * scale) return TRACOPT_DQP_BAD_STRUCTURE;
        q->sgn2[gr] = sg;
      }
    } else {
      double *sc = q->sc[pl - q->s0];
      if (kind == SHORT) sc[0] = sc[1] = 0;
      for (k = q->rowptr[r], i = 0; k < q->rowptr[r + 1]; ++k) {
        c = q->rcol[k];
        if (q->kind[c] == TORQUE) sc[i++] = Mx[q->ridx[k]];
        else q->ce[pl] = Mx[q->ridx[k]];
      }
    }
    q->hu[pl] = u[r] < BIG ? 1.0 : 0.0;
    q->bu[pl] = u[r] < BIG ? u[r] - off : 0;
    q->hl[pl] = l[r] > -BIG ? 1.0 : 0.0;
    q->bl[pl] = l[r] > -BIG ? off - l[r] : 0;
    q->n_sides += (u[r] < BIG) + (l[r] > -BIG);
    if (l[r] > -BIG && pl < q->l0) q->l0 = pl;
    if (l[r] > -BIG && pl >= q->l1) q->l1 = pl + 1;
  }
  if (q->l1 < q->l0) q->l0 = q->l1 = 0;
  return TRACOPT_DQP_SOLVED;
}

/* acc[j] += sum_g C_g[j] v[g] (sign -1: -=); by the rows of the groups (axpy, the
 * compiler vectorises it), C_g[j] = 0 for j >= g_hi[g] (zeros from init) */
static void ct_times(const tracopt_dqp *q, const double *v, double *restrict acc,
                     double sign) {
  int j, g;
  for (g = 0; g + 3 < q->ng; g += 4) {  /* four groups a pass (sorted by hi) */
    const double *restrict c0 = q->Cg[g], *restrict c1 = q->Cg[g + 1];
    const double *restrict c2 = q->Cg[g + 2], *restrict c3 = q->Cg[g + 3];
    const double t0 = sign * v[g], t1 = sign * v[g + 1], t2 = sign * v[g + 2];
    const double t3 = sign * v[g + 3];
    const int hi = q->g_hi[g + 3];
    for (j = 0; j < hi; ++j) acc[j] += (t0 * c0[j] + t1 * c1[j]) + (t2 * c2[j] + t3 * c3[j]);
  }
  for (; g < q->ng; ++g) {
    const double *restrict row = q->Cg[g], t = sign * v[g];
    const int hi = q->g_hi[g];
    for (j = 0; j < hi; ++j) acc[j] += t * row[j];
  }
}

/* out[g] = sum_j CT[j][g] y[j]; four columns j a pass (CT[j][g] = 0 for g < gstart[j],
 * zeros from init) */
static void c_times(const tracopt_dqp *q, const double *y, double *restrict out) {
  int j, g;
  const int ng = q->ng;
  for (g = 0; g < ng; ++g) out[g] = 0;
  for (j = 0; j + 3 < NU; j += 4) {
    const double *restrict c0 = q->CT[j], *restrict c1 = q->CT[j + 1];
    const double *restrict c2 = q->CT[j + 2], *restrict c3 = q->CT[j + 3];
    const double y0 = y[j], y1 = y[j + 1], y2 = y[j + 2], y3 = y[j + 3];
    for (g = q->gstart[j]; g < ng; ++g)
      out[g] += (c0[g] * y0 + c1[g] * y1) + (c2[g] * y2 + c3[g] * y3);
  }
  for (; j < NU; ++j) {
    const double *restrict row = q->CT[j], yj = y[j];
    for (g = q->gstart[j]; g < ng; ++g) out[g] += row[g] * yj;
  }
}

/* pivot k of the Cholesky factorisation: R[k][k] = sqrt(S[k][k]), the rest of row k
 * scaled; 0 ok, 1 not positive definite */
static int chol_pivot(double *Sk, int k, double *dinv) {
  int i;
  double d = Sk[k], inv;
  if (!(d > 0)) return 1;
  d = sqrt(d);
  inv = 1.0 / d;
  Sk[k] = d;
  dinv[k] = inv;
  for (i = k + 1; i < NU; ++i) Sk[i] *= inv;
  return 0;
}

/* Cholesky S = R'R in place, R upper triangular (S and R in the upper triangle, by
 * rows): right-looking, four pivots at a time (rank-four updates, axpys along the rows;
 * the rest two and one at a time);
 * inverse pivots in dinv. 0 ok, 1 not positive definite */
static int cholesky(double S[NU][NU], double *dinv) {
  int i, j, k;
  for (k = 0; k + 3 < NU; k += 4) {  /* four pivots, then a rank-four update */
    double *restrict S0 = S[k], *restrict S1 = S[k + 1];
    double *restrict S2 = S[k + 2], *restrict S3 = S[k + 3];
    if (chol_pivot(S0, k, dinv)) return 1;
    for (i = k + 1; i < NU; ++i) S1[i] -= S0[k + 1] * S0[i];
    if (chol_pivot(S1, k + 1, dinv)) return 1;
    for (i = k + 2; i < NU; ++i) S2[i] -= S0[k + 2] * S0[i] + S1[k + 2] * S1[i];
    if (chol_pivot(S2, k + 2, dinv)) return 1;
    for (i = k + 3; i < NU; ++i)
      S3[i] -= (S0[k + 3] * S0[i] + S1[k + 3] * S1[i]) + S2[k + 3] * S2[i];
    if (chol_pivot(S3, k + 3, dinv)) return 1;
    for (j = k + 4; j < NU; ++j) {
      double *restrict Sj = S[j];
      const double t0 = S0[j], t1 = S1[j], t2 = S2[j], t3 = S3[j];
      for (i = j; i < NU; ++i) Sj[i] -= (t0 * S0[i] + t1 * S1[i]) + (t2 * S2[i] + t3 * S3[i]);
    }
  }
  for (; k + 1 < NU; k += 2) {
    double *restrict S0 = S[k], *restrict S1 = S[k + 1];
    if (chol_pivot(S0, k, dinv)) return 1;
    for (i = k + 1; i < NU; ++i) S1[i] -= S0[k + 1] * S0[i];
    if (chol_pivot(S1, k + 1, dinv)) return 1;
    for (j = k + 2; j < NU; ++j) {
      double *restrict Sj = S[j];
      const double t0 = S0[j], t1 = S1[j];
      for (i = j; i < NU; ++i) Sj[i] -= t0 * S0[i] + t1 * S1[i];
    }
  }
  if (k < NU && chol_pivot(S[k], k, dinv)) return 1;
  return 0;
}

/* x := (R'R)^-1 x with the factor of cholesky */
static void chol_solve(const tracopt_dqp *q, double *x) {
  int i, k;
  for (k = 0; k < NU; ++k) {  /* R'y = x: by columns of R' (axpy) */
    const double *Rk = q->L[k], v = x[k] * q->Ldiag_inv[k];
    x[k] = v;
    for (i = k + 1; i < NU; ++i) x[i] -= v * Rk[i];
  }
  for (k = NU - 1; k >= 0; --k)  /* R x = y: by rows of R */
    x[k] = (x[k] - dot(q->L[k], x, k + 1, NU)) * q->Ldiag_inv[k];
}

/* Newton direction for the complementarity residuals rcu, rcl: the predictor's
 * (corrector 0: rc = s l) or the corrector's (rc = s l + ds dl - smu, with the
 * predictor's steps ds, dl); the largest step in (0, amax] to the boundary of the
 * sides (returned) */
static double direction(tracopt_dqp *q, double amax, int corrector, double smu) {
  int i, j, k, g;
  const int ng = q->ng, nr = q->nr, s0 = q->s0, b0 = q->b0, l0 = q->l0, l1 = q->l1;
  double bu[NU], m;
  for (i = 0; i < nr; ++i) {
    const double rc = corrector
        ? q->hu[i] * (q->su[i] * q->lu[i] + q->dsu[i] * q->dlu[i] - smu)
        : q->su[i] * q->lu[i];
    q->rcu[i] = rc;
    q->psi[i] = (q->lu[i] * q->rpu[i] - rc) * q->isu[i];
  }
  for (i = l0; i < l1; ++i) {
    const double rc = corrector
        ? q->hl[i] * (q->sl[i] * q->ll[i] + q->dsl[i] * q->dll[i] - smu)
        : q->sl[i] * q->ll[i];
    q->rcl[i] = rc;
    q->psi[i] -= (q->ll[i] * q->rpl[i] - rc) * q->isl[i];
  }
  for (j = 0; j <= NE; ++j) q->be[j] = -q->rd_e[j];
  for (k = 0; k < q->n_bound; ++k) q->be[BS(k)] -= q->ce[b0 + k] * q->psi[b0 + k];
  for (g = 0; g < ng; ++g) {  /* the rows of the group, the slack block eliminated */
    const int js = GS(g);
    const double be = q->be[js] - (q->ce[g] * q->psi[g] + q->ce[ng + g] * q->psi[ng + g]);
    q->be[js] = be;
    q->gv[g] = q->psi[g] + q->sgn2[g] * q->psi[ng + g] + q->ga12[g] * be * q->Dinv[js];
  }
  for (j = 0; j < NU; ++j) bu[j] = -q->rd_u[j];
  for (k = 0; k < q->n_short; ++k) {
    const double p = q->psi[s0 + k];
    bu[q->sj[k][0]] -= q->sc[k][0] * p;
    bu[q->sj[k][1]] -= q->sc[k][1] * p;
  }
  ct_times(q, q->gv, bu, -1.0);
  chol_solve(q, bu);
  memcpy(q->dzu, bu, sizeof bu);
  c_times(q, q->dzu, q->gv);  /* C_g dzu */
  for (j = 0; j <= NE; ++j) q->dze[j] = q->be[j] * q->Dinv[j];
  for (g = 0; g < ng; ++g) {
    const int js = GS(g);
    const double dz = (q->be[js] - q->ga12[g] * q->gv[g]) * q->Dinv[js];
    q->dze[js] = dz;
    q->cdy[g] = q->gv[g] + q->ce[g] * dz;
    q->cdy[ng + g] = q->sgn2[g] * q->gv[g] + q->ce[ng + g] * dz;
  }
  for (k = 0; k < q->n_short; ++k)
    q->cdy[s0 + k] = q->sc[k][0] * q->dzu[q->sj[k][0]] + q->sc[k][1] * q->dzu[q->sj[k][1]];
  for (k = 0; k < q->n_bound; ++k) q->cdy[b0 + k] = q->ce[b0 + k] * q->dze[BS(k)];
  /* the sides' steps; the largest ratio -d/v of a decreasing slack or multiplier v
   * (masked sides: d = 0) */
  for (i = 0; i < nr; ++i) {
    const double dsu = q->hu[i] * (-q->rpu[i] - q->cdy[i]);
    const double dlu = (-q->rcu[i] - q->lu[i] * dsu) * q->isu[i];
    const double t1 = -dsu * q->isu[i], t2 = -dlu * q->ilu[i];
    q->dsu[i] = dsu;
    q->dlu[i] = dlu;
    q->wr2[i] = t1 > t2 ? t1 : t2;
  }
  for (i = l0; i < l1; ++i) {
    const double dsl = q->hl[i] * (-q->rpl[i] + q->cdy[i]);
    const double dll = (-q->rcl[i] - q->ll[i] * dsl) * q->isl[i];
    const double t3 = -dsl * q->isl[i], t4 = -dll * q->ill[i], t34 = t3 > t4 ? t3 : t4;
    q->dsl[i] = dsl;
    q->dll[i] = dll;
    q->wr2[i] = t34 > q->wr2[i] ? t34 : q->wr2[i];
  }
  m = max_of(q->wr2, nr);
  return m * amax > 1 ? 1.0 / m : amax;
}

/* the Newton matrix L = H + sum_g coef_g C_g C_g' + short rows, slacks eliminated */
static void newton_matrix(tracopt_dqp *q) {
  int i, j, k, g, a, b;
  const int ng = q->ng, nr = q->nr, s0 = q->s0, b0 = q->b0;
  double *w = q->wr;
  for (i = 0; i < nr; ++i) {
    const double isu = 1.0 / q->su[i];
    q->isu[i] = isu;
    q->ilu[i] = q->hu[i] / (q->lu[i] + (1.0 - q->hu[i]));  /* 1/lu, 0 where masked */
    w[i] = q->lu[i] * isu;
  }
  for (i = q->l0; i < q->l1; ++i) {
    const double isl = 1.0 / q->sl[i];
    q->isl[i] = isl;
    q->ill[i] = q->hl[i] / (q->ll[i] + (1.0 - q->hl[i]));
    w[i] += q->ll[i] * isl;
  }
  for (j = 0; j <= NE; ++j) q->D[j] = q->He[j];
  for (k = 0; k < q->n_bound; ++k) {  /* D_j without the dense rows of slack j */
    i = b0 + k;
    q->D[BS(k)] += w[i] * q->ce[i] * q->ce[i];
  }
  for (g = 0; g < ng; ++g) {
    const int js = GS(g);
    const double w1 = w[g], w2 = w[ng + g];
    const double c1 = q->ce[g], c2 = q->sgn2[g] * q->ce[ng + g];
    const double dr = q->D[js], d = dr + w1 * c1 * c1 + w2 * c2 * c2;
    q->D[js] = d;
    q->ga12[g] = w1 * c1 + w2 * c2;
    /* (w1 + w2) - a12^2 / D = [(w1 + w2) dr + w1 w2 (c1 - c2)^2] / D, no cancellation
     * (without a slack: the spare slot, dr = D = 1, c1 = c2 = 0: w1 + w2) */
    q->gcoef[g] = ((w1 + w2) * dr + w1 * w2 * (c1 - c2) * (c1 - c2)) / d;
  }
  for (j = 0; j <= NE; ++j) q->Dinv[j] = 1.0 / q->D[j];
  memcpy(q->L, q->H, sizeof q->L);  /* upper triangle used */
  /* + coef_g C_g C_g', four groups at a time (rank-four updates of the rows): the
   * groups are sorted by hi and C_g[j] = 0 for j >= hi_g, so the last one's hi serves */
  for (g = 0; g + 3 < ng; g += 4) {
    const int hi = q->g_hi[g + 3];
    const double *restrict c0 = q->Cg[g], *restrict c1 = q->Cg[g + 1];
    const double *restrict c2 = q->Cg[g + 2], *restrict c3 = q->Cg[g + 3];
    const double k0 = q->gcoef[g], k1 = q->gcoef[g + 1], k2 = q->gcoef[g + 2];
    const double k3 = q->gcoef[g + 3];
    for (b = 0; b < hi; ++b) {
      double *restrict Lb = q->L[b];
      const double t0 = k0 * c0[b], t1 = k1 * c1[b], t2 = k2 * c2[b], t3 = k3 * c3[b];
      for (a = b; a < hi; ++a) Lb[a] += (t0 * c0[a] + t1 * c1[a]) + (t2 * c2[a] + t3 * c3[a]);
    }
  }
  for (; g < ng; ++g) {
    const int hi = q->g_hi[g];
    const double *restrict c0 = q->Cg[g], k0 = q->gcoef[g];
    for (b = 0; b < hi; ++b) {
      double *restrict Lb = q->L[b];
      const double t0 = k0 * c0[b];
      for (a = b; a < hi; ++a) Lb[a] += t0 * c0[a];
    }
  }
  for (k = 0; k < q->n_short; ++k) {
    const int j0 = q->sj[k][0], j1 = q->sj[k][1];
    const double c0 = q->sc[k][0], c1 = q->sc[k][1], wk = w[s0 + k];
    q->L[j0][j0] += wk * c0 * c0;
    q->L[j1][j1] += wk * c1 * c1;
    if (j0 < j1) q->L[j0][j1] += wk * c0 * c1;
    else if (j1 < j0) q->L[j1][j0] += wk * c0 * c1;
  }
}

/* (step 1) the rows' step alpha: cy, s, lambda; then their residuals: rpu, rpl, the
 * largest |rp| a row (wr2), s'lambda a row (psi), lambda_u - lambda_l (lr) */
static void update_rows(tracopt_dqp *q, int step, double alpha, double *lr) {
  int i;
  const int nr = q->nr, l0 = q->l0, l1 = q->l1;
  for (i = 0; i < nr; ++i) {
    double pu;
    if (step) {
      q->cy[i] += alpha * q->cdy[i];
      q->su[i] += alpha * q->dsu[i];
      q->lu[i] += alpha * q->dlu[i];
    }
    pu = q->hu[i] * (q->cy[i] + q->su[i] - q->bu[i]);
    q->rpu[i] = pu;
    q->wr2[i] = fabs(pu);
    q->psi[i] = q->su[i] * q->lu[i];
    lr[i] = q->lu[i];
  }
  for (i = l0; i < l1; ++i) {
    double pl, al;
    if (step) {
      q->sl[i] += alpha * q->dsl[i];
      q->ll[i] += alpha * q->dll[i];
    }
    pl = q->hl[i] * (-q->cy[i] + q->sl[i] - q->bl[i]);
    al = fabs(pl);
    q->rpl[i] = pl;
    q->wr2[i] = al > q->wr2[i] ? al : q->wr2[i];
    q->psi[i] += q->sl[i] * q->ll[i];
    lr[i] -= q->ll[i];
  }
}

/* the starting point: z = 0 and the rows' slacks and multipliers, cold or warm (the
 * last solution's, each at least WARM_MIN); then the rows' residuals (update_rows) */
static void start(tracopt_dqp *q, int warm, double *lr) {
  int i;
  const int nr = q->nr;
  memset(q->zu, 0, sizeof q->zu);
  memset(q->ze, 0, sizeof q->ze);
  if (warm) {
    for (i = 0; i < nr; ++i) {
      q->cy[i] = 0;
      q->su[i] = q->hu[i] > 0 ? (q->su[i] > WARM_MIN ? q->su[i] : WARM_MIN) : SLACK0;
      q->lu[i] = q->hu[i] > 0 ? (q->lu[i] > WARM_MIN ? q->lu[i] : WARM_MIN) : 0;
      q->sl[i] = q->hl[i] > 0 ? (q->sl[i] > WARM_MIN ? q->sl[i] : WARM_MIN) : SLACK0;
      q->ll[i] = q->hl[i] > 0 ? (q->ll[i] > WARM_MIN ? q->ll[i] : WARM_MIN) : 0;
    }
  } else {  /* at y = 0: the gap, at least SLACK0; missing sides SLACK0, 0 */
    for (i = 0; i < nr; ++i) {
      q->cy[i] = 0;
      q->su[i] = q->hu[i] > 0 && q->bu[i] > SLACK0 ? q->bu[i] : SLACK0;
      q->lu[i] = q->hu[i];
      q->sl[i] = q->hl[i] > 0 && q->bl[i] > SLACK0 ? q->bl[i] : SLACK0;
      q->ll[i] = q->hl[i];
    }
  }
  /* the lower sides are in [l0, l1) (outside: masked, their slacks and multipliers
   * stay at SLACK0, 0 and their residuals and steps are not used) */
  update_rows(q, 0, 0.0, lr);
}

int tracopt_dqp_solve(tracopt_dqp *q, const tracopt_dqp_settings *set) {
  int it, i, j, k, g, warm = set->warm && q->warm;
  const int nr = q->nr, ng = q->ng, s0 = q->s0, b0 = q->b0, l0 = q->l0, l1 = q->l1;
  const double inv_n = q->n_sides > 0 ? 1.0 / q->n_sides : 0;
  double lr[2 * NI];
  start(q, warm, lr);
  q->status = TRACOPT_DQP_MAX_ITER;
  q->iter = 0;
  for (it = 0;; ++it) {
    double mu = 0, rd = 0, rp = 0, alpha, mu_aff, sigma;
    /* residuals (the rows': update_rows) */
    rp = max_of(q->wr2, nr);
    mu = sum_of(q->psi, nr);
    mu *= inv_n;
    memcpy(q->rd_u, q->g, sizeof q->rd_u);  /* g + H zu (axpys along the rows of H) */
    for (j = 0; j < NU; ++j) {
      const double *Hj = q->H[j], t = q->zu[j];
      for (i = 0; i < NU; ++i) q->rd_u[i] += t * Hj[i];
    }
    for (j = 0; j <= NE; ++j) q->rd_e[j] = q->ge[j] + q->He[j] * q->ze[j];
    for (k = 0; k < q->n_bound; ++k) q->rd_e[BS(k)] += q->ce[b0 + k] * lr[b0 + k];
    for (g = 0; g < ng; ++g) {
      q->rd_e[GS(g)] += q->ce[g] * lr[g] + q->ce[ng + g] * lr[ng + g];
      q->gv[g] = lr[g] + q->sgn2[g] * lr[ng + g];
    }
    for (k = 0; k < q->n_short; ++k) {
      q->rd_u[q->sj[k][0]] += q->sc[k][0] * lr[s0 + k];
      q->rd_u[q->sj[k][1]] += q->sc[k][1] * lr[s0 + k];
    }
    ct_times(q, q->gv, q->rd_u, 1.0);
    for (i = 0; i < NU; ++i) if (fabs(q->rd_u[i]) > rd) rd = fabs(q->rd_u[i]);
    for (j = 0; j < NE; ++j) if (fabs(q->rd_e[j]) > rd) rd = fabs(q->rd_e[j]);
    q->res_d = rd;
    q->res_p = rp;
    q->mu = mu;
    q->iter = it;
    if (rd == rd && rp == rp && mu == mu && rd <= set->tol && rp <= set->tol && mu <= set->tol) {
      q->status = TRACOPT_DQP_SOLVED;
      break;
    }
    if (it >= set->max_iter) break;
    if (warm && (it >= WARM_ITER || !(rd == rd) || !(rp == rp) || !(mu == mu))) {
      /* the warm start does not converge: the cold start, the iterations count on */
      warm = 0;
      start(q, 0, lr);
      --it;
      continue;
    }
    if (!(rd == rd) || !(rp == rp) || !(mu == mu)) { q->status = TRACOPT_DQP_NUMERICAL; break; }
    newton_matrix(q);
    if (cholesky(q->L, q->Ldiag_inv)) {
      if (warm) {
        warm = 0;
        start(q, 0, lr);
        --it;
        continue;
      }
      q->status = TRACOPT_DQP_NUMERICAL;
      break;
    }
    /* predictor (affine scaling) */
    alpha = direction(q, 1.0, 0, 0.0);
    for (i = 0; i < nr; ++i)
      q->psi[i] = (q->su[i] + alpha * q->dsu[i]) * (q->lu[i] + alpha * q->dlu[i]);
    for (i = l0; i < l1; ++i)
      q->psi[i] += (q->sl[i] + alpha * q->dsl[i]) * (q->ll[i] + alpha * q->dll[i]);
    mu_aff = sum_of(q->psi, nr);
    mu_aff *= inv_n;
    sigma = mu_aff / mu;
    sigma = sigma * sigma * sigma;
    /* corrector */
    alpha = FRACTION * direction(q, 1.0 / FRACTION, 1, sigma * mu);
    if (alpha > 1) alpha = 1;
    for (i = 0; i < NU; ++i) q->zu[i] += alpha * q->dzu[i];
    for (j = 0; j <= NE; ++j) q->ze[j] += alpha * q->dze[j];
    update_rows(q, 1, alpha, lr);
  }
  q->warm = q->status == TRACOPT_DQP_SOLVED;
  /* the solution of the sparse QP */
  for (i = 0; i < NW; ++i) {
    const int p = q->pos[i];
    if (q->kind[i] == TORQUE) {
      q->z[i] = q->zu[p];
    } else if (q->kind[i] == SLACK) {
      q->z[i] = q->ze[p];
    } else {
      double v = q->s[p];
      for (j = 0; j < q->hi_x[p]; ++j) v += q->T[p][j] * q->zu[j];
      q->z[i] = v;
    }
  }
  return q->status;
}
