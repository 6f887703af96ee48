"""Accuracy of :func:`tracopt.wheel_forces` against the independent reference.

The reference (``tests/reference.py``) evaluates the model of ``model.md`` with
adaptive quadrature to ~1e-13 (checked against 30-digit mpmath and closed
forms in ``test_reference.py``); it shares no code with the package.  Only
the package's public API is used here: ``tracopt.Soil``, ``tracopt.Wheel`` and
``tracopt.wheel_forces``.

Error measures (all relative):

* DP and Fz: ``|x - x_ref| / max(|Fz_ref|, |DP_ref|)``.  DP crosses zero, so it
  is measured against the load ``|Fz_ref|``; the ``max`` only matters in rare
  states (high cohesion, braking, small wheels) where the braking shear nearly
  cancels Fz itself, and there it keeps the measure meaningful.
* T: ``|T - T_ref| / (r^2 b int |tau|)`` (T crosses zero under braking).

Domain (issue 2): h/r in [0.005, 0.95], s in [-1, 1] including -1, 0 and 1
exactly, n in [0.5, 1.6], r in [0.02, 2] m, K in [0.005, 0.05] m,
b in [0.05, 0.5] m, c in [0, 5000] Pa, phi in [15, 45] deg, the k_c, k_phi of
the paper's two soils (model.md table).

Slip-dependent sinkage exponent (issue 13): n(s) = n + n_slip_driving s (s >= 0),
n + n_slip_braking |s| (s < 0), with n(s) anywhere in [0.2, 3.0] (below and above
the constant-n range: the graded rules absorb the end-point singularity x^n(s)).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import pytest
from reference import reference_forces

import tracopt

RTOL = 1e-9  # issue 2 target: relative error of DP, Fz and T (scales above)

# theta_f = arccos(1 - h/r) has condition number (1 - h/r) / (theta_f sin theta_f)
# with respect to 1 - h/r, at most ~100 for h/r >= 0.005; an algebraically
# equivalent formula (e.g. 2 asin(sqrt(h/2r))) may thus differ from numpy's
# arccos(1 - h/r) by ~100 ulp = 2.2e-14.  1e-13 allows that, with margin, and
# nothing else.
ANGLE_RTOL = 1e-13

#: k moduli of the paper's soils as they enter k = k_c/b + k_phi (model.md table).
PAPER_MODULI = ((900.0, 1523.4e3), (1379.0, 814.4e3))

PAPER_SOILS = {
    # Nagaoka, Mizukami & Kubota (2012), Table 1 (labels corrected in model.md)
    "dry_sand": {"n": 1.1, "k_c": 900.0, "k_phi": 1523.4e3, "cohesion": 1000.0, "friction_angle": 28.0,
                     "shear_deformation_modulus": 0.025},
    # Nagaoka, Mizukami & Kubota (2012), Table 2 (labels corrected in model.md)
    "lunar_soil": {"n": 1.0, "k_c": 1379.0, "k_phi": 814.4e3, "cohesion": 170.0, "friction_angle": 35.0,
                       "shear_deformation_modulus": 0.0178},
}

GRID_SINKAGE_RATIOS = np.array([0.005, 0.01, 0.02, 0.05, 0.1, 0.15, 0.2, 0.29, 0.4, 0.5, 0.6,
                                0.78, 0.95])
GRID_SLIPS = np.array([-1.0, -0.9, -0.5, -0.3, -0.2, -0.1, -0.05, -0.01, -1e-6, 0.0, 1e-6, 0.01,
                       0.05, 0.1, 0.2, 0.3, 0.5, 0.7, 0.9, 1.0])


@dataclass(frozen=True)
class Case:
    """One evaluation point (SI units, friction angle in degrees)."""

    r: float
    b: float
    n: float
    k_c: float
    k_phi: float
    cohesion: float
    phi: float
    K: float
    c1: float
    c2: float
    hr: float
    s: float
    n_drive: float = 0.0  # n_slip_driving
    n_brake: float = 0.0  # n_slip_braking

    @property
    def sinkage(self) -> float:
        return self.hr * self.r

    @property
    def exponent(self) -> float:
        """n(s) at this case's slip."""
        return self.n + (self.n_drive * self.s if self.s >= 0 else -self.n_brake * self.s)

    def describe(self) -> str:
        slope = (f" n_slip=({self.n_drive:.6g}, {self.n_brake:.6g}) n(s)={self.exponent:.6g}"
                 if self.n_drive or self.n_brake else "")
        return (f"r={self.r:.6g} b={self.b:.4g} K={self.K:.6g} n={self.n:.6g}{slope} "
                f"c={self.cohesion:.6g} phi={self.phi:.6g} k_c={self.k_c:g} "
                f"h/r={self.hr:.9g} s={self.s:.12g}")


