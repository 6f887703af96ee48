"""The tractive-limit NLP, max h/r s.t. DP(h, s) >= 0, built once for IPOPT."""

from __future__ import annotations

from functools import cache

import casadi as ca

from .. import optim
from ..model.contact import contact_forces
from ..model.soil import SOIL_PARAMETERS


@cache
def limit_solver(fixed_slip: bool, mode: str) -> ca.Function:
    """The limit NLP as an IPOPT ``casadi.Function`` (built once, reused).

    Variables x = [h/r] (fixed slip) or [h/r, s]; parameters
    p = [r, b, soil (len(SOIL_PARAMETERS)), DP scale, s] (the last used for a fixed slip only);
    maximise h/r subject to DP(h, s) / scale >= 0.
    """
    p = ca.SX.sym("p", 2 + len(SOIL_PARAMETERS) + 2)
    r, b = p[0], p[1]
    soil = [p[2 + i] for i in range(len(SOIL_PARAMETERS))]
    scale = p[2 + len(SOIL_PARAMETERS)]
    if fixed_slip:
        x = ca.SX.sym("x", 1)
        s = p[3 + len(SOIL_PARAMETERS)]
    else:
        x = ca.SX.sym("x", 2)
        s = x[1]
    dp = contact_forces(x[0] * r, s, r, b, soil, mode=mode)["drawbar_pull"]
    opts = optim.ipopt_options(1e-12, constr_viol_tol=1e-12, max_iter=200)
    return ca.nlpsol(f"tractive_limit_{'s' if fixed_slip else 'interval'}_{mode}", "ipopt",
                     {"x": x, "p": p, "f": -x[0], "g": dp / scale}, opts)


def solve_limit_nlp(hr0, s0, lo, hi, hr_lo, hr_hi, wheel, soil_vec, scale) -> optim.Solution:
    """Solve the limit NLP once from (hr0, s0) inside the bracket [hr_lo, hr_hi].

    Returns the :class:`tracopt.optim.Solution`: ``x`` = [h/r] for a fixed slip
    (``lo == hi``), else [h/r, s]; converged under the "acceptable" rule (the point is
    then polished and certified, :mod:`tracopt.optim`).
    """
    fixed = lo == hi
    mode = "driving" if lo >= 0 else "general"
    solver = limit_solver(fixed, mode)
    p = [wheel.radius, wheel.width, *soil_vec, scale, lo]
    if fixed:
        return optim.solve(solver, x0=[hr0], p=p, lbx=[hr_lo], ubx=[hr_hi], lbg=0.0,
                           ubg=ca.inf)
    return optim.solve(solver, x0=[hr0, s0], p=p, lbx=[hr_lo, lo], ubx=[hr_hi, hi], lbg=0.0,
                       ubg=ca.inf)
