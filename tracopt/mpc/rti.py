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
straight into preallocated scipy CSC matrices of fixed sparsity, and solved by OSQP
through ``qpsolvers.solve_problem``, warm started (``initvals``) with the previous
step shifted; the new plan is w_bar + D z. One QP per step,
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

from .codegen import generated, qp_nonzeros_function, variable_scale
from .nmpc import StepResult, fallback_torque
from .ocp import NP, NX, OCPSettings, discretise, initial_guess, layout, shift_index

#: Hessian regularisation delta (the states without a cost term get a tiny curvature).
REGULARISATION = 1e-8
#: OSQP settings (forwarded by qpsolvers) of the closed loop. Tolerances 1e-4 in the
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


class RTI:
    """Real-time iteration MPC with OSQP (via qpsolvers) and generated derivative code.

    Parameters
    ----------
    settings : OCPSettings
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
    OSQP is warm-started with the previous z shifted by one stage and with the step
    size rho its adaptive-rho rule ended with in the previous step (``rho``, a setup
    option forwarded by qpsolvers).
    """

    name = "rti"

    def __init__(self, settings: OCPSettings, *, osqp_options: dict | None = None,
                 compiled: bool = True):
        _pin_osqp_algebra()
        self.settings = settings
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
                out = sp.csc_matrix((np.zeros(spars.nnz()), np.array(spars.row(), np.int32),
                                     np.array(spars.colind(), np.int32)), shape=spars.shape)
                out.has_sorted_indices = True  # CasADi's column-compressed rows are sorted
                self._buffer.set_res(i, memoryview(out.data))
            self._qp.append(out)
        self._soil = self._soil_vector = None
        self.reset()

    def reset(self):
        """Forget the previous solution."""
        self._w = None
        self._z = None
        self._rho = None

    def _parameters(self, x, u_prev, v_ref, f_ext, soil, bound):
        """Fill the parameter buffer p (layout of :func:`tracopt.mpc.ocp.parameters`)."""
        p = self._p_in
        p[0:NX] = x
        p[NX], p[NX + 1], p[NX + 2], p[NP - 1] = u_prev, v_ref, f_ext, bound
        if soil is not self._soil:
            self._soil, self._soil_vector = soil, np.asarray(soil.parameter_vector(), float)
        p[NX + 3:NP - 1] = self._soil_vector

    def step(self, x, u_prev, v_ref, f_ext, soil, bound, *, shift_guess: bool = True
             ) -> StepResult:
        """One RTI step at state ``x`` (arguments as :meth:`tracopt.mpc.nmpc.NMPC.step`)."""
        from qpsolvers import Problem, solve_problem

        st, lay = self.settings, self._lay
        t0 = time.perf_counter()
        self._parameters(x, u_prev, v_ref, f_ext, soil, bound)
        if self._w is None:
            w_bar = initial_guess(st, x, u_prev)
        else:
            w_bar = self._w[self._shift] if shift_guess else self._w.copy()
        self._w_in[:] = w_bar
        self._eval()
        P, q, G, h, A, b = self._qp
        init = None
        if self._z is not None:
            init = self._z[self._shift] if shift_guess else self._z
        options = self.options if self._rho is None else {**self.options, "rho": self._rho}
        try:
            sol = solve_problem(Problem(P, q, G, h, A, b), solver="osqp", initvals=init,
                                **options)
            info = sol.extras["info"]
            iterations, status = int(info.iter), str(info.status)
            found = bool(sol.found) and sol.x is not None and bool(np.all(np.isfinite(sol.x)))
        except Exception as exc:  # noqa: BLE001 (a solver error is a failed step, never a crash)
            found, status, iterations = False, f"error: {exc}", 0
        if found:
            z = np.array(sol.x, float)
            self._w = w_bar + self._scale * z
            self._z = z
            if self.options.get("adaptive_rho", True) and np.isfinite(info.rho_estimate) \
                    and info.rho_estimate > 0:
                self._rho = float(info.rho_estimate)
            torque = float(np.clip(self._w[lay.u[0]], st.torque_min, st.torque_max))
            plan = self._w
        else:
            torque = fallback_torque(st, self._w, u_prev)
            self._w = w_bar if self._w is not None else None
            self._z = None
            self._rho = None
            plan = w_bar
        return StepResult(torque, found, status, time.perf_counter() - t0, iterations, plan)
