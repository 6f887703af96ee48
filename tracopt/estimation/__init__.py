"""Single-wheel test analysis and soil parameter estimation (paper Sec. 5).

Data and analysis:

* :mod:`~tracopt.estimation.rigdata`: the CSV format of rig data, :func:`read_rig_data`,
  :class:`RigData`;
* :mod:`~tracopt.estimation.analysis`: DP from the rail force, the self-propelled
  point, averages of repeated runs (slip from velocities, Eq. 3, is
  :func:`tracopt.model.kinematics.slip_from_velocities`);
* :mod:`~tracopt.estimation.multiwheel`: the steady slip of an N-wheel vehicle;
* :mod:`~tracopt.estimation.figures`: plots of data, fits and residuals.

The fit, :func:`fit_soil` in :mod:`~tracopt.estimation.fit`, whose
:class:`~tracopt.estimation.fit.SoilFit` runs the steps of the modules below, in order:

* :mod:`~tracopt.estimation.parameters`: the fittable parameters, their scaling and
  bounds;
* :mod:`~tracopt.estimation.setup`: the checked inputs of one fit (rows, quantities,
  start, bounds, starts);
* :mod:`~tracopt.estimation.weights`: the noise levels of the weights, given or
  estimated (feasible weighted least squares);
* :mod:`~tracopt.estimation.layout`: the model branch of each row;
* :mod:`~tracopt.estimation.nlp`: the least-squares NLP, solved by IPOPT through
  :mod:`tracopt.optim`;
* :mod:`~tracopt.estimation.residuals`: numeric residuals and their exact Jacobian;
* :mod:`~tracopt.estimation.covariance` (with :mod:`~tracopt.estimation.stats`, the
  t quantiles): the Gauss–Newton covariance and identifiability;
* :mod:`~tracopt.estimation.intervals`, :mod:`~tracopt.estimation.diagnostics`:
  estimates with intervals, and the warnings;
* :mod:`~tracopt.estimation.replicates`: replicate groups, pure error and the
  lack-of-fit test;
* :mod:`~tracopt.estimation.profile`: profile-likelihood intervals;
* :mod:`~tracopt.estimation.inference`: intervals, tests and warnings at the estimate;
* :mod:`~tracopt.estimation.result`: :class:`FitResult`.

:func:`~tracopt.estimation.compare.compare_models` fits the sinkage models and the
optional terms (n(s), cohesion) side by side (``tracopt fit --compare``).
"""

from ..model.kinematics import slip_from_velocities  # re-exported: the public name
from .analysis import (
    RunAverages,
    SelfPropelledPoint,
    average_runs,
    drawbar_pull_from_rail_force,
    self_propelled_point,
)
from .compare import Comparison, compare_models
from .fit import FITTABLE, SINKAGE_MODELS, FitError, FitResult, fit_soil
from .multiwheel import SteadyState, steady_slip
from .rigdata import RigData, RigDataError, parse_rig_csv, read_rig_data, rig_data

__all__ = [
    "FITTABLE",
    "Comparison",
    "SINKAGE_MODELS",
    "FitError",
    "FitResult",
    "RigData",
    "RigDataError",
    "RunAverages",
    "SelfPropelledPoint",
    "SteadyState",
    "average_runs",
    "compare_models",
    "drawbar_pull_from_rail_force",
    "fit_soil",
    "parse_rig_csv",
    "read_rig_data",
    "rig_data",
    "self_propelled_point",
    "slip_from_velocities",
    "steady_slip",
]
