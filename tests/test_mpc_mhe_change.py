"""The moving-horizon estimator at an unannounced soil change (tracopt.mpc.mhe, "Soil changes").

The data: the estimators' own model (tracopt.mpc.augmented.augmented_interval) with the
firm lunar variant of problems/mpc-adaptive-soil-weakens.toml (phi 45 deg, K 8.9 mm)
and then lunar soil (phi 35 deg, K 17.8 mm), seeded sensor noise of the scenarios
(speeds 1 %, sinkage 0.5 mm). The reference is the pair of soils the data were made
with, nothing the estimator computes.
"""

import math

import numpy as np
import pytest

import tracopt
from tracopt.common.errors import InputError
from tracopt.mpc.augmented import EstimatorSettings, augmented_interval
from tracopt.mpc.mhe import MovingHorizonEstimator

LUNAR = tracopt.soils.get("lunar")
FIRM = LUNAR.replace(friction_angle=45.0, shear_deformation_modulus=0.0089)
CHANGE = 40  # samples on the firm soil; the interval from sample 40 to 41 is on lunar soil


def _data(settings, steps=80, seed=4):
    """(measurements, torques, rail forces): firm soil for CHANGE intervals, then lunar.

    The wheel at 0.1 m/s under a speed PI on the true state, the rail force stepping
    between 2 and 4 N every 1.5 s (the scenarios' excitation).
    """
    f = augmented_interval(settings)
    rng = np.random.default_rng(seed)
    x, integral = np.array([0.1, 1.08, 0.0153]), 0.0
    xs, us, fs = [x], [], []
    for k in range(steps):
        soil = FIRM if k < CHANGE else LUNAR
        force = 2.0 if (k // 15) % 2 == 0 else 4.0
        integral += 0.1 - x[0]
        u = 1.0 + 60.0 * (0.1 - x[0]) + 15.0 * integral
        x = np.asarray(f(x, settings.coordinates(soil), u, force,
                         soil.parameter_vector())[0]).ravel()
        xs.append(x)
        us.append(u)
        fs.append(force)
    ys = [x + rng.normal(scale=[0.01 * abs(x[0]), 0.01 * abs(x[1]), 5e-4]) for x in xs]
    return ys, us, fs


def _run(settings):
    ys, us, fs = _data(settings)
    mhe = MovingHorizonEstimator(settings, FIRM, compiled=False)
    est = [mhe.update(ys[0])]
    for k, (u, force) in enumerate(zip(us, fs)):
        est.append(mhe.update(ys[k + 1], u, force))
    assert all(e.success for e in est)
    errors = np.array([[e.values()[0] - (45.0 if k <= CHANGE else 35.0),
                        e.values()[1] / (0.0089 if k <= CHANGE else 0.0178) - 1.0]
                       for k, e in enumerate(est)])
    return mhe, errors


def _within(errors):
    return (np.abs(errors[:, 0]) <= 2.0) & (np.abs(errors[:, 1]) <= 0.2)


@pytest.fixture(scope="module")
def settings():
    return EstimatorSettings(horizon=20)


def test_the_window_restarts_at_the_change_and_follows_it(settings):
    # one restart, at the first measurement after the change (sample 41), none before;
    # within 2 deg / 20 % of lunar soil within 0.5 s of the change and to the end
    mhe, errors = _run(settings)
    assert mhe.changes == [CHANGE + 1]
    within = _within(errors)
    first = CHANGE + 1 + int(np.argmax(within[CHANGE + 1:]))
    assert first - CHANGE <= 5 and within[first:].all(), errors[CHANGE:]


def test_without_the_restart_the_window_fits_one_compromise_soil(settings):
    # the cause of the stuck MHE-adaptive MPC of mpc-adaptive-soil-weakens: theta is
    # constant over the window, and while the window holds samples of both soils its
    # least squares has its minimum at neither: far off lunar soil for most of the
    # window's length after the change (phi down to 23 deg, K to its bound 4 mm)
    from dataclasses import replace

    mhe, errors = _run(replace(settings, change_threshold=math.inf))
    assert mhe.changes == []
    assert not _within(errors[CHANGE + 1:CHANGE + 16]).any(), errors[CHANGE:]
    assert errors[CHANGE + 1:CHANGE + 16, 0].min() < -10.0


def test_the_innovation_test_is_chi_square_without_a_change(settings):
    # on the firm soil alone, the estimate settled, the normalised innovation squared
    # has 3 degrees of freedom: its mean over 20 samples near 3, far below 100
    ys, us, fs = _data(settings)
    mhe = MovingHorizonEstimator(settings, FIRM, compiled=False)
    assert math.isnan(mhe.innovation(ys[0], us[0], fs[0]))   # no estimate yet
    mhe.update(ys[0])
    nis = []
    for k in range(CHANGE):
        if k >= 20:
            nis.append(mhe.innovation(ys[k + 1], us[k], fs[k]))
        mhe.update(ys[k + 1], us[k], fs[k])
    assert max(nis) < settings.change_threshold
    assert 1.0 < np.mean(nis) < 6.0, nis
    assert mhe.innovation(ys[CHANGE + 1], us[CHANGE], fs[CHANGE]) > settings.change_threshold


@pytest.mark.parametrize("value", [0.0, -1.0, "x", True, math.nan])
def test_bad_change_threshold_is_one_input_error(value):
    with pytest.raises(InputError, match="change_threshold"):
        EstimatorSettings(change_threshold=value)
