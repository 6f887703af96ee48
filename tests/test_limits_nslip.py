"""Tractive limits with a slip-dependent sinkage exponent n(s) (issue 13) against a brute
force on the independent reference (tests/reference.py), over driving and mixed slip
intervals.

The wheels and soils are those of tests/test_limits_random.py with, in addition,
n_slip_driving and n_slip_braking drawn so that n(1) and n(-1) lie in [0.2, 3]. The
limit of ``tractive_limit`` (and of a one-point ``limit_surface``) must be a sign
change of the brute force's max over slip within 1e-9 in h/r: the brute force's maximum
< 0 at h/r + 1e-9, the reference DP >= 0 at h/r - 1e-9 at the reported worst slip, and
no pull on a coarse scan of larger h/r. With n(s) the curvature bound of the branch and
bound over slip has a front-region term (tracopt.limits.curvature), and braking slips
near 0 get extra starting points (tracopt.limits.slip.BRAKING_NEAR_ZERO).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from reference import (
    brute_max_over_slip,
    brute_tractive_limit,
    reference_forces,
    reference_forces_slips,
)
from test_limits_random import draw_cases, params_of

import tracopt

TOL = 1e-9
INTERVALS = ((0.0, 1.0), (-1.0, 1.0))


def _cases(n, seed):
    rng = np.random.default_rng(seed)
    out = []
    for wheel, soil in draw_cases(n, seed=seed):
        nd = float(rng.uniform(max(0.2 - soil.n, -1.0), 3.0 - soil.n))
        nb = float(rng.uniform(max(0.2 - soil.n, -1.0), 3.0 - soil.n))
        out.append((wheel, soil.replace(n_slip_driving=nd, n_slip_braking=nb)))
    return out


CASES = _cases(10, seed=31)
DEFAULT_CASES = 3


def _kw(soil):
    return {"n_slip_driving": soil.n_slip_driving, "n_slip_braking": soil.n_slip_braking}


def _bf_max(params, kw, hr, lo, hi, points=801):
    return brute_max_over_slip(params, hr * params[0], lo, hi, points=points, **kw)[0]


def check(k, interval, bisect=False):
    wheel, soil = CASES[k]
    lo, hi = interval
    params, kw = params_of(wheel, soil), _kw(soil)
    try:
        lim = tracopt.tractive_limit(wheel, soil, interval)
        single = (lim.sinkage_ratio, lim.slip, lim.status)
    except tracopt.TractiveLimitError as exc:
        single = (math.nan, math.nan, exc.status)
    surf = tracopt.limit_surface(soil, radius=[wheel.radius], width=wheel.width,
                                 slip=interval, progress=False)
    assert single[2] == str(surf.status[0]), (k, single, surf.status)
    status = single[2]
    assert status in ("optimal", "no-limit", "no-traction"), (k, single)
    if status == "no-limit":
        assert _bf_max(params, kw, tracopt.limits.result.MAX_RATIO, lo, hi) >= 0, k
        return
    if status == "no-traction":
        ratios = np.concatenate([np.geomspace(1e-6, 0.01, 9), np.linspace(0.02, 0.995, 40)])
        assert max(_bf_max(params, kw, float(x), lo, hi, 201) for x in ratios) < 0, k
        return
    hr_t, s_t = single[0], single[1]
    assert abs(hr_t - float(surf.sinkage_ratio[0])) < TOL, (k, hr_t, surf.sinkage_ratio)
    assert _bf_max(params, kw, hr_t + TOL, lo, hi) < 0, (k, hr_t)
    assert reference_forces(*params, (hr_t - TOL) * wheel.radius, s_t, **kw).drawbar_pull >= 0
    for x in np.linspace(hr_t + TOL + 0.02, 0.995, 5):
        assert _bf_max(params, kw, float(x), lo, hi, 51) < 0, (k, x)
    if bisect:
        hr_bf, st = brute_tractive_limit(params, lo, hi, **kw)
        assert st == "optimal" and abs(hr_bf - hr_t) < TOL, (k, hr_bf, hr_t)


def test_reference_slips_agree_with_reference_forces_with_n_slip():
    # the vectorised reference against the per-state one (mpmath-checked in test_reference)
    wheel, soil = CASES[0]
    params, kw = params_of(wheel, soil), _kw(soil)
    h = 0.3 * wheel.radius
    slips = np.array([-1.0, -0.6, -0.01, 0.0, 0.02, 0.5, 1.0])
    dp, fz = reference_forces_slips(*params, h, slips, epsrel=1e-11, **kw)
    for s, a, b in zip(slips, dp, fz):
        one = reference_forces(*params, h, float(s), **kw)
        assert a == pytest.approx(one.drawbar_pull, rel=1e-8, abs=1e-9 * abs(one.vertical_force))
        assert b == pytest.approx(one.vertical_force, rel=1e-8)


@pytest.mark.parametrize("interval", INTERVALS)
@pytest.mark.parametrize("k", range(DEFAULT_CASES))
def test_limit_with_n_slip_against_brute_force(k, interval):
    check(k, interval)


@pytest.mark.slow
@pytest.mark.parametrize("interval", INTERVALS)
@pytest.mark.parametrize("k", range(DEFAULT_CASES, len(CASES)))
def test_limit_with_n_slip_against_brute_force_all(k, interval):
    check(k, interval, bisect=k == DEFAULT_CASES)


def test_polish_at_the_braking_side_of_zero():
    # issue 16: slow case 3 on its side [-1, 0], the limit at s = 0: the polish from
    # IPOPT's point must stop at s = 0 (evaluated with the braking side's slope, which
    # points out of the interval there) and its limit be the reference's sign change
    from tracopt.limits.certify import polish

    wheel, soil = CASES[3]
    params, kw = params_of(wheel, soil), _kw(soil)
    P = np.asarray(soil.parameter_vector(), float)[None, :]
    hr, s, conv = polish([0.6055193763310427], [-1.3799222851603763e-12], -1.0, 0.0,
                         [wheel.radius], [wheel.width], P, [0.6], [0.62], iterations=10)
    assert conv[0] and s[0] == 0.0
    for x, pulls in ((hr[0] - TOL, True), (hr[0] + TOL, False)):
        dp = reference_forces(*params, x * wheel.radius, -1e-12, **kw).drawbar_pull
        assert (dp >= 0) == pulls, (x, dp)