@functools.cache
def _reference(case: Case):
    """Reference forces, cached for the session (the sample is reused by tests)."""
    return reference_forces(case.r, case.b, case.n, case.k_c, case.k_phi, case.cohesion,
                            case.phi, case.K, case.c1, case.c2, case.sinkage, case.s,
                            n_slip_driving=case.n_drive, n_slip_braking=case.n_brake)


def _soil(case: Case):
    return tracopt.Soil(n=case.n, k_c=case.k_c, k_phi=case.k_phi, cohesion=case.cohesion,
                        friction_angle=case.phi, shear_deformation_modulus=case.K,
                        c1=case.c1, c2=case.c2, n_slip_driving=case.n_drive,
                        n_slip_braking=case.n_brake)


def _scalar(x) -> float:
    return np.asarray(x, dtype=float).item()


def _package(case: Case):
    """(DP, Fz, T, theta_f, theta_m) from the package at one point."""
    res = tracopt.wheel_forces(tracopt.Wheel(radius=case.r, width=case.b), _soil(case),
                               case.sinkage, case.s)
    return tuple(_scalar(getattr(res, name)) for name in
                 ("drawbar_pull", "vertical_force", "torque", "entry_angle",
                  "max_stress_angle"))


def _errors(dp, fz, t, ref):
    f_scale = max(abs(ref.vertical_force), abs(ref.drawbar_pull))
    return (abs(dp - ref.drawbar_pull) / f_scale,
            abs(fz - ref.vertical_force) / f_scale,
            abs(t - ref.torque) / ref.abs_torque_scale)


def _random_cases(count: int, seed: int) -> list[Case]:
    """Fixed-seed sample of the issue-2 domain, with the special slips forced.

    Every tenth point in turn gets s = -1, s = 0, s = 1, h/r = 0.005, h/r = 0.95,
    a braking slip with an interior zero of j (1 - sin tf/tf < |s| < 1 - cos tf),
    a near-locked slip s = -1 + 10^U(-9, -2), or a tiny slip +-10^U(-8, -2).
    r and K are drawn log-uniformly, the rest uniformly.
    """
    rng = np.random.default_rng(seed)
    cases = []
    for i in range(count):
        r = math.exp(rng.uniform(math.log(0.02), math.log(2.0)))
        K = math.exp(rng.uniform(math.log(0.005), math.log(0.05)))
        b = rng.uniform(0.05, 0.5)
        n = rng.uniform(0.5, 1.6)
        c = rng.uniform(0.0, 5000.0)
        phi = rng.uniform(15.0, 45.0)
        k_c, k_phi = PAPER_MODULI[i % 2]
        hr = rng.uniform(0.005, 0.95)
        s = rng.uniform(-1.0, 1.0)
        kind = i % 10
        if kind == 0:
            s = -1.0
        elif kind == 1:
            s = 0.0
        elif kind == 2:
            s = 1.0
        elif kind == 3:
            hr = 0.005
        elif kind == 4:
            hr = 0.95
        elif kind == 5:
            tf = math.acos(1.0 - hr)
            s = -rng.uniform(1.0 - math.sin(tf) / tf, 1.0 - math.cos(tf))
        elif kind == 6:
            s = -1.0 + 10.0 ** rng.uniform(-9.0, -2.0)
        elif kind == 7:
            s = rng.choice([-1.0, 1.0]) * 10.0 ** rng.uniform(-8.0, -2.0)
        cases.append(Case(r, b, n, k_c, k_phi, c, phi, K, 0.4, 0.15, hr, float(s)))
    return cases


def _corner_cases() -> list[Case]:
    """All corners of (r, K, n, h/r) x s in {-1, 0, 1}, both soils' moduli."""
    cases = []
    for r in (0.02, 2.0):
        for K in (0.005, 0.05):
            for n in (0.5, 1.6):
                for hr in (0.005, 0.95):
                    for s in (-1.0, 0.0, 1.0):
                        for j, (k_c, k_phi) in enumerate(PAPER_MODULI):
                            cases.append(Case(r, (0.05, 0.5)[j], n, k_c, k_phi,
                                              (0.0, 5000.0)[j], (15.0, 45.0)[j], K, 0.4, 0.15,
                                              hr, s))
    return cases


