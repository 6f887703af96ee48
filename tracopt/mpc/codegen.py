"""Generated C code of the MPC: the OCP's functions and their derivatives.

The functions IPOPT and the real-time iteration evaluate are ``casadi.Function``
objects generated as C code, compiled with the system C compiler, loaded with
``casadi.external`` and cached on disk under a hash of the generated code
(:func:`tracopt.numeric.compile.compiled`). Where no compiler exists (or
``TRACOPT_NO_COMPILE=1``) the uncompiled CasADi functions are used: same values,
slower.

The model enters through one interval function and its derivatives, mapped over the
N stages (the code does not grow with N):

* :func:`interval_jacobian_function` ``(x, u, f_ext, soil) -> (x_next, A, B)``, the
  RK4 interval with its exact Jacobians by the chain rule through the RK4 stages;
* :func:`interval_hessian_function`, the interval's Hessian weighted by multipliers.

On top of them, SX functions of the model-free part of the OCP assemble
:func:`qp_nonzeros_function` ``(w, p) -> (P, q, G, h, A, b)``, the RTI's whole QP in
one call, and :func:`nlp_functions` (cost, constraints, gradient, Jacobian and
Hessian of the Lagrangian for IPOPT). :func:`linearisation_function`
``(w, p) -> (R, dR/dw, g, dg/dw)`` by CasADi's AD on the whole OCP, and
:func:`qp_function`, are the references the tests compare with.
"""

from __future__ import annotations

from functools import cache

import casadi as ca
import numpy as np

from ..common.errors import InputError
from ..model.contact import contact_forces
from ..model.kinematics import regularised_slip
from ..model.soil import Soil
from ..numeric.compile import compiled
from . import forcetable
from .dynamics import clipped_sinkage, rates
from .integrator import rk4
from .layout import NP, NX, PARAMETERS, layout
from .ocp import (
    OCPSettings,
    constraints_and_residuals,
    discretise,
    interval_function,
    linear_cost_weights,
    stage_matrices,
)

#: Hessian regularisation delta of the Gauss–Newton QP (the states without a cost term
#: get a tiny curvature): P = 2 JR' JR + delta I.
REGULARISATION = 1e-8


@cache
def linearisation_function(settings: OCPSettings) -> ca.Function:
    """The uncompiled ``(w, p) -> (R, JR, g, Jg)`` (MX over SX interval functions).

    Residuals R, constraints g of :func:`tracopt.mpc.ocp.discretise` and their
    Jacobians by CasADi's AD on the whole OCP: the reference of the tests.

    Examples
    --------
    >>> from tracopt.mpc.ocp import OCPSettings
    >>> f = linearisation_function(OCPSettings(horizon=2))
    >>> f.name_out(), f.size_out("Jg")
    (['R', 'JR', 'g', 'Jg'], (17, 15))
    """
    quadrature_only(settings, "the reference linearisation")
    ocp = discretise(settings)
    R, g = ocp.residuals, ocp.g
    return ca.Function(f"tracopt_mpc_lin_{_tag(settings)}", [ocp.w, ocp.p],
                       [R, ca.jacobian(R, ocp.w), g, ca.jacobian(g, ocp.w)],
                       ["w", "p"], ["R", "JR", "g", "Jg"])


