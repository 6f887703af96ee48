"""Real-time iteration (RTI): one sparse QP per control step, solved by OSQP.

At each step the OCP of :mod:`tracopt.mpc.ocp` is linearised along the previous
solution shifted by one interval (w_bar), with one call of a generated, compiled
function of :mod:`tracopt.mpc.codegen` (the interval Jacobians mapped over the
horizon, the constraints, the residuals and their exact Jacobians, assembled into
the QP), and the Gauss–Newton QP in the step d = w - w_bar = D z (D: variable scales),

    minimise   1/2 d' (2 JR' JR + delta I) d + (2 JR' R + rho_1 1_e)' d
    s.t.       g(w_bar) + Jg d = 0                      (initial state and gaps)
               lbg <= g(w_bar) + Jg d <= ubg            (sinkage, slip, torque rate)
               lbw <= w_bar + d <= ubw                  (torque bounds, slacks >= 0)

is assembled in the generated C code (:func:`tracopt.mpc.codegen.qp_nonzeros_function`)
straight into preallocated arrays of fixed sparsity, and solved by OSQP, warm started
with the previous step shifted; the new plan is w_bar + D z. Two QP back ends
(``qp_backend``): ``"osqp"`` (default, :class:`PersistentOSQP`) is the embedded use
of OSQP: one solver set up once for the fixed sparsity, then per step only the new
numbers (``update``), the shifted primal *and* dual solution (``warm_start``) and
``solve``; ``"qpsolvers"`` calls ``qpsolvers.solve_problem`` with the QP as
(P, q, G, h, A, b), primal warm start (``initvals``), which sets up a new
``osqp.OSQP`` each step. One QP per step,
no line search (Diehl, Bock, Schlöder, "A real-time iteration scheme for nonlinear
optimization in optimal feedback control", SIAM J. Control Optim. 43, 2005). Repeated
at a fixed state (``shift_guess=False``) the iteration is an SQP method that converges
to the KKT point of the NMPC (same OCP, see tests/test_mpc_controllers.py).

A QP that OSQP does not solve is a failed step: counted, with the fallback input of
:func:`tracopt.mpc.step.fallback_torque`. What counts as "not solved" is the QP
solver's own verdict only: a failure status, no (or a non-finite) solution, or an
exception of the solvers' own types (:func:`solver_exceptions`), reported as the
step's status ``"error: <message>"``. Any other exception (a ``TypeError``, an
``IndexError``, ...) is a bug and propagates with its traceback.
"""

from __future__ import annotations

import time
from functools import cache

import numpy as np
import scipy.sparse as sp

from ..common.errors import InputError, SolverError
from .codegen import (
    REGULARISATION,
    generated,
    qp_inequality_rows,
    qp_nonzeros_function,
    table_function,
    variable_scale,
)
from .layout import NP, PARAMETERS, constraint_shift_index, initial_guess, layout, shift_index
from .ocp import OCPSettings, discretise
from .step import StepResult, fallback_torque

__all__ = ["DEFAULT_QP_BACKEND", "OSQP_OPTIONS", "QP_BACKENDS", "REGULARISATION", "RTI",
           "PersistentOSQP", "solver_exceptions"]

#: QP back ends of :class:`RTI`.
QP_BACKENDS = ("qpsolvers", "osqp")
#: The default QP back end: the persistent OSQP solver (:class:`PersistentOSQP`).
DEFAULT_QP_BACKEND = "osqp"

