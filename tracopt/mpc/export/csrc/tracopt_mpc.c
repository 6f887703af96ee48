/* The RTI controller step in C (see tracopt_mpc.h). C99, no heap, no static state. */
#include "tracopt_mpc.h"

#include <math.h>
#include <string.h>

#define NW TRACOPT_MPC_NW

static double clip(double v, double lo, double hi) { return v < lo ? lo : (v > hi ? hi : v); }

void tracopt_mpc_default_options(tracopt_mpc_options *opt) {
  opt->tol = 1e-6;
  opt->max_iter = 30;
  opt->shift_plan = 1;
  opt->warm_start = 1;
}

static int valid(const tracopt_mpc_options *o) {
  return o->tol > 0 && isfinite(o->tol) && o->max_iter >= 1 &&
         (o->shift_plan == 0 || o->shift_plan == 1) &&
         (o->warm_start == 0 || o->warm_start == 1);
}

int tracopt_mpc_set_options(tracopt_mpc_mem *mem, const tracopt_mpc_options *opt) {
  if (!valid(opt)) return TRACOPT_MPC_BAD_INPUT;
  mem->opt = *opt;
  return TRACOPT_MPC_OK;
}

int tracopt_mpc_init(tracopt_mpc_mem *mem, const tracopt_mpc_options *opt) {
  tracopt_mpc_options o;
  if (opt) o = *opt;
  else tracopt_mpc_default_options(&o);
  memset(mem, 0, sizeof *mem);
  if (!valid(&o)) return TRACOPT_MPC_BAD_INPUT;
  mem->opt = o;
  if (tracopt_dqp_init(&mem->qp) != TRACOPT_DQP_SOLVED) return TRACOPT_MPC_BAD_STRUCTURE;
  mem->hb[TRACOPT_MPC_NB + TRACOPT_MPC_NH] = 2 * TRACOPT_DQP_INFINITY;  /* "no bound" */
  return TRACOPT_MPC_OK;
}

void tracopt_mpc_reset(tracopt_mpc_mem *mem) {
  mem->have_plan = 0;
  mem->have_guess = 0;
  mem->qp.warm = 0;
}

void tracopt_mpc_set_guess(tracopt_mpc_mem *mem, const double w[TRACOPT_MPC_NW]) {
  memcpy(mem->guess, w, sizeof mem->guess);
  mem->have_guess = 1;
}

const double *tracopt_mpc_plan(const tracopt_mpc_mem *mem) {
  return mem->have_plan ? mem->w : 0;
}

int tracopt_mpc_set_soil(tracopt_mpc_mem *mem, const double soil[TRACOPT_MPC_N_SOIL]) {
  int i;
  for (i = 0; i < TRACOPT_MPC_N_SOIL; ++i)
    if (!isfinite(soil[i])) return TRACOPT_MPC_BAD_INPUT;
#if TRACOPT_MPC_TABLE
  mem->arg[0] = soil;
  mem->res[0] = mem->tab;
  if (tracopt_mpc_table(mem->arg, mem->res, mem->iw, mem->work, 0)) {
    mem->have_soil = 0;
    return TRACOPT_MPC_QP_FAILED;
  }
  for (i = 0; i < TRACOPT_MPC_NTAB; ++i)
    if (!isfinite(mem->tab[i])) {
      mem->have_soil = 0;
      return TRACOPT_MPC_QP_FAILED;
    }
  /* in the order the QP data read it (the work is free here) */
  memcpy(mem->work, mem->tab, sizeof mem->tab);
  tracopt_mpc_qpdata_layout(mem->work, mem->tab);
#endif
  memcpy(mem->soil, soil, sizeof mem->soil);
  mem->have_soil = 1;
  mem->qp.warm = 0;  /* a new soil: the interior point starts cold */
  return TRACOPT_MPC_OK;
}

/* the fallback of tracopt.mpc.step.fallback_torque (see tracopt_mpc.h) */
static double fallback(const tracopt_mpc_mem *mem, double u_prev) {
  const int finite = isfinite(u_prev);
  double u = mem->have_plan ? mem->w[TRACOPT_MPC_U1_INDEX] : (finite ? u_prev : 0.0);
  if (finite) u = clip(u, u_prev - TRACOPT_MPC_MAX_STEP, u_prev + TRACOPT_MPC_MAX_STEP);
  return clip(u, TRACOPT_MPC_TORQUE_MIN, TRACOPT_MPC_TORQUE_MAX);
}

static int finish(tracopt_mpc_info *info, int status, int iterations, double res, double mu) {
  if (info) {
    info->status = status;
    info->iterations = iterations;
    info->qp_residual = res;
    info->qp_mu = mu;
  }
  return status;
}

