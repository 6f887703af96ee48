"""Checks of the independent reference implementation (``tests/reference.py``).

The accuracy tests of :mod:`tracopt` trust ``reference_forces`` to about
1e-12 relative; this module earns that trust without using any package code:

* the scipy back end against the 30-digit mpmath back end (different
  quadrature, different precision, same model);
* closed forms derived by hand for the cases where the integrals are
  elementary (``n = 1`` stresses, ``s = -1`` where ``tau = -tau_max``,
  ``s = 1`` with ``phi = 0`` where ``tau = c (1 - exp(-r (theta_f - theta)/K))``,
  and ``theta_m = 0`` where the sigma-sin integral is elementary for any ``n``);
* structural properties: the braking root of the shear displacement and the
  continuity of the model at ``s = 0`` and ``s -> -1``.

The closed forms are evaluated with mpmath at 40 digits from the same
double-precision inputs, so that they carry no cancellation of their own.
"""

from __future__ import annotations

import math

import mpmath
import numpy as np
import pytest
from reference import braking_shear_root, reference_forces, shear_displacement

# The package target is 1e-9 (issue 2); the reference must be far better than
# that for the comparison to mean anything.  Observed scipy-vs-mpmath and
# closed-form agreement is ~1e-15; 1e-12 leaves room for quad's own 1e-13
# per-piece tolerance summed over up to ~20 pieces, and still 1000x below target.
REF_RTOL = 1e-12

DRY_SAND = {"k_c": 900.0, "k_phi": 1523.4e3, "cohesion": 1000.0, "friction_angle_deg": 28.0, "K": 0.025,
                "n": 1.1}
LUNAR = {"k_c": 1379.0, "k_phi": 814.4e3, "cohesion": 170.0, "friction_angle_deg": 35.0, "K": 0.0178,
             "n": 1.0}


def _call(p, method="scipy"):
    return reference_forces(p["r"], p["b"], p["n"], p["k_c"], p["k_phi"], p["cohesion"],
                            p["phi"], p["K"], p["c1"], p["c2"], p["hr"] * p["r"], p["s"],
                            method=method, n_slip_driving=p.get("n_slip_driving", 0.0),
                            n_slip_braking=p.get("n_slip_braking", 0.0))


def _point(**kw):
    p = {"r": 0.1, "b": 0.1, "n": 1.0, "k_c": 900.0, "k_phi": 1523.4e3, "cohesion": 1000.0, "phi": 28.0,
             "K": 0.025, "c1": 0.4, "c2": 0.15, "hr": 0.2, "s": 0.3}
    p.update(kw)
    return p


# ---------------------------------------------------------------------------
# scipy back end vs mpmath back end
# ---------------------------------------------------------------------------

# theta_f(hr) for the braking point below: hr = 0.5 -> theta_f = pi/3, and an
# interior root needs 1 - sin(tf)/tf = 0.173 < |s| < 1 - cos(tf) = 0.5.
CROSS_CHECK_POINTS = {
    "dry_sand_driving": _point(n=1.1, hr=0.2, s=0.3),
    "lunar_braking_interior_root": _point(n=1.0, k_c=1379.0, k_phi=814.4e3, cohesion=170.0,
                                          phi=35.0, K=0.0178, hr=0.5, s=-0.2),
    "braking_s_minus_1_large_r_deep": _point(r=2.0, b=0.3, n=0.5, cohesion=3000.0, phi=40.0,
                                             K=0.005, hr=0.9, s=-1.0),
    "zero_slip_small_wheel_shallow": _point(r=0.02, b=0.05, n=1.6, k_c=1379.0, k_phi=814.4e3,
                                            cohesion=0.0, phi=15.0, K=0.05, hr=0.005, s=0.0),
    "full_slip_shallow_thin_layer": _point(r=1.0, b=0.5, n=0.7, cohesion=5000.0, phi=45.0,
                                           K=0.005, hr=0.01, s=1.0),
    "near_lock_deepest": _point(r=0.5, b=0.2, n=1.3, k_c=1379.0, k_phi=814.4e3, cohesion=2000.0,
                                phi=30.0, K=0.01, hr=0.95, s=-0.999),
    "large_r_over_K_braking_root": _point(r=2.0, b=0.5, n=0.6, cohesion=500.0, phi=20.0,
                                          K=0.005, hr=0.3, s=-0.2),
}


