"""Extended Kalman filter on the augmented state (v, omega, h, theta): the simple baseline.

The model is that of the moving-horizon estimator
(:func:`tracopt.mpc.augmented.augmented_interval`, as
:func:`~tracopt.mpc.augmented.compact_interval`): z_{k+1} = (F(x_k, u_k, F_k; theta_k),
theta_k) + w_k with w_k ~ N(0, diag(sigma_w^2, q_theta)), q_theta the parameters'
random walk over one interval, and y_k = x_k + v_k, v_k ~ N(0, diag(sigma_y,k^2)).
One step, with the interval's exact Jacobian A = dz_{k+1}/dz_k at the previous
estimate [1]:

    predict   z- = (F(x, u, F_ext; theta), theta),   P- = A P A' + Q
    update    S = P-_xx + R,   K = P-_{:,x} S^-1,   z = z- + K (y - x-),
              P = (I - K H) P- (I - K H)' + K R K'                     (Joseph form)

with H = [I 0]; theta is then clipped to its bounds (the estimate projected onto the
box) and the parameter block of P capped at the prior's
(:func:`~tracopt.mpc.augmented.cap_parameter_covariance`, no windup). The whole step
is one ``casadi.Function`` (generated C where a compiler exists): R, the interval,
its Jacobian, the update, the clipping and the cap (its eigendecomposition by
unrolled Jacobi rotations, :func:`~tracopt.mpc.augmented.symmetric_eigen_sx`).

Time in a closed loop. Run back to back (benchmarks/bench_adaptive.py, replaying a
recorded loop) a step takes ~0.06 ms; between the NMPC's solves and the plant's
steps of a closed loop every piece of it took 3-5 times longer (0.2-0.5 ms before
this layout): the code and data of the step are evicted from the caches by the
work in between (and, on a shared machine, by other processes while the loop
waits), so each Python-level operation and each array touched pays its cold
misses. The step is therefore one compiled call on preallocated arrays, the
estimate kept in the call's input arrays, no NumPy work on the path of a
successful step but the copies into the returned :class:`Estimate`.

A failed step — a non-finite prediction, Jacobian or update — is reported with
:attr:`~tracopt.mpc.augmented.Estimate.success` False (the caller counts it): the
estimate is then the prediction alone where it is finite (the measurement ignored
for that step), else the previous estimate with the covariance inflated by Q.

References
----------
.. [1] D. Simon, *Optimal State Estimation: Kalman, H-infinity, and Nonlinear
   Approaches*, Wiley, 2006, Sec. 13.2 (the discrete-time extended Kalman filter) and
   Sec. 5.1 (the Joseph form).
"""

from __future__ import annotations

import math
import time
from functools import cache

import casadi as ca
import numpy as np

from ..common.errors import InputError
from ..model.soil import Soil
from .augmented import (
    NOISE_FLOOR,
    Estimate,
    EstimatorSettings,
    cap_parameter_covariance,
    cap_parameter_covariance_sx,
    compact_interval,
)
from .dynamics import STATES

NX = len(STATES)