#: OSQP settings of the closed loop (forwarded by qpsolvers, or the setup settings of
#: :class:`PersistentOSQP`). Tolerances 1e-4 in the
#: scaled QP (z of order one: 1e-4 is 1e-5 m/s of speed, 1e-6 m of sinkage, 2e-4 N m
#: of torque), far below what the prediction model resolves (its DP is within 0.03 N)
#: and below the torque resolution that matters for the plant; no polishing (an extra
#: factorisation; ``polishing`` is osqp 1.x's name of ``polish``); no printing; warm
#: start on (the primal of the shifted previous step, passed as ``initvals``, and the
#: step size rho of the previous step, see :class:`RTI`).
#: Termination checked every 5 iterations and rho adapted every 10 (osqp's defaults,
#: 25 and 0 = timed against the setup, cost 90 iterations a step in the stuck-risk
#: closed loop against 45, and make the iterations depend on the machine's load);
#: 3 Ruiz scaling passes instead of 10 (z is already of order one: same iterations,
#: shorter setup). ``raise_error=False``: the status is checked here.
OSQP_OPTIONS = {"eps_abs": 1e-4, "eps_rel": 1e-4, "max_iter": 4000, "polishing": False,
                "verbose": False, "warm_starting": True, "adaptive_rho": True,
                "check_termination": 5, "adaptive_rho_interval": 10, "scaling": 3,
                "raise_error": False}


@cache
def solver_exceptions() -> tuple:
    """The exception types by which the QP solvers report a failure of their own.

    ``osqp.interface.OSQPException`` (OSQP's wrapper re-raises its C errors as it),
    ``qpsolvers.exceptions.QPError`` (base of qpsolvers' errors) and ``ValueError``,
    which OSQP's bindings raise for data they reject (``update``, ``warm_start``:
    see ``osqp.interface.OSQP``) and qpsolvers documents for a solver that fails on a
    non-convex problem (``qpsolvers.solve_problem``). Only these, raised by a solver
    call, make a failed step; everything else propagates.

    Examples
    --------
    >>> ValueError in solver_exceptions(), TypeError in solver_exceptions()
    (True, False)
    """
    from osqp.interface import OSQPException
    from qpsolvers.exceptions import QPError

    return (OSQPException, QPError, ValueError)


def _pin_osqp_algebra():
    """Let osqp skip its failed imports of the optional cuda/mkl algebras at every OSQP().

    qpsolvers builds a new ``osqp.OSQP()`` per problem, and osqp looks for its cuda and
    mkl algebra modules each time (two failed imports, ~0.3 ms). Where only the builtin
    algebra exists we set osqp's own override (the ``OSQP_ALGEBRA_BACKEND`` variable,
    read into ``osqp.interface``) to it: the algebra osqp picks anyway.
    """
    try:
        from osqp import interface
    except ImportError:  # pragma: no cover (qpsolvers reports the missing solver)
        return
    if interface.OSQP_ALGEBRA_BACKEND is None \
            and interface.algebras_available() == ["builtin"]:
        interface.OSQP_ALGEBRA_BACKEND = "builtin"