def _rel_errors(a, m):
    """Errors of DP and Fz scaled by max(|Fz|, |DP|) of ``m`` (the load |Fz|
    except in the rare states where the shear nearly cancels Fz), of T and
    int|tau| scaled by ``m.abs_torque_scale``."""
    fz = max(abs(m.vertical_force), abs(m.drawbar_pull))
    return (abs(a.drawbar_pull - m.drawbar_pull) / fz,
            abs(a.vertical_force - m.vertical_force) / fz,
            abs(a.torque - m.torque) / m.abs_torque_scale,
            abs(a.abs_torque_scale - m.abs_torque_scale) / m.abs_torque_scale)


@pytest.mark.parametrize("name", sorted(CROSS_CHECK_POINTS))
def test_scipy_reference_matches_mpmath_30_digits(name):
    p = CROSS_CHECK_POINTS[name]
    a = _call(p, "scipy")
    m = _call(p, "mpmath")
    errs = _rel_errors(a, m)
    # DP scaled by |Fz| (DP may vanish), T by int|tau| (T may vanish under braking)
    assert max(errs) <= REF_RTOL, f"{name}: DP, Fz, T, |T| errors {errs}"
    assert a.entry_angle == pytest.approx(m.entry_angle, rel=1e-15, abs=0)
    assert a.max_stress_angle == pytest.approx(m.max_stress_angle, rel=1e-15, abs=0)


def test_braking_cross_check_point_has_interior_root():
    """The braking cross-check point really exercises the sign change of j."""
    p = CROSS_CHECK_POINTS["lunar_braking_interior_root"]
    tf = math.acos(1 - p["hr"])
    assert braking_shear_root(tf, p["s"]) is not None
    p = CROSS_CHECK_POINTS["large_r_over_K_braking_root"]
    tf = math.acos(1 - p["hr"])
    assert braking_shear_root(tf, p["s"]) is not None


@pytest.mark.slow
def test_scipy_reference_matches_mpmath_random_sample():
    """40 random points over the accuracy-test domain, scipy vs mpmath."""
    rng = np.random.default_rng(20120101)
    worst = (0.0, None)
    for i in range(40):
        hr = rng.uniform(0.005, 0.95)
        tf = math.acos(1 - hr)
        s = [rng.uniform(-1, 1), -1.0, 0.0, 1.0,
             -rng.uniform(1 - math.sin(tf) / tf, 1 - math.cos(tf))][i % 5]
        p = _point(r=math.exp(rng.uniform(math.log(0.02), math.log(2.0))),
                   b=rng.uniform(0.05, 0.5), n=rng.uniform(0.5, 1.6),
                   cohesion=rng.uniform(0, 5000), phi=rng.uniform(15, 45),
                   K=math.exp(rng.uniform(math.log(0.005), math.log(0.05))), hr=hr, s=s,
                   **([{}, {"k_c": 1379.0, "k_phi": 814.4e3}][i % 2]))
        e = max(_rel_errors(_call(p, "scipy"), _call(p, "mpmath")))
        if e > worst[0]:
            worst = (e, p)
    assert worst[0] <= REF_RTOL, f"worst scipy-vs-mpmath error {worst}"


# ---------------------------------------------------------------------------
# closed forms (n = 1 unless stated)
# ---------------------------------------------------------------------------


@pytest.fixture(autouse=True)
def _forty_digits():
    """Closed forms below are evaluated at 40 significant digits."""
    with mpmath.workdps(40):
        yield


def _mp(x):
    return mpmath.mpf(float(x))


