"""The curvature bound d2DP/ds2 <= M of tracopt.limits.curvature and the branch and bound
over slip that rests on it, against the compiled model's exact second derivative, finite
differences of the independent reference and dense slip grids."""

import numpy as np
import pytest
from reference import reference_forces
from test_limits_random import draw_cases, params_of

import tracopt.limits.curvature as cv
from tracopt.limits.slip import maximise_over_slip
from tracopt.limits.surface_points import proven_negative
from tracopt.model.contact import SCAN_QUADRATURE
from tracopt.numeric.engine import evaluate

CASES = draw_cases(300, seed=5)
R = np.array([w.radius for w, _ in CASES])
B = np.array([w.width for w, _ in CASES])
P = np.array([s.parameter_vector() for _, s in CASES])
RNG = np.random.default_rng(7)
HR = RNG.uniform(1e-4, 0.995, len(CASES))


def test_bound_holds_for_the_compiled_second_derivative():
    # exact AD second derivative of the compiled model on 300 wheels x 41 driving slips
    s = np.linspace(0.0, 1.0, 41)
    d_ss = evaluate("dp_derivatives", (HR * R)[:, None], s[None, :], R[:, None], B[:, None],
                    P[:, None, :])[5]
    m = cv.slip_curvature_bound(HR[:, None], s[None, :], R[:, None], B[:, None], P[:, None, :])
    fz = np.abs(evaluate("forces", HR * R, 0.5, R, B, P)[1])[:, None]
    # the bound itself (without SAFETY) holds; 1e-9 |Fz| is the model's accuracy
    assert np.all(d_ss <= m + 1e-9 * fz)
    # and it is far below the size of the concave part it leaves out
    assert np.median(m.max(axis=1) / -d_ss.min(axis=1)) < 0.5


def test_bound_holds_for_reference_finite_differences():
    # independent: second differences of the reference DP in slip (step 1e-3; rounding
    # ~1e-13 |Fz| / 1e-6 = 1e-7 |Fz|, truncation O(1e-6 d4DP/ds4))
    eta = 1e-3
    for k in range(6):
        wheel, soil = CASES[k]
        params = params_of(wheel, soil)
        h = HR[k] * wheel.radius
        for s in (0.3, 0.7):
            f = [reference_forces(*params, h, s + d).drawbar_pull for d in (-eta, 0.0, eta)]
            fz = reference_forces(*params, h, s).vertical_force
            second = (f[0] - 2 * f[1] + f[2]) / eta**2
            m = float(cv.slip_curvature_bound(HR[k], s, wheel.radius, wheel.width,
                                              soil.parameter_vector()))
            assert second <= m + 1e-5 * abs(fz), (k, s, second, m)


def test_bound_holds_for_the_scan_quadrature():
    # the coarse rows of surfaces are proven negative with M on the cheap quadrature of
    # scans (tracopt.limits.surface_points.proven_negative): its exact second derivative
    # satisfies the bound too, on 300 wheels x 41 slips
    s = np.linspace(0.0, 1.0, 41)
    d_ss = evaluate("dp_derivatives", (HR * R)[:, None], s[None, :], R[:, None], B[:, None],
                    P[:, None, :], SCAN_QUADRATURE)[5]
    m = cv.slip_curvature_bound(HR[:, None], s[None, :], R[:, None], B[:, None], P[:, None, :])
    fz = np.abs(evaluate("forces", HR * R, 0.5, R, B, P)[1])[:, None]
    assert np.all(d_ss <= m + 1e-9 * fz)


