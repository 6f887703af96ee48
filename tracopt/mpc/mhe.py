"""Moving-horizon estimation of the wheel's states and soil parameters, one Gauss–Newton step a sample.

At each sample t the estimator solves, over the window of the last N + 1 measurements
y_{t-N}, ..., y_t (fewer at the start) and the N inputs between them (torque u_k and
rail force F_k, both known), the least-squares problem

    minimise  || L_P ((x_{t-N}, theta) - z_bar) ||^2                       (arrival cost)
            + sum_k || (y_k - x_k) / sigma_y,k ||^2                         (measurements)
            + sum_k || (x_{k+1} - F(x_k, u_k, F_k; theta)) / sigma_w ||^2    (model error)
    over      x_{t-N}, ..., x_t, theta,    subject to   theta_lo <= theta <= theta_hi

(multiple shooting, the states free, the model error a weighted residual; theta
constant over the window). F is one interval of the estimators' model
(:func:`tracopt.mpc.augmented.augmented_interval`: the OCP's symbolic prediction model
with theta in the soil vector), sigma_y the measurement noise
(:meth:`~tracopt.mpc.augmented.EstimatorSettings.measurement_std`), sigma_w the
process noise, L_P' L_P = P^-1 the arrival cost's information.

Real-time iteration (Kühl, Diehl et al. [1]): one Gauss–Newton step per sample
(``iterations`` of them if asked), linearised at the previous solution shifted by one
sample (the new node at its measurement: it enters the residuals linearly), the step
with the bounds on theta solved exactly by the active-set method of
:mod:`tracopt.mpc.boxqp`, full step, no line search.

Arrival cost. When the window slides past the sample t-N, the prior of the new first
node is the window's current estimate of it, z_bar = (x_{t-N+1}, theta) (the
"smoothed" update: the filtered mean of an EKF lags the data, and an MHE anchored to it
converges no faster than the EKF), with the covariance of one extended-Kalman-filter
step linearised at the current estimate [1, 2]: the measurement update with y_{t-N},
then the prediction through the interval, P <- A P A' + diag(sigma_w^2, q_theta) with
q_theta the parameters' random walk over one interval, its parameter block capped at
the prior's (:func:`~tracopt.mpc.augmented.cap_parameter_covariance`: no windup where
the data do not excite). The random walk is what lets the estimate follow an
unannounced soil change.

Soil changes. theta is constant over the window, so a window that holds samples of
two soils fits one soil to both: after an abrupt change its least squares has its
minimum at neither, often beyond both (firm lunar variant -> lunar soil, docs/mpc.md:
phi 24 deg and K at its 4 mm bound against 35 deg and 17.8 mm, until the window holds
only the new soil's samples, N samples later). Before each update the new measurement
is tested against the last estimate: the normalised innovation squared
nu' S^-1 nu (:meth:`MovingHorizonEstimator.innovation`; nu = y - F(x_hat; theta_hat),
S = A P A' + diag(sigma_w^2) + R, 3 degrees of freedom where model and estimate are
right) above ``change_threshold`` (default 100) restarts the window at the sample
before the new one: the older samples are dropped, and the arrival cost of the new
first node is the last estimate with its covariance, the parameter block grown by the
random walk over the window's span, N q_theta (what the random walk allows over the
data dropped), capped at the prior's. (The prior's own spread, 5 deg, was tried and
not kept: by the margin rule it drops the bound below the sinkage at which the wheel
pulls on dry sand, and the wheel stopped.) The EKF has no such test: its random walk
follows a change sample by sample (overshooting an abrupt one; a covariance reset at a
detected change was tried and not kept, docs/mpc.md).

Covariance of the estimate: the (x_t, theta) block of the inverse Gauss–Newton matrix
(J'J)^-1 of the last step.

A failed step — a non-finite model value or Jacobian, or a step the box QP does not
solve (status "singular" or "iteration-limit") — is counted by the caller
(:attr:`~tracopt.mpc.augmented.Estimate.success` False): the estimate is then the
previous one predicted through the model (theta unchanged), its covariance the
previous one propagated with the process noise (so that the uncertainty, and the
sinkage margin that follows from it, grow); the window keeps its data and its
linearisation point.

References
----------
.. [1] P. Kühl, M. Diehl, T. Kraus, J. P. Schlöder, H. G. Bock, "A real-time algorithm
   for moving horizon state and parameter estimation", Comput. Chem. Eng. 35, 2011.
.. [2] C. V. Rao, J. B. Rawlings, "Constrained process monitoring: moving-horizon
   approach", AIChE J. 48, 2002 (the EKF update of the arrival cost).
"""