def _n1_stress_integrals(tf, tm):
    """Hand-derived integrals of sigma/k for n = 1, at mpmath precision.

    Front, sigma/k = cos(t) - cos(tf) on [tm, tf]:
        Fc = int (cos t - cos tf) cos t = [t/2 + sin(2t)/4] - cos tf (sin tf - sin tm)
        Fs = int (cos t - cos tf) sin t = (cos tm - cos tf)^2 / 2
        F1 = int (cos t - cos tf)       = sin tf - sin tm - (tf - tm) cos tf
    Rear, sigma/k = cos(tf - a t) - cos(tf) on [0, tm], a = (tf - tm)/tm, with
    cos A cos t = [cos(tf - (a-1)t) + cos(tf - (a+1)t)]/2,
    cos A sin t = [sin(tf - (a-1)t) - sin(tf - (a+1)t)]/2 and
    C(beta) = int_0^tm cos(tf - beta t) = (sin tf - sin(tf - beta tm))/beta,
    S(beta) = int_0^tm sin(tf - beta t) = (cos(tf - beta tm) - cos tf)/beta.
    """
    cos, sin = mpmath.cos, mpmath.sin
    a = (tf - tm) / tm

    def C(beta):
        return tm * cos(tf) if beta == 0 else (sin(tf) - sin(tf - beta * tm)) / beta

    def S(beta):
        return tm * sin(tf) if beta == 0 else (cos(tf - beta * tm) - cos(tf)) / beta

    Fc = (tf - tm) / 2 + (sin(2 * tf) - sin(2 * tm)) / 4 - cos(tf) * (sin(tf) - sin(tm))
    Fs = (cos(tm) - cos(tf)) ** 2 / 2
    F1 = sin(tf) - sin(tm) - (tf - tm) * cos(tf)
    Rc = (C(a - 1) + C(a + 1)) / 2 - cos(tf) * sin(tm)
    Rs = (S(a - 1) - S(a + 1)) / 2 - cos(tf) * (1 - cos(tm))
    R1 = C(a) - tm * cos(tf)
    return Fc + Rc, Fs + Rs, F1 + R1


def _setup(p):
    """Exact (40-digit) r, b, theta_f, theta_m and k for the float inputs of ``p``."""
    r, b = _mp(p["r"]), _mp(p["b"])
    tf = mpmath.acos(1 - _mp(p["hr"] * p["r"]) / r)
    tm = (_mp(p["c1"]) + _mp(p["c2"]) * _mp(p["s"])) * tf
    k = (_mp(p["k_c"]) / b + _mp(p["k_phi"])) * r ** _mp(p["n"])
    return r, b, tf, tm, k


def _assert_close(ref, dp, fz, t, tscale, label):
    fz_scale = max(abs(float(fz)), abs(float(dp)))
    e_dp = abs(ref.drawbar_pull - float(dp)) / fz_scale
    e_fz = abs(ref.vertical_force - float(fz)) / fz_scale
    e_t = abs(ref.torque - float(t)) / float(tscale) if tscale else abs(ref.torque)
    assert max(e_dp, e_fz, e_t) <= REF_RTOL, f"{label}: DP {e_dp:.2e} Fz {e_fz:.2e} T {e_t:.2e}"


@pytest.mark.parametrize("hr", [0.005, 0.1, 0.5, 0.95])
@pytest.mark.parametrize("s", [-0.6, -0.05, 0.0, 0.4, 1.0])
def test_normal_stress_integrals_match_closed_form_n1(hr, s):
    """c = 0 and phi = 0 kill tau: Fz = r b k (Fc + Rc), DP = -r b k (Fs + Rs), T = 0."""
    p = _point(n=1.0, cohesion=0.0, phi=0.0, hr=hr, s=s, r=0.3, b=0.15)
    r, b, tf, tm, k = _setup(p)
    i_cos, i_sin, _ = _n1_stress_integrals(tf, tm)
    ref = _call(p)
    _assert_close(ref, -r * b * k * i_sin, r * b * k * i_cos, 0, 0, f"hr={hr} s={s}")
    assert ref.torque == 0.0 and ref.abs_torque_scale == 0.0