@pytest.mark.parametrize("lo,hi", [(0.0, 1.0), (0.2, 0.6)])
@pytest.mark.parametrize("shift", [0.0, 0.1, 0.3])
def test_rows_proven_negative_are_negative_on_a_dense_grid(lo, hi, shift):
    # a proof of proven_negative against 2001 slips of the same (scan) model; most rows
    # that are negative are proven, none that is not
    hr = np.clip(HR + shift, 1e-4, 0.995)
    proven = proven_negative(hr, R, B, P, lo, hi)
    s = np.linspace(lo, hi, 2001)
    dense = evaluate("dp", (hr * R)[:, None], s[None, :], R[:, None], B[:, None],
                     P[:, None, :], SCAN_QUADRATURE)[0].max(axis=1)
    assert not np.any(proven & (dense >= 0))
    assert proven.sum() >= 0.9 * (dense < 0).sum() > 0
    assert not proven_negative(hr, R, B, P, -0.5, 0.5).any()  # braking: never


@pytest.mark.parametrize("n_slip", [0.0, 0.4])
def test_compiled_bound_is_the_numpy_formula(n_slip, monkeypatch):
    # the kernel of slip_curvature_bound against the same formula in numpy (the path a
    # copy of the nodes takes), with and without a slip-dependent exponent
    s = np.linspace(0.0, 1.0, 9)
    p = P.copy()
    p[:, 8] = n_slip * RNG.uniform(-1.0, 1.0, len(CASES))
    args = (HR[:, None], s[None, :], R[:, None], B[:, None], p[:, None, :])
    compiled = cv.slip_curvature_bound(*args)
    monkeypatch.setattr(cv, "_T", cv._T.copy())
    numpy = cv.slip_curvature_bound(*args)
    assert np.all(np.isfinite(compiled))
    scale = np.abs(numpy).max(axis=1, keepdims=True)  # a value near 0 cancels terms
    assert np.max(np.abs(compiled - numpy) / scale) < 1e-10


def test_bound_quadrature_and_variation_in_slip_are_inside_safety():
    # 16 mapped Gauss-Legendre nodes against 200; the largest M over a cell of 9 slips
    # against its end values (the module claims < 0.4 % and < 1e-4, SAFETY = 1.25)
    s = np.linspace(0.0, 1.0, 81)
    m16 = cv.slip_curvature_bound(HR[:, None], s[None, :], R[:, None], B[:, None],
                                  P[:, None, :])
    nodes, weights, t, q = cv._NODES, cv._WEIGHTS, cv._T, cv._MAP
    try:
        cv._NODES, cv._WEIGHTS = np.polynomial.legendre.leggauss(200)
        cv._T = 0.5 * (cv._NODES + 1.0)
        m200 = cv.slip_curvature_bound(HR[:, None], s[None, :], R[:, None], B[:, None],
                                       P[:, None, :])
    finally:
        cv._NODES, cv._WEIGHTS, cv._T, cv._MAP = nodes, weights, t, q
    assert np.max(np.abs(m16 / m200 - 1)) < 0.01
    ends = np.maximum(m200[:, 0], m200[:, -1])
    assert np.all(m200.max(axis=1) <= ends * (1 + 1e-6))  # the maximum is at an end
    assert cv.SAFETY >= 1.2


@pytest.mark.parametrize("lo,hi", [(0.0, 1.0), (-1.0, 0.0), (-1.0, 1.0), (0.2, 0.6)])
def test_branch_and_bound_finds_the_dense_grid_maximum(lo, hi):
    # the maximum over slip is never below that of a 4001-slip grid of the same model
    n = 60
    res = maximise_over_slip(HR[:n], lo, hi, R[:n], B[:n], P[:n])
    assert res.proven.all()
    s = np.linspace(lo, hi, 4001)
    dense = evaluate("forces", (HR[:n] * R[:n])[:, None], s[None, :], R[:n, None],
                     B[:n, None], P[:n, None, :])[0].max(axis=1)
    fz = np.abs(evaluate("forces", HR[:n] * R[:n], 0.5, R[:n], B[:n], P[:n])[1])
    assert np.all(res.value >= dense - 1e-12 * fz)


