"""Online estimation (tracopt.mpc.mhe, ekf, boxqp, augmented): recovery, optimality, errors.

The references: the parameters the noise-free data were generated with; scipy's
bounded least squares (an independent optimiser) for the box QP and the converged
Gauss–Newton window; brute-force enumeration of active sets.
"""

import itertools
import math

import numpy as np
import pytest
from scipy.optimize import least_squares, lsq_linear

import tracopt
from tracopt.common.errors import InputError
from tracopt.mpc.augmented import EstimatorSettings, augmented_interval
from tracopt.mpc.boxqp import solve_box_qp
from tracopt.mpc.ekf import ExtendedKalmanFilter
from tracopt.mpc.mhe import MovingHorizonEstimator

LUNAR = tracopt.soils.get("lunar")
TWO = ("friction_angle", "shear_deformation_modulus")
FOUR = ("friction_angle", "shear_deformation_modulus", "cohesion", "k_phi")


def _data(settings, soil, steps, force=1.0):
    """Noise-free samples of the estimators' own model with ``soil``'s parameters."""
    f = augmented_interval(settings)
    theta = settings.coordinates(soil)
    x = np.array([0.1, 1.3, 0.024])
    ys, us = [x], []
    for k in range(steps):
        u = 3.5 + 1.5 * np.sin(0.6 * k) + 0.8 * np.sin(1.7 * k)  # excitation
        x = np.asarray(f(x, theta, u, force, soil.parameter_vector())[0]).ravel()
        ys.append(x)
        us.append(u)
    return ys, us


# the box QP ------------------------------------------------------------------------

def test_box_qp_matches_bounded_least_squares():
    # min ||J d + r||^2 with bounds, against scipy's BVLS (an independent method)
    rng = np.random.default_rng(1)
    for _ in range(200):
        n = int(rng.integers(2, 12))
        m = n + int(rng.integers(0, 10))
        J = rng.normal(size=(m, n)) * np.exp(2 * rng.normal(size=n))
        r = 3 * rng.normal(size=m)
        lo = np.where(rng.random(n) < 0.5, -np.abs(rng.normal(size=n)), -np.inf)
        hi = np.where(rng.random(n) < 0.5, np.abs(rng.normal(size=n)), np.inf)
        res = solve_box_qp(J.T @ J, J.T @ r, lo, hi)
        ref = lsq_linear(J, -r, bounds=(lo, hi), method="bvls", tol=1e-14)
        assert res.success
        cost = [float(np.sum((J @ d + r) ** 2)) for d in (res.step, ref.x)]
        # both are the global minimum of a strictly convex QP: equal up to rounding
        assert cost[0] <= cost[1] * (1 + 1e-10) + 1e-12
        assert np.all(res.step >= lo - 1e-12) and np.all(res.step <= hi + 1e-12)


def test_box_qp_matches_brute_force_over_active_sets():
    # every combination of free / lower / upper for n = 4: the feasible KKT point
    rng = np.random.default_rng(2)
    for _ in range(30):
        A = rng.normal(size=(6, 4))
        H, g = A.T @ A + 0.1 * np.eye(4), 3 * rng.normal(size=4)
        lo, hi = -np.abs(rng.normal(size=4)), np.abs(rng.normal(size=4))
        best = None
        for pattern in itertools.product((0, -1, 1), repeat=4):
            fixed = np.array(pattern) != 0
            d = np.where(np.array(pattern) == -1, lo, np.where(np.array(pattern) == 1, hi, 0.0))
            free = ~fixed
            if free.any():
                d[free] = np.linalg.solve(H[np.ix_(free, free)],
                                          -(g[free] + H[np.ix_(free, fixed)] @ d[fixed]))
            if np.all(d >= lo - 1e-12) and np.all(d <= hi + 1e-12):
                val = 0.5 * d @ H @ d + g @ d
                best = val if best is None else min(best, val)
        res = solve_box_qp(H, g, lo, hi)
        assert 0.5 * res.step @ H @ res.step + g @ res.step == pytest.approx(best, abs=1e-12)


def test_box_qp_rejects_an_infeasible_start():
    with pytest.raises(InputError, match="d = 0 must be feasible"):
        solve_box_qp(np.eye(2), np.zeros(2), np.array([0.5, -1.0]), np.array([1.0, 1.0]))


# recovery from noise-free data ------------------------------------------------------