@pytest.mark.parametrize("n", [0.5, 0.8, 1.0, 1.37, 1.6])
@pytest.mark.parametrize("hr", [0.005, 0.3, 0.95])
def test_front_only_sigma_sin_integral_closed_form_any_n(n, hr):
    """c1 = c2 = 0 puts theta_m at 0, so sigma = k (cos t - cos tf)^n on all of
    [0, tf] and int sigma sin = k (1 - cos tf)^(n+1) / (n+1) for every n: this
    exercises the algebraic end-point singularity (tf - t)^n for non-integer n."""
    p = _point(n=n, cohesion=0.0, phi=0.0, hr=hr, c1=0.0, c2=0.0)
    r, b, tf, tm, k = _setup(p)
    assert tm == 0
    ref = _call(p)
    expected_dp = -r * b * k * (1 - mpmath.cos(tf)) ** (_mp(n) + 1) / (_mp(n) + 1)
    assert abs(ref.drawbar_pull - float(expected_dp)) <= REF_RTOL * abs(float(expected_dp))


@pytest.mark.parametrize("hr", [0.005, 0.2, 0.7, 0.95])
@pytest.mark.parametrize("r,K", [(0.1, 0.025), (2.0, 0.005), (0.02, 0.05)])
def test_locked_wheel_s_minus_1_closed_form_n1(hr, r, K):
    """s = -1: j = -inf, tau = -(c + sigma tan phi) exactly, so with n = 1
    T  = -r^2 b [c tf + tan(phi) k (F1 + R1)],
    DP = r b [-(c sin tf + tan(phi) k (Fc + Rc)) - k (Fs + Rs)],
    Fz = r b [-(c (1 - cos tf) + tan(phi) k (Fs + Rs)) + k (Fc + Rc)]."""
    p = _point(n=1.0, hr=hr, s=-1.0, r=r, K=K, cohesion=1500.0, phi=33.0, b=0.2)
    r_, b, tf, tm, k = _setup(p)
    i_cos, i_sin, i_one = _n1_stress_integrals(tf, tm)
    tp = mpmath.tan(_mp(p["phi"]) * mpmath.pi / 180)
    c = _mp(p["cohesion"])
    t = -r_**2 * b * (c * tf + tp * k * i_one)
    dp = r_ * b * (-(c * mpmath.sin(tf) + tp * k * i_cos) - k * i_sin)
    fz = r_ * b * (-(c * (1 - mpmath.cos(tf)) + tp * k * i_sin) + k * i_cos)
    ref = _call(p)
    _assert_close(ref, dp, fz, t, -t, f"hr={hr} r={r} K={K}")
    assert ref.abs_torque_scale == pytest.approx(float(-t), rel=REF_RTOL)


@pytest.mark.parametrize("hr", [0.005, 0.2, 0.7, 0.95])
@pytest.mark.parametrize("r,K", [(0.1, 0.025), (2.0, 0.005), (0.02, 0.05), (1.0, 0.005)])
def test_full_slip_cohesive_shear_closed_form(hr, r, K):
    """s = 1, phi = 0: j = r (tf - t), tau = c (1 - exp(-L (tf - t))), L = r/K, so
    int tau     = c [tf - (1 - e^{-L tf})/L],
    int tau cos = c [sin tf - (L cos tf + sin tf - L e^{-L tf})/(L^2 + 1)],
    int tau sin = c [1 - cos tf - (L sin tf - cos tf + e^{-L tf})/(L^2 + 1)],
    from int e^{Lt} cos t = e^{Lt}(L cos t + sin t)/(L^2+1) and
    int e^{Lt} sin t = e^{Lt}(L sin t - cos t)/(L^2+1); sigma terms as for n = 1.
    r/K up to 400 makes a steep boundary layer at tf."""
    p = _point(n=1.0, hr=hr, s=1.0, r=r, K=K, cohesion=2500.0, phi=0.0, b=0.4)
    r_, b, tf, tm, k = _setup(p)
    i_cos, i_sin, _ = _n1_stress_integrals(tf, tm)
    c, L = _mp(p["cohesion"]), r_ / _mp(K)
    e = mpmath.exp(-L * tf)
    cos, sin = mpmath.cos, mpmath.sin
    tau_1 = c * (tf + mpmath.expm1(-L * tf) / L)
    tau_cos = c * (sin(tf) - (L * cos(tf) + sin(tf) - L * e) / (L**2 + 1))
    tau_sin = c * (1 - cos(tf) - (L * sin(tf) - cos(tf) + e) / (L**2 + 1))
    ref = _call(p)
    _assert_close(ref, r_ * b * (tau_cos - k * i_sin), r_ * b * (tau_sin + k * i_cos),
                  r_**2 * b * tau_1, r_**2 * b * tau_1, f"hr={hr} r={r} K={K}")


