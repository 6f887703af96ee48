"""Generated C code of the MPC functions against the CasADi SX/MX originals."""

import numpy as np

import tracopt
from tracopt._compile import compiled
from tracopt.mpc import codegen, ocp

SETTINGS = ocp.OCPSettings()
LUNAR = tracopt.soils.get("lunar")


def _point(seed):
    rng = np.random.default_rng(seed)
    x = np.array([0.1, 1.4, 0.025]) * (1 + 0.1 * rng.standard_normal(3))
    w = ocp.initial_guess(SETTINGS, x, 3.0)
    w += 1e-3 * rng.standard_normal(w.size)
    p = ocp.parameters(x, 3.0, 0.1, 3.0, LUNAR, 0.5)
    return w, p


def test_generated_linearisation_equals_casadi_function():
    gen = codegen.generated(SETTINGS)
    ref = codegen.linearisation_function(SETTINGS)
    for seed in range(3):
        w, p = _point(seed)
        for a, b in zip(gen(w, p), ref(w, p)):
            a, b = np.asarray(a.full()), np.asarray(b.full())
            # same operations in C and in CasADi's VM: equal to rounding (1e-12 relative)
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12 * np.abs(b).max())


def test_generated_values_qp_and_interval_equal_casadi_function():
    w, p = _point(7)
    for which, ref in (("values", codegen.values_function), ("qp", codegen.qp_function)):
        for a, b in zip(codegen.generated(SETTINGS, which)(w, p), ref(SETTINGS)(w, p)):
            scale = max(1.0, np.abs(b.full()).max())
            np.testing.assert_allclose(a.full(), b.full(), rtol=1e-12, atol=1e-12 * scale)
    args = ([0.1, 1.4, 0.025], 3.0, 3.0, LUNAR.parameter_vector())
    for a, b in zip(codegen.generated(SETTINGS, "interval")(*args),
                    codegen.interval_jacobian_function(SETTINGS)(*args)):
        np.testing.assert_allclose(a.full(), b.full(), rtol=1e-12, atol=1e-14)


def test_interval_jacobian_against_finite_differences():
    f = ocp.interval_function(SETTINGS)
    jac = codegen.generated(SETTINGS, "interval")
    x = np.array([0.1, 1.4, 0.025])
    u, fe, soil = 3.0, 3.0, LUNAR.parameter_vector()
    _, A, B = (np.asarray(z.full()) for z in jac(x, u, fe, soil))
    fd = np.zeros((3, 4))
    for j in range(4):
        step = 1e-6 * max(1.0, abs(np.r_[x, u][j]))
        dz = np.zeros(4)
        dz[j] = step
        hi = np.asarray(f(x + dz[:3], u + dz[3], fe, soil)).ravel()
        lo = np.asarray(f(x - dz[:3], u - dz[3], fe, soil)).ravel()
        fd[:, j] = (hi - lo) / (2 * step)
    # central differences: truncation ~ step^2 |f'''|, rounding ~ 1e-16 / step -> 1e-6
    np.testing.assert_allclose(np.hstack([A, B]), fd, rtol=1e-5, atol=1e-6)


def test_fallback_without_compiler(monkeypatch):
    monkeypatch.setenv("TRACOPT_NO_COMPILE", "1")
    fn = codegen.interval_jacobian_function(SETTINGS)
    assert compiled(fn) is fn  # the SX function itself is the fallback