@cache
def ekf_step_function(settings: EstimatorSettings) -> ca.Function:
    """``(z, P, u, f_ext, soil, y) -> (z_pred, P_pred, z_new, P_new, check)`` of one EKF step (SX).

    The whole step of the module notes in one expression: R from y
    (:meth:`~tracopt.mpc.augmented.EstimatorSettings.measurement_std`), Q, the
    prediction, the Joseph-form update, theta clipped to its bounds and the parameter
    block of P capped (:func:`~tracopt.mpc.augmented.cap_parameter_covariance_sx`).
    ``check`` is the sum of z_new and P_new: finite exactly when both are. P enters
    and leaves as a dense (nz x nz) matrix (symmetric: either storage order). Cached
    per settings.

    Examples
    --------
    >>> f = ekf_step_function(EstimatorSettings())
    >>> f.name_in(), f.size_out("P_new")
    (['z', 'P', 'u', 'f_ext', 'soil', 'y'], (5, 5))
    """
    nth = settings.n_parameters
    nz = NX + nth
    interval = compact_interval(settings)
    z, P = ca.SX.sym("z", nz), ca.SX.sym("P", nz, nz)
    xf, ax, at = ca.SX.sym("xf", NX), ca.SX.sym("A_x", NX, NX), ca.SX.sym("A_theta", NX, nth)
    y = ca.SX.sym("y", NX)
    rel_v, rel_w, sd_h = settings.measurement_noise
    r = ca.vertcat(ca.fmax(rel_v * ca.fabs(y[0]), NOISE_FLOOR[0]),
                   ca.fmax(rel_w * ca.fabs(y[1]), NOISE_FLOOR[1]), sd_h) ** 2
    q = ca.DM(np.concatenate([np.asarray(settings.process_noise) ** 2,
                              settings.parameter_noise()]))
    lo, hi = (ca.DM(b) for b in settings.coordinate_bounds)
    A = ca.blockcat([[ax, at], [ca.DM.zeros(nth, NX), ca.DM.eye(nth)]])
    z_pred = ca.vertcat(xf, z[NX:])
    P_pred = ca.mtimes([A, P, A.T]) + ca.diag(q)
    P_pred = 0.5 * (P_pred + P_pred.T)
    H = ca.horzcat(ca.DM.eye(NX), ca.DM.zeros(NX, nth))
    S = P_pred[:NX, :NX] + ca.diag(r)
    K = ca.solve(S, P_pred[:NX, :]).T  # P- H' S^-1 (S symmetric)
    z_new = z_pred + ca.mtimes(K, y - xf)
    z_new = ca.vertcat(z_new[:NX], ca.fmin(ca.fmax(z_new[NX:], lo), hi))
    IKH = ca.DM.eye(nz) - ca.mtimes(K, H)
    P_new = ca.mtimes([IKH, P_pred, IKH.T]) + ca.mtimes([K, ca.diag(r), K.T])
    P_new = cap_parameter_covariance_sx(0.5 * (P_new + P_new.T), settings.prior_std)
    check = ca.sum1(z_new) + ca.sum1(ca.sum2(P_new))
    import hashlib

    tag = hashlib.sha256(repr(settings).encode()).hexdigest()[:10]
    update = ca.Function(f"tracopt_mpc_ekfupdate_{tag}", [z, P, xf, ax, at, y],
                         [z_pred, P_pred, z_new, P_new, check])
    Z, PP = ca.MX.sym("z", nz), ca.MX.sym("P", nz, nz)
    U, F, Y = ca.MX.sym("u"), ca.MX.sym("f_ext"), ca.MX.sym("y", NX)
    B = ca.MX.sym("soil", interval.size1_in(4))
    outs = update(Z, PP, *interval(Z[:NX], Z[NX:], U, F, B), Y)
    return ca.Function(f"tracopt_mpc_ekf2_{tag}", [Z, PP, U, F, B, Y], outs,
                       ["z", "P", "u", "f_ext", "soil", "y"],
                       ["z_pred", "P_pred", "z_new", "P_new", "check"])


@cache
def _compiled_step(settings: EstimatorSettings, use_compiled: bool) -> ca.Function:
    fn = ekf_step_function(settings)
    if not use_compiled:
        return fn
    from ..numeric.compile import compiled

    return compiled(fn)