# ---------------------------------------------------------------------------
# structural properties of the shear displacement and of the limits
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("theta_f", [0.1, 0.5, 1.0, 1.4])
def test_braking_root_exists_exactly_in_predicted_slip_window(theta_f):
    """j changes sign in (0, tf) iff 1 - sin(tf)/tf < |s| < 1 - cos(tf); at the
    root j = 0, j < 0 behind it and j > 0 in front of it."""
    lo, hi = 1 - math.sin(theta_f) / theta_f, 1 - math.cos(theta_f)
    for frac in (0.01, 0.3, 0.7, 0.99):
        s = -(lo + frac * (hi - lo))
        tj = braking_shear_root(theta_f, s)
        assert tj is not None and 0 < tj < theta_f
        assert abs(shear_displacement(tj, theta_f, 1.0, s)) < 1e-14
        assert shear_displacement(0.5 * tj, theta_f, 1.0, s) < 0
        assert shear_displacement(0.5 * (tj + theta_f), theta_f, 1.0, s) > 0
    for s in (-0.5 * lo, -min(1.0, 1.5 * hi), -1.0, 0.0, 0.5):
        assert braking_shear_root(theta_f, s) is None


def test_shear_displacement_matches_textbook_formula():
    """The cancellation-free j equals the plain formula of model.md eq. 5."""
    tf, r = 0.9, 0.3
    for s in (-0.7, -0.2, 0.0, 0.3, 1.0):
        for t in (0.0, 0.2, 0.5, 0.85):
            a = (1 - s) if s >= 0 else 1 / (1 + s)
            plain = r * ((tf - t) - a * (math.sin(tf) - math.sin(t)))
            assert shear_displacement(t, tf, r, s) == pytest.approx(plain, rel=1e-13,
                                                                    abs=1e-16)


@pytest.mark.parametrize("p", [CROSS_CHECK_POINTS["dry_sand_driving"],
                               CROSS_CHECK_POINTS["large_r_over_K_braking_root"]])
def test_reference_continuous_at_zero_slip(p):
    """Driving and braking formulas of j agree at s = 0: s = +-1e-12 differ from
    s = 0 by O(1e-12) only (the theta_m and j dependence on s is smooth)."""
    f0 = _call(dict(p, s=0.0))
    for eps in (1e-12, -1e-12):
        f = _call(dict(p, s=eps))
        assert max(_rel_errors(f, f0)[:3]) < 1e-10


@pytest.mark.parametrize("p", [CROSS_CHECK_POINTS["braking_s_minus_1_large_r_deep"],
                               CROSS_CHECK_POINTS["lunar_braking_interior_root"]])
def test_reference_locked_limit_is_continuous(p):
    """The explicit s = -1 branch (tau = -tau_max) is the limit of s -> -1+:
    the unsaturated layer at tf has width ~ K (1+s) / r, so the gap is O(1+s)."""
    f1 = _call(dict(p, s=-1.0))
    for eps in (1e-6, 1e-9):
        f = _call(dict(p, s=-1.0 + eps))
        assert max(_rel_errors(f, f1)[:3]) < 50 * eps


# ---------------------------------------------------------------------------
# slip-dependent sinkage exponent n(s) (Ding et al., 2011; issue 13)
# ---------------------------------------------------------------------------

# n(s) = n + n_slip_driving s (s >= 0), n + n_slip_braking |s| (s < 0), at both ends of
# the range the package claims (0.2 .. 3) and in between
SLIP_EXPONENT_POINTS = {
    "driving_exponent_2p9": _point(n=0.7, n_slip_driving=2.2, hr=0.4, s=1.0),
    "driving_exponent_0p2": _point(n=0.6, n_slip_driving=-0.5, hr=0.1, s=0.8, r=0.5, K=0.005),
    "locked_exponent_3": _point(n=0.8, n_slip_braking=2.2, hr=0.86, s=-1.0, r=0.058, b=0.05),
    "braking_root_exponent_1p7": _point(n=1.0, n_slip_braking=3.5, k_c=1379.0,
                                        k_phi=814.4e3, cohesion=170.0, phi=35.0, K=0.0178,
                                        hr=0.5, s=-0.2),
}


