"""The extended Kalman filter at an abrupt soil change: why it is slower than the MHE.

The data of tests/test_mpc_mhe_change.py (the estimators' own model, firm lunar variant
phi 45 deg / K 8.9 mm, then lunar soil phi 35 deg / K 17.8 mm, seeded sensor noise):
the model can represent both soils, so what is measured here is the filter, not a
model error. The reference is the pair of soils the data were made with.

docs/mpc.md ("Why the EKF does not come back to dry sand"): the EKF's one linearised
update of a large innovation overshoots an abrupt change, and what follows (the
steady states between the force steps) determines phi and K only weakly, so the
filter comes back slowly; the MHE, which re-solves its window, does not overshoot.
"""

import numpy as np
import pytest
from test_mpc_mhe_change import CHANGE, FIRM, _data

from tracopt.mpc.augmented import EstimatorSettings
from tracopt.mpc.ekf import ExtendedKalmanFilter
from tracopt.mpc.mhe import MovingHorizonEstimator


def _errors(estimator, settings, seed):
    ys, us, fs = _data(settings, seed=seed)
    est = [estimator.update(ys[0])]
    est += [estimator.update(ys[k + 1], u, f) for k, (u, f) in enumerate(zip(us, fs))]
    assert all(e.success for e in est)
    return np.array([[e.values()[0] - (45.0 if k <= CHANGE else 35.0),
                      e.values()[1] / (0.0089 if k <= CHANGE else 0.0178) - 1.0]
                     for k, e in enumerate(est)])


@pytest.mark.parametrize("seed", [4, 5, 6])
def test_the_ekf_overshoots_an_abrupt_change_and_the_mhe_does_not(seed):
    # before the change the EKF is within 2 deg of the firm soil; one sample after the
    # first measurement of lunar soil the EKF's phi is more than 5 deg below lunar
    # soil's 35 deg (measured -6.6, -10.1, -11.0 deg for seeds 4, 5, 6) and still more
    # than 2 deg below it 0.5 s later (-3.4, -5.5, -5.3 deg); the MHE (its window
    # restarted at the change, re-solved each sample) is within 2 deg of lunar soil
    # 0.5 s after the change and stays there
    st = EstimatorSettings(horizon=20)
    ekf = _errors(ExtendedKalmanFilter(st, FIRM, compiled=False), st, seed)
    mhe = _errors(MovingHorizonEstimator(st, FIRM, compiled=False), st, seed)
    assert np.abs(ekf[CHANGE - 5:CHANGE + 1, 0]).max() <= 2.0, ekf[:CHANGE + 1]
    assert ekf[CHANGE + 2, 0] < -5.0, ekf[CHANGE:]
    assert ekf[CHANGE + 6, 0] < -2.0, ekf[CHANGE:]
    assert np.abs(mhe[CHANGE + 6:, 0]).max() <= 2.0, mhe[CHANGE:]
