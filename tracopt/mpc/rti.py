"""Real-time iteration (RTI): one sparse QP per control step, solved by OSQP.

At each step the OCP of :mod:`tracopt.mpc.ocp` is linearised along the previous
solution shifted by one interval (w_bar), with the generated, compiled functions of
:mod:`tracopt.mpc.codegen` (residuals, constraints and their exact Jacobians), and
the Gauss–Newton QP in the step d = w - w_bar,

    minimise   1/2 d' (2 JR' JR + delta I) d + (2 JR' R + rho_1 1_e)' d
    s.t.       g(w_bar) + Jg d = 0                      (initial state and gaps)
               lbg <= g(w_bar) + Jg d <= ubg            (sinkage, slip, torque rate)
               lbw <= w_bar + d <= ubw                  (torque bounds, slacks >= 0)

is assembled in the generated C code (:func:`tracopt.mpc.codegen.qp_function`), wrapped
as scipy CSC matrices and solved by OSQP through ``qpsolvers.solve_problem``, warm
started (``initvals``) with the previous step shifted; the new plan is w_bar + d. One QP per step,
no line search (Diehl, Bock, Schlöder, "A real-time iteration scheme for nonlinear
optimization in optimal feedback control", SIAM J. Control Optim. 43, 2005). Repeated
at a fixed state (``shift_guess=False``) the iteration is an SQP method that converges
to the KKT point of the NMPC (same OCP, see tests/test_mpc_controllers.py).

A QP that OSQP does not solve is a failed step: counted, with the fallback input of
:class:`tracopt.mpc.nmpc.StepResult`.
"""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp

from .codegen import generated
from .nmpc import StepResult, fallback_torque
from .ocp import OCPSettings, discretise, initial_guess, layout, parameters, shift

#: Hessian regularisation delta (the states without a cost term get a tiny curvature).
REGULARISATION = 1e-8
#: OSQP settings (forwarded by qpsolvers) of the closed loop; the tolerance
#: 1e-4 is far below what the prediction model resolves (its DP is within 0.03 N).
OSQP_OPTIONS = {"eps_abs": 1e-4, "eps_rel": 1e-4, "max_iter": 4000, "polish": False}


def _vec(dm) -> np.ndarray:
    return np.asarray(dm.full()).ravel()


def _csc(dm) -> sp.csc_matrix:
    """A casadi DM (sparse, column-compressed) as a scipy csc_matrix, without densifying."""
    spars = dm.sparsity()
    return sp.csc_matrix((np.asarray(dm.nonzeros()), np.asarray(spars.row()),
                          np.asarray(spars.colind())), shape=dm.shape)


class RTI:
    """Real-time iteration MPC with OSQP (via qpsolvers) and generated derivative code.

    Parameters
    ----------
    settings : OCPSettings
    osqp_options : dict, optional
        Overrides of :data:`OSQP_OPTIONS` (e.g. ``max_iter`` to force a failure).
    compiled : bool
        Use the generated C code (default); False uses the CasADi functions (slower).
    """

    name = "rti"

    def __init__(self, settings: OCPSettings, *, osqp_options: dict | None = None,
                 compiled: bool = True):
        from .codegen import qp_function

        self.settings = settings
        self.options = {**OSQP_OPTIONS, **(osqp_options or {})}
        #: (w, p) -> (P, q, A, b, G, h), generated C (or the CasADi function)
        self.qp_data = generated(settings, "qp") if compiled else qp_function(settings)
        ocp = discretise(settings)
        self._lay = layout(settings)
        self._lbw, self._ubw = ocp.lbw, ocp.ubw
        self.reset()

    def reset(self):
        """Forget the previous solution."""
        self._w = None
        self._d = None

    def step(self, x, u_prev, v_ref, f_ext, soil, bound, *, shift_guess: bool = True
             ) -> StepResult:
        """One RTI step at state ``x`` (arguments as :meth:`tracopt.mpc.nmpc.NMPC.step`)."""
        from qpsolvers import Problem, solve_problem

        st, lay = self.settings, self._lay
        t0 = time.perf_counter()
        p = parameters(x, u_prev, v_ref, f_ext, soil, bound)
        if self._w is None:
            w_bar = initial_guess(st, x, u_prev)
        else:
            w_bar = shift(st, self._w) if shift_guess else self._w.copy()
        P, q, A, b, G, h = self.qp_data(w_bar, p)
        problem = Problem(_csc(P), _vec(q), _csc(G), _vec(h), _csc(A), _vec(b),
                          self._lbw - w_bar, self._ubw - w_bar)
        init = None
        if self._d is not None:
            init = shift(st, self._d) if shift_guess else self._d
        try:
            sol = solve_problem(problem, solver="osqp", initvals=init, **self.options)
            iterations = int(sol.extras["info"].iter)
            found = bool(sol.found) and sol.x is not None and bool(np.all(np.isfinite(sol.x)))
            status = str(sol.extras.get("info").status) if sol.extras.get("info") is not None \
                else ("solved" if found else "failed")
        except Exception as exc:  # noqa: BLE001 (a solver error is a failed step, never a crash)
            found, status, iterations = False, f"error: {exc}", 0
        if found:
            d = np.asarray(sol.x, float)
            self._w = w_bar + d
            self._d = d
            torque = float(np.clip(self._w[lay.u[0]], st.torque_min, st.torque_max))
            plan = self._w
        else:
            torque = fallback_torque(st, self._w, u_prev)
            self._w = w_bar if self._w is not None else None
            self._d = None
            plan = w_bar
        return StepResult(torque, found, status, time.perf_counter() - t0, iterations, plan)