@cache
def qp_function(settings: OCPSettings) -> ca.Function:
    """The uncompiled ``(w, p) -> (P, q, A, b, G, h)``: the RTI's QP at w (see rti.py).

    P = 2 JR' JR + delta I (Gauss–Newton), q = 2 JR' R + rho_1 1_e; A d = b the
    linearised equalities (initial state, gaps); G d <= h the linearised inequalities
    with a finite bound (upper rows, then lower rows negated). All sparse, assembled in
    the generated code so that Python only wraps the arrays.

    Examples
    --------
    >>> from tracopt.mpc.ocp import OCPSettings
    >>> qp = qp_function(OCPSettings(horizon=2))
    >>> qp.name_out(), qp.size_out("A")
    (['P', 'q', 'A', 'b', 'G', 'h'], (9, 15))
    """
    quadrature_only(settings, "the reference QP")
    ocp = discretise(settings)
    lay = ocp.layout
    R, g = ocp.residuals, ocp.g
    JR, Jg = ca.jacobian(R, ocp.w), ca.jacobian(g, ocp.w)
    mask = np.zeros(lay.n_w)
    mask[lay.e.ravel()] = settings.slack_l1
    P = 2 * ca.mtimes(JR.T, JR) + REGULARISATION * ca.MX.eye(lay.n_w)
    q = 2 * ca.mtimes(JR.T, R) + mask
    eq = [int(i) for i in lay.eq]
    ineq = np.arange(lay.eq.size, lay.n_g)
    up = [int(i) for i in ineq[np.isfinite(ocp.ubg[ineq])]]
    lo = [int(i) for i in ineq[np.isfinite(ocp.lbg[ineq])]]
    A, b = Jg[eq, :], -g[eq]
    G = ca.vertcat(Jg[up, :], -Jg[lo, :])
    h = ca.vertcat(ocp.ubg[up] - g[up], g[lo] - ocp.lbg[lo])
    return ca.Function(f"tracopt_mpc_qp_{_tag(settings)}", [ocp.w, ocp.p],
                       [P, q, A, b, G, h], ["w", "p"], ["P", "q", "A", "b", "G", "h"])


def variable_scale(settings: OCPSettings) -> np.ndarray:
    """D of the QP's scaled step d = D z: typical magnitudes of the entries of w.

    Speed 0.1 m/s, angular speed 1 rad/s, sinkage 0.01 m, torque the largest change
    per interval du_max dt, slacks 0.1: z is of order one, which lowers the number of
    OSQP iterations (its Ruiz equilibration acts on the KKT matrix, not on the units):
    in the stuck-risk closed loop 90 a step against 420 unscaled. (Slacks at 0.01
    save a further 40 iterations there but leave OSQP at its iteration limit at the
    soil change of mpc-soil-change, when the slacks become active.)

    Examples
    --------
    >>> from tracopt.mpc.ocp import OCPSettings
    >>> variable_scale(OCPSettings(horizon=1, torque_rate=20.0, dt=0.1)).tolist()
    [0.1, 1.0, 0.01, 2.0, 0.1, 1.0, 0.01, 0.1, 0.1]
    """
    lay = layout(settings)
    scale = np.ones(lay.n_w)
    scale[lay.x[:, 0]] = 0.1
    scale[lay.x[:, 1]] = 1.0
    scale[lay.x[:, 2]] = 0.01
    scale[lay.u] = settings.max_step
    scale[lay.e.ravel()] = 0.1
    return scale


def _linearised(settings: OCPSettings):
    """SX symbols (w, p, xf, Jx, Ju) and the exact (g, Jg, R, JR) at w built from them.

    The gap rows' Jacobian is assembled from the interval Jacobians Jx = [A_0 ..],
    Ju = [B_0 ..] (inputs), the rest by CasADi's AD on the cheap, model-free part of
    the OCP (slip, torque rate, slacks): g(w) + Jg d is the OCP's linearisation.
    """
    n, lay = settings.horizon, layout(settings)
    w, p = ca.SX.sym("w", lay.n_w), ca.SX.sym("p", NP)
    xf, jx, ju = ca.SX.sym("xf", NX, n), ca.SX.sym("Jx", NX, NX * n), ca.SX.sym("Ju", NX, n)
    c = ca.SX.sym("c", lay.n_w)  # the linearisation point (= w), for the Jacobian only
    X, U, _ = stage_matrices(settings, w)
    Xc, Uc, _ = stage_matrices(settings, c)
    lin = ca.horzcat(*[xf[:, k] + ca.mtimes(jx[:, NX * k:NX * (k + 1)], X[:, k] - Xc[:, k])
                       + ju[:, k] * (U[k] - Uc[k]) for k in range(n)])
    g_lin, R = constraints_and_residuals(settings, w, p, lin)
    g, _ = constraints_and_residuals(settings, w, p, xf)
    Jg, JR = ca.jacobian(g_lin, w), ca.jacobian(R, w)
    for e in (Jg, JR):  # c only enters through w - c, whose Jacobian is free of it
        assert not ca.depends_on(e, c)
    return (w, p, xf, jx, ju), (g, Jg, R, JR)