def _assert_accurate(cases, label):
    """Compare package and reference on ``cases``; report the worst errors."""
    worst = [(0.0, None)] * 3
    failing = []
    for case in cases:
        dp, fz, t, _, _ = _package(case)
        errs = _errors(dp, fz, t, _reference(case))
        for k in range(3):
            if not errs[k] <= worst[k][0]:  # also catches NaN
                worst[k] = (errs[k], case)
        if not max(errs) <= RTOL:
            failing.append((errs, case))
    summary = (f"{label}: {len(cases)} points, max relative error "
               f"DP {worst[0][0]:.3e} [{worst[0][1] and worst[0][1].describe()}], "
               f"Fz {worst[1][0]:.3e} [{worst[1][1] and worst[1][1].describe()}], "
               f"T {worst[2][0]:.3e} [{worst[2][1] and worst[2][1].describe()}]")
    print(summary)
    lines = [f"  DP {e[0]:.3e} Fz {e[1]:.3e} T {e[2]:.3e} at {c.describe()}"
             for e, c in sorted(failing, key=lambda x: -max(x[0]))[:40]]
    assert not failing, (f"{summary}\n{len(failing)} points above rtol={RTOL:g}:\n"
                         + "\n".join(lines))


FAST_CASES = _random_cases(40, seed=2012)


def test_wheel_forces_match_reference_random_sample():
    """40 random points of the issue-2 domain (fast)."""
    _assert_accurate(FAST_CASES, "random sample (40)")


@pytest.mark.slow
def test_wheel_forces_match_reference_large_random_sample():
    """1000 random points of the issue-2 domain."""
    _assert_accurate(_random_cases(1000, seed=1956), "random sample (1000)")


@pytest.mark.slow
def test_wheel_forces_match_reference_domain_corners():
    """Corners of the domain in r, K, n and h/r, at s = -1, 0, 1."""
    _assert_accurate(_corner_cases(), "domain corners")


def _strong_braking_cases(full: bool) -> list[Case]:
    """Deep sinkage under strong braking, 1 + s from 0.18 down to 1e-6.

    There j = r [(tf - t) - (sin tf - sin t)/(1 + s)] is steep: tau goes from 0
    at tf to -tau_max within ~K (1 + s) / (r (1 - (1 + s) cos tf)) of the entry
    angle, a boundary layer that a fixed rule under-resolves.  ``full=False``
    is a 48-point subset for the fast suite.
    """
    radii = (0.02, 0.1, 1.0, 2.0) if full else (0.02, 1.0)
    ratios = (0.5, 0.8, 0.95) if full else (0.8, 0.95)
    gaps = (0.178, 0.0316, 0.00562, 0.00178, 1.78e-4, 1e-6) if full else (0.178, 0.0316,
                                                                          0.00178)
    cases = []
    for r in radii:
        for K in (0.005, 0.05):
            for hr in ratios:
                for n in (0.5, 1.3):
                    for one_plus_s in gaps:
                        cases.append(Case(r, 0.3, n, 900.0, 1523.4e3, 3000.0, 30.0, K, 0.4,
                                          0.15, hr, -1.0 + one_plus_s))
    return cases


def test_wheel_forces_match_reference_strong_braking_deep_sinkage():
    """Steep shear boundary layer at the entry angle (s -> -1, large h/r), subset."""
    _assert_accurate(_strong_braking_cases(full=False), "strong braking, deep sinkage (48)")


@pytest.mark.slow
def test_wheel_forces_match_reference_strong_braking_deep_sinkage_full():
    """Steep shear boundary layer at the entry angle (s -> -1, large h/r), 288 points."""
    _assert_accurate(_strong_braking_cases(full=True), "strong braking, deep sinkage (288)")


