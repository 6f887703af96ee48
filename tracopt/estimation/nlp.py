"""The weighted least-squares NLP of a soil fit, built per layout and solved by IPOPT.

For the weights w_i = 1 / sigma_i of the measured values (:mod:`~.weights`) the NLP is

    min_{z, y}  1/2 sum_q sum_{i in I_q} (w_i (y_q(z, h_i, s_i) - y_q,i))^2
    s.t.        Fz(h_i, s_i) = W_i              (load model: h_i = r_i y_i),
                c1 - c2 >= C_MARGIN, c1 + c2 <= 1 - C_MARGIN   (both fitted),
                n + n_slip_driving >= N_MIN, n + n_slip_braking >= N_MIN
                                                 (n or a slope fitted: n(s) > 0),
                1e-3 <= h_i / r_i <= 0.95        (slip–sinkage model, h0 or c3 fitted),
                z_lower <= z <= z_upper,

over the fitting coordinates z (:mod:`~tracopt.estimation.parameters`) and, for the
load balance, the sinkage ratios y; each row has its own wheel (r_i, b_i). Parameters
can be held fixed (:attr:`LeastSquaresNLP.fixed`), as the profile likelihood of
:mod:`~tracopt.estimation.profile` does. It is built in CasADi MX over the symbolic model of
:func:`tracopt.model.contact.force_function` (Eqs. 1-9 of [1]), one mapped block per
branch of the rows' layout (:mod:`~tracopt.estimation.layout`), with the weights as
the NLP's parameters: a reweighting re-solves the same NLP. IPOPT [2] is called
through :mod:`tracopt.optim`; a status counts as converged under its "acceptable" rule
(``Solve_Succeeded`` or ``Solved_To_Acceptable_Level``: CasADi's success flag less
``Feasible_Point_Found``, which IPOPT returns for square problems only, and a fit has
at least one free parameter).

References
----------
.. [1] K. Nagaoka, N. Mizukami, T. Kubota, "Prediction of Tractive Limitations of a
   Rigid Wheel on Loose Soil", 2012, Eqs. (1)-(9).
.. [2] A. Waechter, L. T. Biegler, "On the implementation of an interior-point filter
   line-search algorithm for large-scale nonlinear programming", Math. Program. 106,
   2006 (IPOPT).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import cache

import casadi as ca
import numpy as np

from .. import optim
from ..model.contact import force_function
from ..model.soil import SOIL_PARAMETERS
from ..model.wheel import Wheel
from ..numeric.loadbalance import LoadNotCarriedError, sinkage_for_load
from .layout import (
    LAYOUT_MARGIN,
    SINKAGE_RATIO_RANGE,
    blocks,
    row_layout,
    sinkage_ratio_bounds,
    switch_ratio,
)
from .parameters import C_MARGIN, FITTABLE, N_MIN, SPECS, value_expr
from .setup import FitSetup

#: IPOPT settings. The derivatives of the model carry round-off of ~1e-10 (moving
#: quadrature break points, unrolled Newton steps): a tighter tol only makes IPOPT
#: cycle in its line search at the optimum. "Solved_To_Acceptable_Level" (3 iterations
#: within 1e-6) counts as converged (:data:`RULE`); any other status is a failure.
IPOPT_OPTIONS = optim.ipopt_options(1e-8, max_iter=300, bound_relax_factor=0.0,
                                    acceptable_tol=1e-6, acceptable_iter=3,
                                    casadi_show_eval_warnings=False, casadi_calc_lam_p=False)
#: The success rule of :data:`tracopt.optim.CONVERGED` a fit uses.
RULE = "acceptable"
#: Times the layouts of the rows may be revised in one solve.
MAX_LAYOUT_ROUNDS = 8


@dataclass(frozen=True)
class Run:
    """One solve of the fit's NLP.

    Attributes
    ----------
    z : ndarray (k,)
        Fitting coordinates.
    y : ndarray (M,) or (0,)
        h/r of the rows (load model only).
    f : float
        Objective, 1/2 the weighted RSS.
    status : str
        IPOPT's return status, or "Layout_Not_Settled" when the rows' layouts kept
        changing.
    converged : bool
        ``status`` under :data:`RULE`, and the layouts settled.
    iterations : int
    """

    z: np.ndarray
    y: np.ndarray
    f: float
    status: str
    converged: bool
    iterations: int


@cache
def _mapped(mode: str, count: int) -> ca.Function:
    """The model of one branch mapped over ``count`` rows (cached: CasADi keeps the
    derivative functions it generates with the Function object)."""
    return force_function(mode).map(count)


class LeastSquaresNLP:
    """The NLP of one fit (module docstring), rebuilt when the rows' layout changes.

    Parameters
    ----------
    setup : FitSetup

    Attributes
    ----------
    modes : ndarray of str or None
        Layout of the rows the current solver is built for (None before the first
        build).
    fixed : dict int -> float
        Fitting coordinates held at a value (index into z -> value); empty for a fit.

    Examples
    --------
    One solve from the start, DP weighted by 1 / (0.01 N):

    >>> import tracopt
    >>> from tracopt.estimation.setup import fit_setup
    >>> data = tracopt.estimation.rig_data([0.1, 0.3, 0.5, 0.7], [-9.170, -3.802, -0.136, 2.351],
    ...                                    sinkage=[0.02] * 4)
    >>> start = tracopt.soils.get("dry-sand").replace(friction_angle=33.0)
    >>> setup = fit_setup(data, tracopt.Wheel(0.1, 0.1), start, "friction_angle")
    >>> nlp = LeastSquaresNLP(setup)
    >>> run = nlp.solve(setup.z_start, [100.0] * 4)
    >>> run.converged, round(10 * float(run.z[0]), 2), nlp.modes.tolist()
    (True, 28.0, ['driving', 'driving', 'driving', 'driving'])
    """

    def __init__(self, setup: FitSetup):
        self.setup = setup
        self.switch = switch_ratio(setup.slip)
        self.modes = None
        self.fixed = {}
        self._solver = None
        self._solvers = {}  # layout -> (solver, lbg, ubg): one nlpsol per layout

    def initial_sinkage(self, values: dict) -> np.ndarray:
        """h/r of the rows where the soil at ``values`` carries their loads (0.5 for a
        wheel where the numeric load balance finds no sinkage that carries them): the
        start of y in the load model."""
        return initial_sinkage_ratio(self.setup, values)

    def build(self, modes, y0=None) -> None:
        """Build the IPOPT solver for the layout ``modes`` (y0: h/r that places the
        load-balance rows on the sides of their switches, :func:`sinkage_ratio_bounds`)."""
        st = self.setup
        self.modes = np.asarray(modes)
        key = tuple(self.modes.tolist())
        if key not in self._solvers:  # the NLP depends on the layout only, not on y0
            z = ca.MX.sym("z", len(st.parameters))
            w = ca.MX.sym("w", st.count)  # 1 / sigma_i of each measured value
            y = ca.MX.sym("y", st.slip.size) if st.model == "load" else None  # h / r
            val, h = self._values_and_sinkage(z, y)
            Y = self._model(val, h)
            g, lbg, ubg = self._constraints(val, h, Y)
            nlp = {"x": z if y is None else ca.vertcat(z, y), "p": w,
                   "f": self._objective(w, h, Y), "g": ca.vertcat(*g) if g else ca.MX(0, 1)}
            self._solvers[key] = (ca.nlpsol("tracopt_fit", "ipopt", nlp, IPOPT_OPTIONS),
                                  lbg, ubg)
        self._solver, self._lbg, self._ubg = self._solvers[key]
        ylo, yhi = (sinkage_ratio_bounds(self.modes, self.switch, y0) if st.model == "load"
                    else ([], []))
        self._lbx, self._ubx = np.r_[st.z_lower, ylo], np.r_[st.z_upper, yhi]

    def _values_and_sinkage(self, z, y):
        """Parameter values (expressions of z, the fixed ones numbers) and the rows'
        sinkage h [m]: measured, r y (load balance) or h0 + c3 s (Eq. 9)."""
        st = self.setup
        val = {p: st.start[p] for p in FITTABLE}
        for i, p in enumerate(st.parameters):
            val[p] = value_expr(p, z[i])
        if st.model == "measured":
            h = ca.DM(st.sinkage)
        elif st.model == "load":
            h = ca.DM(st.radius) * y
        else:
            h = val["base_sinkage"] + val["slip_coefficient"] * ca.DM(st.slip)
        return val, h

    def _model(self, val, h):
        """[DP; Fz; T] of the rows (3 x M), each block of rows in its branch."""
        st = self.setup
        soil = ca.vertcat(*[val[p] * SPECS[p].to_si for p in SOIL_PARAMETERS])
        outs, perm = [], []
        for mode, idx in blocks(self.modes):
            o = _mapped(mode, idx.size)(ca.reshape(h[idx.tolist()], 1, idx.size),
                                        ca.DM(st.slip[idx]).T, ca.DM(st.radius[idx]).T,
                                        ca.DM(st.width[idx]).T,
                                        ca.repmat(soil, 1, idx.size))
            outs.append(ca.vertcat(o[0], o[1], o[2]))
            perm.extend(idx.tolist())
        return ca.horzcat(*outs)[:, np.argsort(perm).tolist()]

    def _objective(self, w, h, Y):
        """1/2 the weighted RSS over the measured rows of each quantity."""
        st = self.setup
        pred = {"drawbar_pull": Y[0, :].T, "load": Y[1, :].T, "torque": Y[2, :].T,
                "sinkage": h}
        res = ca.vertcat(*[pred[q][st.index[q].tolist()] - ca.DM(st.measured[q][st.index[q]])
                           for q in st.measured])
        return 0.5 * ca.sumsqr(w * res)

    def _constraints(self, val, h, Y):
        """(g, lbg, ubg): the load balance Fz = W (relative), the Soil's conditions on
        c1, c2 (both fitted), 1e-3 <= h/r <= 0.95 (slip–sinkage with h0 or c3 fitted)."""
        st = self.setup
        M = st.slip.size
        g, lbg, ubg = [], [], []
        if st.model == "load":
            g.append((Y[1, :].T - ca.DM(st.load)) / ca.DM(st.load))
            lbg += [0.0] * M
            ubg += [0.0] * M
        if "c1" in st.parameters and "c2" in st.parameters:
            g.append(ca.vertcat(val["c1"] - val["c2"], val["c1"] + val["c2"]))
            lbg += [C_MARGIN, -ca.inf]
            ubg += [ca.inf, 1 - C_MARGIN]
        if {"n", "n_slip_driving", "n_slip_braking"} & set(st.parameters):
            g.append(ca.vertcat(val["n"] + val["n_slip_driving"],
                                val["n"] + val["n_slip_braking"]))
            lbg += [N_MIN, N_MIN]
            ubg += [ca.inf, ca.inf]
        sinkage_fitted = {"base_sinkage", "slip_coefficient"} & set(st.parameters)
        if st.model == "slip-sinkage" and sinkage_fitted:
            g.append(h / ca.DM(st.radius))
            lbg += [1e-3] * M
            ubg += [0.95] * M
        return g, lbg, ubg

    def solve(self, z0, weights, y0=None) -> Run:
        """Solve from z0 (and y0), rebuilding the NLP while the rows' layouts change.

        With the load balance, each braking row's sinkage is bounded to the side of
        the layout it is evaluated with; a row that ends on that bound changes layout
        and the NLP is solved again from there. A row that changes twice sits at the
        switch itself, where both layouts agree (to the model's accuracy): it stays.

        Parameters
        ----------
        z0 : ndarray (k,)
        weights : sequence of float
            1 / sigma_i of every measured value, stacked in ``setup.quantities`` order
            (:meth:`~tracopt.estimation.weights.Noise.weights`).
        y0 : ndarray (M,), optional
            Start of h/r (load model; default :meth:`initial_sinkage` at z0).
        """
        st = self.setup
        load = st.model == "load"
        z0 = np.asarray(z0, dtype=float)
        if load and y0 is None:
            y0 = self.initial_sinkage(st.values(z0))
        flips = np.zeros(st.slip.size, dtype=int)
        for _ in range(MAX_LAYOUT_ROUNDS):
            modes = row_layout(st.slip, st.model_sinkage(z0, y0), st.radius)
            if load:
                if self.modes is not None:
                    keep = flips >= 2
                    modes[keep] = self.modes[keep]
                y0 = np.clip(y0, *sinkage_ratio_bounds(modes, self.switch, y0))
            if self.modes is None or (modes != self.modes).any() or load:
                self.build(modes, y0)
            out = self._solve_once(z0, weights, y0)
            if out.status == "Invalid_Number_Detected" and (self.modes == "braking_root").any():
                # an iterate crossed into the other layout of a braking row, where the
                # root layout's derivatives are NaN: solve with the layout without the
                # interior zero (finite everywhere, exact where there is no zero), then
                # let the loop restore the right layouts from that point
                self.build(np.where(st.slip < 0, "braking_noroot", "driving"), y0)
                out = self._solve_once(z0, weights, y0)
                if out.converged:
                    out = replace(out, converged=False)  # not final: layouts checked below
                    z0, y0 = out.z, out.y
                    flips[:] = 0
                    continue
            if not out.converged:
                return out
            z0, y0 = out.z, out.y
            if load:
                at = self._rows_at_switch(y0, flips)
                if at is None:
                    return out
                at_lo, at_hi, lo, hi = at
                flips += at_lo | at_hi
                # step just across the switch: row_layout then picks the other side
                y0 = np.where(at_lo, lo * (1 - 3 * LAYOUT_MARGIN), y0)
                y0 = np.where(at_hi, hi * (1 + 3 * LAYOUT_MARGIN), y0)
                continue
            if (row_layout(st.slip, st.model_sinkage(z0, y0), st.radius)
                    == self.modes).all():
                return out
        return replace(out, converged=False, status="Layout_Not_Settled")

    def _rows_at_switch(self, y, flips):
        """Braking rows whose h/r ended on a layout bound (and may still flip), as
        (at_lo, at_hi, lo, hi); None if there are none."""
        k = len(self.setup.parameters)
        braking = self.setup.slip < 0
        lo, hi = self._lbx[k:], self._ubx[k:]
        at_lo = (np.abs(y - lo) <= 1e-6 * lo) & braking & (lo > SINKAGE_RATIO_RANGE[0])
        at_hi = (np.abs(y - hi) <= 1e-6 * hi) & braking & (hi < SINKAGE_RATIO_RANGE[1])
        may = flips < 2
        at_lo, at_hi = at_lo & may, at_hi & may
        if not (at_lo | at_hi).any():
            return None
        return at_lo, at_hi, lo, hi

    def _solve_once(self, z0, weights, y0) -> Run:
        """One IPOPT call from (z0, y0) clipped to the bounds, status checked."""
        x0 = np.r_[z0, y0] if self.setup.model == "load" else z0
        lbx, ubx = self._lbx.copy(), self._ubx.copy()
        for j, value in self.fixed.items():
            lbx[j] = ubx[j] = value
        x0 = np.clip(x0, lbx, ubx)
        sol = optim.solve(self._solver, RULE, x0=x0, p=weights, lbx=lbx, ubx=ubx,
                          lbg=self._lbg, ubg=self._ubg)
        k = len(self.setup.parameters)
        return Run(sol.x[:k], sol.x[k:], sol.f, sol.status, sol.converged, sol.iterations)


def initial_sinkage_ratio(setup: FitSetup, values: dict) -> np.ndarray:
    """h/r of each row where the soil at ``values`` carries its load (Fz = W), one wheel
    at a time; 0.5 for the rows of a wheel whose load the numeric load balance reports
    as not carried (the NLP then finds the sinkage itself, where there is one)."""
    out = np.full(setup.slip.size, 0.5)
    soil = setup.soil_with(values)
    for r, b in set(zip(setup.radius.tolist(), setup.width.tolist())):
        sel = (setup.radius == r) & (setup.width == b)
        try:
            out[sel] = sinkage_for_load(Wheel(r, b), soil, setup.load[sel],
                                        setup.slip[sel]) / r
        except LoadNotCarriedError:
            pass
    return out
