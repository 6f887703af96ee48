"""The record of an online estimator over a closed-loop run, against the truth.

:func:`tracopt.mpc.simulate.simulate` fills an :class:`EstimationTrace` for a
controller whose steps carry estimates (:class:`tracopt.mpc.adaptive.AdaptiveMPC`):
the estimated parameters with their two-sigma bands, the plant's true values, the
interpolated limit at the estimate and the bound, the estimator's time and failures.
Its metrics (:meth:`EstimationTrace.metrics`) are the adaptive controllers' entries of
``tracopt run --json``.

Errors: the friction angle in degrees (estimate - truth), the parameters estimated in
log coordinates (K, k_phi, k_c) relative (estimate / truth - 1), the others in their
public units. The target of issue 15: phi within :data:`FRICTION_TOLERANCE` degrees and
K within :data:`MODULUS_TOLERANCE` (relative) of the truth within 3 s of a change.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .augmented import LOG_PARAMETERS

#: |phi error| [deg] and |K error| (relative) of a settled estimate.
FRICTION_TOLERANCE = 2.0
MODULUS_TOLERANCE = 0.2


@dataclass(frozen=True)
class EstimationTrace:
    """Estimates of one closed-loop run, one row a step (the estimate at the step's start).

    Attributes
    ----------
    parameters : tuple of str
    time : ndarray (n,) [s]
    values, lower, upper : ndarray (n, p)
        Estimates and their +-2 sigma band, public units (phi in degrees).
    truth : ndarray (n, p)
        The plant soil's values at ``time``.
    state : ndarray (n, nx)
        Estimated (v, omega, h).
    limit, worst, bound : ndarray (n,) [-]
        Interpolated limit at the estimate, its kappa-sigma minimum, the OCP's bound.
    estimator_time : ndarray (n,) [s]
    success : ndarray (n,) of bool
        Whether each estimator update succeeded.
    change_times : tuple of float
        0 and the times of the soil changes [s].
    """

    parameters: tuple
    time: np.ndarray
    values: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    truth: np.ndarray
    state: np.ndarray
    limit: np.ndarray
    worst: np.ndarray
    bound: np.ndarray
    estimator_time: np.ndarray
    success: np.ndarray
    change_times: tuple = (0.0,)

    @property
    def failures(self) -> int:
        """Failed estimator updates (the fallback estimate was used)."""
        return int(np.sum(~self.success))

    def errors(self) -> np.ndarray:
        """Estimate errors over time (module notes), (n, p).

        Examples
        --------
        >>> import numpy as np
        >>> t = EstimationTrace(("friction_angle", "shear_deformation_modulus"), np.zeros(1),
        ...                     np.array([[36.0, 0.02]]), None, None, np.array([[35.0, 0.016]]),
        ...                     None, None, None, None, None, np.ones(1, bool))
        >>> t.errors().round(6).tolist()
        [[1.0, 0.25]]
        """
        rel = np.array([n in LOG_PARAMETERS for n in self.parameters])
        return np.where(rel[None, :], self.values / self.truth - 1.0, self.values - self.truth)

    def final_error(self) -> dict:
        """The last step's errors: ``{"friction_angle": deg, "shear_deformation_modulus": rel}``.

        The two keys of issue 15 (``estimate_error`` of ``tracopt run --json``).
        """
        e = self.errors()[-1]
        i, j = (self.parameters.index(n) for n in ("friction_angle", "shear_deformation_modulus"))
        return {"friction_angle": float(e[i]), "shear_deformation_modulus": float(e[j])}

    def settling_times(self, friction: float = FRICTION_TOLERANCE,
                       modulus: float = MODULUS_TOLERANCE) -> list:
        """After each change: the seconds until phi and K stay within tolerance.

        Returns
        -------
        list of [change time, seconds or None]
            None: not within tolerance by the next change (or the end of the run).
        """
        e = self.errors()
        i, j = (self.parameters.index(n) for n in ("friction_angle", "shear_deformation_modulus"))
        ok = (np.abs(e[:, i]) <= friction) & (np.abs(e[:, j]) <= modulus)
        out = []
        ends = (*self.change_times[1:], np.inf)
        for start, end in zip(self.change_times, ends):
            sel = (self.time >= start - 1e-9) & (self.time < end - 1e-9)
            if not sel.any():
                continue
            seg_ok, seg_t = ok[sel], self.time[sel]
            bad = np.flatnonzero(~seg_ok)
            if bad.size == 0:
                out.append([float(start), 0.0])
            elif bad[-1] == seg_ok.size - 1:
                out.append([float(start), None])
            else:
                out.append([float(start), float(seg_t[bad[-1] + 1] - start)])
        return out

    def metrics(self) -> dict:
        """The estimator's entries of ``tracopt run --json`` (issue 15, plus two)."""
        ms = self.estimator_time * 1e3
        return {"estimate_error": self.final_error(),
                "estimator_time_ms": {"median": float(np.median(ms)), "max": float(ms.max())},
                "estimator_failures": self.failures,
                "estimate_settling_s": self.settling_times()}