def _sign_change_cases(count: int, seed: int) -> list[Case]:
    """Braking with an interior sign change of j, deep sinkage and large r/K.

    For 1 - sin(tf)/tf < -s < 1 - cos(tf) the shear displacement j changes sign at an
    interior angle theta_j, around which the shear function saturates within a layer of
    width ~K (1 + s) / (r (cos theta_j - 1 - s)) on both sides; near the top of the
    window (theta_j close to 0, thin layers) and at h/r -> 0.95 these layers are the
    hardest part of the contact integral to resolve. r/K is drawn from [100, 400].
    """
    rng = np.random.default_rng(seed)
    cases = []
    for i in range(count):
        hr = rng.uniform(0.85, 0.95)
        tf = math.acos(1.0 - hr)
        lo, hi = 1.0 - math.sin(tf) / tf, 1.0 - math.cos(tf)
        s = -(lo + (hi - lo) * rng.uniform(0.9, 0.999))
        K = math.exp(rng.uniform(math.log(0.005), math.log(0.02)))
        r = min(K * math.exp(rng.uniform(math.log(100.0), math.log(400.0))), 2.0)
        k_c, k_phi = PAPER_MODULI[i % 2]
        cases.append(Case(r, rng.uniform(0.05, 0.5), rng.uniform(0.5, 1.6), k_c, k_phi,
                          rng.uniform(0.0, 5000.0), rng.uniform(15.0, 45.0), K, 0.4, 0.15,
                          hr, float(s)))
    return cases


def test_wheel_forces_match_reference_braking_sign_change_thin_layers():
    """Thin shear layers around the braking sign change of j (40 points).

    This region was under-resolved (errors up to 2e-9) before the layouts of
    tracopt.model.contact.layout_function and their node counts were tuned on it.
    """
    _assert_accurate(_sign_change_cases(40, seed=11), "braking sign change, thin layers (40)")


def test_symbolic_root_layout_matches_reference_wherever_theta_m_lies():
    """The symbolic "braking_root" function (the general layout for states with a sign
    change of j, used by NLPs whose sinkage moves theta_m across the theta_j layers)
    must hold 1e-9 for every position of theta_m, not only where the engine uses it."""
    from tracopt.model.contact import force_function

    f = force_function("braking_root")
    cases = _sign_change_cases(40, seed=11) + _sign_change_cases(20, seed=13)
    worst = 0.0
    for case in cases:
        soil = _soil(case)
        dp, fz, t = (float(v) for v in f(case.sinkage, case.s, case.r, case.b,
                                         soil.parameter_vector())[:3])
        worst = max(worst, *_errors(dp, fz, t, _reference(case)))
    print(f"symbolic braking_root layout: {len(cases)} points, max relative error {worst:.3e}")
    assert worst <= RTOL


@pytest.mark.slow
def test_wheel_forces_match_reference_braking_sign_change_thin_layers_full():
    """As above, 400 points."""
    _assert_accurate(_sign_change_cases(400, seed=12), "braking sign change, thin layers (400)")


@pytest.mark.parametrize("soil_name", sorted(PAPER_SOILS))
def test_wheel_forces_match_reference_paper_soils_grid(soil_name):
    """Paper soils on the nominal wheel r = b = 0.1 m, on an h/r x s grid,
    evaluated in one broadcast call (sinkage column times slip row)."""
    params = PAPER_SOILS[soil_name]
    soil = tracopt.Soil(**params)  # c1 = 0.4, c2 = 0.15 by default, as in the paper
    r = b = 0.1
    sinkage = (GRID_SINKAGE_RATIOS * r)[:, None]
    res = tracopt.wheel_forces(tracopt.Wheel(radius=r, width=b), soil, sinkage, GRID_SLIPS)
    shape = (GRID_SINKAGE_RATIOS.size, GRID_SLIPS.size)
    out = {name: np.broadcast_to(np.asarray(getattr(res, name), dtype=float), shape)
           for name in ("drawbar_pull", "vertical_force", "torque")}
    for name in out:
        assert np.shape(getattr(res, name)) == shape, name
    worst = [(0.0, None)] * 3
    failing = []
    for i, hr in enumerate(GRID_SINKAGE_RATIOS):
        for j, s in enumerate(GRID_SLIPS):
            case = Case(r, b, params["n"], params["k_c"], params["k_phi"], params["cohesion"],
                        params["friction_angle"], params["shear_deformation_modulus"], 0.4,
                        0.15, float(hr), float(s))
            ref = _reference(case)
            errs = _errors(out["drawbar_pull"][i, j], out["vertical_force"][i, j],
                           out["torque"][i, j], ref)
            for k in range(3):
                if not errs[k] <= worst[k][0]:
                    worst[k] = (errs[k], (float(hr), float(s)))
            if not max(errs) <= RTOL:
                failing.append(f"  h/r={hr:g} s={s:g}: DP {errs[0]:.3e} Fz {errs[1]:.3e}"
                               f" T {errs[2]:.3e}")
    summary = (f"{soil_name} grid: max relative error DP {worst[0][0]:.3e} at (h/r, s)="
               f"{worst[0][1]}, Fz {worst[1][0]:.3e} at {worst[1][1]}, T {worst[2][0]:.3e}"
               f" at {worst[2][1]}")
    print(summary)
    assert not failing, f"{summary}\n{len(failing)} points above rtol={RTOL:g}:\n" + "\n".join(
        failing)


