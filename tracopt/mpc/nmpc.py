"""Nonlinear MPC: the OCP of :mod:`tracopt.mpc.ocp` solved by IPOPT at every step.

The solver is built once per :class:`~tracopt.mpc.ocp.OCPSettings` (and iteration
limit, Hessian choice, IPOPT options) and cached. By default IPOPT evaluates the
generated, compiled functions of :mod:`tracopt.mpc.codegen` (one evaluation of
residuals, constraints and their Jacobians per iterate, shared by f, g, their
derivatives and the Gauss–Newton Hessian). Each step is warm-started with the previous
solution shifted by one interval, primal *and* dual (``lam_x0``, ``lam_g0``), with
IPOPT's ``warm_start_init_point: yes``, a small initial barrier parameter and small
bound pushes (IPOPT options reference, "Warm Start").

A step whose IPOPT return status is not a success is a *failed solve*: it is counted,
and the controller applies the documented fallback input (see :class:`StepResult`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from functools import cache

import casadi as ca
import numpy as np

from .ocp import OCPSettings, discretise, initial_guess, layout, parameters, shift

#: IPOPT return statuses accepted as a solution.
SUCCESS = ("Solve_Succeeded", "Solved_To_Acceptable_Level")

#: IPOPT options of the controller (see the IPOPT options reference: warm starts need
#: warm_start_init_point and the multipliers; the push options keep the warm point
#: where it is instead of moving it into the interior).
IPOPT_OPTIONS = {
    "print_level": 0, "sb": "yes", "tol": 1e-6, "acceptable_tol": 1e-4,
    "max_iter": 50, "linear_solver": "mumps", "mu_strategy": "monotone",
    "warm_start_init_point": "yes", "warm_start_bound_push": 1e-8,
    "warm_start_slack_bound_push": 1e-8, "warm_start_mult_bound_push": 1e-8,
    "mu_init": 1e-4,
}


@dataclass(frozen=True)
class StepResult:
    """One control step of an MPC controller.

    Attributes
    ----------
    torque : float [N m]
        The input to apply. For a failed solve the fallback: the next torque of the
        last successful plan (shifted) if there is one, else the previous input, in both
        cases clipped to the torque and torque-rate bounds.
    success : bool
        Whether the solver reported success.
    status : str
        The solver's status (IPOPT return status, OSQP status string).
    solve_time : float [s]
        Wall time of the step (time.perf_counter), linearisation and solve included.
    iterations : int
    plan : ndarray
        The decision vector w of the plan (the warm start of the next step).
    """

    torque: float
    success: bool
    status: str
    solve_time: float
    iterations: int
    plan: np.ndarray = field(repr=False, compare=False)


@cache
def nlp_solver(settings: OCPSettings, max_iter: int = 50, hessian: str = "gauss-newton",
               options: tuple = ()) -> ca.Function:
    """The cached IPOPT solver of the OCP (one per settings, iteration limit, Hessian, options).

    ``options`` is a tuple of (name, value) IPOPT options overriding :data:`IPOPT_OPTIONS`.

    ``hessian="gauss-newton"`` (default): IPOPT is given the generated, compiled
    functions of :mod:`tracopt.mpc.codegen` for the cost, the constraints, their
    Jacobians, and the Gauss–Newton Hessian 2 lam_f JR' JR of the Lagrangian (the
    constraints' curvature left out; same KKT points, see :mod:`tracopt.mpc.ocp`), via
    nlpsol's ``grad_f``, ``jac_g`` and ``hess_lag`` options. ``hessian="exact"``: the
    exact Hessian by CasADi's AD on the expanded SX graph, uncompiled (1.5 million
    instructions at N = 20: a reference variant, too slow for real time).
    """
    from .codegen import generated

    ocp = discretise(settings)
    ipopt = {**IPOPT_OPTIONS, "max_iter": int(max_iter), **dict(options)}
    opts = {"print_time": False, "error_on_fail": False, "calc_lam_p": False, "ipopt": ipopt}
    if hessian == "exact":
        nlp = {"x": ocp.w, "p": ocp.p, "f": ocp.cost, "g": ocp.g}
        return ca.nlpsol("tracopt_mpc_nmpc_exact", "ipopt", nlp, {**opts, "expand": True})
    if hessian != "gauss-newton":
        raise ValueError(f"hessian must be 'gauss-newton' or 'exact', got {hessian!r}")
    memo = _Memo(generated(settings))
    values, lin = _Values(settings, memo), _Linearisation(memo)
    w, p = ca.MX.sym("w", ocp.w.numel()), ca.MX.sym("p", ocp.p.numel())
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", ocp.g.numel())
    mask = np.zeros(ocp.w.numel())
    mask[ocp.layout.e.ravel()] = settings.slack_l1
    R, g = values(w, p)
    f = ca.sumsqr(R) + ca.dot(mask, w)
    R1, JR, g1, Jg = lin(w, p)
    grad_f = ca.Function("grad_f", [w, p], [ca.sumsqr(R1) + ca.dot(mask, w),
                                            2 * ca.mtimes(JR.T, R1) + mask])
    jac_g = ca.Function("jac_g", [w, p], [g1, Jg])
    hess = ca.triu(2 * lam_f * ca.mtimes(JR.T, JR))
    hess_lag = ca.Function("hess_lag", [w, p, lam_f, lam_g], [hess])
    _KEEP.extend([values, lin])  # Callbacks must outlive the solver that calls them
    nlp = {"x": w, "p": p, "f": f, "g": g}
    return ca.nlpsol("tracopt_mpc_nmpc", "ipopt", nlp,
                     {**opts, "grad_f": grad_f, "jac_g": jac_g, "hess_lag": hess_lag})


_KEEP = []


class _Memo:
    """The compiled linearisation, evaluated once per distinct (w, p).

    IPOPT asks for f and g at a trial point and then for the gradient, the Jacobian
    and the Hessian at the accepted one: all come from one evaluation of the generated
    ``(w, p) -> (R, JR, g, Jg)``.
    """

    def __init__(self, function: ca.Function):
        self.function = function
        self._key = None
        self._out = None

    def get(self, w, p):
        key = (bytes(np.asarray(w).data), bytes(np.asarray(p).data))
        if key != self._key:
            self._out = self.function(w, p)
            self._key = key
        return self._out


class _Linearisation(ca.Callback):
    """(w, p) -> (R, JR, g, Jg) from the shared :class:`_Memo`."""

    def __init__(self, memo: _Memo):
        ca.Callback.__init__(self)
        self._memo = memo
        self.construct(f"tracopt_mpc_lin_cb_{id(self)}", {})

    def get_n_in(self):
        return 2

    def get_n_out(self):
        return 4

    def get_sparsity_in(self, i):
        return self._memo.function.sparsity_in(i)

    def get_sparsity_out(self, i):
        return self._memo.function.sparsity_out(i)

    def eval(self, arg):
        return list(self._memo.get(arg[0], arg[1]))


class _Values(ca.Callback):
    """(w, p) -> (R, g) from the shared :class:`_Memo`, with its Jacobian.

    IPOPT's interface builds a gradient function of the NLP at initialisation; a
    Callback with a Jacobian lets it do so on top of the generated functions (the
    Jacobian with respect to p is not provided: ``calc_lam_p`` is off).
    """

    def __init__(self, settings: OCPSettings, memo: _Memo):
        ca.Callback.__init__(self)
        self._memo = memo
        self._ocp = discretise(settings)
        self.construct(f"tracopt_mpc_values_cb_{id(self)}", {})

    def get_n_in(self):
        return 2

    def get_n_out(self):
        return 2

    def get_sparsity_in(self, i):
        return ca.Sparsity.dense((self._ocp.w if i == 0 else self._ocp.p).numel(), 1)

    def get_sparsity_out(self, i):
        return ca.Sparsity.dense((self._ocp.residuals if i == 0 else self._ocp.g).numel(), 1)

    def eval(self, arg):
        out = self._memo.get(arg[0], arg[1])
        return [out[0], out[2]]

    def has_jacobian(self):
        return True

    def get_jacobian(self, name, inames, onames, opts):
        w = ca.MX.sym("w", self._ocp.w.numel())
        p = ca.MX.sym("p", self._ocp.p.numel())
        outs = [ca.MX.sym(n, self.sparsity_out(i)) for i, n in enumerate(("R", "g"))]
        _, JR, _, Jg = self._memo.function(w, p)
        zr = ca.MX(JR.shape[0], p.numel())
        zg = ca.MX(Jg.shape[0], p.numel())
        return ca.Function(name, [w, p, *outs], [JR, zr, Jg, zg], inames, onames, opts)


def fallback_torque(settings: OCPSettings, plan, u_prev: float) -> float:
    """The fallback input of a failed step (see :class:`StepResult`)."""
    lay = layout(settings)
    u = float(plan[lay.u[1]]) if plan is not None and settings.horizon > 1 else float(u_prev)
    u = min(max(u, u_prev - settings.max_step), u_prev + settings.max_step)
    return float(np.clip(u, settings.torque_min, settings.torque_max))


class NMPC:
    """Nonlinear MPC with IPOPT, warm-started primal and dual.

    Parameters
    ----------
    settings : OCPSettings
    max_iter : int
        IPOPT iteration limit per step (a step that reaches it is a failed solve).
    hessian : {"gauss-newton", "exact"}
        See :func:`nlp_solver`.
    ipopt_options : dict, optional
        Overrides of :data:`IPOPT_OPTIONS` (e.g. a tighter ``tol``).
    """

    name = "nmpc"

    def __init__(self, settings: OCPSettings, *, max_iter: int = 50,
                 hessian: str = "gauss-newton", ipopt_options: dict | None = None):
        self.settings = settings
        self.solver = nlp_solver(settings, max_iter, hessian,
                                 tuple(sorted((ipopt_options or {}).items())))
        self._ocp = discretise(settings)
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
        x : array (3,)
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
        """
        st, ocp = self.settings, self._ocp
        t0 = time.perf_counter()
        p = parameters(x, u_prev, v_ref, f_ext, soil, bound)
        if self._w is None:
            w0 = initial_guess(st, x, u_prev)
            args = {}
        else:
            w0 = shift(st, self._w) if shift_guess else self._w
            lam_g = self._lam_g
            if shift_guess:  # multipliers of stage k+1 become those of stage k
                lam_g = _shift_multipliers(st, lam_g)
            args = {"lam_g0": lam_g, "lam_x0": shift(st, self._lam_x) if shift_guess
                    else self._lam_x}
        w0 = w0.copy()
        w0[layout(st).x[0]] = x
        sol = self.solver(x0=w0, p=p, lbx=ocp.lbw, ubx=ocp.ubw, lbg=ocp.lbg, ubg=ocp.ubg,
                          **args)
        stats = self.solver.stats()
        status = stats.get("return_status", "unknown")
        w = np.asarray(sol["x"]).ravel()
        ok = status in SUCCESS and bool(np.all(np.isfinite(w)))
        if ok:
            self._w = w
            self._lam_g = np.asarray(sol["lam_g"]).ravel()
            self._lam_x = np.asarray(sol["lam_x"]).ravel()
            torque = float(w[layout(st).u[0]])
            self._plan_ok = w
        else:
            torque = fallback_torque(st, self._plan_ok, u_prev)
            if self._plan_ok is not None:
                self._plan_ok = shift(st, self._plan_ok)
        elapsed = time.perf_counter() - t0
        return StepResult(torque, ok, status, elapsed, int(stats.get("iter_count", 0)),
                          w if ok else (self._plan_ok if self._plan_ok is not None else w))


def _shift_multipliers(settings: OCPSettings, lam_g: np.ndarray) -> np.ndarray:
    """Shift the constraint multipliers stage-wise (layout of :func:`discretise`)."""
    n, nx = settings.horizon, 3
    out = lam_g.copy()
    gaps = out[nx:nx * (n + 1)].reshape(n, nx)
    gaps[:-1] = gaps[1:].copy()
    base = nx * (n + 1)
    for block in range(4):  # sinkage, slip max, slip min, rate: n rows each
        seg = out[base + block * n: base + (block + 1) * n]
        seg[:-1] = seg[1:].copy()
    return out
