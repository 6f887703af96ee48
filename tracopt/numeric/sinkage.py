"""Sinkage models: how the sinkage h of a wheel is fixed at a slip s.

Three ways to fix the sinkage h of a wheel at slip s, each usable numerically
(arrays) and symbolically (CasADi expressions, for NLPs and MPC):

* :class:`ConstantSinkage`: h given;
* :class:`SlipSinkage`: h = h0 + c3 s, Eq. (9) in [1] (after Yamakawa et al.);
* :class:`LoadBalance`: h such that Fz(h, s) = W for a wheel load W.

References
----------
.. [1] K. Nagaoka, N. Mizukami, T. Kubota, "Prediction of Tractive Limitations of a
   Rigid Wheel on Loose Soil", 2012.
.. [2] M. G. Bekker, *Introduction to Terrain-Vehicle Systems*, 1969 (the rigid-wheel
   sinkage estimate used as a starting guess).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..common import validation as v
from ..model.contact import contact_forces
from ..model.soil import Soil
from ..model.wheel import Wheel
from .forces import ForceResult, check_slip, wheel_forces
from .loadbalance import bekker_sinkage_guess, sinkage_for_load


class _SinkageModel:
    """What the sinkage models share: forces at the model's sinkage."""

    def sinkage_at(self, wheel: Wheel, soil: Soil, slip) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError

    def forces(self, wheel: Wheel, soil: Soil, slip) -> ForceResult:
        """:func:`tracopt.wheel_forces` at the sinkage of this model for ``slip``."""
        return wheel_forces(wheel, soil, self.sinkage_at(wheel, soil, slip), slip)


@dataclass(frozen=True)
class ConstantSinkage(_SinkageModel):
    """Sinkage independent of slip: h = ``sinkage`` [m].

    Examples
    --------
    >>> import tracopt
    >>> model = tracopt.ConstantSinkage(0.02)
    >>> model.sinkage_at(tracopt.Wheel(0.1, 0.1), tracopt.soils.get("dry-sand"), [0.1, 0.5])
    array([0.02, 0.02])
    """

    sinkage: float

    def __post_init__(self):
        object.__setattr__(self, "sinkage", v.positive("sinkage", self.sinkage, " m"))

    def sinkage_at(self, wheel: Wheel, soil: Soil, slip) -> np.ndarray:
        """Numeric sinkage [m] at ``slip`` (broadcast)."""
        s = check_slip(slip)
        return np.where(np.isnan(s), np.nan, self.sinkage)

    def expression(self, slip, radius, width, soil):
        """Symbolic sinkage (CasADi) at ``slip``."""
        return self.sinkage + 0 * slip


@dataclass(frozen=True)
class SlipSinkage(_SinkageModel):
    """Slip–sinkage model h = h0 + c3 s, Eq. (9) in [1].

    Parameters
    ----------
    base_sinkage : float [m]
        h0, the sinkage at zero slip, > 0.
    slip_coefficient : float [m]
        c3 >= 0.

    Examples
    --------
    >>> import tracopt
    >>> wheel, soil = tracopt.Wheel(0.1, 0.1), tracopt.soils.get("dry-sand")
    >>> model = tracopt.SlipSinkage(base_sinkage=0.01, slip_coefficient=0.02)
    >>> model.sinkage_at(wheel, soil, [0.0, 0.5])
    array([0.01, 0.02])
    >>> print(f"DP at s = 0.5: {float(model.forces(wheel, soil, 0.5).drawbar_pull):.3f} N")
    DP at s = 0.5: -0.136 N
    """

    base_sinkage: float
    slip_coefficient: float

    def __post_init__(self):
        object.__setattr__(self, "base_sinkage",
                           v.positive("base_sinkage", self.base_sinkage, " m"))
        object.__setattr__(self, "slip_coefficient",
                           v.nonnegative("slip_coefficient", self.slip_coefficient, " m"))

    def sinkage_at(self, wheel: Wheel, soil: Soil, slip) -> np.ndarray:
        """Numeric sinkage [m] at ``slip``; it must lie in (0, r)."""
        s = check_slip(slip)
        return self.base_sinkage + self.slip_coefficient * s

    def expression(self, slip, radius, width, soil):
        """Symbolic sinkage h0 + c3 s."""
        return self.base_sinkage + self.slip_coefficient * slip


@dataclass(frozen=True)
class LoadBalance(_SinkageModel):
    """Sinkage at which the wheel carries its load: Fz(h, s) = W.

    Parameters
    ----------
    load : float [N]
        Wheel load W > 0.

    Examples
    --------
    >>> import tracopt
    >>> wheel, soil = tracopt.Wheel(0.1, 0.1), tracopt.soils.get("dry-sand")
    >>> model = tracopt.LoadBalance(40.0)
    >>> print(f"h = {float(model.sinkage_at(wheel, soil, 0.3)) * 1e3:.4f} mm, "
    ...       f"Fz = {float(model.forces(wheel, soil, 0.3).vertical_force):.6f} N")
    h = 16.1789 mm, Fz = 40.000000 N
    """

    load: float

    def __post_init__(self):
        object.__setattr__(self, "load", v.positive("load", self.load, " N"))

    def sinkage_at(self, wheel: Wheel, soil: Soil, slip) -> np.ndarray:
        """Numeric sinkage [m], see :func:`sinkage_for_load`."""
        return sinkage_for_load(wheel, soil, self.load, slip)

    def residual(self, sinkage, slip, radius, width, soil):
        """Symbolic residual Fz(h, s) - W, for use as an NLP equality constraint."""
        out = contact_forces(sinkage, slip, radius, width, soil)
        return out["vertical_force"] - self.load

    def expression(self, slip, radius, width, soil):
        """Symbolic sinkage through a CasADi Newton rootfinder (implicit derivatives).

        Returns an MX expression; the rootfinder starts from Bekker's estimate
        :func:`bekker_sinkage_guess`.
        """
        h = ca.SX.sym("h")
        s, r, b = ca.SX.sym("s"), ca.SX.sym("r"), ca.SX.sym("b")
        p = ca.SX.sym("soil", len(Soil.parameter_names))
        res = self.residual(h, s, r, b, [p[i] for i in range(p.numel())]) / self.load
        g = ca.Function("load_balance", [h, ca.vertcat(s, r, b, p)], [res])
        solver = ca.rootfinder("load_balance_solver", "newton", g,
                               {"abstol": 1e-13, "max_iter": 50, "error_on_fail": True})
        soil_vec = ca.vertcat(*soil)
        guess = bekker_sinkage_guess(radius, width, soil, self.load)
        return solver(guess, ca.vertcat(slip, radius, width, soil_vec))