@pytest.mark.parametrize("name", sorted(SLIP_EXPONENT_POINTS))
def test_slip_exponent_scipy_matches_mpmath_30_digits(name):
    """n(s) computed separately by each back end (float, and 45-digit mpmath)."""
    p = SLIP_EXPONENT_POINTS[name]
    errs = _rel_errors(_call(p, "scipy"), _call(p, "mpmath"))
    assert max(errs) <= REF_RTOL, f"{name}: DP, Fz, T, |T| errors {errs}"


@pytest.mark.parametrize("n, slope, s", [(0.5, 1.0, 0.5), (0.25, 0.75, 1.0),
                                         (0.75, 0.5, -0.5), (1.5, -0.5, -1.0)])
@pytest.mark.parametrize("hr", [0.01, 0.3, 0.9])
def test_slip_exponent_one_matches_the_n1_closed_form(n, slope, s, hr):
    """Slopes chosen so that n(s) = 1 exactly (binary fractions): the n = 1 closed form
    with k = (k_c/b + k_phi) r^1 must hold, so n(s) enters both r^n and the stress law,
    on the branch of the slip's sign."""
    p = _point(n=n, cohesion=0.0, phi=0.0, hr=hr, s=s, r=0.3, b=0.15,
               **({"n_slip_driving": slope} if s >= 0 else {"n_slip_braking": slope}))
    r, b, tf, tm, k = _setup(dict(p, n=1.0))
    i_cos, i_sin, _ = _n1_stress_integrals(tf, tm)
    _assert_close(_call(p), -r * b * k * i_sin, r * b * k * i_cos, 0, 0, f"hr={hr} s={s}")
    # the slope of the other branch has no effect
    other = {"n_slip_braking": 7.0} if s >= 0 else {"n_slip_driving": 7.0}
    assert _call(dict(p, **other)) == _call(p)


@pytest.mark.parametrize("n_s", [0.2, 0.45, 2.0, 3.0])
@pytest.mark.parametrize("hr", [0.005, 0.5, 0.95])
def test_slip_exponent_front_only_closed_form(n_s, hr):
    """theta_m = 0 (c1 = c2 = 0): int sigma sin = k (1 - cos tf)^(n+1) / (n+1) with
    n = n(s) = 0.2 .. 3, the end-point singularity (tf - t)^n(s) on either side of 1."""
    s = -0.5
    p = _point(n=0.8, n_slip_braking=(n_s - 0.8) / 0.5, cohesion=0.0, phi=0.0, hr=hr, c1=0.0,
               c2=0.0, s=s)
    r, b, tf, tm, k = _setup(dict(p, n=0.8 + p["n_slip_braking"] * 0.5))
    nn = _mp(0.8 + p["n_slip_braking"] * 0.5)
    expected_dp = -r * b * k * (1 - mpmath.cos(tf)) ** (nn + 1) / (nn + 1)
    assert abs(_call(p).drawbar_pull - float(expected_dp)) <= REF_RTOL * abs(float(expected_dp))


def test_slip_exponent_zero_slopes_change_nothing():
    """Both slopes zero: the reference computes what it computed before issue 13 (the
    very same floating-point operations, bit for bit)."""
    for p in CROSS_CHECK_POINTS.values():
        assert _call(dict(p, n_slip_driving=0.0, n_slip_braking=0.0)) == reference_forces(
            p["r"], p["b"], p["n"], p["k_c"], p["k_phi"], p["cohesion"], p["phi"], p["K"],
            p["c1"], p["c2"], p["hr"] * p["r"], p["s"])


def test_slip_exponent_continuous_at_zero_slip():
    """n(s) -> n from both sides, so the model stays continuous at s = 0."""
    p = _point(n=0.9, n_slip_driving=1.5, n_slip_braking=-0.6, hr=0.3)
    f0 = _call(dict(p, s=0.0))
    for eps in (1e-12, -1e-12):
        assert max(_rel_errors(_call(dict(p, s=eps)), f0)[:3]) < 1e-10