class ExtendedKalmanFilter:
    """EKF of (v, omega, h) and soil parameters (module notes).

    Parameters
    ----------
    settings : EstimatorSettings
        Parameters, bounds, noise (the horizon and iterations are not used).
    soil : Soil
        Nominal soil: the prior mean of the estimated parameters and the rest.
    compiled : bool
        Generated, compiled C (default) or CasADi SX.

    Examples
    --------
    >>> import tracopt
    >>> ekf = ExtendedKalmanFilter(EstimatorSettings(), tracopt.soils.get("lunar"),
    ...                            compiled=False)
    >>> e = ekf.update([0.1, 1.43, 0.024])
    >>> e.success, e.values().round(4).tolist()
    (True, [35.0, 0.0178])
    """

    name = "ekf"

    def __init__(self, settings: EstimatorSettings, soil: Soil, *, compiled: bool = True):
        if not isinstance(settings, EstimatorSettings):
            raise InputError("settings must be a tracopt.mpc.augmented.EstimatorSettings, "  # noqa: TRY004
                             f"got {type(settings).__name__}")
        self.settings = settings
        self.soil = soil
        self._theta0 = settings.nominal_coordinates("ekf", soil)
        self._lo, self._hi = settings.coordinate_bounds
        self._step = _compiled_step(settings, compiled)
        nz = NX + settings.n_parameters
        q = np.concatenate([np.asarray(settings.process_noise) ** 2, settings.parameter_noise()])
        # the step's inputs and outputs as preallocated arrays, evaluated through
        # CasADi's function buffer (no conversion per call: ~15 us instead of ~250 us);
        # the estimate (z, P) lives in the input arrays between steps
        self._in = [np.zeros(nz), np.zeros(nz * nz), np.zeros(1), np.zeros(1),
                    np.asarray(soil.parameter_vector(), float), np.zeros(NX)]
        self._out = [np.zeros(nz), np.zeros(nz * nz), np.zeros(nz), np.zeros(nz * nz),
                     np.zeros(1)]
        self._buffer, self._eval = self._step.buffer()
        for i, a in enumerate(self._in):
            self._buffer.set_arg(i, memoryview(a))
        for i, a in enumerate(self._out):
            self._buffer.set_res(i, memoryview(a))
        self._q = q
        self._nz = nz
        self.reset()

    def reset(self):
        """Forget the estimate (the next update starts from the prior)."""
        self._started = False

    def update(self, y, torque=None, external_force=None) -> Estimate:
        """Predict over the last interval and update with the measurement y.

        Arguments as :meth:`tracopt.mpc.mhe.MovingHorizonEstimator.update`. After the
        first measurement, the step is one call of the compiled
        :func:`ekf_step_function` on preallocated arrays (the Python around it is a
        few array copies: what runs in a closed loop between solves of the NMPC, with
        cold caches, is as little as possible).
        """
        t0 = time.perf_counter()
        st = self.settings
        y = np.asarray(y, float).ravel()
        if y.size != NX or not np.all(np.isfinite(y)):
            raise InputError(f"a measurement must be {NX} finite numbers {STATES}, got {y!r}")
        arg, out, nz = self._in, self._out, self._nz
        ok, status = True, "solved"
        if not self._started:  # the first measurement: the prior, updated with y
            r = st.measurement_std(y) ** 2
            P = np.diag(np.concatenate([np.asarray(st.initial_state_std) ** 2,
                                        np.asarray(st.prior_std) ** 2]))
            K = P[:, :NX] / (P.diagonal()[:NX] + r)[None, :]
            z = np.concatenate([y, self._theta0])
            P = cap_parameter_covariance(P - K @ P[:NX, :], st.prior_std)
            z[NX:] = np.clip(z[NX:], self._lo, self._hi)
            arg[0][:], arg[1][:] = z, P.ravel()
            self._started = True
        else:
            if torque is None or external_force is None:
                raise InputError("update needs the torque and the external force of the "
                                 "interval that ended at this measurement")
            arg[2][0], arg[3][0] = torque, external_force
            arg[5][:] = y
            self._eval()
            if math.isfinite(out[4][0]):
                arg[0][:], arg[1][:] = out[2], out[3]
            else:
                ok, status = False, "not-finite"
                if np.all(np.isfinite(out[0])) and np.all(np.isfinite(out[1])):
                    z, P = out[0].copy(), out[1].reshape(nz, nz)
                else:
                    z, P = arg[0].copy(), arg[1].reshape(nz, nz) + np.diag(self._q)
                z[NX:] = np.clip(z[NX:], self._lo, self._hi)
                arg[0][:] = z
                arg[1][:] = cap_parameter_covariance(P, st.prior_std).ravel()
        z = arg[0]
        return Estimate(z[:NX].copy(), z[NX:].copy(), arg[1].reshape(nz, nz).copy(),
                        st.parameters, ok, status, time.perf_counter() - t0, 1)
