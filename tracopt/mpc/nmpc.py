"""Nonlinear MPC: the OCP of :mod:`tracopt.mpc.ocp` solved by IPOPT at every step.

The solver is built once per :class:`~tracopt.mpc.ocp.OCPSettings` (and iteration
limit, Hessian choice, IPOPT options) and cached. IPOPT evaluates generated, compiled
C functions of :mod:`tracopt.mpc.codegen` (:func:`~tracopt.mpc.codegen.nlp_functions`),
all plain ``casadi.Function`` objects (no Python callback on IPOPT's path): the cost
(model-free), the constraints, the cost gradient, the constraint Jacobian (the mapped
interval Jacobian) and the Hessian of the Lagrangian, exact by default (the interval
Hessians mapped over the stages: 2 IPOPT iterations a step in closed loop against 5
with the Gauss–Newton one). Each step is warm-started with the previous solution
shifted by one interval, primal *and* dual (``lam_x0``, ``lam_g0``), with IPOPT's
``warm_start_init_point: yes``, a small initial barrier parameter and small bound
pushes (IPOPT options reference, "Warm Start").

IPOPT's options come from :func:`tracopt.optim.ipopt_options` (quiet, no exception
on failure) with the warm start of :data:`tracopt.optim.WARM_START` and the
controller's own tolerances (:data:`IPOPT_OPTIONS`). Each step is one call of
:func:`tracopt.optim.solve`, whose status is checked by the rule :data:`RULE`
("acceptable" of :data:`tracopt.optim.CONVERGED`: ``Solve_Succeeded`` or
``Solved_To_Acceptable_Level``, tracopt's rule for the NMPC): IPOPT stops at ``tol``
or, failing that, once its acceptable level (``acceptable_tol``) has held for
``acceptable_iter`` iterations; either plan is applied for one interval only and
re-solved, warm-started, from the next measured state. A step whose status does not
pass the rule, or whose solution is not finite, is a *failed solve*: it is counted,
and the controller applies the documented fallback input
(:func:`tracopt.mpc.step.fallback_torque`).
"""

from __future__ import annotations

import hashlib
import time
from functools import cache

import casadi as ca
import numpy as np

from .. import optim
from ..common.errors import InputError
from ..numeric.compile import compiled
from .codegen import generated, interval_hessian_function, quadrature_only
from .layout import NP, NX, PARAMETERS, initial_guess, layout, parameters, shift, shift_multipliers
from .ocp import (
    OCPSettings,
    constraints_and_residuals,
    discretise,
    interval_function,
    linear_cost_weights,
    stage_matrices,
)
from .step import StepResult, fallback_torque

__all__ = ["HESSIANS", "IPOPT_OPTIONS", "NMPC", "RULE", "StepResult", "derivative_functions",
           "fallback_torque", "nlp_solver", "solver_options"]

#: Hessians of the Lagrangian :func:`nlp_solver` offers.
HESSIANS = ("exact", "gauss-newton", "exact-sx")
#: Rule of :data:`tracopt.optim.CONVERGED` by which a step's IPOPT status is a success.
RULE = "acceptable"

#: IPOPT options of the controller, on top of :func:`tracopt.optim.ipopt_options` and
#: its warm start (IPOPT options reference: warm starts need warm_start_init_point and
#: the multipliers; the push options keep the warm point where it is instead of moving
#: it into the interior; mu_init 1e-6 starts the barrier near where the warm point's
#: complementarity is). tol 1e-4 (IPOPT's scaled KKT error; acceptable at 1e-3 for 2
#: iterations): with the exact Hessian (quadratic convergence) the stuck-risk closed
#: loop's torques stay within 1e-4 N m of those at tol 1e-9 (speed within 1e-6 m/s;
#: the same as at tol 1e-5), far below the prediction model's own error (DP within
#: 0.03 N), in 2 iterations a step instead of 3. MUMPS' scaling and permutation
#: (computed at every factorisation) off: same iterations, less time on this small,
#: well-scaled KKT system (measured, benchmarks/bench_mpc.py).
IPOPT_OPTIONS = {
    "tol": 1e-4, "acceptable_tol": 1e-3, "acceptable_iter": 2, "max_iter": 50,
    "linear_solver": "mumps", "mu_strategy": "monotone",
    "mumps_permuting_scaling": 0, "mumps_scaling": 0,
}