class PersistentOSQP:
    """One ``osqp.OSQP`` object for the RTI's QPs of fixed sparsity (the embedded use of OSQP).

    The QP of a step, in the generated form (P upper triangle, q; G z <= h; A z = b),
    is passed to OSQP as l <= M z <= u with one constraint matrix M whose sparsity is
    built once here: the equality rows (l = u = b), then one row per constraint of g
    with a finite bound and one per entry of w with a finite bound. A constraint
    bounded on both sides (torque rate, torque) is *one* two-sided row (its G row
    of the upper bound; the negated G row of the lower bound gives l = -h), a
    constraint bounded below only is its negated G row with l = -inf: M has 2N rows
    fewer than [G; A] and its nonzeros are those of G and A as generated (no sign
    change; only l takes -h). The generated code writes
    the nonzeros of A and G into one array, b and h into another; the data of M, l and
    u are gathers from them through index arrays computed here (``numpy.take``; no
    scipy.sparse construction per step).

    Per step, after :meth:`load`: :meth:`solve` calls ``setup`` on the first step
    (scaling, symbolic and numeric KKT factorisation) and afterwards only
    ``update(q=, l=, u=, Px=, Ax=)`` (OSQP re-equilibrates and refactors numerically,
    the symbolic factorisation is kept), ``warm_start(x=, y=)`` with the given primal
    and dual guess (zeros without one) and ``solve``. The step size rho is OSQP's own
    between steps (adapted within each solve). An exception inside OSQP drops the
    solver: the next step sets it up again; one of :func:`solver_exceptions` is
    raised again as a :class:`tracopt.common.errors.SolverError` (``.status``
    ``"error: <message>"``), any other as it is.

    Parameters
    ----------
    settings : OCPSettings
    sparsity : dict
        CasADi sparsity of the generated outputs "P", "G" and "A".
    options : dict
        OSQP settings (``raise_error`` is not one: the status is returned).
    """

    def __init__(self, settings: OCPSettings, sparsity: dict, options: dict):
        lay = layout(settings)
        self.options = {k: v for k, v in options.items() if k != "raise_error"}
        up, lo, ub_i, lb_i = qp_inequality_rows(settings)
        n_b, n_h = lay.eq.size, len(up) + len(lo) + len(ub_i) + len(lb_i)
        inf_at = n_b + n_h  # self.hb[inf_at] = inf
        g_rows = ([("g", int(i)) for i in lay.eq]
                  + [("g", i) for i in sorted(set(up) | set(lo))]
                  + [("w", i) for i in sorted(set(ub_i) | set(lb_i))])
        offset = {"g": (up, lo, 0), "w": (ub_i, lb_i, len(up) + len(lo))}
        source, i_u, i_l, sign_l = [], [], [], []
        for kind, i in g_rows:
            if kind == "g" and i < n_b:  # equality row j = i of A
                source.append(i)
                i_u.append(i)
                i_l.append(i)
                sign_l.append(1.0)
                continue
            upper, lower, base = offset[kind]
            r_up = n_b + base + upper.index(i) if i in upper else None
            r_lo = n_b + base + len(upper) + lower.index(i) if i in lower else None
            if r_up is not None:
                source.append(r_up)
                i_u.append(r_up)
                i_l.append(r_lo if r_lo is not None else inf_at)
            else:  # -Jg z <= g - lbg: the negated row as it is, no upper bound
                source.append(r_lo)
                i_u.append(r_lo)
                i_l.append(inf_at)
            sign_l.append(-1.0)
        # M = [A; G][source]: the positions of M's nonzeros in (A.data, G.data), found
        # by building M once from matrices whose data are 1-based labels of them
        nnz_a, nnz_g = sparsity["A"].nnz(), sparsity["G"].nnz()
        labels = [_csc(sparsity["A"], 1.0 + np.arange(nnz_a)),
                  _csc(sparsity["G"], 1.0 + nnz_a + np.arange(nnz_g))]
        m = sp.vstack(labels, format="csr")[np.array(source), :].tocsc()
        m.sort_indices()
        if m.nnz != m.data.size or np.any(m.data < 1):  # pragma: no cover (a layout bug)
            raise RuntimeError("the combined constraint matrix lost or merged nonzeros")
        self.permutation = (m.data - 1).astype(np.intp)
        self.ga = np.empty(nnz_a + nnz_g)   # A.data then G.data (the generated code's)
        self.hb = np.empty(n_b + n_h + 1)   # b then h, then inf
        self.hb[inf_at] = np.inf
        self.i_u, self.i_l = np.array(i_u, np.intp), np.array(i_l, np.intp)
        self.sign_l = np.array(sign_l)
        self.matrix = sp.csc_matrix((np.zeros(m.nnz), m.indices.astype(np.int32),
                                     m.indptr.astype(np.int32)), shape=m.shape)
        self.matrix.has_sorted_indices = True
        self.l, self.u = np.empty(m.shape[0]), np.empty(m.shape[0])
        # dual warm start: the row of the same constraint one stage later
        row = {key: k for k, key in enumerate(g_rows)}
        g_next, w_next = constraint_shift_index(settings), shift_index(settings)
        self.dual_shift = np.array(
            [row[(kind, int(g_next[i] if kind == "g" else w_next[i]))] for kind, i in g_rows],
            np.intp)
        self.n, self.m = lay.n_w, m.shape[0]
        import osqp  # here, not in the first step (its import is not part of a step)
        from osqp.interface import SolverStatus

        self._osqp, self._solved = osqp, SolverStatus.OSQP_SOLVED
        self.solver = None

    def load(self):
        """M's data, l and u from the generated arrays ``ga`` and ``hb`` (gathers only)."""
        np.take(self.ga, self.permutation, out=self.matrix.data)
        np.take(self.hb, self.i_u, out=self.u)
        np.take(self.hb, self.i_l, out=self.l)
        self.l *= self.sign_l

    def solve(self, P, q, x=None, y=None):
        """Set up (first call) or update, warm start, solve: ``(results, solved)``."""
        try:
            if self.solver is None:
                solver = self._osqp.OSQP()
                solver.setup(P, q, self.matrix, self.l, self.u, **self.options)
                self.solver = solver
            else:
                self.solver.update(q=q, l=self.l, u=self.u, Px=P.data, Ax=self.matrix.data)
            self.solver.warm_start(x=np.zeros(self.n) if x is None else x,
                                   y=np.zeros(self.m) if y is None else y)
            res = self.solver.solve(raise_error=False)
        except solver_exceptions() as exc:
            self.solver = None  # set up again at the next step
            raise SolverError(f"OSQP failed: {exc}", status=f"error: {exc}") from exc
        except BaseException:
            self.solver = None  # its state is unknown
            raise
        return res, res.info.status_val == self._solved