@pytest.mark.parametrize("names, steps", [(TWO, 60), (FOUR, 100)])
def test_mhe_recovers_the_parameters_from_noise_free_data(names, steps):
    # data of the estimators' own model with lunar soil; the prior 4.6 deg, a factor
    # 1.5 in K (and 300 Pa, a factor 0.74 in k_phi) away. One Gauss–Newton step a
    # sample. The data determine theta exactly: 1e-6 (issue 15) in coordinates
    # (radians, relative for K and k_phi, kPa)
    st = EstimatorSettings(parameters=names, horizon=10)
    ys, us = _data(st, LUNAR, steps)
    truth = st.coordinates(LUNAR)
    start = st.soil(LUNAR, truth + np.array([0.08, 0.4, 0.3, -0.3][:len(names)]))
    mhe = MovingHorizonEstimator(st, start, compiled=False)
    est = mhe.update(ys[0])
    for k in range(steps):
        est = mhe.update(ys[k + 1], us[k], 1.0)
        assert est.success
    np.testing.assert_allclose(est.theta, truth, rtol=0, atol=1e-6)
    np.testing.assert_allclose(est.state, ys[-1], rtol=1e-6)
    assert est.values()[0] == pytest.approx(35.0, abs=math.degrees(1e-6))


def test_ekf_converges_on_noise_free_data():
    # the baseline filter: the same data, its estimate moves toward the truth but more
    # slowly than the MHE's (a random-walk filter keeps a gain; 150 samples)
    st = EstimatorSettings(parameters=TWO)
    ys, us = _data(st, LUNAR, 150)
    truth = st.coordinates(LUNAR)
    start = st.soil(LUNAR, truth + np.array([0.08, 0.4]))
    ekf = ExtendedKalmanFilter(st, start, compiled=False)
    est = ekf.update(ys[0])
    errors = []
    for k in range(150):
        est = ekf.update(ys[k + 1], us[k], 1.0)
        assert est.success
        errors.append(np.abs(est.theta - truth).max())
    assert errors[-1] < 0.02 * 0.4 and errors[-1] < errors[20] < errors[0]


def test_one_window_converged_is_the_least_squares_minimum():
    # a full window, Gauss–Newton iterated to convergence, against scipy's
    # least_squares on the cost written out here (arrival, measurements, gaps), with
    # the upper bound of phi active: same minimiser to 1e-7 (scipy's tolerance)
    st = EstimatorSettings(parameters=TWO, horizon=6, iterations=30,
                           bounds=((15.0, 34.0), (0.004, 0.08)))
    ys, us = _data(st, LUNAR, 6)
    rng = np.random.default_rng(3)
    ys = [y + rng.normal(scale=[1e-3, 1e-2, 5e-4]) for y in ys]  # noisy: a real optimum
    start = LUNAR.replace(friction_angle=32.0)
    mhe = MovingHorizonEstimator(st, start, compiled=False)
    est = mhe.update(ys[0])
    for k in range(6):
        est = mhe.update(ys[k + 1], us[k], 1.0)
    z_bar, P = mhe.arrival_cost
    f = augmented_interval(st)
    soil = np.asarray(start.parameter_vector())
    lt = np.linalg.cholesky(np.linalg.inv(P)).T
    sw = np.asarray(st.process_noise)

    def residuals(v):
        X, th = v[:21].reshape(7, 3), v[21:]
        r = [lt @ (np.concatenate([X[0], th]) - z_bar)]
        r += [(X[k] - ys[k]) / st.measurement_std(ys[k]) for k in range(7)]
        r += [(X[k + 1] - np.asarray(f(X[k], th, us[k], 1.0, soil)[0]).ravel()) / sw
              for k in range(6)]
        return np.concatenate(r)

    lo, hi = st.coordinate_bounds
    v0 = np.concatenate([np.array(ys).ravel(), st.coordinates(start)])
    ref = least_squares(residuals, v0, bounds=(np.r_[np.full(21, -np.inf), lo],
                                               np.r_[np.full(21, np.inf), hi]),
                        xtol=1e-15, ftol=1e-15, gtol=1e-15, x_scale="jac")
    assert est.theta[0] == pytest.approx(math.radians(34.0), abs=1e-12)  # the bound
    assert ref.x[21] == pytest.approx(math.radians(34.0), abs=1e-9)
    np.testing.assert_allclose(est.theta, ref.x[21:], atol=1e-7)
    np.testing.assert_allclose(mhe.window.ravel(), ref.x[:21], rtol=1e-7, atol=1e-9)


# failures and bad input -------------------------------------------------------------