def solver_options(max_iter: int = 50, overrides: dict | None = None) -> dict:
    """The ``nlpsol`` options of the NMPC's IPOPT solver.

    :func:`tracopt.optim.ipopt_options` with ``warm_start=True`` and
    :data:`IPOPT_OPTIONS`, then ``overrides`` (IPOPT option names without the
    ``ipopt.`` prefix); CasADi's ``calc_lam_p`` off (the multipliers of p are not used).

    Parameters
    ----------
    max_iter : int
        IPOPT's iteration limit.
    overrides : dict, optional
        IPOPT options that replace those above (e.g. ``{"tol": 1e-9}``).

    Returns
    -------
    dict

    Examples
    --------
    >>> opts = solver_options(20, {"tol": 1e-9})
    >>> opts["ipopt.tol"], opts["ipopt.max_iter"], opts["ipopt.warm_start_init_point"]
    (1e-09, 20, 'yes')
    """
    ipopt = {**IPOPT_OPTIONS, "max_iter": int(max_iter), **(overrides or {})}
    tol, iterations = ipopt.pop("tol"), ipopt.pop("max_iter")
    return optim.ipopt_options(tol, max_iter=iterations, warm_start=True,
                               casadi_calc_lam_p=False, **ipopt)


@cache
def nlp_solver(settings: OCPSettings, max_iter: int = 50, hessian: str = "exact",
               options: tuple = ()) -> ca.Function:
    """The cached IPOPT solver of the OCP (one per settings, iteration limit, Hessian, options).

    ``options`` is a tuple of (name, value) IPOPT options overriding those of
    :func:`solver_options` (a tuple, so that it keys the cache).

    ``hessian="exact"`` (default) or ``"gauss-newton"``: IPOPT is given generated,
    compiled functions of :mod:`tracopt.mpc.codegen` for the cost and the constraints
    (the NLP), the cost gradient, the constraint Jacobian and the Hessian of the
    Lagrangian via nlpsol's ``grad_f``, ``jac_g`` and ``hess_lag`` options: the exact
    Hessian (``hess_exact``), or the Gauss–Newton one 2 lam_f JR' JR (constraint
    curvature left out; same KKT points, linear convergence). ``hessian="exact-sx"``:
    the exact Hessian by CasADi's AD on the expanded SX graph, uncompiled (1.5 million
    instructions at N = 20: a reference variant, too slow for real time).
    """
    quadrature_only(settings, "the NMPC")
    ocp = discretise(settings)
    opts = solver_options(max_iter, dict(options))
    if hessian == "exact-sx":
        nlp = {"x": ocp.w, "p": ocp.p, "f": ocp.cost, "g": ocp.g}
        return ca.nlpsol("tracopt_mpc_nmpc_exact", "ipopt", nlp, {**opts, "expand": True})
    if hessian not in HESSIANS:
        raise InputError(f"hessian must be one of {HESSIANS}, got {hessian!r}")
    if settings.slip_smoothing:  # the structured functions of codegen have the kink
        # IPOPT's interface builds a gradient of the NLP (for the final multipliers):
        # the reverse derivatives of f and g go into their libraries
        fns = {name: compiled(fn, derivatives=(fn.reverse(1),) if name in ("f", "g") else ())
               for name, fn in derivative_functions(settings).items()}
        fns["hess_lag"] = fns.pop("hess_exact" if hessian == "exact" else "hess_gn")
    else:
        fns = {name: generated(settings, f"nlp:{name}")
               for name in ("f", "g", "grad_f", "jac_g")}
        fns["hess_lag"] = generated(settings, "nlp:hess_exact" if hessian == "exact"
                                    else "nlp:hess_lag")
    w, p = ca.MX.sym("w", ocp.w.numel()), ca.MX.sym("p", ocp.p.numel())
    # f and g as separate calls: IPOPT's nlp_f then never evaluates the model
    nlp = {"x": w, "p": p, "f": fns["f"](w, p), "g": fns["g"](w, p)}
    return ca.nlpsol("tracopt_mpc_nmpc", "ipopt", nlp,
                     {**opts, "grad_f": fns["grad_f"], "jac_g": fns["jac_g"],
                      "hess_lag": fns["hess_lag"]})


