"""Generated C code for the real-time iteration: the OCP's functions and their Jacobians.

One ``casadi.Function`` ``linearisation(w, p) -> (R, dR/dw, g, dg/dw)`` of the OCP of
:mod:`tracopt.mpc.ocp` (residuals R of the least-squares cost, constraints g, and their
exact sparse Jacobians by CasADi's AD) is generated as C code, compiled with the system
C compiler, loaded with ``casadi.external`` and cached on disk under a hash of the
generated code (:func:`tracopt._compile.compiled`). The shooting intervals enter as a
``map`` of one interval function and of its Jacobian, so the code stays small whatever
the horizon. Where no compiler exists (or ``TRACOPT_NO_COMPILE=1``) the uncompiled
CasADi function is used: same values, slower.

A second generated function, ``interval_jacobian(x, u, f_ext, soil) -> (x_next,
dx_next/dx, dx_next/du)``, is the model function with its derivatives on its own; the
tests compare it, and the linearisation, with the SX originals.
"""

from __future__ import annotations

from functools import cache

import casadi as ca
import numpy as np

from .._compile import compiled
from .ocp import OCPSettings, discretise, interval_function


@cache
def linearisation_function(settings: OCPSettings) -> ca.Function:
    """The uncompiled ``(w, p) -> (R, JR, g, Jg)`` (MX over SX interval functions)."""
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
    """
    from .rti import REGULARISATION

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


@cache
def values_function(settings: OCPSettings) -> ca.Function:
    """The uncompiled ``(w, p) -> (R, g)``: residuals and constraints, no derivatives."""
    ocp = discretise(settings)
    return ca.Function(f"tracopt_mpc_val_{_tag(settings)}", [ocp.w, ocp.p],
                       [ocp.residuals, ocp.g], ["w", "p"], ["R", "g"])


@cache
def interval_jacobian_function(settings: OCPSettings) -> ca.Function:
    """The uncompiled ``(x, u, f_ext, soil) -> (x_next, A, B)`` of one interval (SX)."""
    f = interval_function(settings)
    x, u, fe, soil = (ca.SX.sym(n, f.size1_in(i)) for i, n in enumerate(f.name_in()))
    xn = f(x, u, fe, soil)
    return ca.Function(f"tracopt_mpc_intjac_{_tag(settings)}", [x, u, fe, soil],
                       [xn, ca.jacobian(xn, x), ca.jacobian(xn, u)],
                       ["x", "u", "f_ext", "soil"], ["xf", "A", "B"])


def _tag(settings: OCPSettings) -> str:
    """A short name for the settings (the disk cache is keyed by the code's hash anyway)."""
    import hashlib

    return hashlib.sha256(repr(settings).encode()).hexdigest()[:10]


@cache
def generated(settings: OCPSettings, which: str = "linearisation") -> ca.Function:
    """Compiled (generated C) version of ``which`` in {"linearisation", "qp", "values", "interval"}.

    Compiled once per machine and cached on disk; the SX/MX function is returned, with
    a RuntimeWarning, where no C compiler is available.
    """
    if which == "linearisation":
        return compiled(linearisation_function(settings))
    if which == "qp":
        return compiled(qp_function(settings))
    if which == "values":
        return compiled(values_function(settings))
    if which == "interval":
        return compiled(interval_jacobian_function(settings))
    raise ValueError("which must be 'linearisation', 'qp', 'values' or 'interval', "
                     f"got {which!r}")