def test_certificate_mode_gives_a_witness_or_a_proof():
    n = 60
    res = maximise_over_slip(HR[:n], 0.0, 1.0, R[:n], B[:n], P[:n], threshold=np.zeros(n))
    assert np.all(res.witness ^ res.proven)
    dp = evaluate("forces", HR[:n] * R[:n], res.slip, R[:n], B[:n], P[:n])[0]
    np.testing.assert_array_equal(dp[res.witness] >= 0, True)  # a witness is a real point
    s = np.linspace(0.0, 1.0, 4001)
    dense = evaluate("forces", (HR[:n] * R[:n])[:, None], s[None, :], R[:n, None],
                     B[:n, None], P[:n, None, :])[0].max(axis=1)
    assert np.all(dense[res.proven] < 0)


# -- the assumptions docs/limits.md states, measured on samples (slow) --------------------


@pytest.mark.slow
def test_max_over_slip_is_unimodal_in_sinkage_ratio():
    # the scans in h/r rely on it: max_s DP(h, s) has one local maximum in h/r (a single
    # window of traction); 500 random wheels and soils, 200 ratios, 129 slips
    from tracopt.model.contact import SCAN_QUADRATURE

    cases = draw_cases(500, seed=13)
    r = np.array([w.radius for w, _ in cases])
    b = np.array([w.width for w, _ in cases])
    p = np.array([s.parameter_vector() for _, s in cases])
    ratios = np.unique(np.concatenate([np.geomspace(1e-4, 0.05, 30), np.linspace(0.05, 0.995, 170)]))
    slips = np.linspace(0.0, 1.0, 129)
    m = np.stack([evaluate("forces", (x * r)[:, None], slips[None, :], r[:, None], b[:, None],
                           p[:, None, :], SCAN_QUADRATURE)[0].max(axis=1) for x in ratios],
                 axis=1)
    d = np.sign(np.diff(m, axis=1))
    maxima = ((d[:, :-1] > 0) & (d[:, 1:] < 0)).sum(axis=1)
    assert maxima.max() <= 1
    pos = (m >= 0).astype(int)
    windows = (np.diff(pos, axis=1) == 1).sum(axis=1) + pos[:, 0]
    assert windows.max() <= 1


@pytest.mark.slow
def test_vertical_force_rises_with_sinkage_at_driving_slips():
    # the load balance's first equilibrium and the critical load's "every h is a record
    # point" at driving slips: Fz increasing in h/r on 2000 random soils (wider than the
    # database: n 0.1-1.6, k_phi 1e3-6e6, c 0-70 kPa, phi 5-50 deg, K 1-100 mm,
    # c1 0.05-0.6, c2 0-0.4), 5 slips, 400 ratios
    rng = np.random.default_rng(0)
    n = 2000
    c1 = rng.uniform(0.05, 0.6, n)
    p = np.stack([rng.uniform(0.1, 1.6, n), np.exp(rng.uniform(np.log(10), np.log(1e5), n)),
                  np.exp(rng.uniform(np.log(1e3), np.log(6e6), n)), rng.uniform(0, 7e4, n),
                  np.radians(rng.uniform(5, 50, n)),
                  np.exp(rng.uniform(np.log(0.001), np.log(0.1), n)), c1,
                  np.minimum(rng.uniform(0, 0.4, n), 0.99 * np.minimum(c1, 1 - c1))], axis=1)
    r = np.exp(rng.uniform(np.log(0.03), np.log(2.0), n))
    b = np.exp(rng.uniform(np.log(0.03), np.log(0.5), n))
    ratios = np.linspace(0.005, 0.999, 400)
    for s in (0.0, 0.05, 0.2, 0.5, 1.0):
        fz = evaluate("forces", ratios[None, :] * r[:, None], s, r[:, None], b[:, None],
                      p[:, None, :])[1]
        assert np.all(np.diff(fz, axis=1) > 0), s