@cache
def derivative_functions(settings: OCPSettings) -> dict:
    """IPOPT's functions of the OCP for settings the generated ones of codegen do not cover.

    The route of ``slip_smoothing`` > 0 (the structured interval Jacobian of
    :func:`tracopt.mpc.codegen.nlp_functions` has the kink of max(s, 0) written in):
    the same structure, with the interval's derivatives by CasADi's AD on the SX
    interval :func:`tracopt.mpc.ocp.interval_function` (which has the smoothing):

    ``f`` (w, p) -> cost (model-free); ``g`` (w, p) -> g; ``grad_f`` (w, p) -> (f,
    grad f); ``jac_g`` (w, p) -> (g, Jg), the gap rows from the interval Jacobians
    (x_next, A, B) mapped over the stages, the rest by AD on the model-free part;
    ``hess_exact`` (w, p, lam_f, lam_g) -> the upper triangle of the Hessian of the
    Lagrangian lam_f f + lam_g' g: the model-free part by AD, minus, per stage, the
    interval's Hessian weighted by the gap multipliers mu_k
    (:func:`tracopt.mpc.codegen.interval_hessian_function`, mapped); ``hess_gn``, the
    Gauss–Newton one 2 lam_f JR' JR. Uncompiled (:func:`nlp_solver` compiles them);
    the names of inputs and outputs nlpsol expects.

    Examples
    --------
    >>> fns = derivative_functions(OCPSettings(horizon=2, slip_smoothing=0.01))
    >>> sorted(fns), fns["jac_g"].size_out(1)
    (['f', 'g', 'grad_f', 'hess_exact', 'hess_gn', 'jac_g'], (17, 15))
    """
    n, lay, ocp = settings.horizon, layout(settings), discretise(settings)
    tag = hashlib.sha256(repr(settings).encode()).hexdigest()[:10]
    interval = interval_function(settings)
    x, u = ca.SX.sym("x", NX), ca.SX.sym("u")
    fe, soil = ca.SX.sym("f_ext"), ca.SX.sym("soil", interval.size1_in(3))
    xn = interval(x, u, fe, soil)
    int_jac = ca.Function(f"tracopt_mpc_adintjac_{tag}", [x, u, fe, soil],
                          [xn, ca.jacobian(xn, x), ca.jacobian(xn, u)])
    # SX symbols: w, p, the interval ends xf and Jacobians (Jx, Ju) at w
    ws, ps = ca.SX.sym("w", lay.n_w), ca.SX.sym("p", NP)
    xf, jx, ju = ca.SX.sym("xf", NX, n), ca.SX.sym("Jx", NX, NX * n), ca.SX.sym("Ju", NX, n)
    c = ca.SX.sym("c", lay.n_w)  # the linearisation point (= w)
    Xs, Us, _ = stage_matrices(settings, ws)
    Xc, Uc, _ = stage_matrices(settings, c)
    lin = ca.horzcat(*[xf[:, k] + ca.mtimes(jx[:, NX * k:NX * (k + 1)], Xs[:, k] - Xc[:, k])
                       + ju[:, k] * (Us[k] - Uc[k]) for k in range(n)])
    g_lin, _ = constraints_and_residuals(settings, ws, ps, lin)
    g_free, _ = constraints_and_residuals(settings, ws, ps, xf)
    _, Rs = constraints_and_residuals(settings, ws, ps, ca.SX.zeros(NX, n))
    cw = linear_cost_weights(settings)
    cost = ca.sumsqr(Rs) + ca.dot(cw, ws)
    JRs = ca.jacobian(Rs, ws)
    jac_asm = ca.Function(f"tracopt_mpc_adjacasm_{tag}", [ws, ps, xf, jx, ju],
                          [g_free, ca.jacobian(g_lin, ws)])
    lam_f, lam_g = ca.SX.sym("lam_f"), ca.SX.sym("lam_g", ocp.g.numel())
    hk = ca.SX.sym("Hk", NX + 1, (NX + 1) * n)
    quad = 0
    for k in range(n):
        zk = ca.vertcat(Xs[:, k], Us[k])
        quad += 0.5 * ca.bilin(hk[:, (NX + 1) * k:(NX + 1) * (k + 1)], zk, zk)
    lag = lam_f * cost + ca.dot(lam_g, g_free)  # g_free is linear in xf
    hess_asm = ca.Function(f"tracopt_mpc_adhessasm_{tag}", [ws, ps, lam_f, lam_g, hk],
                           [ca.triu(ca.hessian(lag, ws)[0] - ca.hessian(quad, ws)[0])])
    # MX wrappers: the interval functions mapped over the stages
    wm, pm = ca.MX.sym("x", lay.n_w), ca.MX.sym("p", NP)
    lfm, lgm = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", ocp.g.numel())
    Xm, Um, _ = stage_matrices(settings, wm)
    fem, soilm = pm[PARAMETERS.external_force], pm[PARAMETERS.soil]
    xfm, jxm, jum = int_jac.map(n, "serial")(Xm[:, :n], Um, fem, soilm)
    gm, Jgm = jac_asm(wm, pm, xfm, jxm, jum)
    gaps = lay.state_rows[1:]  # (N, nx): the rows of x_{k+1} = F(x_k, u_k), contiguous
    mum = ca.reshape(lgm[int(gaps[0, 0]):int(gaps[-1, -1]) + 1], NX, n)
    hkm = interval_hessian_function(settings).map(n, "serial")(Xm[:, :n], Um, fem, soilm, mum)
    return {
        "f": ca.Function(f"tracopt_mpc_adf_{tag}", [ws, ps], [cost], ["x", "p"], ["f"]),
        "g": ca.Function(f"tracopt_mpc_adg_{tag}", [ocp.w, ocp.p], [ocp.g], ["x", "p"], ["g"]),
        "grad_f": ca.Function(f"tracopt_mpc_adgradf_{tag}", [ws, ps],
                              [cost, 2 * ca.mtimes(JRs.T, Rs) + cw], ["x", "p"], ["f", "grad_f_x"]),
        "jac_g": ca.Function(f"tracopt_mpc_adjacg_{tag}", [wm, pm], [gm, Jgm],
                             ["x", "p"], ["g", "jac_g_x"]),
        "hess_exact": ca.Function(f"tracopt_mpc_adhess_{tag}", [wm, pm, lfm, lgm],
                                  [hess_asm(wm, pm, lfm, lgm, hkm)],
                                  ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"]),
        "hess_gn": ca.Function(f"tracopt_mpc_adhessgn_{tag}", [ws, ps, lam_f, lam_g],
                               [ca.triu(2 * lam_f * ca.mtimes(JRs.T, JRs))],
                               ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"]),
    }


class NMPC:
    """Nonlinear MPC with IPOPT, warm-started primal and dual.

    Parameters
    ----------
    settings : OCPSettings
    max_iter : int
        IPOPT iteration limit per step (a step that reaches it is a failed solve).
    hessian : {"exact", "gauss-newton", "exact-sx"}
        See :func:`nlp_solver`.
    ipopt_options : dict, optional
        IPOPT options that override those of :func:`solver_options` (e.g. a tighter
        ``tol``).

    Examples
    --------
    >>> import tracopt
    >>> from tracopt.mpc import NMPC, OCPSettings
    >>> controller = NMPC(OCPSettings())  # doctest: +SKIP
    >>> res = controller.step([0.1, 1.45, 0.028], 3.0, 0.1, 3.0,
    ...                       tracopt.soils.get("lunar"), 0.5)  # doctest: +SKIP
    >>> res.success, res.status  # doctest: +SKIP
    (True, 'Solve_Succeeded')
    """

    name = "nmpc"

    def __init__(self, settings: OCPSettings, *, max_iter: int = 50,
                 hessian: str = "exact", ipopt_options: dict | None = None):
        self.settings = settings
        self.solver = nlp_solver(settings, max_iter, hessian,
                                 tuple(sorted((ipopt_options or {}).items())))
        self._ocp = discretise(settings)
        self._layout = layout(settings)
        self.reset()

    def reset(self):
        """Forget the previous solution (the next step starts cold)."""
        self._w = self._lam_g = self._lam_x = None
        self._plan_ok = None

    def step(self, x, u_prev, v_ref, f_ext, soil, bound, *, shift_guess: bool = True
             ) -> StepResult:
        """Solve the OCP at state ``x`` and return the input to apply.

        Parameters
        ----------
        x : array (nx,)
            Measured state (v [m/s], omega [rad/s], h [m]).
        u_prev : float [N m]
            Input applied in the previous interval.
        v_ref : float [m/s]
            Speed reference.
        f_ext : float [N]
            External (rail) force predicted constant over the horizon.
        soil : Soil
            Soil of the prediction model.
        bound : float [-]
            Largest allowed h/r, (1 - margin) times the tractive limit.
        shift_guess : bool
            Shift the previous solution by one interval (True in closed loop; False to
            iterate at a fixed state).

        Returns
        -------
        StepResult
            The torque to apply (the fallback if the solve failed), the IPOPT status
            and whether it passed :data:`RULE`, the time and iterations, the plan.
        """
        st, ocp, lay = self.settings, self._ocp, self._layout
        t0 = time.perf_counter()
        p = parameters(x, u_prev, v_ref, f_ext, soil, bound)
        if self._w is None:
            w0 = initial_guess(st, x, u_prev)
            warm = {}
        elif shift_guess:  # stage k+1 of the previous solution becomes stage k
            w0 = shift(st, self._w)
            warm = {"lam_g0": shift_multipliers(st, self._lam_g),
                    "lam_x0": shift(st, self._lam_x)}
        else:
            w0 = self._w.copy()
            warm = {"lam_g0": self._lam_g, "lam_x0": self._lam_x}
        w0[lay.x[0]] = x
        sol = optim.solve(self.solver, RULE, x0=w0, p=p, lbx=ocp.lbw, ubx=ocp.ubw,
                          lbg=ocp.lbg, ubg=ocp.ubg, **warm)
        w = sol.x
        ok = sol.converged and bool(np.all(np.isfinite(w)))
        if ok:
            self._w, self._lam_g, self._lam_x = w, sol.lam_g, sol.lam_x
            torque = float(w[lay.u[0]])
            self._plan_ok = w
        else:
            torque = fallback_torque(st, self._plan_ok, u_prev)
            if self._plan_ok is not None:
                self._plan_ok = shift(st, self._plan_ok)
        elapsed = time.perf_counter() - t0
        plan = w if ok else (self._plan_ok if self._plan_ok is not None else w)
        return StepResult(torque, ok, sol.status, elapsed, sol.iterations, plan)
