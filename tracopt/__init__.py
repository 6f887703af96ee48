"""tracopt: tractive limits, optimisation and control of rigid wheels on loose soil.

Built on the wheel–soil model of Nagaoka, Mizukami & Kubota (2012) (Bekker
pressure–sinkage, Wong–Reece stress distribution, Janosi–Hanamoto shear), in CasADi.
"""

from . import soils
from .critical import CriticalSlipSinkage, critical_slip_sinkage
from .forces import ForceResult, StressDistribution, stress_distribution, wheel_forces
from .limits import LimitResult, TractiveLimitError, tractive_limit
from .prediction import PredictionFit, fit_prediction_curve
from .sinkage import (
                      ConstantSinkage,
                      LoadBalance,
                      LoadNotCarriedError,
                      SlipSinkage,
                      sinkage_for_load,
)
from .soil import Soil
from .surface import LimitSurface, limit_surface
from .wheel import Wheel

__version__ = "0.1.0.dev0"

#: Subpackages imported on first use (``tracopt.mpc``, ...), so that ``import tracopt``
#: stays light.
_SUBPACKAGES = ("mpc", "design", "estimation")


def __getattr__(name):
    if name in _SUBPACKAGES:
        import importlib

        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

__all__ = [
                      "ConstantSinkage",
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
                      "critical_slip_sinkage",
                      "fit_prediction_curve",
                      "limit_surface",
                      "sinkage_for_load",
                      "soils",
                      "stress_distribution",
                      "tractive_limit",
                      "wheel_forces",
]
