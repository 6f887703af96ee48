"""Slip-regulating model predictive control of a driven wheel on loose soil.

Model -> OCP -> solvers -> simulation:

* :mod:`~tracopt.mpc.integrator`: the RK4 scheme of every integrator below;
* :mod:`~tracopt.mpc.dynamics`: the driven wheel / single-wheel rig (v, omega, h; torque);
* :mod:`~tracopt.mpc.ocp`: the one multiple-shooting OCP shared by all controllers;
* :mod:`~tracopt.mpc.step`: a controller's step result and the fallback input of a
  failed step;
* :mod:`~tracopt.mpc.nmpc` (IPOPT), :mod:`~tracopt.mpc.rti` (real-time iteration, OSQP
  via qpsolvers or one persistent OSQP solver), :mod:`~tracopt.mpc.codegen` (generated C code),
  :mod:`~tracopt.mpc.baselines` (constant torque, PI slip control);
* :mod:`~tracopt.mpc.forcetable`: the tabulated prediction forces
  (``OCPSettings(prediction_forces="table")``);
* :mod:`~tracopt.mpc.export` (:func:`export_c`): the RTI controller as a self-contained C
  project; :mod:`~tracopt.mpc.ccontroller` (:class:`CController`): that C controller
  run from Python;
* :mod:`~tracopt.mpc.augmented`, :mod:`~tracopt.mpc.mhe`, :mod:`~tracopt.mpc.ekf`,
  :mod:`~tracopt.mpc.boxqp`: online estimation of the states and soil parameters;
  :mod:`~tracopt.mpc.interpolated_limit`: the tractive limit over the soil
  parameters; :mod:`~tracopt.mpc.adaptive`: the soil-adaptive MPC and the oracle;
* :mod:`~tracopt.mpc.simulate`: closed loop against a higher-fidelity plant
  (:mod:`~tracopt.mpc.estimates`: the estimates against the truth);
* :mod:`~tracopt.app.kinds.mpc`: the ``mpc`` kind of ``tracopt run``.

See docs/mpc.md.
"""

from .adaptive import AdaptiveMPC, Oracle
from .augmented import EstimatorSettings
from .baselines import ConstantTorque, SlipPI
from .ccontroller import CController
from .dynamics import WheelDynamics
from .ekf import ExtendedKalmanFilter
from .export import ExportResult, export_c
from .interpolated_limit import InterpolatedLimit
from .mhe import MovingHorizonEstimator
from .nmpc import NMPC
from .ocp import OCPSettings
from .rti import RTI
from .simulate import ClosedLoopResult, Scenario, simulate, sinkage_limit
from .step import StepResult

__all__ = ["NMPC", "RTI", "AdaptiveMPC", "CController", "ClosedLoopResult", "ConstantTorque",
           "EstimatorSettings", "ExportResult", "ExtendedKalmanFilter", "InterpolatedLimit",
           "MovingHorizonEstimator", "OCPSettings", "Oracle", "Scenario", "SlipPI",
           "StepResult", "WheelDynamics", "export_c", "simulate", "sinkage_limit"]