def test_entry_and_max_stress_angles_match_definition_random_sample():
    """theta_f = arccos(1 - h/r) (eq. 4), theta_m = (c1 + c2 s) theta_f (eq. 6)."""
    for case in FAST_CASES:
        _, _, _, tf, tm = _package(case)
        expected_tf = np.arccos(1.0 - case.sinkage / case.r)
        assert tf == pytest.approx(expected_tf, rel=ANGLE_RTOL, abs=0), case.describe()
        # one more rounding (the product) on top of theta_f's
        assert tm == pytest.approx((case.c1 + case.c2 * case.s) * expected_tf,
                                   rel=ANGLE_RTOL, abs=0), case.describe()


@pytest.mark.parametrize("soil_name", sorted(PAPER_SOILS))
def test_entry_and_max_stress_angles_broadcast_grid(soil_name):
    """The angles on the broadcast h/r x s grid, with non-default c1, c2."""
    soil = tracopt.Soil(**PAPER_SOILS[soil_name], c1=0.3, c2=0.2)
    r = 0.25
    sinkage = (GRID_SINKAGE_RATIOS * r)[:, None]
    res = tracopt.wheel_forces(tracopt.Wheel(radius=r, width=0.2), soil, sinkage, GRID_SLIPS)
    expected_tf = np.arccos(1.0 - sinkage / r)
    shape = (GRID_SINKAGE_RATIOS.size, GRID_SLIPS.size)
    tf = np.broadcast_to(np.asarray(res.entry_angle, dtype=float), shape)
    tm = np.asarray(res.max_stress_angle, dtype=float)
    assert tm.shape == shape
    np.testing.assert_allclose(tf, np.broadcast_to(expected_tf, shape), rtol=ANGLE_RTOL, atol=0)
    np.testing.assert_allclose(tm, (0.3 + 0.2 * GRID_SLIPS) * expected_tf, rtol=ANGLE_RTOL,
                               atol=0)



# ------------------------------------------------------------------------------------
# slip-dependent sinkage exponent n(s) (issue 13, after Ding et al., 2011)
# ------------------------------------------------------------------------------------

#: Range of n(s) over which the accuracy claim is extended (docs/model.md, Accuracy).
EXPONENT_RANGE = (0.2, 3.0)


def _slip_exponent_cases(count: int, seed: int) -> list[Case]:
    """The random sample of :func:`_random_cases` with slip-dependent exponents.

    n is drawn from [0.2, 1.6] and n + n_slip_driving, n + n_slip_braking (the exponents
    at s = 1 and s = -1) uniformly from EXPONENT_RANGE, so that n(s), linear in |s| on
    each side, covers [0.2, 3.0] and the special slips (-1, 0, 1, near -1, tiny) and
    sinkages of the sample meet both its ends.
    """
    rng = np.random.default_rng(seed)
    out = []
    for case in _random_cases(count, seed):
        n = rng.uniform(0.2, 1.6)
        n_drive = rng.uniform(*EXPONENT_RANGE) - n
        n_brake = rng.uniform(*EXPONENT_RANGE) - n
        out.append(Case(case.r, case.b, n, case.k_c, case.k_phi, case.cohesion, case.phi,
                        case.K, case.c1, case.c2, case.hr, case.s, n_drive, n_brake))
    return out


def test_slip_exponent_sample_spans_the_exponent_range():
    """The sample below meets both ends of the claimed n(s) range."""
    exps = [c.exponent for c in _slip_exponent_cases(200, seed=2011)]
    assert min(exps) < 0.3 and max(exps) > 2.8
    assert all(EXPONENT_RANGE[0] <= x <= EXPONENT_RANGE[1] for x in exps)


def test_wheel_forces_match_reference_slip_exponent_random_sample():
    """40 random points with n(s) in [0.2, 3] (fast)."""
    _assert_accurate(_slip_exponent_cases(40, seed=2011), "n(s) random sample (40)")


