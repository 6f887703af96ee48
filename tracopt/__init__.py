"""tracopt: tractive limits, optimisation and control of rigid wheels on loose soil.

Built on the wheel–soil model of Nagaoka, Mizukami & Kubota (2012) (Bekker
pressure–sinkage, Wong–Reece stress distribution, Janosi–Hanamoto shear), in CasADi.
"""

import sys as _sys

from .common.errors import InputError, SolverError, TracoptError
from .common.version import __version__
from .limits.critical import CriticalSlipSinkage, critical_slip_sinkage
from .limits.load_limit import CriticalLoad, CriticalLoadGrid, critical_load
from .limits.prediction import PredictionFit, fit_prediction_curve
from .limits.surface import LimitSurface, limit_atlas, limit_surface
from .limits.tractive import LimitResult, TractiveLimitError, tractive_limit
from .model import contact, soils
from .model.soil import Soil
from .model.wheel import Wheel
from .numeric.forces import ForceResult, StressDistribution, stress_distribution, wheel_forces
from .numeric.loadbalance import LoadNotCarriedError, sinkage_for_load
from .numeric.sinkage import ConstantSinkage, LoadBalance, SlipSinkage

# public module paths that now live in the model layer: ``tracopt.contact`` (the symbolic
# model) and ``tracopt.soils`` (the soil database) are ``tracopt.model.contact`` and
# ``tracopt.model.soils`` themselves (the same module objects), so that
# ``from tracopt.contact import contact_forces`` and ``import tracopt.soils`` keep working
_sys.modules[__name__ + ".contact"] = contact
_sys.modules[__name__ + ".soils"] = soils

#: Subpackages imported on first use (``tracopt.mpc``, ...), so that ``import tracopt``
#: stays light.
_SUBPACKAGES = ("mpc", "design", "estimation")


def __getattr__(name):
    if name in _SUBPACKAGES:
        import importlib

        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

__all__ = [
    "__version__",
    "contact",
    "critical_load",
    "critical_slip_sinkage",
    "fit_prediction_curve",
    "limit_atlas",
    "limit_surface",
    "sinkage_for_load",
    "soils",
    "stress_distribution",
    "tractive_limit",
    "wheel_forces",
    "ConstantSinkage",
    "InputError",
    "SolverError",
    "TracoptError",
    "CriticalLoad",
    "CriticalLoadGrid",
    "CriticalSlipSinkage",
    "ForceResult",
    "LimitResult",
    "LimitSurface",
    "LoadBalance",
    "LoadNotCarriedError",
    "PredictionFit",
    "SlipSinkage",
    "Soil",
    "StressDistribution",
    "TractiveLimitError",
    "Wheel",
]