def _mapped_intervals(settings: OCPSettings, w, p):
    """MX (xf, Jx, Ju) at w: the interval Jacobian mapped over the N stages."""
    n = settings.horizon
    X, U, _ = stage_matrices(settings, w)
    f_ext, soil = p[PARAMETERS.external_force], p[PARAMETERS.soil]
    return interval_jacobian_function(settings).map(n, "serial")(X[:, :n], U, f_ext, soil)


def qp_inequality_rows(settings: OCPSettings) -> tuple:
    """Where the rows of G in :func:`qp_assembly_function` come from.

    Returns ``(up, lo, ub_i, lb_i)``: the rows of g with a finite upper bound (G's first
    rows, Jg z <= ubg - g), those with a finite lower bound (next, negated: -Jg z <=
    g - lbg), then the entries of w with a finite upper bound and those with a finite
    lower bound (identity rows, the lower ones negated). Tuples of int, in G's order.

    Examples
    --------
    N = 2: sinkage rows 9, 10 and slip rows 11, 12 bounded above, slip rows 13, 14
    below, torque-rate rows 15, 16 both; torques (3, 7) both, slacks (11..14) below:

    >>> from tracopt.mpc.ocp import OCPSettings
    >>> qp_inequality_rows(OCPSettings(horizon=2))
    ((9, 10, 11, 12, 15, 16), (13, 14, 15, 16), (3, 7), (3, 7, 11, 12, 13, 14))
    """
    lay, ocp = layout(settings), discretise(settings)
    ineq = np.arange(lay.eq.size, lay.n_g)
    up = tuple(int(i) for i in ineq[np.isfinite(ocp.ubg[ineq])])
    lo = tuple(int(i) for i in ineq[np.isfinite(ocp.lbg[ineq])])
    ub_i = tuple(int(i) for i in np.flatnonzero(np.isfinite(ocp.ubw)))
    lb_i = tuple(int(i) for i in np.flatnonzero(np.isfinite(ocp.lbw)))
    return up, lo, ub_i, lb_i