@pytest.mark.slow
def test_braking_grid_finds_the_dense_maximum():
    # BRAKING_SPACING: the search over braking slips (no derived bound) finds the
    # maximum of a 4001-slip grid on 800 random wheels, soils and sinkages
    cases = draw_cases(400, seed=3)
    r = np.array([w.radius for w, _ in cases])
    b = np.array([w.width for w, _ in cases])
    p = np.array([s.parameter_vector() for _, s in cases])
    for seed in (1, 2):
        hr = np.random.default_rng(seed).uniform(0.01, 0.99, r.size)
        res = maximise_over_slip(hr, -1.0, 0.0, r, b, p)
        s = np.linspace(-1.0, 0.0, 4001)
        dense = evaluate("forces", (hr * r)[:, None], s[None, :], r[:, None], b[:, None],
                         p[:, None, :])[0].max(axis=1)
        fz = np.abs(evaluate("forces", hr * r, 0.5, r, b, p)[1])
        assert np.all(res.value >= dense - 1e-9 * fz)


# -- a slip-dependent sinkage exponent n(s) = n + n_slip s (issue 13) ----------------------


def _with_n_slip(p, seed, column=8):
    """Soil rows with a random n_slip (column 8 driving, 9 braking), n(+-1) in [0.2, 3]."""
    rng = np.random.default_rng(seed)
    q = p.copy()
    q[:, column] = rng.uniform(np.maximum(0.2 - q[:, 0], -1.0), 3.0 - q[:, 0])
    return q


def test_bound_holds_with_a_slip_dependent_exponent():
    # n(s) adds a front-region term and s-dependence everywhere (tracopt.limits.curvature)
    s = np.linspace(0.0, 1.0, 41)
    for seed in (1, 2):
        p = _with_n_slip(P, seed)
        d_ss = evaluate("dp_derivatives", (HR * R)[:, None], s[None, :], R[:, None],
                        B[:, None], p[:, None, :])[5]
        m = cv.slip_curvature_bound(HR[:, None], s[None, :], R[:, None], B[:, None],
                                    p[:, None, :])
        fz = np.abs(evaluate("forces", HR * R, 0.5, R, B, p)[1])[:, None]
        assert np.all(d_ss <= m + 1e-9 * fz)


def test_bound_with_n_slip_holds_for_reference_finite_differences():
    eta = 1e-3
    p = _with_n_slip(P, 3)
    for k in range(4):
        wheel = CASES[k][0]
        params = (wheel.radius, wheel.width, p[k, 0], p[k, 1], p[k, 2], p[k, 3],
                  np.degrees(p[k, 4]), p[k, 5], p[k, 6], p[k, 7])
        h = HR[k] * wheel.radius
        for s in (0.3, 0.7):
            f = [reference_forces(*params, h, s + d, n_slip_driving=p[k, 8]).drawbar_pull
                 for d in (-eta, 0.0, eta)]
            fz = reference_forces(*params, h, s, n_slip_driving=p[k, 8]).vertical_force
            second = (f[0] - 2 * f[1] + f[2]) / eta**2
            m = float(cv.slip_curvature_bound(HR[k], s, wheel.radius, wheel.width, p[k]))
            assert second <= m + 1e-5 * abs(fz), (k, s, second, m)


def test_probe_slips_find_the_largest_bound_with_n_slip():
    # PROBE_SLIPS slips against 401: the largest M over the interval, within 5 % (SAFETY
    # is 1.25)
    from tracopt.limits.slip import PROBE_SLIPS

    p = _with_n_slip(P, 4)
    m = cv.slip_curvature_bound(HR[:, None], np.linspace(0, 1, 401)[None, :], R[:, None],
                                B[:, None], p[:, None, :]).max(axis=1)
    mp = cv.slip_curvature_bound(HR[:, None], np.linspace(0, 1, PROBE_SLIPS)[None, :],
                                 R[:, None], B[:, None], p[:, None, :]).max(axis=1)
    pos = m > 0
    assert np.all(mp[pos] >= 0.95 * m[pos])


