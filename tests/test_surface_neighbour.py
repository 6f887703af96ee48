"""The neighbour start of limit surfaces (issue 16, item 6) and limit atlases.

The neighbour start changes where each point's solve starts, never its certificate:
every point must agree with tractive_limit (IPOPT multi-start from its own accurate
scan, an independent method) to the tolerance of both, 1e-9 in h/r, with the same
status; the slow test checks the sign change on the reference's brute force
(tests/reference.py, independent of tracopt) at h/r -+ 1e-9.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from reference import brute_max_over_slip, reference_forces
from test_limits_random import draw_cases, params_of

import tracopt
from tracopt.common.errors import InputError
from tracopt.limits.surface import limit_atlas

TOL = 1e-9


def single(wheel, soil, slip):
    try:
        lim = tracopt.tractive_limit(wheel, soil, slip)
        return lim.sinkage_ratio, lim.slip, lim.status
    except tracopt.TractiveLimitError as exc:
        return math.nan, math.nan, exc.status


def line_case(k, n=12):
    """A random wheel and soil (as tests/test_limits_random.py draws them) with K swept
    along a line of ``n`` log-spaced values around its own."""
    wheel, soil = draw_cases(k + 1, seed=16)[k]
    K = soil.shear_deformation_modulus * np.geomspace(0.5, 2.0, n)
    return wheel, soil, K


@pytest.mark.parametrize("k", range(3))
def test_neighbour_start_agrees_with_tractive_limit_along_a_line(k):
    wheel, soil, K = line_case(k)
    surf = tracopt.limit_surface(soil, [wheel.radius], [soil.friction_angle], K,
                                 width=wheel.width, progress=False, workers=1)
    for j, kk in enumerate(K):
        hr, s, st = single(wheel, soil.replace(shear_deformation_modulus=float(kk)), (0.0, 1.0))
        assert surf.status[0, 0, j] == st, (k, j, surf.status[0, 0, j], st)
        if st == "optimal":
            assert abs(surf.sinkage_ratio[0, 0, j] - hr) < TOL, (k, j)


@pytest.mark.parametrize("slip", [(0.0, 1.0), 1.0, pytest.param((-0.5, 0.5), marks=pytest.mark.slow)])
def test_neighbour_start_equals_the_scan_start(slip):
    # braking slips cost ~50 ms a point (their certificate's finer slip grid): slow run
    r, phi, K = [0.05, 0.4, 1.2], [18.0, 27.0, 44.0], np.linspace(0.004, 0.06, 17)
    kw = {"width": 0.1, "slip": slip, "progress": False, "workers": 1}
    nb = tracopt.limit_surface(tracopt.soils.get("dry-sand"), r, phi, K, **kw)
    sc = tracopt.limit_surface(tracopt.soils.get("dry-sand"), r, phi, K, start="scan", **kw)
    assert np.array_equal(nb.status, sc.status)
    ok = nb.status == "optimal"
    assert ok.sum() > 0
    assert np.max(np.abs(nb.sinkage_ratio[ok] - sc.sinkage_ratio[ok])) < 2 * TOL
    assert np.all(np.isnan(nb.sinkage_ratio[~ok]))


def test_the_numbers_do_not_depend_on_the_chunks():
    r, phi, K = [0.1, 0.6], [24.0, 38.0], np.linspace(0.005, 0.05, 20)
    kw = {"progress": False, "workers": 1}
    whole = tracopt.limit_surface(tracopt.soils.get("lunar"), r, phi, K, **kw)
    lines = tracopt.limit_surface(tracopt.soils.get("lunar"), r, phi, K, chunk=20, **kw)
    for key in ("sinkage_ratio", "slip"):
        assert np.array_equal(getattr(whole, key), getattr(lines, key), equal_nan=True)
    assert np.array_equal(whole.status, lines.status)


def test_atlas_sweeps_any_input_and_agrees_with_tractive_limit():
    soil = tracopt.soils.get("lunar")
    atlas = limit_atlas(soil, {"radius": [0.2], "width": [0.1], "k_phi": [4e5, 8e5, 1.6e6],
                               "c2": [0.1, 0.3]}, slip=1.0, progress=False, workers=1)
    assert atlas.shape == (1, 1, 3, 2) and list(atlas.axes) == ["radius", "width", "k_phi", "c2"]
    for i, kp in enumerate([4e5, 8e5, 1.6e6]):
        for j, c2 in enumerate([0.1, 0.3]):
            hr, _, st = single(tracopt.Wheel(0.2, 0.1), soil.replace(k_phi=kp, c2=c2), 1.0)
            assert atlas.status[0, 0, i, j] == st
            assert abs(atlas.sinkage_ratio[0, 0, i, j] - hr) < TOL
    with pytest.raises(InputError, match="not an input"):
        limit_atlas(soil, {"radius": [0.1], "width": [0.1], "radios": [1.0]})
    with pytest.raises(InputError, match="needs a width axis"):
        limit_atlas(soil, {"radius": [0.1]})


@pytest.mark.slow
@pytest.mark.parametrize("k", range(6))
def test_neighbour_start_sign_change_on_the_reference(k):
    wheel, soil, K = line_case(k, n=10)
    surf = tracopt.limit_surface(soil, [wheel.radius], [soil.friction_angle], K,
                                 width=wheel.width, progress=False, workers=1)
    for j, kk in enumerate(K):
        if surf.status[0, 0, j] != "optimal":
            continue
        params = params_of(wheel, soil.replace(shear_deformation_modulus=float(kk)))
        hr, s = float(surf.sinkage_ratio[0, 0, j]), float(surf.slip[0, 0, j])
        assert brute_max_over_slip(params, (hr + TOL) * wheel.radius, 0.0, 1.0)[0] < 0
        assert reference_forces(*params, (hr - TOL) * wheel.radius, s).drawbar_pull >= 0