from __future__ import annotations

import math
import time

import numpy as np
from scipy.linalg import cho_factor, cho_solve

from ..common.errors import InputError
from ..model.soil import Soil
from .augmented import Estimate, EstimatorSettings, cap_parameter_covariance, compiled_interval
from .boxqp import solve_box_qp
from .dynamics import STATES

NX = len(STATES)


class MovingHorizonEstimator:
    """Moving-horizon estimator of (v, omega, h) and soil parameters (module notes).

    Parameters
    ----------
    settings : EstimatorSettings
        Parameters to estimate, bounds, noise, horizon N, Gauss–Newton iterations.
    soil : Soil
        The nominal soil: the prior mean of the estimated parameters and the values of
        all the others.
    compiled : bool
        Evaluate the model as generated, compiled C (default; cached on disk) or as
        CasADi SX.

    Attributes
    ----------
    changes : list of int
        The samples (0 = the first update after :meth:`reset`) at which the window
        restarted because the innovation test saw a soil change (module notes).

    Examples
    --------
    >>> import tracopt
    >>> from tracopt.mpc.augmented import EstimatorSettings
    >>> mhe = MovingHorizonEstimator(EstimatorSettings(horizon=5), tracopt.soils.get("lunar"),
    ...                              compiled=False)
    >>> e = mhe.update([0.1, 1.43, 0.024])
    >>> e.success, e.values().round(4).tolist()
    (True, [35.0, 0.0178])
    """

    name = "mhe"

    def __init__(self, settings: EstimatorSettings, soil: Soil, *, compiled: bool = True):
        if not isinstance(settings, EstimatorSettings):
            raise InputError("settings must be a tracopt.mpc.augmented.EstimatorSettings, "  # noqa: TRY004
                             f"got {type(settings).__name__}")
        self.settings = settings
        self.soil = soil
        self._theta0 = settings.nominal_coordinates("mhe", soil)
        self._lo, self._hi = settings.coordinate_bounds
        self._interval = compiled_interval(settings, compiled)
        self._maps = {}
        self._soil_vector = np.asarray(soil.parameter_vector(), float)
        nth = settings.n_parameters
        self._q = np.concatenate([np.asarray(settings.process_noise) ** 2,
                                  settings.parameter_noise()])
        self._sigma_w = np.asarray(settings.process_noise)
        self._n_theta = nth
        self._step_limit = np.asarray(settings.prior_std, float)
        self.reset()

    def reset(self):
        """Forget all data (the next update starts from the prior)."""
        self._y, self._s, self._u, self._f = [], [], [], []
        self._x = None          # (k + 1, nx) states of the window's solution
        self._theta = None
        self._prior = None      # (z_bar, P) of the window's first node
        self._lin = None        # (F, A_x, A_theta) of the first interval at the last step
        self._last = None
        self.changes = []       # sample indices at which the window restarted (soil change)
        self._samples = 0

    @property
    def arrival_cost(self) -> tuple:
        """(mean, covariance) of the prior of the window's first node (x, theta), or None."""
        return None if self._prior is None else (self._prior[0].copy(), self._prior[1].copy())

    @property
    def window(self) -> np.ndarray:
        """The states of the window's current solution, one row a sample (oldest first)."""
        return self._x.copy()

    def _window(self, n: int) -> "_Window":
        """The mapped interval over n stages with its buffers and the Jacobian's indices."""
        if n not in self._maps:
            self._maps[n] = _Window(self._interval.map(n), n, self._n_theta,
                                    self._soil_vector, self._sigma_w)
        return self._maps[n]

    def update(self, y, torque=None, external_force=None) -> Estimate:
        """Add the measurement y, taken after an interval of ``torque`` and ``external_force``.

        Parameters
        ----------
        y : array (nx,)
            Measured (v [m/s], omega [rad/s], h [m]).
        torque : float [N m]
            Torque applied over the interval that ended at this measurement (None for
            the first measurement after :meth:`reset`).
        external_force : float [N]
            Rail force over that interval.

        Returns
        -------
        Estimate
            At the time of ``y``.
        """
        t0 = time.perf_counter()
        st = self.settings
        y = np.asarray(y, float).ravel()
        if y.size != NX or not np.all(np.isfinite(y)):
            raise InputError(f"a measurement must be {NX} finite numbers {STATES}, got {y!r}")
        self._samples += 1
        if self._x is None:
            prior_std = np.concatenate([np.hypot(st.initial_state_std, st.measurement_std(y)),
                                        np.asarray(st.prior_std)])
            self._prior = _prior(np.concatenate([y, self._theta0]), np.diag(prior_std ** 2))
            self._y, self._s = [y], [st.measurement_std(y)]
            self._x, self._theta = y[None, :].copy(), self._theta0.copy()
        else:
            if torque is None or external_force is None:
                raise InputError("update needs the torque and the external force of the "
                                 "interval that ended at this measurement")
            if self._changed(y, float(torque), float(external_force)):
                self._restart()
            self._y.append(y)
            self._s.append(st.measurement_std(y))
            self._u.append(float(torque))
            self._f.append(float(external_force))
            self._x = np.vstack([self._x, y])
            if len(self._y) > st.horizon + 1:
                self._slide()
        status, ok, iterations, cov = "solved", True, 0, None
        x_lin, th_lin = self._x.copy(), self._theta.copy()
        for _ in range(st.iterations):
            iterations += 1
            step = self._gauss_newton(x_lin, th_lin)
            if step is None or not step[2].success:
                status = "model-not-finite" if step is None else step[2].status
                ok = False
                break
            x_lin, th_lin, _, cov, lin = step
        if ok:
            self._x, self._theta, self._lin = x_lin, th_lin, lin
            est = Estimate(self._x[-1].copy(), self._theta.copy(), cov, st.parameters, True,
                           status, 0.0, iterations)
        else:
            est = self._predicted(status, iterations)
            self._x[-1] = est.state
        est = _with_time(est, time.perf_counter() - t0)
        self._last = est
        return est

    def _gauss_newton(self, X, theta):
        """One GN step from (X, theta): (X, theta, box QP result, covariance, first interval).

        The Gauss–Newton matrix H = J'J and gradient g = J'r are summed block by block
        (arrival cost, measurements, the gap of each interval) with small dense
        products: no large matrix product, which a threaded BLAS would spread over
        the cores (milliseconds of thread wake-ups on a loaded machine).
        """
        nth = self._n_theta
        n = X.shape[0] - 1
        z_bar, _, _, p_inv = self._prior
        cols = NX * (n + 1) + nth
        th = slice(NX * (n + 1), cols)
        H = np.zeros((cols, cols))
        g = np.zeros(cols)
        za = np.r_[0:NX, NX * (n + 1):cols]  # the arrival cost's columns (x_0, theta)
        ez = np.concatenate([X[0], theta]) - z_bar
        H[np.ix_(za, za)] += p_inv
        g[za] += p_inv @ ez
        s_inv2 = 1.0 / np.concatenate(self._s) ** 2
        m = np.arange(NX * (n + 1))
        H[m, m] += s_inv2
        g[m] += s_inv2 * (X.ravel() - np.concatenate(self._y))
        lin = None
        if n:
            win = self._window(n)
            xf, ax, at = win.evaluate(X[:-1], theta, self._u, self._f)
            if not (np.all(np.isfinite(xf)) and np.all(np.isfinite(ax))
                    and np.all(np.isfinite(at))):
                return None
            win.add_gaps(H, g, (X[1:] - xf), ax, at)
            lin = (xf[0].copy(), ax[0].copy(), at[0].copy())
        if not (np.all(np.isfinite(H)) and np.all(np.isfinite(g))):
            return None
        scale = 1.0 / np.sqrt(np.diag(H))  # column scaling of the QP
        Hs = H * scale[:, None] * scale[None, :]
        lo = np.full(cols, -np.inf)
        hi = np.full(cols, np.inf)
        # theta within its bounds, and (a trust region) within one prior standard
        # deviation of the linearisation point: no overshoot of a full step
        step = self._step_limit
        lo[th] = np.maximum(self._lo - theta, -step) / scale[th]
        hi[th] = np.minimum(self._hi - theta, step) / scale[th]
        # rounding may put theta a hair outside its bounds: 0 must stay feasible
        lo, hi = np.minimum(lo, 0.0), np.maximum(hi, 0.0)
        qp = solve_box_qp(Hs, g * scale, lo, hi)
        if not qp.success:
            return None, None, qp, None, None
        d = qp.step * scale
        X_new = X + d[:NX * (n + 1)].reshape(n + 1, NX)
        theta_new = np.clip(theta + d[th], self._lo, self._hi)
        # covariance of (x_n, theta): those columns of H^-1 (Hs is definite: the QP solved)
        idx = np.r_[NX * n:cols]
        unit = np.zeros((cols, idx.size))
        unit[idx, np.arange(idx.size)] = scale[idx]
        cols_inv = cho_solve(cho_factor(Hs, lower=True, check_finite=False), unit,
                             check_finite=False)
        cov = cols_inv[idx] * scale[idx][:, None]
        return X_new, theta_new, qp, 0.5 * (cov + cov.T), lin

    def innovation(self, y, torque: float, external_force: float) -> float:
        """Normalised innovation squared of a new measurement against the last estimate.

        nu = y - F(x_hat, u, F_ext; theta_hat), S = A P A' + diag(sigma_w^2) + R(y),
        A = [A_x A_theta] at the last estimate (x_hat, theta_hat) with its covariance
        P: nu' S^-1 nu, chi-square with 3 degrees of freedom where the model and the
        estimate are right (module notes, "Soil changes"). NaN before the first
        estimate or where the model is not finite.
        """
        prev = self._last
        if prev is None:
            return math.nan
        # the one-interval window: its preallocated buffers (no conversion per call)
        xf, ax, at = self._window(1).evaluate(prev.state[None, :], prev.theta, torque,
                                              external_force)
        A = np.hstack([ax[0], at[0]])
        S = (A @ prev.covariance @ A.T + np.diag(self._sigma_w ** 2)
             + np.diag(self.settings.measurement_std(y) ** 2))
        nu = np.asarray(y, float) - xf.ravel()
        if not (np.all(np.isfinite(nu)) and np.all(np.isfinite(S))):
            return math.nan
        return float(nu @ np.linalg.solve(S, nu))

    def _changed(self, y, torque: float, external_force: float) -> bool:
        """Whether the new measurement says the soil changed (module notes)."""
        if not math.isfinite(self.settings.change_threshold) or len(self._y) < 2:
            return False
        return self.innovation(y, torque, external_force) > self.settings.change_threshold

    def _restart(self):
        """Restart the window at its newest sample (module notes, "Soil changes").

        The data before the change belong to another soil: a window that keeps them
        fits one compromise soil to both. The arrival cost of the new first node (the
        newest sample) is the last estimate of (x, theta) with its covariance, the
        parameter block grown by the random walk over the window's span
        (N q_theta) and capped at the prior's.
        """
        st, prev = self.settings, self._last
        P = prev.covariance.copy()
        P[NX:, NX:] += np.diag(st.horizon * self._q[NX:])
        P = cap_parameter_covariance(P, st.prior_std)
        theta = np.clip(prev.theta, self._lo, self._hi)
        self._prior = _prior(np.concatenate([prev.state, theta]), P)
        self._y, self._s = self._y[-1:], self._s[-1:]
        self._u, self._f = [], []
        self._x = prev.state[None, :].copy()
        self._theta = theta
        self._lin = None
        self.changes.append(self._samples - 1)

    def _slide(self):
        """Drop the oldest sample; its data go into the arrival cost (EKF update)."""
        st, nth = self.settings, self._n_theta
        P = self._prior[1]
        y0 = self._y[0]
        R = np.diag(st.measurement_std(y0) ** 2)
        S = P[:NX, :NX] + R
        K = np.linalg.solve(S, P[:NX, :]).T          # P H' S^-1 with H = [I 0]
        P_plus = P - K @ P[:NX, :]
        x_hat, th_hat = self._x[0], self._theta
        if self._lin is not None:
            _, ax, at = self._lin
        else:  # pragma: no cover (every accepted step with n >= 1 stores it)
            out = self._interval(x_hat, th_hat, self._u[0], self._f[0], self._soil_vector)
            ax, at = np.asarray(out[1]), np.asarray(out[2])
        A = np.eye(NX + nth)
        A[:NX, :NX], A[:NX, NX:] = ax, at
        P_next = cap_parameter_covariance(A @ P_plus @ A.T + np.diag(self._q), st.prior_std)
        # the mean: the window's own estimate of the new first node (smoothed), see notes
        self._prior = _prior(np.concatenate([self._x[1], np.clip(th_hat, self._lo, self._hi)]),
                             P_next)
        self._y.pop(0)
        self._s.pop(0)
        self._u.pop(0)
        self._f.pop(0)
        self._x = self._x[1:]
        self._lin = None

    def _predicted(self, status: str, iterations: int) -> Estimate:
        """The fallback estimate of a failed step (module notes)."""
        st = self.settings
        prev = self._last
        if prev is None or not self._u:
            x = self._y[-1].copy()
            theta = self._theta.copy()
            cov = self._prior[1].copy()
        else:
            out = self._interval(prev.state, prev.theta, self._u[-1], self._f[-1],
                                 self._soil_vector)
            xf, ax, at = (np.asarray(o) for o in out)
            x = xf.ravel() if np.all(np.isfinite(xf)) else self._y[-1].copy()
            theta = prev.theta.copy()
            A = np.eye(prev.covariance.shape[0])
            if np.all(np.isfinite(ax)) and np.all(np.isfinite(at)):
                A[:NX, :NX], A[:NX, NX:] = ax, at
            cov = A @ prev.covariance @ A.T + np.diag(self._q)
        return Estimate(x, theta, cov, st.parameters, False, status, 0.0, iterations)