@pytest.mark.parametrize("lo,hi", [(0.0, 1.0), (-1.0, 1.0)])
def test_branch_and_bound_with_n_slip_finds_the_dense_grid_maximum(lo, hi):
    n = 60
    p = _with_n_slip(_with_n_slip(P[:n], 5), 6, column=9)
    res = maximise_over_slip(HR[:n], lo, hi, R[:n], B[:n], p)
    assert res.proven.all()
    s = np.linspace(lo, hi, 4001)
    dense = evaluate("forces", (HR[:n] * R[:n])[:, None], s[None, :], R[:n, None],
                     B[:n, None], p[:, None, :])[0].max(axis=1)
    fz = np.abs(evaluate("forces", HR[:n] * R[:n], 0.5, R[:n], B[:n], p)[1])
    assert np.all(res.value >= dense - 1e-9 * fz)


@pytest.mark.slow
def test_braking_grid_finds_the_dense_maximum_with_n_slip():
    # BRAKING_SPACING with a braking slope n_slip_braking: 400 random wheels and soils
    cases = draw_cases(400, seed=8)
    r = np.array([w.radius for w, _ in cases])
    b = np.array([w.width for w, _ in cases])
    p = _with_n_slip(np.array([s.parameter_vector() for _, s in cases]), 9, column=9)
    hr = np.random.default_rng(10).uniform(0.01, 0.99, r.size)
    res = maximise_over_slip(hr, -1.0, 0.0, r, b, p)
    s = np.linspace(-1.0, 0.0, 4001)
    dense = evaluate("forces", (hr * r)[:, None], s[None, :], r[:, None], b[:, None],
                     p[:, None, :])[0].max(axis=1)
    fz = np.abs(evaluate("forces", hr * r, 0.5, r, b, p)[1])
    assert np.all(res.value >= dense - 1e-9 * fz)


def test_the_cheaper_derivative_kernels_are_the_derivatives_of_the_reference():
    # the branch and bound evaluates (DP, DP_h, DP_s) at driving slips and (DP, DP_s,
    # DP_ss) at braking ones, the polish (DP, DP_h, DP_s) at an end of the interval:
    # independent check against central differences of the reference DP (steps 1e-5
    # in h/r, 1e-4 / 1e-3 in s), at driving and braking slips
    for k in range(4):
        wheel, soil = CASES[k]
        params, r, b = params_of(wheel, soil), wheel.radius, wheel.width
        p = soil.parameter_vector()
        hr = min(max(HR[k], 0.05), 0.9)
        for s in (-0.6, 0.35):
            dp, d_h, d_s = evaluate("dp_gradient", hr * r, s, r, b, p)
            dp2, d_s2, d_ss = evaluate("dp_slip_derivatives", hr * r, s, r, b, p)

            def ref(hr_, s_, params=params, r=r):
                return reference_forces(*params, hr_ * r, s_).drawbar_pull

            fz = abs(reference_forces(*params, hr * r, s).vertical_force)
            e_h, e_s, e_ss = 1e-5, 1e-4, 1e-3
            fd_h = (ref(hr + e_h, s) - ref(hr - e_h, s)) / (2 * e_h)  # d DP / d(h/r)
            fd_s = (ref(hr, s + e_s) - ref(hr, s - e_s)) / (2 * e_s)
            fd_ss = (ref(hr, s + e_ss) - 2 * ref(hr, s) + ref(hr, s - e_ss)) / e_ss**2
            assert abs(float(dp) - ref(hr, s)) <= 1e-8 * fz
            assert abs(float(dp2) - float(dp)) <= 1e-12 * fz
            assert abs(float(d_h) * r - fd_h) <= 1e-5 * fz, (k, s)  # kernel: d/dh [N/m]
            assert abs(float(d_s) - fd_s) <= 1e-5 * fz, (k, s)
            assert abs(float(d_s2) - float(d_s)) <= 1e-10 * fz
            assert abs(float(d_ss) - fd_ss) <= 1e-3 * fz, (k, s)