@pytest.mark.parametrize("cls", [MovingHorizonEstimator, ExtendedKalmanFilter])
def test_a_failed_update_falls_back_to_the_prediction(cls, monkeypatch):
    st = EstimatorSettings(parameters=TWO, horizon=4)
    ys, us = _data(st, LUNAR, 8)
    est_ = cls(st, LUNAR, compiled=False)
    est = est_.update(ys[0])
    for k in range(5):
        est = est_.update(ys[k + 1], us[k], 1.0)
    before = est
    if cls is MovingHorizonEstimator:
        from tracopt.mpc import mhe as module

        monkeypatch.setattr(module._Window, "evaluate",
                            lambda self, *a: tuple(np.full_like(r, np.nan) for r in
                                                   (np.zeros((self.n, 3)),
                                                    np.zeros((self.n, 3, 3)),
                                                    np.zeros((self.n, 3, self.nth)))))
    else:
        est_._eval = lambda: [a.fill(np.nan) for a in est_._out]
    est = est_.update(ys[6], us[5], 1.0)
    assert not est.success and est.status in ("model-not-finite", "not-finite")
    # the fallback: theta unchanged, the state the model's prediction, more uncertain
    np.testing.assert_array_equal(est.theta, before.theta)
    if cls is MovingHorizonEstimator:
        pred = np.asarray(augmented_interval(st)(before.state, before.theta, us[5], 1.0,
                                                 LUNAR.parameter_vector())[0]).ravel()
        np.testing.assert_allclose(est.state, pred, rtol=1e-12)
    assert np.all(np.isfinite(est.state))
    assert np.all(est.std() > before.std())


@pytest.mark.parametrize("kw, words", [
    ({"parameters": ("friction_angle",)}, ["must include friction_angle"]),
    ({"parameters": ("friction_angle", "shear_deformation_modulus", "grip")},
     ["soil parameters", "'grip'"]),
    ({"parameters": ("friction_angle", "friction_angle", "shear_deformation_modulus")},
     ["must not repeat"]),
    ({"bounds": ((30.0, 20.0), (0.004, 0.08))}, ["bounds of friction_angle", "lower < upper"]),
    ({"bounds": ((15.0, 50.0), (0.0, 0.08))}, ["shear_deformation_modulus", "> 0"]),
    ({"bounds": ((15.0, 95.0), (0.004, 0.08))}, ["friction_angle", "(0, 90)"]),
    ({"bounds": ((15.0, 50.0),)}, ["one entry per parameter"]),
    ({"prior_std": (0.1, -1.0)}, ["prior_std of shear_deformation_modulus", "-1"]),
    ({"parameters": ("friction_angle", "shear_deformation_modulus", "c1")},
     ["bounds must be given for c1"]),
    ({"horizon": 0}, ["horizon", "integer >= 1"]),
    ({"iterations": 2.5}, ["iterations", "integer >= 1"]),
    ({"measurement_noise": (0.01, 0.01)}, ["measurement_noise", "3 entries"]),
    ({"process_noise": (1e-4, 0.0, 1e-5)}, ["process_noise of angular_speed"]),
    ({"uncertainty_factor": -1.0}, ["uncertainty_factor"]),
])
def test_bad_estimator_settings_are_one_input_error(kw, words):
    with pytest.raises(InputError) as exc:
        EstimatorSettings(**kw)
    for w in words:
        assert w in str(exc.value)


@pytest.mark.parametrize("cls", [MovingHorizonEstimator, ExtendedKalmanFilter])
def test_estimator_input_errors(cls):
    st = EstimatorSettings()
    with pytest.raises(InputError, match="outside the estimator bounds"):
        cls(st, LUNAR.replace(friction_angle=55.0), compiled=False)
    est = cls(st, LUNAR, compiled=False)
    with pytest.raises(InputError, match="3 finite numbers"):
        est.update([0.1, np.nan, 0.02])
    est.update([0.1, 1.4, 0.02])
    with pytest.raises(InputError, match="torque and the external force"):
        est.update([0.1, 1.4, 0.02])


# the compiled EKF step's parts -------------------------------------------------------

@pytest.mark.parametrize("n", [1, 2, 3, 5])
def test_symmetric_eigen_sx_matches_lapack(n):
    # the unrolled Jacobi rotations against numpy's eigh (LAPACK) on random matrices,
    # and V orthogonal with V diag(lambda) V' = C
    import casadi as ca

    from tracopt.mpc.augmented import symmetric_eigen_sx

    C = ca.SX.sym("C", n, n)
    lam, V = symmetric_eigen_sx(ca.triu(C) + ca.triu(C, False).T)
    f = ca.Function("eig", [C], [lam, V])
    rng = np.random.default_rng(n)
    for _ in range(50):
        A = rng.normal(size=(n, n)) * np.exp(rng.normal(size=n))[:, None]
        M = A @ A.T
        lam_, V_ = (np.asarray(o) for o in f(M))
        np.testing.assert_allclose(np.sort(lam_.ravel()), np.linalg.eigvalsh(M),
                                   rtol=1e-12, atol=1e-12 * np.abs(M).max())
        np.testing.assert_allclose(V_.T @ V_, np.eye(n), atol=1e-12)
        np.testing.assert_allclose(V_ @ np.diag(lam_.ravel()) @ V_.T, M,
                                   atol=1e-12 * np.abs(M).max())