class _Window:
    """The interval mapped over the n stages of a window, evaluated through CasADi's buffer.

    Inputs and outputs are preallocated arrays (no conversion per call); :meth:`add_gaps`
    adds the gaps' Gauss–Newton blocks with precomputed indices.
    """

    def __init__(self, mapped, n: int, n_theta: int, soil_vector, sigma_w):
        self.n, self.nth = n, n_theta
        # map() stacks every input n times (the buffer does not broadcast)
        self.args = [np.zeros(NX * n), np.zeros(n_theta * n), np.zeros(n), np.zeros(n),
                     np.tile(np.asarray(soil_vector, float), n)]
        self.res = [np.zeros(NX * n), np.zeros(NX * NX * n), np.zeros(NX * n_theta * n)]
        self.buffer, self.eval = mapped.buffer()
        for i, a in enumerate(self.args):
            self.buffer.set_arg(i, memoryview(a))
        for i, a in enumerate(self.res):
            self.buffer.set_res(i, memoryview(a))
        size = NX * (n + 1) + n_theta
        k = np.arange(n)[:, None]
        cols = np.concatenate([NX * k + np.arange(2 * NX)[None, :],
                               np.broadcast_to(NX * (n + 1) + np.arange(n_theta), (n, n_theta))],
                              axis=1)                              # (n, 2 nx + n_theta)
        self.h_index = (cols[:, :, None] * size + cols[:, None, :]).ravel()
        self.g_index = cols.ravel()
        self.w_inv = 1.0 / np.asarray(sigma_w, float)

    def evaluate(self, x, theta, u, f):
        """(x_next (n, nx), A_x (n, nx, nx), A_theta (n, nx, n_theta)) at the stages."""
        a = self.args
        a[0][:] = x.ravel()  # column-major (nx x n) = the stages' states one after another
        a[1].reshape(self.n, self.nth)[:] = theta
        a[2][:], a[3][:] = u, f
        self.eval()
        n, nth = self.n, self.nth
        return (self.res[0].reshape(n, NX), self.res[1].reshape(n, NX, NX).transpose(0, 2, 1),
                self.res[2].reshape(n, nth, NX).transpose(0, 2, 1))

    def add_gaps(self, H, g, gaps, ax, at):
        """Add the gap residuals' J'J and J'r to H and g (module notes).

        Gap k, weighted by 1/sigma_w, has the Jacobian G_k = W [-A_x,k, I, -A_theta,k]
        on the columns (x_k, x_k+1, theta); its blocks G_k' G_k and G_k' r_k are
        scattered into H and g with the precomputed indices (bincount sums the
        overlaps).
        """
        n, w = self.n, self.w_inv
        G = np.concatenate([-ax * w[None, :, None], np.broadcast_to(np.diag(w), (n, NX, NX)),
                            -at * w[None, :, None]], axis=2)
        r = gaps * w[None, :]
        size = H.shape[0]
        H += np.bincount(self.h_index, np.einsum("kij,kil->kjl", G, G).ravel(),
                         minlength=size * size).reshape(size, size)
        g += np.bincount(self.g_index, np.einsum("kij,ki->kj", G, r).ravel(), minlength=size)


def _prior(mean: np.ndarray, cov: np.ndarray) -> tuple:
    """(mean, covariance, Lt, P^-1) of an arrival cost, Lt' Lt = P^-1."""
    cov = 0.5 * (cov + cov.T)
    p_inv = np.linalg.inv(cov)
    p_inv = 0.5 * (p_inv + p_inv.T)
    return mean, cov, np.linalg.cholesky(p_inv).T, p_inv


def _with_time(est: Estimate, elapsed: float) -> Estimate:
    from dataclasses import replace

    return replace(est, elapsed=elapsed)


def _singular(qp):  # pragma: no cover
    from .boxqp import BoxQPResult

    return BoxQPResult(qp.step, qp.active, qp.iterations, "singular")