@pytest.mark.slow
def test_wheel_forces_match_reference_slip_exponent_large_random_sample():
    """1000 random points with n(s) in [0.2, 3]."""
    _assert_accurate(_slip_exponent_cases(1000, seed=2010), "n(s) random sample (1000)")


def _slip_exponent_corner_cases() -> list[Case]:
    """Corners of (r, K, h/r) x s in {-1, 1} with n(s) at both ends of its range (the
    other branch's exponent at the other end), both soils' moduli."""
    lo, hi = EXPONENT_RANGE
    cases = []
    for base in _corner_cases():
        if base.s == 0.0 or base.n != 0.5:
            continue
        for target in (lo, hi):
            other = hi if target == lo else lo
            n_drive, n_brake = ((target - 0.5, other - 0.5) if base.s > 0
                                else (other - 0.5, target - 0.5))
            cases.append(Case(base.r, base.b, 0.5, base.k_c, base.k_phi, base.cohesion,
                              base.phi, base.K, base.c1, base.c2, base.hr, base.s,
                              n_drive, n_brake))
    return cases


def test_wheel_forces_match_reference_slip_exponent_corners():
    """n(s) = 0.2 and 3.0 at the corners of r, K and h/r, at s = -1 and 1 (64 points)."""
    cases = _slip_exponent_corner_cases()
    assert len(cases) == 64
    _assert_accurate(cases, "n(s) domain corners (64)")


def test_wheel_forces_match_reference_slip_exponent_strong_braking():
    """Deep sinkage under strong braking, where skidding wheels sink (n(-1) up to 3)."""
    cases = [Case(c.r, c.b, c.n, c.k_c, c.k_phi, c.cohesion, c.phi, c.K, c.c1, c.c2, c.hr,
                  c.s, 0.3, n_brake)
             for c in _strong_braking_cases(full=False) if c.n == 0.5
             for n_brake in (-0.3, 2.5)]
    _assert_accurate(cases, "n(s) strong braking, deep sinkage (48)")


def test_slip_exponent_symbolic_functions_match_reference():
    """The symbolic functions (general, and the braking layouts an NLP uses) carry
    n(s) like the compiled engine: 1e-9 against the reference."""
    from tracopt.model.contact import force_function

    cases = _slip_exponent_cases(30, seed=7) + _sign_change_cases(10, seed=17)
    worst = 0.0
    for k, case in enumerate(cases):
        if k >= 30:  # a sign change of j, with n(s) != n
            case = Case(*[getattr(case, f) for f in ("r", "b", "n", "k_c", "k_phi", "cohesion",
                                                     "phi", "K", "c1", "c2", "hr", "s")],
                        0.4, 1.3)
        p = _soil(case).parameter_vector()
        modes = ["general"] + (["braking_root"] if k >= 30 else [])
        for mode in modes:
            dp, fz, t = (float(v) for v in force_function(mode)(case.sinkage, case.s, case.r,
                                                                 case.b, p)[:3])
            worst = max(worst, *_errors(dp, fz, t, _reference(case)))
    print(f"symbolic n(s): {len(cases)} points, max relative error {worst:.3e}")
    assert worst <= RTOL


def test_slip_exponent_enters_like_a_constant_exponent_at_each_slip():
    """At every state, n(s) acts as the constant exponent n(s): a soil with slopes gives
    the forces of the soil with n = n(s) and no slopes (both r^n and the stress law)."""
    wheel = tracopt.Wheel(0.058, 0.05)
    base = tracopt.soils.get("dry-sand").replace(n=0.7, n_slip_driving=0.4,
                                                 n_slip_braking=1.1)
    slips = np.array([-1.0, -0.6, -0.05, 0.0, 0.3, 0.9])
    h = 0.02
    with_slopes = tracopt.wheel_forces(wheel, base, h, slips)
    for i, s in enumerate(slips):
        const = base.replace(n=base.sinkage_exponent(s), n_slip_driving=0.0,
                             n_slip_braking=0.0)
        one = tracopt.wheel_forces(wheel, const, h, s)
        for name in ("drawbar_pull", "vertical_force", "torque"):
            # the same expressions at the same exponent, up to its rounding (n + slope s)
            assert float(getattr(one, name)) == pytest.approx(
                float(getattr(with_slopes, name)[i]), rel=1e-13, abs=1e-13), (name, s)