def _csc(sparsity, data) -> sp.csc_matrix:
    """A scipy CSC matrix of a CasADi sparsity (CasADi's row indices are sorted)."""
    out = sp.csc_matrix((data, np.array(sparsity.row(), np.int32),
                         np.array(sparsity.colind(), np.int32)), shape=sparsity.shape)
    out.has_sorted_indices = True
    return out


class RTI:
    """Real-time iteration MPC with OSQP and generated derivative code.

    Parameters
    ----------
    settings : OCPSettings
    qp_backend : {"osqp", "qpsolvers"}
        "osqp" (default, :data:`DEFAULT_QP_BACKEND`): one persistent OSQP solver
        (:class:`PersistentOSQP`), updated with the new numbers each step and
        warm-started primal and dual; "qpsolvers": ``qpsolvers.solve_problem`` per step
        (a new OSQP solver each step, primal warm start).
    osqp_options : dict, optional
        Overrides of :data:`OSQP_OPTIONS` (e.g. ``max_iter`` to force a failure).
    compiled : bool
        Use the generated C code (default); False uses the CasADi functions (slower).

    Notes
    -----
    The QP data of a step come from one call of
    :func:`tracopt.mpc.codegen.qp_nonzeros_function` (generated C): it writes the
    nonzeros of P (upper triangle), G, A and the vectors q, h, b straight into the
    ``data`` arrays of preallocated ``scipy.sparse.csc_matrix`` objects (the sparsity is
    fixed), through CasADi's function buffer (no conversion, no allocation). The QP is
    in the scaled step z = D^-1 (w - w_bar) (:func:`tracopt.mpc.codegen.variable_scale`).
    With ``qp_backend="qpsolvers"`` OSQP is warm-started with the previous z shifted
    by one stage and with the step size rho its adaptive-rho rule ended with in the
    previous step (``rho``, a setup option forwarded by qpsolvers). With
    ``qp_backend="osqp"`` the generated code writes A's and G's nonzeros, b and h into
    the arrays of :class:`PersistentOSQP`, which gathers them into its one constraint
    matrix; it is warm-started with the previous z and OSQP's multipliers y, both
    shifted by one stage. After a failed step both start cold (z = 0, y = 0).

    Examples
    --------
    With the uncompiled CasADi functions (no C compilation) and a short horizon:

    >>> import tracopt
    >>> rti = RTI(OCPSettings(horizon=5), compiled=False)
    >>> res = rti.step([0.1, 1.45, 0.028], 3.0, 0.1, 3.0, tracopt.soils.get("lunar"), 0.5)
    >>> res.success, res.status, 0.0 <= res.torque <= 15.0
    (True, 'solved', True)
    """

    name = "rti"

    def __init__(self, settings: OCPSettings, *, qp_backend: str = DEFAULT_QP_BACKEND,
                 osqp_options: dict | None = None, compiled: bool = True):
        if qp_backend not in QP_BACKENDS:
            raise InputError(f"qp_backend must be one of {', '.join(QP_BACKENDS)}, "
                             f"got {qp_backend!r}")
        _pin_osqp_algebra()
        self.settings = settings
        self.qp_backend = qp_backend
        self.options = {**OSQP_OPTIONS, **(osqp_options or {})}
        #: (w, p) -> (P, q, G, h, A, b) nonzeros, generated C (or the CasADi function)
        self.qp_data = generated(settings, "qp-nonzeros") if compiled \
            else qp_nonzeros_function(settings)
        ocp = discretise(settings)
        self._lay = layout(settings)
        self._lbw, self._ubw = ocp.lbw, ocp.ubw
        self._scale = variable_scale(settings)
        self._shift = shift_index(settings)
        self._w_in = np.zeros(self._lay.n_w)
        self._p_in = np.zeros(NP)
        self._buffer, self._eval = self.qp_data.buffer()
        self._buffer.set_arg(0, memoryview(self._w_in))
        self._buffer.set_arg(1, memoryview(self._p_in))
        self._qp = []
        for i in range(self.qp_data.n_out()):
            spars = self.qp_data.sparsity_out(i)
            if spars.is_dense() and spars.size2() == 1:
                out = np.zeros(spars.size1())
                self._buffer.set_res(i, memoryview(out))
            else:
                out = _csc(spars, np.zeros(spars.nnz()))
                self._buffer.set_res(i, memoryview(out.data))
            self._qp.append(out)
        # with qp_backend="osqp" the outputs G, h, A, b go to PersistentOSQP's arrays
        # instead (their matrices in self._qp then stay unused)
        self._osqp = None
        if qp_backend == "qpsolvers":
            # imported here (~0.1 s), so that the first step does not pay for it
            from qpsolvers import Problem, solve_problem

            self._qpsolvers = (Problem, solve_problem)
        else:
            names = self.qp_data.name_out()
            sparsity = {k: self.qp_data.sparsity_out(names.index(k)) for k in ("P", "G", "A")}
            self._osqp = qp = PersistentOSQP(settings, sparsity, self.options)
            n_a, n_b = sparsity["A"].nnz(), self._qp[names.index("b")].size
            # the generated code writes A, G, b, h straight into the back end's arrays
            for key, view in (("A", qp.ga[:n_a]), ("G", qp.ga[n_a:]), ("b", qp.hb[:n_b]),
                              ("h", qp.hb[n_b:-1])):
                self._buffer.set_res(names.index(key), memoryview(view))
        self._soil = self._soil_vector = None
        self._table = None
        if settings.prediction_forces == "table":
            #: soil -> force table (table mode), generated C (or the CasADi function)
            self._table = generated(settings, "table") if compiled else table_function(settings)
            self._tab = np.zeros(self._table.size1_out(0))
            self._buffer.set_arg(2, memoryview(self._tab))
        self.reset()

    def reset(self):
        """Forget the previous solution."""
        self._w = None
        self._z = None
        self._y = None
        self._rho = None

    def _parameters(self, x, u_prev, v_ref, f_ext, soil, bound):
        """Fill the parameter buffer p (layout :data:`tracopt.mpc.ocp.PARAMETERS`)."""
        p, at = self._p_in, PARAMETERS
        p[at.state] = x
        p[at.torque], p[at.speed_reference] = u_prev, v_ref
        p[at.external_force], p[at.bound] = f_ext, bound
        if soil is not self._soil:
            vector = np.asarray(soil.parameter_vector(), float)
            if self._table is not None and (self._soil_vector is None
                                            or not np.array_equal(vector, self._soil_vector)):
                self._tab[:] = np.asarray(self._table(vector)).ravel()  # a soil change
            self._soil, self._soil_vector = soil, vector
        p[at.soil] = self._soil_vector

    def step(self, x, u_prev, v_ref, f_ext, soil, bound, *, shift_guess: bool = True,
             guess=None) -> StepResult:
        """One RTI step at state ``x`` (arguments as :meth:`tracopt.mpc.nmpc.NMPC.step`).

        With ``prediction_forces="table"`` a soil with other parameter values than the
        previous step's rebuilds the force table first (part of this step's time).

        Parameters
        ----------
        guess : array (n_w,), optional
            The linearisation point w_bar of this step, instead of the previous plan
            (shifted with ``shift_guess``) or, without a plan, the held state and input.

        Returns
        -------
        StepResult
            The torque (the fallback of :func:`tracopt.mpc.step.fallback_torque` if the
            QP failed), OSQP's status (``"error: <message>"`` for one of
            :func:`solver_exceptions`), the time, OSQP's iterations and the plan.

        Raises
        ------
        Exception
            Any exception of another type than :func:`solver_exceptions` (a bug)
            propagates unchanged.
        """
        st, lay = self.settings, self._lay
        t0 = time.perf_counter()
        self._parameters(x, u_prev, v_ref, f_ext, soil, bound)
        if guess is not None:
            w_bar = np.array(guess, float)
            if w_bar.shape != (lay.n_w,):
                raise InputError(f"guess must have {lay.n_w} entries, got shape {w_bar.shape}")
        elif self._w is None:
            w_bar = initial_guess(st, x, u_prev)
        else:
            w_bar = self._w[self._shift] if shift_guess else self._w.copy()
        self._w_in[:] = w_bar
        self._eval()
        solve = self._solve_osqp if self._osqp is not None else self._solve_qpsolvers
        try:
            x_sol, y_sol, info, found = solve(shift_guess)
        except SolverError as exc:  # the solver's own failure: a failed step
            found, status, iterations = False, exc.status, 0
        else:
            iterations, status = int(info.iter), str(info.status)
            found = found and x_sol is not None and bool(np.all(np.isfinite(x_sol)))
        if found:
            z = np.array(x_sol, float)
            self._w = w_bar + self._scale * z
            self._z = z
            self._y = None if y_sol is None else np.array(y_sol, float)
            if self._osqp is None and self.options.get("adaptive_rho", True) \
                    and np.isfinite(info.rho_estimate) and info.rho_estimate > 0:
                self._rho = float(info.rho_estimate)
            torque = float(np.clip(self._w[lay.u[0]], st.torque_min, st.torque_max))
            plan = self._w
        else:
            torque = fallback_torque(st, self._w, u_prev)
            self._w = w_bar if self._w is not None else None
            self._z = self._y = None
            self._rho = None
            plan = w_bar
        return StepResult(torque, found, status, time.perf_counter() - t0, iterations, plan)

    def _solve_qpsolvers(self, shift_guess):
        """The QP by ``qpsolvers.solve_problem``: (x, y, info, solved)."""
        Problem, solve_problem = self._qpsolvers
        P, q, G, h, A, b = self._qp
        init = None
        if self._z is not None:
            init = self._z[self._shift] if shift_guess else self._z
        options = self.options if self._rho is None else {**self.options, "rho": self._rho}
        try:
            sol = solve_problem(Problem(P, q, G, h, A, b), solver="osqp", initvals=init,
                                **options)
        except solver_exceptions() as exc:
            raise SolverError(f"OSQP failed: {exc}", status=f"error: {exc}") from exc
        return sol.x, None, sol.extras["info"], bool(sol.found)

    def _solve_osqp(self, shift_guess):
        """The QP by the persistent OSQP solver: (x, y, info, solved)."""
        qp = self._osqp
        qp.load()
        x = y = None
        if self._z is not None:
            x = self._z[self._shift] if shift_guess else self._z
            y = self._y[qp.dual_shift] if shift_guess else self._y
        res, solved = qp.solve(self._qp[0], self._qp[1], x, y)
        return res.x, res.y, res.info, bool(solved)
