"""Numeric predictions of a fit's model, its weighted residuals and their Jacobian.

At a point z of the fitting coordinates, each row is evaluated with the branch of
its layout (:mod:`~tracopt.estimation.layout`), on its own wheel, at its model
sinkage: measured, h0 + c3 s (Eq. 9 of [1]), or for the load balance the NLP's root of
Fz(h) = W when it is given (y), else the smallest root by
:func:`tracopt.numeric.loadbalance.sinkage_for_load`. Derivatives d/dz come from exact
AD of the same symbolic model, with the implicit derivative of the load-balance
sinkage, dh/dz = -(dFz/dh)^-1 dFz/dz. The weighted residuals

    r_w = (y_q(z) - y_q) / sigma_q,     J_w = d r_w / d z,

feed the Gauss–Newton covariance (:mod:`~tracopt.estimation.covariance`) and the
noise estimates of feasible weighted least squares (:mod:`~tracopt.estimation.weights`).

References
----------
.. [1] K. Nagaoka, N. Mizukami, T. Kubota, "Prediction of Tractive Limitations of a
   Rigid Wheel on Loose Soil", 2012, Eqs. (1)-(9).
.. [2] G. A. F. Seber, C. J. Wild, *Nonlinear Regression*, Wiley, 1989, Ch. 2.
"""

from __future__ import annotations

from functools import cache
from typing import NamedTuple

import casadi as ca
import numpy as np

from ..model.contact import force_function
from ..model.soil import SOIL_PARAMETERS
from ..model.wheel import Wheel
from ..numeric.loadbalance import sinkage_for_load
from .layout import blocks, row_layout
from .parameters import SPECS, dvalue_dz
from .setup import FitSetup


class Prediction(NamedTuple):
    """One quantity at the rows: values and their derivatives d/dz."""

    value: np.ndarray  # (M,)
    jacobian: np.ndarray  # (M, k)


class Evaluation(NamedTuple):
    """The model at z: ``predictions`` per quantity (drawbar_pull, load = Fz, torque,
    sinkage) and the model ``sinkage`` [m] of the rows."""

    predictions: dict
    sinkage: np.ndarray


class WeightedResiduals(NamedTuple):
    """r_w and J_w stacked over the residual quantities (in ``setup.quantities``
    order), with the :class:`Evaluation` they come from."""

    residuals: np.ndarray  # (m,)
    jacobian: np.ndarray  # (m, k)
    predictions: dict
    sinkage: np.ndarray


@cache
def _row_function(mode: str) -> ca.Function:
    """(h, s, r, b, soil) -> ([DP, Fz, T], d[DP, Fz, T]/d[h, soil]) of one branch."""
    f = force_function(mode)
    h, s, r, b = (ca.SX.sym(x) for x in ("h", "s", "r", "b"))
    p = ca.SX.sym("soil", len(SOIL_PARAMETERS))
    y = ca.vertcat(*f(h, s, r, b, p)[:3])
    return ca.Function(f"tracopt_fit_row_{mode}", [h, s, r, b, p],
                       [y, ca.jacobian(y, ca.vertcat(h, p))])


