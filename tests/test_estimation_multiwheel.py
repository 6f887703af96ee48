"""Multi-wheel force balance: steady slip against a brute-force dense slip grid."""

from __future__ import annotations

import numpy as np
import pytest

import tracopt
from tracopt.estimation.multiwheel import steady_slip

WHEEL = tracopt.Wheel(radius=0.1, width=0.1)
SOIL = tracopt.soils.get("dry-sand")
LOADS = [40.0, 40.0, 60.0, 60.0]


def _brute_force_total(slips, wheels, loads):
    """Sum of DP on a dense slip grid, each wheel at its load-balance sinkage."""
    total = np.zeros_like(slips)
    pairs = list(zip(wheels, loads))
    for w, load in dict.fromkeys(pairs):  # identical wheels: evaluate once
        h = tracopt.sinkage_for_load(w, SOIL, load, slips)
        total += pairs.count((w, load)) * tracopt.wheel_forces(w, SOIL, h, slips).drawbar_pull
    return total


DENSE = np.linspace(-1.0, 1.0, 2001)  # spacing 1e-3 in slip


@pytest.fixture(scope="module")
def dense_total():
    return _brute_force_total(DENSE, [WHEEL] * 4, LOADS)


@pytest.mark.parametrize("resistance", [0.0, 5.0, 15.0, -5.0, -150.0])
def test_steady_slip_against_dense_grid(resistance, dense_total):
    st = steady_slip(WHEEL, SOIL, LOADS, resistance)
    assert st.status == "steady"
    d = dense_total - resistance
    i0 = np.flatnonzero(DENSE == 0.0)[0]
    # brute force: walk from s = 0 towards the balance, first sign change
    if d[i0] < 0:
        j = i0 + np.flatnonzero(np.sign(d[i0:]) != np.sign(d[i0]))[0]
        lo, hi = DENSE[j - 1], DENSE[j]
    else:
        j = i0 - np.flatnonzero(np.sign(d[i0::-1]) != np.sign(d[i0]))[0]
        lo, hi = DENSE[j], DENSE[j + 1]
    assert lo <= st.slip <= hi  # the root lies in the grid cell where the sign changes
    # the sum of pulls balances R to the root tolerance (1e-12 in slip x dDP/ds ~ 1e2 N)
    assert st.total_drawbar_pull == pytest.approx(resistance, abs=1e-8)
    assert st.drawbar_pulls.sum() == pytest.approx(st.total_drawbar_pull, abs=1e-12)
    # each wheel carries its load at its sinkage (load balance per wheel)
    fz = tracopt.wheel_forces(WHEEL, SOIL, st.sinkages, st.slip).vertical_force
    np.testing.assert_allclose(fz, LOADS, rtol=1e-9)  # model accuracy


def test_stuck_when_resistance_exceeds_every_pull(dense_total):
    drive = dense_total[DENSE >= 0]
    resistance = drive.max() + 1.0
    st = steady_slip(WHEEL, SOIL, LOADS, resistance)
    assert st.stuck and st.slip is None and st.drawbar_pulls is None
    # the grid maximum of the steady-state search agrees with the dense brute force
    assert st.max_total_drawbar_pull <= drive.max() + 1e-9
    assert st.max_total_drawbar_pull == pytest.approx(drive.max(), abs=0.05)


def test_cannot_brake_below_least_pull(dense_total):
    brake = dense_total[DENSE <= 0]
    st = steady_slip(WHEEL, SOIL, LOADS, brake.min() - 5.0)
    assert st.status == "cannot-brake" and st.slip is None


def test_different_wheels_and_a_heavy_rover_that_is_stuck():
    wheels = [WHEEL, WHEEL, tracopt.Wheel(0.15, 0.12)]
    loads = [30.0, 30.0, 50.0]
    st = steady_slip(wheels, SOIL, loads, 2.0)
    dense = np.linspace(0.0, 1.0, 2001)
    total = _brute_force_total(dense, wheels, loads) - 2.0
    first = np.flatnonzero(total > 0)[0]
    assert dense[first - 1] <= st.slip <= dense[first]


def test_heavy_rover_carries_its_load_but_is_stuck():
    # Sec. 5 of the paper: the wheels sink until they carry the load, and at 200 N a
    # wheel on dry sand is beyond its tractive limit: DP < 0 at every slip in [0, 1]
    st = steady_slip(WHEEL, SOIL, [200.0] * 4, 0.0)
    dense = np.linspace(0.0, 1.0, 2001)
    total = _brute_force_total(dense, [WHEEL] * 4, [200.0] * 4)
    assert total.max() < 0  # brute force: no steady state on the way from s = 0
    assert st.stuck and st.max_total_drawbar_pull == pytest.approx(total.max(), abs=0.5)


def test_bad_input():
    with pytest.raises(ValueError, match="loads must be"):
        steady_slip(WHEEL, SOIL, [40.0, -1.0])
    with pytest.raises(ValueError, match="one per load"):
        steady_slip([WHEEL, WHEEL], SOIL, [40.0, 40.0, 40.0])
    with pytest.raises(ValueError, match="points"):
        steady_slip(WHEEL, SOIL, [40.0], points=5)
    with pytest.raises(tracopt.LoadNotCarriedError):
        steady_slip(WHEEL, SOIL, [1e6])