def test_capped_covariance_sx_is_the_lapack_cap():
    # the EKF's compiled cap against cap_parameter_covariance (numpy's eigh): the same
    # matrices, capped or not (unchanged bit for bit where no direction exceeds the prior)
    import casadi as ca

    from tracopt.mpc.augmented import cap_parameter_covariance, cap_parameter_covariance_sx

    rng = np.random.default_rng(7)
    for nth in (1, 2, 4):
        n = 3 + nth
        d = rng.uniform(0.1, 2.0, nth)
        P = ca.SX.sym("P", n, n)
        f = ca.Function("cap", [P], [cap_parameter_covariance_sx(P, d)])
        capped = 0
        for _ in range(100):
            A = rng.normal(size=(n, n)) * np.r_[np.full(3, 0.01),
                                                 d * rng.uniform(0.1, 1.3, nth) / np.sqrt(n)][:, None]
            M = A @ A.T
            ref = cap_parameter_covariance(M, d)
            got = np.asarray(f(M))
            if np.array_equal(ref, M):
                np.testing.assert_array_equal(got, M)
            else:
                capped += 1
                np.testing.assert_allclose(got, ref, rtol=0, atol=1e-13 * np.abs(ref).max())
        assert 0 < capped < 100


@pytest.mark.parametrize("names", [TWO, FOUR])
def test_compact_interval_is_the_inlined_one(names):
    # the call-based interval (chain rule through RK4 by hand) against CasADi's AD of
    # the inlined one, at random states and parameters: equal to rounding
    from tracopt.mpc.augmented import compact_interval

    st = EstimatorSettings(parameters=names)
    a, b = augmented_interval(st), compact_interval(st)
    rng = np.random.default_rng(3)
    truth = st.coordinates(LUNAR)
    for _ in range(5):
        x = np.array([0.1, 1.3, 0.024]) * rng.uniform(0.7, 1.3, 3)
        th = truth + rng.normal(scale=0.05, size=truth.size)
        args = (x, th, rng.uniform(1.0, 8.0), rng.uniform(0.0, 4.0), LUNAR.parameter_vector())
        for ra, rb in zip(a(*args), b(*args)):
            np.testing.assert_allclose(np.asarray(rb), np.asarray(ra), rtol=1e-11,
                                       atol=1e-13 * float(np.abs(np.asarray(ra)).max()))


def test_ekf_step_matches_the_filter_written_out():
    # one compiled EKF step against the textbook equations in numpy (Simon 2006, 13.2),
    # with the inlined interval's Jacobian: predict, Joseph update, clip, cap
    from tracopt.mpc.augmented import cap_parameter_covariance

    st = EstimatorSettings(parameters=TWO)
    ys, us = _data(st, LUNAR, 3)
    ekf = ExtendedKalmanFilter(st, LUNAR, compiled=False)
    e0 = ekf.update(ys[0])
    e1 = ekf.update(ys[1] + np.array([1e-3, -1e-2, 4e-4]), us[0], 1.0)
    xf, ax, at = (np.asarray(o) for o in augmented_interval(st)(
        e0.state, e0.theta, us[0], 1.0, LUNAR.parameter_vector()))
    A = np.block([[ax, at], [np.zeros((2, 3)), np.eye(2)]])
    Q = np.diag(np.r_[np.asarray(st.process_noise) ** 2, st.parameter_noise()])
    P = A @ e0.covariance @ A.T + Q
    y = ys[1] + np.array([1e-3, -1e-2, 4e-4])
    R = np.diag(st.measurement_std(y) ** 2)
    Hm = np.hstack([np.eye(3), np.zeros((3, 2))])
    K = P @ Hm.T @ np.linalg.inv(Hm @ P @ Hm.T + R)
    z = np.r_[xf.ravel(), e0.theta] + K @ (y - xf.ravel())
    IKH = np.eye(5) - K @ Hm
    Pn = cap_parameter_covariance(IKH @ P @ IKH.T + K @ R @ K.T, st.prior_std)
    lo, hi = st.coordinate_bounds
    z[3:] = np.clip(z[3:], lo, hi)
    np.testing.assert_allclose(np.r_[e1.state, e1.theta], z, rtol=1e-10)
    np.testing.assert_allclose(e1.covariance, Pn, rtol=1e-8, atol=1e-14)