def evaluate_model(setup: FitSetup, z, y=None, sinkage=None) -> Evaluation:
    """Predictions per quantity and their derivatives d/dz (rows in setup order).

    ``y`` (load model): the rows' h/r at which Fz = W (the NLP's), instead of the
    smallest root. ``sinkage`` [m]: evaluate at these sinkages instead, held fixed
    (d h / d z = 0), e.g. the measured ones.

    Examples
    --------
    >>> import numpy as np, tracopt
    >>> from tracopt.estimation.setup import fit_setup
    >>> data = tracopt.estimation.rig_data([0.1, 0.5, -0.3], [0.0, 0.0, 0.0],
    ...                                    sinkage=[0.02, 0.02, 0.02])
    >>> setup = fit_setup(data, tracopt.Wheel(0.1, 0.1), tracopt.soils.get("dry-sand"),
    ...                   "friction_angle")
    >>> ev = evaluate_model(setup, setup.z_start)
    >>> dp = ev.predictions["drawbar_pull"]
    >>> dp.value.shape, dp.jacobian.shape, bool(dp.jacobian[1, 0] > 0)  # DP grows with phi
    ((3,), (3, 1), True)
    """
    st = setup
    vals = st.values(z)
    r, b, M, k = st.radius, st.width, st.slip.size, len(st.parameters)
    p_si = np.array([vals[p] * SPECS[p].to_si for p in SOIL_PARAMETERS])
    dpdz = np.zeros((len(SOIL_PARAMETERS), k))
    dh = np.zeros((M, k))
    for j, p in enumerate(st.parameters):
        dv = dvalue_dz(p, vals[p])
        if p in SOIL_PARAMETERS:
            dpdz[SOIL_PARAMETERS.index(p), j] = dv * SPECS[p].to_si
        elif p == "base_sinkage":
            dh[:, j] = dv
        else:
            dh[:, j] = dv * st.slip
    model = st.model
    if sinkage is not None:
        h, dh, model = np.asarray(sinkage, dtype=float).copy(), np.zeros((M, k)), "fixed"
    elif st.model == "measured":
        h = st.sinkage.copy()
    elif st.model == "load":
        h = (np.asarray(y, dtype=float) * r if y is not None
             else smallest_roots(st, st.soil_with(vals)))
    else:
        h = vals["base_sinkage"] + vals["slip_coefficient"] * st.slip
    Y = np.zeros((3, M))
    JY = np.zeros((3, 1 + len(SOIL_PARAMETERS), M))
    for mode, idx in blocks(row_layout(st.slip, h, r)):
        out, jac = _row_function(mode).map(idx.size)(
            h[idx][None, :], st.slip[idx][None, :], r[idx][None, :], b[idx][None, :],
            np.tile(p_si[:, None], (1, idx.size)))
        Y[:, idx] = np.asarray(out)
        JY[:, :, idx] = np.asarray(jac).reshape(3, idx.size, -1).transpose(0, 2, 1)
    if model == "load":  # implicit function: dFz/dh dh + dFz/dp dp = 0
        dh = -(JY[1, 1:, :].T @ dpdz) / JY[1, 0, :][:, None]
    dY = JY[:, 0, :][:, :, None] * dh[None] + np.einsum("qpm,pk->qmk", JY[:, 1:, :], dpdz)
    pred = {"drawbar_pull": Prediction(Y[0], dY[0]), "load": Prediction(Y[1], dY[1]),
            "torque": Prediction(Y[2], dY[2]), "sinkage": Prediction(h, dh)}
    return Evaluation(pred, h)


def smallest_roots(setup: FitSetup, soil) -> np.ndarray:
    """The smallest root of Fz(h) = W of each row, one wheel at a time [m]
    (:func:`tracopt.sinkage_for_load`; raises its LoadNotCarriedError)."""
    h = np.empty(setup.slip.size)
    for r, b in set(zip(setup.radius.tolist(), setup.width.tolist())):
        sel = (setup.radius == r) & (setup.width == b)
        h[sel] = sinkage_for_load(Wheel(r, b), soil, setup.load[sel], setup.slip[sel])
    return h


def weighted_residuals(setup: FitSetup, z, sigma, y=None) -> WeightedResiduals:
    """r_w = (y_q(z) - y_q) / sigma_i and J_w at z over the measured rows of each
    residual quantity (``sigma``: a :class:`~tracopt.estimation.weights.Noise`, or a
    dict quantity -> sigma_q; 1 gives the plain residuals). ``y`` as for
    :func:`evaluate_model`.

    Examples
    --------
    >>> import numpy as np, tracopt
    >>> from tracopt.estimation.setup import fit_setup
    >>> data = tracopt.estimation.rig_data([0.1, 0.5, -0.3], [1.0, 2.0, 3.0],
    ...                                    sinkage=[0.02, 0.02, 0.02])
    >>> setup = fit_setup(data, tracopt.Wheel(0.1, 0.1), tracopt.soils.get("dry-sand"),
    ...                   "friction_angle")
    >>> one, two = (weighted_residuals(setup, setup.z_start, {"drawbar_pull": s})
    ...             for s in (1.0, 2.0))
    >>> np.allclose(one.residuals, 2 * two.residuals), one.jacobian.shape
    (True, (3, 1))
    """
    pred, h = evaluate_model(setup, z, y)
    r_all, J_all = [], []
    for q in setup.measured:
        i = setup.index[q]
        value, dv = pred[q]
        sd = (sigma.row_sigma(setup, q) if hasattr(sigma, "row_sigma")
              else np.full(i.size, float(sigma[q])))
        r_all.append((value[i] - setup.measured[q][i]) / sd)
        J_all.append(dv[i] / sd[:, None])
    return WeightedResiduals(np.concatenate(r_all), np.vstack(J_all), pred, h)
