"""The soil record: Bekker, Wong–Reece and Janosi–Hanamoto parameters.

References
----------
.. [1] K. Nagaoka, N. Mizukami, T. Kubota, "Prediction of Tractive Limitations of a
   Rigid Wheel on Loose Soil", 2012 (Tables 1 and 2; their k_c/k_phi labels are
   swapped, see docs/model.md).
.. [2] M. G. Bekker, *Introduction to Terrain-Vehicle Systems*, 1969.
.. [3] J. Y. Wong, *Theory of Ground Vehicles*, 4th ed., Wiley, 2008.
.. [4] L. Ding, H. Gao, Z. Deng, K. Nagatani, K. Yoshida, "Experimental study and
   analysis on driving wheels' performance for planetary exploration rovers moving in
   deformable soil", Journal of Terramechanics 48(1), 27-45, 2011 (the slip-dependent
   sinkage exponent).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..common import validation as v
from ..common.errors import InputError

#: Order of the soil entries in the parameter vector used by the symbolic model.
#: Largest shear deformation modulus K accepted [m] (beyond it the model's shear overflows).
MAX_SHEAR_MODULUS = 1e3

SOIL_PARAMETERS = (
    "n",
    "k_c",
    "k_phi",
    "cohesion",
    "friction_angle",
    "shear_deformation_modulus",
    "c1",
    "c2",
    "n_slip_driving",
    "n_slip_braking",
)


@dataclass(frozen=True)
class Soil:
    """Parameters of a loose soil, validated on construction.

    Parameters
    ----------
    n : float [-]
        Pressure–sinkage exponent of Bekker's law, Eq. (5) in [1]; > 0.
    k_c : float [N/m^(n+1)]
        Cohesive pressure–sinkage modulus; >= 0. Its unit depends on ``n``.
    k_phi : float [N/m^(n+2)]
        Frictional pressure–sinkage modulus; >= 0. Its unit depends on ``n``.
    cohesion : float [Pa]
        Cohesion c of the Mohr–Coulomb shear strength, Eq. (7) in [1]; >= 0.
    friction_angle : float [deg]
        Internal friction angle phi, in (0, 90) degrees (degrees at this boundary only,
        as soil tables publish it; the model works in radians).
    shear_deformation_modulus : float [m]
        Janosi–Hanamoto shear deformation modulus K, Eq. (7) in [1]; > 0.
    c1, c2 : float [-]
        Coefficients of the maximum-stress angle theta_m = (c1 + c2 s) theta_f, Eq. (6).
        They must keep theta_m strictly inside the contact for every slip in [-1, 1]:
        c2 >= 0, c1 - c2 > 0 and c1 + c2 < 1.
    n_slip_driving, n_slip_braking : float [-], optional
        Growth of the sinkage exponent with slip, n(s) = n + n_slip_driving s for
        s >= 0 and n + n_slip_braking |s| for s < 0 (after [4]); default 0, the
        constant exponent of [1]. Either sign is allowed as long as n(s) > 0 for every
        slip in [-1, 1], i.e. n + n_slip_driving > 0 and n + n_slip_braking > 0.
    name : str, optional
        A label, used in reports.

    Notes
    -----
    The normal-stress modulus enters the model as k = (k_c / b + k_phi) r^n, Eq. (5);
    k_c and k_phi must not both be zero. With a slip-dependent exponent, n(s) replaces
    n in both places of Eq. (5), in r^n and in (cos theta - cos theta_f)^n, as in [4].

    Examples
    --------
    The lunar soil simulant of the paper's Table 2 (k_c and k_phi as in docs/model.md):

    >>> soil = Soil(n=1.0, k_c=1379, k_phi=814.4e3, cohesion=170, friction_angle=35,
    ...             shear_deformation_modulus=0.0178, name="lunar")
    >>> round(soil.friction_angle_rad, 4), soil.c1, soil.c2
    (0.6109, 0.4, 0.15)
    >>> soil.replace(friction_angle=95)
    Traceback (most recent call last):
    ...
    tracopt.common.errors.InputError: friction_angle must be in (0, 90) degrees, got 95
    """

    n: float
    k_c: float
    k_phi: float
    cohesion: float
    friction_angle: float
    shear_deformation_modulus: float
    c1: float = 0.4
    c2: float = 0.15
    n_slip_driving: float = 0.0
    n_slip_braking: float = 0.0
    name: str = ""

    #: Names of the model parameters, in the order of :meth:`parameter_vector`.
    parameter_names: ClassVar[tuple] = SOIL_PARAMETERS

    def __post_init__(self) -> None:
        checked = {
            "n": v.positive("n", self.n),
            "k_c": v.nonnegative("k_c", self.k_c, " N/m^(n+1)"),
            "k_phi": v.nonnegative("k_phi", self.k_phi, " N/m^(n+2)"),
            "cohesion": v.nonnegative("cohesion", self.cohesion, " Pa"),
            "friction_angle": v.open_interval("friction_angle", self.friction_angle, 0.0, 90.0,
                                              " degrees"),
            "shear_deformation_modulus": v.positive("shear_deformation_modulus",
                                                    self.shear_deformation_modulus, " m"),
            "c1": v.open_interval("c1", self.c1, 0.0, 1.0),
            "c2": v.nonnegative("c2", self.c2),
            "n_slip_driving": v.real("n_slip_driving", self.n_slip_driving),
            "n_slip_braking": v.real("n_slip_braking", self.n_slip_braking),
        }
        if checked["shear_deformation_modulus"] > MAX_SHEAR_MODULUS:  # 1e308 gave NaN forces
            raise InputError(f"shear_deformation_modulus must be <= {MAX_SHEAR_MODULUS:g} m "
                             f"(soils have K of mm to cm), got "
                             f"{v.number_text(checked['shear_deformation_modulus'])}")
        if checked["k_c"] == 0.0 and checked["k_phi"] == 0.0:
            raise InputError("k_c and k_phi must not both be 0: the soil would carry no load")
        if not checked["c1"] - checked["c2"] > 0.0:
            raise InputError(
                f"c1 - c2 must be > 0 so that theta_m > 0 at slip -1, got c1={checked['c1']:g}, "
                f"c2={checked['c2']:g}")
        if not checked["c1"] + checked["c2"] < 1.0:
            raise InputError(
                f"c1 + c2 must be < 1 so that theta_m < theta_f at slip 1, got "
                f"c1={checked['c1']:g}, c2={checked['c2']:g}")
        for key, end in (("n_slip_driving", "n(1) = n + n_slip_driving"),
                         ("n_slip_braking", "n(-1) = n + n_slip_braking")):
            if not checked["n"] + checked[key] > 0.0:
                raise InputError(
                    f"{key} must keep the sinkage exponent > 0 for every slip in [-1, 1], "
                    f"i.e. {key} > -n = {-checked['n']:g}: {end} = "
                    f"{checked['n'] + checked[key]:g}, got {key}={checked[key]:g}")
        if not isinstance(self.name, str):
            raise InputError(f"name must be a string, got {self.name!r}")
        for key, value in checked.items():
            object.__setattr__(self, key, value)

    @property
    def friction_angle_rad(self) -> float:
        """Internal friction angle phi [rad]."""
        return math.radians(self.friction_angle)

    def sinkage_exponent(self, slip):
        """The sinkage exponent n(s) [-] at ``slip`` (float or array), after [4].

        n(s) = n + n_slip_driving s for s >= 0, n + n_slip_braking |s| for s < 0.

        Examples
        --------
        >>> soil = Soil(0.8, 900, 1523.4e3, 1000, 28, 0.025, n_slip_driving=0.3,
        ...             n_slip_braking=1.2)
        >>> [round(soil.sinkage_exponent(s), 12) for s in (-1.0, -0.5, 0.0, 0.5)]
        [2.0, 1.4, 0.8, 0.95]
        """
        s = np.asarray(slip, dtype=float)
        out = self.n + np.where(s >= 0, self.n_slip_driving * s, -self.n_slip_braking * s)
        return float(out) if out.ndim == 0 else out

    def replace(self, **changes) -> Soil:
        """Return a copy with some parameters changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def parameter_vector(self) -> list[float]:
        """The model parameters in :attr:`parameter_names` order, SI (phi in radians).

        This is the ``soil`` argument of the symbolic model
        (:func:`tracopt.contact.contact_forces`) and of the compiled engine.

        Examples
        --------
        >>> soil = Soil(n=1.0, k_c=1379, k_phi=814.4e3, cohesion=170, friction_angle=35,
        ...             shear_deformation_modulus=0.0178)
        >>> [round(x, 4) for x in soil.parameter_vector()]
        [1.0, 1379.0, 814400.0, 170.0, 0.6109, 0.0178, 0.4, 0.15, 0.0, 0.0]
        """
        return [math.radians(value) if key == "friction_angle" else value
                for key, value in self.as_dict().items()]

    def as_dict(self) -> dict:
        """The model parameters by name, in :attr:`parameter_names` order, public units
        (friction angle in degrees).

        Examples
        --------
        >>> Soil(1.0, 900, 1523.4e3, 1000, 28, 0.025).as_dict()["friction_angle"]
        28.0
        """
        return {key: getattr(self, key) for key in self.parameter_names}

    @classmethod
    def from_vector(cls, vector, name: str = "") -> Soil:
        """The soil of a parameter vector (:meth:`parameter_vector`'s inverse).

        Parameters
        ----------
        vector : sequence of float
            In :attr:`parameter_names` order, SI, phi in radians.
        name : str, optional

        Examples
        --------
        >>> soil = Soil(1.0, 900, 1523.4e3, 1000, 28, 0.025)
        >>> Soil.from_vector(soil.parameter_vector()) == soil
        True
        """
        values = [float(x) for x in vector]
        if len(values) != len(cls.parameter_names):
            raise InputError(f"a soil parameter vector has {len(cls.parameter_names)} entries "
                             f"{cls.parameter_names}, got {len(values)}")
        named = dict(zip(cls.parameter_names, values))
        named["friction_angle"] = math.degrees(named["friction_angle"])
        return cls(**named, name=name)