@cache
def qp_assembly_function(settings: OCPSettings) -> ca.Function:
    """SX ``(w, p, xf, Jx, Ju) -> (P, q, G, h, A, b)``: the RTI's scaled QP from the intervals.

    Given the interval ends xf = F(x_k, u_k) (3 x N) and their Jacobians Jx = [A_0 ..
    A_{N-1}] (3 x 3N), Ju = [B_0 .. B_{N-1}] (3 x N) at w, the QP in the scaled step z,
    d = D z (:func:`variable_scale`), of the Gauss–Newton model of the OCP:

        minimise 1/2 z' P z + q' z,  G z <= h,  A z = b

    P = D (2 JR' JR + delta I) D (upper triangle), q = D (2 JR' R + c); A, b the
    linearised initial-state and gap equalities; G, h the linearised inequalities with
    a finite bound (upper rows, lower rows negated), then the bounds of w (torque above
    and below, slacks >= 0). Its sparsity is fixed: the RTI fills preallocated arrays.
    The dynamics enter only through (xf, Jx, Ju), so this function is small (no model
    evaluation) and the model's derivatives are the mapped interval Jacobian.

    Examples
    --------
    >>> from tracopt.mpc.ocp import OCPSettings
    >>> f = qp_assembly_function(OCPSettings(horizon=2))
    >>> f.name_in(), f.size_out("G")
    (['w', 'p', 'xf', 'Jx', 'Ju'], (18, 15))
    """
    lay, ocp = layout(settings), discretise(settings)
    (w, p, xf, jx, ju), (g, Jg, R, JR) = _linearised(settings)
    D = ca.diag(ca.DM(variable_scale(settings)))
    P = ca.triu(ca.mtimes([D, 2 * ca.mtimes(JR.T, JR) + REGULARISATION * ca.DM.eye(lay.n_w), D]))
    q = ca.mtimes(D, 2 * ca.mtimes(JR.T, R) + linear_cost_weights(settings))
    eq = [int(i) for i in lay.eq]
    up, lo, ub_i, lb_i = (list(r) for r in qp_inequality_rows(settings))
    Jgs = ca.mtimes(Jg, D)
    eye = ca.DM.eye(lay.n_w)
    G = ca.vertcat(Jgs[up, :], -Jgs[lo, :], eye[ub_i, :], -eye[lb_i, :])
    dscale = variable_scale(settings)
    h = ca.vertcat(ocp.ubg[up] - g[up], g[lo] - ocp.lbg[lo],
                   (ocp.ubw[ub_i] - w[ub_i]) / dscale[ub_i],
                   (w[lb_i] - ocp.lbw[lb_i]) / dscale[lb_i])
    A, b = Jgs[eq, :], -g[eq]
    outs = [P, q, G, h, A, b]
    return ca.Function(f"tracopt_mpc_qpasm_{_tag(settings)}", [w, p, xf, jx, ju], outs,
                       ["w", "p", "xf", "Jx", "Ju"], ["P", "q", "G", "h", "A", "b"])


@cache
def qp_nonzeros_function(settings: OCPSettings) -> ca.Function:
    """The uncompiled ``(w, p) -> (P, q, G, h, A, b)`` of :func:`qp_assembly_function` at w.

    One call for the whole horizon: the interval Jacobian (:func:`interval_jacobian_function`)
    mapped over the N stages, then the SX assembly. Generated as one C file. With
    ``settings.prediction_forces == "table"`` a third input ``tab``, the force table of
    the soil (:func:`tracopt.mpc.forcetable.table_function`), and the N tabulated
    intervals called one by one (a map would copy the table N times).

    Examples
    --------
    >>> from tracopt.mpc.ocp import OCPSettings
    >>> qp = qp_nonzeros_function(OCPSettings(horizon=2))
    >>> qp.name_out(), qp.size_out("P")
    (['P', 'q', 'G', 'h', 'A', 'b'], (15, 15))
    >>> qp_nonzeros_function(OCPSettings(horizon=2, prediction_forces="table")).name_in()
    ['w', 'p', 'tab']
    """
    lay = layout(settings)
    w, p = ca.MX.sym("w", lay.n_w), ca.MX.sym("p", NP)
    assemble = qp_assembly_function(settings)
    names_out = ["P", "q", "G", "h", "A", "b"]
    if settings.prediction_forces == "table":
        tab = ca.MX.sym("tab", forcetable.table_layout(settings.dynamics).size)
        X, U, _ = stage_matrices(settings, w)
        step = interval_jacobian_function(settings)
        calls = [step(X[:, k], U[k], p[PARAMETERS.external_force], tab)
                 for k in range(settings.horizon)]
        outs = assemble(w, p, *(ca.horzcat(*[c[i] for c in calls]) for i in range(3)))
        return ca.Function(f"tracopt_mpc_qpnz_{_tag(settings)}", [w, p, tab], outs,
                           ["w", "p", "tab"], names_out)
    outs = assemble(w, p, *_mapped_intervals(settings, w, p))
    return ca.Function(f"tracopt_mpc_qpnz_{_tag(settings)}", [w, p], outs,
                       ["w", "p"], names_out)