int tracopt_mpc_step(tracopt_mpc_mem *mem, const double x[3], double u_prev,
                     const tracopt_mpc_params *par, double *u, tracopt_mpc_info *info) {
  int i, st;
  double *w = mem->w, *wb = mem->w_bar, *p = mem->p;
  tracopt_dqp *qp = &mem->qp;
  tracopt_dqp_settings set;
  /* inputs */
  for (i = 0; i < 3; ++i)
    if (!isfinite(x[i])) goto bad;
  if (!isfinite(u_prev) || !isfinite(par->speed_reference) || !isfinite(par->external_force)
      || !isfinite(par->bound))
    goto bad;
  if (!mem->have_soil) {
    *u = fallback(mem, u_prev);
    return finish(info, TRACOPT_MPC_NO_SOIL, 0, 0, 0);
  }
  for (i = 0; i < 3; ++i) p[TRACOPT_MPC_P_STATE + i] = x[i];
  p[TRACOPT_MPC_P_TORQUE] = u_prev;
  p[TRACOPT_MPC_P_SPEED_REFERENCE] = par->speed_reference;
  p[TRACOPT_MPC_P_EXTERNAL_FORCE] = par->external_force;
  for (i = 0; i < TRACOPT_MPC_N_SOIL; ++i) p[TRACOPT_MPC_P_SOIL + i] = mem->soil[i];
  p[TRACOPT_MPC_P_BOUND] = par->bound;
  /* the linearisation point: a guess, the plan (shifted), or x and u_prev held */
  if (mem->have_guess) {
    memcpy(wb, mem->guess, sizeof mem->w_bar);
    mem->have_guess = 0;
  } else if (mem->have_plan && mem->opt.shift_plan) {
    for (i = 0; i < NW; ++i) wb[i] = w[tracopt_mpc_w_shift[i]];
  } else if (mem->have_plan) {
    memcpy(wb, w, sizeof mem->w_bar);
  } else {
    const double u0 = clip(u_prev, TRACOPT_MPC_TORQUE_MIN, TRACOPT_MPC_TORQUE_MAX);
    memset(wb, 0, sizeof mem->w_bar);
    for (i = 0; i < TRACOPT_MPC_NXALL; ++i) wb[tracopt_mpc_x_index[i]] = x[i % 3];
    for (i = 0; i < TRACOPT_MPC_N; ++i) wb[tracopt_mpc_u_index[i]] = u0;
  }
  /* the QP data (generated): P, q, G, h, A, b */
  mem->arg[0] = wb;
  mem->arg[1] = p;
#if TRACOPT_MPC_TABLE
  mem->arg[2] = mem->tab;
#endif
  mem->res[0] = mem->Px;
  mem->res[1] = mem->q;
  mem->res[2] = mem->ga + TRACOPT_MPC_NNZ_A;
  mem->res[3] = mem->hb + TRACOPT_MPC_NB;
  mem->res[4] = mem->ga;
  mem->res[5] = mem->hb;
  if (tracopt_mpc_qpdata(mem->arg, mem->res, mem->iw, mem->work, 0)) {
    st = TRACOPT_DQP_NUMERICAL;
    qp->iter = 0;  /* no solve: info reports 0 iterations and residuals */
    qp->res_d = qp->res_p = qp->mu = 0;
  } else {
    /* l <= M z <= u: gathers */
    for (i = 0; i < TRACOPT_MPC_NNZ_M; ++i) mem->Mx[i] = mem->ga[tracopt_mpc_m_perm[i]];
    for (i = 0; i < TRACOPT_MPC_NM; ++i) {
      mem->u[i] = mem->hb[tracopt_mpc_i_u[i]];
      mem->l[i] = tracopt_mpc_sign_l[i] * mem->hb[tracopt_mpc_i_l[i]];
    }
    set.tol = mem->opt.tol;
    set.max_iter = mem->opt.max_iter;
    set.warm = mem->opt.warm_start;
    st = tracopt_dqp_condense(qp, mem->Px, mem->q, mem->Mx, mem->l, mem->u);
    if (st == TRACOPT_DQP_SOLVED) st = tracopt_dqp_solve(qp, &set);
    else qp->iter = 0;
    if (st == TRACOPT_DQP_SOLVED)
      for (i = 0; i < NW; ++i)
        if (!isfinite(qp->z[i])) st = TRACOPT_DQP_NUMERICAL;
  }
  if (st == TRACOPT_DQP_SOLVED) {
    for (i = 0; i < NW; ++i) w[i] = wb[i] + tracopt_mpc_scale[i] * qp->z[i];
    mem->have_plan = 1;
    *u = clip(w[TRACOPT_MPC_U0_INDEX], TRACOPT_MPC_TORQUE_MIN, TRACOPT_MPC_TORQUE_MAX);
    return finish(info, TRACOPT_MPC_OK, qp->iter, fmax(qp->res_d, qp->res_p), qp->mu);
  }
  /* failed: the fallback of the last plan, whose shift becomes the plan */
  *u = fallback(mem, u_prev);
  if (mem->have_plan) memcpy(w, wb, sizeof mem->w);
  return finish(info, st == TRACOPT_DQP_MAX_ITER ? TRACOPT_MPC_QP_MAX_ITER : TRACOPT_MPC_QP_FAILED,
                qp->iter, fmax(qp->res_d, qp->res_p), qp->mu);
bad:
  *u = fallback(mem, u_prev);
  return finish(info, TRACOPT_MPC_BAD_INPUT, 0, 0, 0);
}