def table_function(settings: OCPSettings) -> ca.Function:
    """The uncompiled ``soil -> tab`` of the prediction forces (table mode).

    :func:`tracopt.mpc.forcetable.table_function` for the settings' dynamics and
    quadrature.
    """
    return forcetable.table_function(settings.dynamics, settings.quadrature)


def quadrature_only(settings: OCPSettings, what: str) -> None:
    """InputError unless the prediction evaluates its forces by quadrature."""
    if settings.prediction_forces != "quadrature":
        raise InputError(f"{what} needs prediction_forces='quadrature', got "
                         f"{settings.prediction_forces!r} (the tabulated forces serve the "
                         f"RTI and the exported C controller)")


@cache
def nlp_functions(settings: OCPSettings) -> dict:
    """The uncompiled functions IPOPT evaluates in :mod:`tracopt.mpc.nmpc`.

    ``f``: (x, p) -> f, the cost ||R||^2 + c'w (model-free: R has no interval);
    ``g``: (x, p) -> g, the constraints (N interval evaluations);
    ``grad_f``: (x, p) -> (f, grad f), grad f = 2 JR' R + c (R is model-free);
    ``jac_g``: (x, p) -> (g, Jg), the gaps' Jacobian from the mapped interval Jacobian;
    ``hess_lag``: (x, p, lam_f, lam_g) -> upper triangle of 2 lam_f JR' JR, the
    Gauss–Newton Hessian of the Lagrangian (constraint curvature left out);
    ``hess_exact``: same arguments, the exact Hessian of the Lagrangian
    lam_f f + lam_g' g: the model-free part by CasADi's AD, plus for each gap row block
    -mu_k' d²F/d(x_k, u_k)² (the interval's Hessian, :func:`interval_hessian_function`,
    mapped over the stages, with mu_k the gap multipliers of stage k).
    Each is generated as its own C file (:func:`generated`, ``which="nlp:<name>"``).

    Examples
    --------
    >>> from tracopt.mpc.ocp import OCPSettings
    >>> sorted(nlp_functions(OCPSettings(horizon=2)))
    ['f', 'g', 'grad_f', 'hess_exact', 'hess_lag', 'jac_g']
    """
    quadrature_only(settings, "the NMPC's NLP")
    ocp, lay = discretise(settings), layout(settings)
    cw = linear_cost_weights(settings)
    w, p = ca.MX.sym("x", lay.n_w), ca.MX.sym("p", NP)
    (ws, ps, xf, jx, ju), (g, Jg, _, _) = _linearised(settings)
    jac = ca.Function(f"tracopt_mpc_jacasm_{_tag(settings)}", [ws, ps, xf, jx, ju], [g, Jg])
    g1, Jg1 = jac(w, p, *_mapped_intervals(settings, w, p))
    # R and JR do not depend on the intervals: an SX function of (w, p) alone
    xs = ca.SX.zeros(NX, settings.horizon)
    _, Rs = constraints_and_residuals(settings, ws, ps, xs)
    JRs = ca.jacobian(Rs, ws)
    lam_f, lam_g = ca.SX.sym("lam_f"), ca.SX.sym("lam_g", ocp.g.numel())
    tag = _tag(settings)
    # exact Hessian: free part (xf held constant) minus the intervals' curvature, entered
    # as a quadratic form in (x_k, u_k) with the interval Hessians Hk as inputs
    n = settings.horizon
    hk = ca.SX.sym("Hk", NX + 1, (NX + 1) * n)
    g_free, _ = constraints_and_residuals(settings, ws, ps, xf)
    Xs, Us, _ = stage_matrices(settings, ws)
    quad = 0
    for k in range(n):
        zk = ca.vertcat(Xs[:, k], Us[k])
        quad += 0.5 * ca.bilin(hk[:, (NX + 1) * k:(NX + 1) * (k + 1)], zk, zk)
    lag = lam_f * (ca.sumsqr(Rs) + ca.dot(cw, ws)) + ca.dot(lam_g, g_free)
    hess_asm = ca.Function(f"tracopt_mpc_hessasm_{tag}", [ws, ps, lam_f, lam_g, xf, hk],
                           [ca.triu(ca.hessian(lag, ws)[0] - ca.hessian(quad, ws)[0])])
    wm, pm = ca.MX.sym("x", lay.n_w), ca.MX.sym("p", NP)
    lfm, lgm = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", ocp.g.numel())
    Xm, Um, _ = stage_matrices(settings, wm)
    gaps = lay.state_rows[1:]  # (N, nx): the rows of x_{k+1} = F(x_k, u_k), contiguous
    mum = ca.reshape(lgm[int(gaps[0, 0]):int(gaps[-1, -1]) + 1], NX, n)
    hkm = interval_hessian_function(settings).map(n, "serial")(
        Xm[:, :n], Um, pm[PARAMETERS.external_force], pm[PARAMETERS.soil], mum)
    xf0 = ca.MX.zeros(NX, n)  # g_free is linear in xf: its Hessian does not depend on it
    return {
        "f": ca.Function(f"tracopt_mpc_f_{tag}", [ws, ps], [ca.sumsqr(Rs) + ca.dot(cw, ws)],
                         ["x", "p"], ["f"]),
        "g": ca.Function(f"tracopt_mpc_g_{tag}", [ocp.w, ocp.p], [ocp.g], ["x", "p"], ["g"]),
        "grad_f": ca.Function(f"tracopt_mpc_gradf_{tag}", [ws, ps],
                              [ca.sumsqr(Rs) + ca.dot(cw, ws), 2 * ca.mtimes(JRs.T, Rs) + cw],
                              ["x", "p"], ["f", "grad_f_x"]),
        "jac_g": ca.Function(f"tracopt_mpc_jacg_{tag}", [w, p], [g1, Jg1],
                             ["x", "p"], ["g", "jac_g_x"]),
        "hess_lag": ca.Function(f"tracopt_mpc_hess_{tag}", [ws, ps, lam_f, lam_g],
                                [ca.triu(2 * lam_f * ca.mtimes(JRs.T, JRs))],
                                ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"]),
        "hess_exact": ca.Function(f"tracopt_mpc_hessx_{tag}", [wm, pm, lfm, lgm],
                                  [hess_asm(wm, pm, lfm, lgm, xf0, hkm)],
                                  ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"]),
    }


@cache
def values_function(settings: OCPSettings) -> ca.Function:
    """The uncompiled ``(w, p) -> (R, g)``: residuals and constraints, no derivatives.

    Examples
    --------
    >>> from tracopt.mpc.ocp import OCPSettings
    >>> values_function(OCPSettings(horizon=2)).size_out("g")
    (17, 1)
    """
    quadrature_only(settings, "the reference values")
    ocp = discretise(settings)
    return ca.Function(f"tracopt_mpc_val_{_tag(settings)}", [ocp.w, ocp.p],
                       [ocp.residuals, ocp.g], ["w", "p"], ["R", "g"])


def _rates_jacobian(settings: OCPSettings) -> ca.Function:
    """SX ``(x, u, f_ext, soil) -> (xdot, d xdot / d(x, u))`` of the prediction model.

    Structured: the forces depend on the state only through (h, s) (the clipped
    sinkage and the driving-branch slip of :func:`tracopt.mpc.dynamics.prediction_rates`),
    so their Jacobian is taken with respect to (h, s) only (two directions through the
    force graph, common subexpressions merged) and chained with the small Jacobians of
    (h, s)(x) and of the rates given the forces. The same values as CasADi's Jacobian
    of the rates (tested to rounding), 28 % fewer instructions.
    """
    dyn, quad = settings.dynamics, settings.quadrature
    n_soil = len(Soil.parameter_names)
    x, u, fe, soil = ca.SX.sym("x", NX), ca.SX.sym("u"), ca.SX.sym("f_ext"), ca.SX.sym("soil", n_soil)
    h, s = ca.SX.sym("h"), ca.SX.sym("s")
    out = contact_forces(h, s, dyn.radius, dyn.wheel.width, [soil[i] for i in range(n_soil)],
                         mode="driving", quadrature=quad)
    names = ("drawbar_pull", "torque") + (("vertical_force",) if dyn.sinkage_model == "load"
                                          else ())
    F = ca.vertcat(*(out[n] for n in names))
    forces = ca.Function("forces", [h, s, soil], ca.cse([F, ca.jacobian(F, ca.vertcat(h, s))]))
    hs = ca.vertcat(clipped_sinkage(dyn, x[2]),
                    ca.fmax(regularised_slip(x[0], x[1], dyn.radius, dyn.speed_epsilon), 0.0))
    Fs = ca.SX.sym("F", F.numel())
    xdot = rates(dyn, x, u, fe, (Fs[0], Fs[1], Fs[2] if F.numel() > 2 else 0.0))
    outer = ca.Function("outer", [x, u, fe, Fs],
                        [xdot, ca.jacobian(xdot, ca.vertcat(x, u)), ca.jacobian(xdot, Fs), hs,
                         ca.jacobian(hs, x)])
    _, _, _, hs_x, _ = outer(x, u, fe, Fs)
    Fv, dF = forces(hs_x[0], hs_x[1], soil)
    k, dk, dkF, _, dhs = outer(x, u, fe, Fv)
    J = dk + ca.horzcat(ca.mtimes([dkF, dF, dhs]), ca.SX.zeros(NX, 1))
    return ca.Function("tracopt_mpc_rates_jac", [x, u, fe, soil], [k, J])


@cache
def interval_jacobian_function(settings: OCPSettings) -> ca.Function:
    """The uncompiled ``(x, u, f_ext, soil) -> (x_next, A, B)`` of one interval (SX).

    x_next is :func:`tracopt.mpc.ocp.interval_function`; A = dx_next/dx and B =
    dx_next/du are its exact derivatives, propagated through the RK4 stages by the
    chain rule: the state and its sensitivity S = dx/d(x, u) integrated together as
    one matrix (x, S) by :func:`tracopt.mpc.integrator.rk4`, with rates
    (f, df/d(x, u) [S; du/d(x, u)]) (the RK4 scheme's own sensitivity equations)
    and the structured Jacobian of the model rates at each stage
    (:func:`_rates_jacobian`): 14322 instructions against 26531 for CasADi's Jacobian
    of the whole interval, same values to rounding (tested).

    With ``settings.prediction_forces == "table"`` the tabulated interval
    ``(x, u, f_ext, tab) -> (x_next, A, B)`` of
    :func:`tracopt.mpc.forcetable.interval_jacobian_function` (MX).

    Examples
    --------
    >>> from tracopt.mpc.ocp import OCPSettings
    >>> f = interval_jacobian_function(OCPSettings())
    >>> f.name_out(), f.size_out("A")
    (['xf', 'A', 'B'], (3, 3))
    """
    if settings.slip_smoothing:
        raise InputError(f"slip_smoothing={settings.slip_smoothing!r} serves the NMPC only "
                         "(tracopt.mpc.NMPC); the RTI and the exported C controller need "
                         "slip_smoothing=0")
    if settings.prediction_forces == "table":
        return forcetable.interval_jacobian_function(settings)
    rates_jac = _rates_jacobian(settings)
    x, u = ca.SX.sym("x", NX), ca.SX.sym("u")
    fe, soil = ca.SX.sym("f_ext"), ca.SX.sym("soil", rates_jac.size1_in(3))
    du = ca.horzcat(ca.DM.zeros(1, NX), ca.DM.ones(1, 1))  # d u / d(x, u)

    def variational(z):
        """Rates of (x, S): (f(x), df/d(x, u) [S; du]), S = dx/d(x, u) the sensitivity."""
        kk, jk = rates_jac(z[:, 0], u, fe, soil)
        return ca.horzcat(kk, ca.mtimes(jk, ca.vertcat(z[:, 1:], du)))

    z0 = ca.horzcat(x, ca.DM.eye(NX), ca.DM.zeros(NX, 1))
    z = rk4(variational, z0, settings.dt, settings.substeps)
    xn, dxn = z[:, 0], z[:, 1:]
    return ca.Function(f"tracopt_mpc_intjac_{_tag(settings)}", [x, u, fe, soil],
                       [xn, dxn[:, :NX], dxn[:, NX]],
                       ["x", "u", "f_ext", "soil"], ["xf", "A", "B"])


@cache
def interval_hessian_function(settings: OCPSettings) -> ca.Function:
    """SX ``(x, u, f_ext, soil, mu) -> d²(mu' F)/d(x, u)²`` of one interval F.

    The Hessian ((nx+1) x (nx+1), dense) of the interval weighted by the multipliers
    mu of its gap rows, by CasADi's AD on the SX interval.

    Examples
    --------
    >>> from tracopt.mpc.ocp import OCPSettings
    >>> interval_hessian_function(OCPSettings()).size_out("H")
    (4, 4)
    """
    quadrature_only(settings, "the interval Hessian")
    f = interval_function(settings)
    x, u = ca.SX.sym("x", NX), ca.SX.sym("u")
    fe, soil, mu = ca.SX.sym("f_ext"), ca.SX.sym("soil", f.size1_in(3)), ca.SX.sym("mu", NX)
    z = ca.vertcat(x, u)
    hess = ca.densify(ca.hessian(ca.dot(mu, f(x, u, fe, soil)), z)[0])
    return ca.Function(f"tracopt_mpc_inthess_{_tag(settings)}", [x, u, fe, soil, mu], [hess],
                       ["x", "u", "f_ext", "soil", "mu"], ["H"])


def _tag(settings: OCPSettings) -> str:
    """A short name for the settings (the disk cache is keyed by the code's hash anyway)."""
    import hashlib

    return hashlib.sha256(repr(settings).encode()).hexdigest()[:10]


@cache
def generated(settings: OCPSettings, which: str = "linearisation") -> ca.Function:
    """Compiled (generated C) version of one of the functions of this module.

    ``which``: "linearisation", "qp", "qp-nonzeros", "values", "interval", "table"
    (the force table of the soil, table mode), or "nlp:<name>" with <name> a key of :func:`nlp_functions` (f, g, grad_f, jac_g,
    hess_lag, hess_exact). Compiled once per machine and cached on disk; the SX/MX
    function is returned, with a RuntimeWarning, where no C compiler is available.

    Examples
    --------
    Not run here (it compiles C code on first use):

    >>> from tracopt.mpc.ocp import OCPSettings
    >>> generated(OCPSettings(), "interval").name_out()  # doctest: +SKIP
    ['xf', 'A', 'B']
    """
    if which == "linearisation":
        return compiled(linearisation_function(settings))
    if which == "qp":
        return compiled(qp_function(settings))
    if which == "values":
        return compiled(values_function(settings))
    if which == "interval":
        return compiled(interval_jacobian_function(settings))
    if which.startswith("nlp:"):
        fn = nlp_functions(settings)[which[4:]]
        # IPOPT's interface builds a gradient of the NLP (nlp_grad, for the final
        # multipliers): the reverse derivatives of f and g go into the same library
        return compiled(fn, derivatives=(fn.reverse(1),) if which in ("nlp:f", "nlp:g") else ())
    if which == "qp-nonzeros":
        return compiled(qp_nonzeros_function(settings))
    if which == "table":
        return compiled(table_function(settings))
    raise InputError("which must be 'linearisation', 'qp', 'qp-nonzeros', 'values', "
                     "'interval', 'table' or 'nlp:<name>', "
                     f"got {which!r}")
