"""Batch evaluation of the symbolic model on numpy arrays.

The SX functions of :mod:`tracopt.model.contact` are evaluated by SIMD kernels emitted from
their instruction lists (:mod:`tracopt.numeric.simd`, W states per instruction with glibc's
vector math) where the machine supports it, else compiled to C (see
:mod:`tracopt.numeric.compile`) and mapped over chunks of states with ``Function.map``.
States with driving slip (s >= 0, and NaN) go to the function built for that branch
only; braking states (s < 0) are sorted by :func:`tracopt.model.contact.layout_function` to the
function whose break points are laid out for them (no sign change of j, theta_m left or
right of the sign change, or the general layout), which saves the nodes of empty
intervals. Everything is broadcast: sinkage, slip, wheel dimensions and soil parameters
may all be arrays. Each call into compiled code runs under
:func:`tracopt.common.interrupts.deferred`: a Ctrl-C is raised when the call returns.
"""

from __future__ import annotations

from functools import cache

import casadi as ca
import numpy as np

from ..common import interrupts
from ..model.contact import (
    DEFAULT_QUADRATURE,
    Layout,
    Mode,
    QuadratureOptions,
    force_function,
    layout_function,
)
from ..model.soil import SOIL_PARAMETERS
from . import simd as _simd
from .compile import compiled

#: Soil parameters of the paper's model (SOIL_PARAMETERS without the n(s) slopes).
N_PAPER_PARAMETERS = 8

#: States per call of a mapped function.
CHUNK = 512


@cache
def _compiled(kind: str, mode: Mode, quadrature: QuadratureOptions) -> ca.Function:
    return compiled(_KINDS[kind][0](mode, quadrature))


@cache
def _mapped(kind: str, mode: Mode, quadrature: QuadratureOptions, chunk: int) -> ca.Function:
    # a CasADi map over the compiled function (measured: no slower than a map
    # generated into the C code, and one compilation serves every chunk size)
    return _compiled(kind, mode, quadrature).map(chunk, "serial")


@cache
def _kernel(kind: str, mode: Mode, quadrature: QuadratureOptions):
    """The SIMD kernel of this function where the machine has one (see tracopt.numeric.simd)."""
    return _simd.kernel(_KINDS[kind][0](mode, quadrature))


#: States per call of a SIMD kernel (bounds the temporary memory).
SIMD_CHUNK = 1 << 16


def _chunk_for(m: int) -> int:
    """Smallest power of two >= m, at most CHUNK: small batches are not padded to CHUNK."""
    return min(CHUNK, 1 << max(int(m) - 1, 0).bit_length())


def load_function(mode: Mode | str = "general",
                  quadrature: QuadratureOptions | None = DEFAULT_QUADRATURE) -> ca.Function:
    """``casadi.Function`` (h, s, r, b, soil) -> (Fz, dFz/dh), for the sinkage solver.

    ``mode`` and ``quadrature`` as for :func:`tracopt.model.contact.force_function`.
    """
    return _load_function(Mode.of(mode), quadrature)


@cache
def _load_function(mode: Mode, quadrature: QuadratureOptions | None) -> ca.Function:
    f = force_function(mode, quadrature)
    h, s, r, b = (ca.SX.sym(x) for x in ("h", "s", "r", "b"))
    p = ca.SX.sym("soil", len(SOIL_PARAMETERS))
    fz = f(h, s, r, b, p)[1]
    return ca.Function(f"tracopt_load_{mode.value}", [h, s, r, b, p], [fz, ca.jacobian(fz, h)],
                       ["h", "s", "r", "b", "soil"], ["Fz", "dFz_dh"])


def _drawbar_pull_symbols(mode: Mode, quadrature: QuadratureOptions | None) -> tuple:
    """Symbols (h, s, r, b, soil) and DP of them: what the DP-derivative kernels share."""
    h, s, r, b = (ca.SX.sym(x) for x in ("h", "s", "r", "b"))
    p = ca.SX.sym("soil", len(SOIL_PARAMETERS))
    return h, s, r, b, p, force_function(mode, quadrature)(h, s, r, b, p)[0]


def drawbar_pull_derivatives(mode: Mode | str = "general",
                             quadrature: QuadratureOptions | None = DEFAULT_QUADRATURE
                             ) -> ca.Function:
    """``casadi.Function`` (h, s, r, b, soil) -> DP and its first and second derivatives.

    Outputs ``DP``, ``DP_h``, ``DP_s``, ``DP_hh``, ``DP_hs``, ``DP_ss`` (exact AD), the
    KKT ingredients of the tractive-limit problems of :mod:`tracopt.limits.tractive`.
    """
    return _drawbar_pull_derivatives(Mode.of(mode), quadrature)


@cache
def _drawbar_pull_derivatives(mode: Mode, quadrature: QuadratureOptions | None
                              ) -> ca.Function:
    h, s, r, b, p, dp = _drawbar_pull_symbols(mode, quadrature)
    hs = ca.vertcat(h, s)
    grad = ca.gradient(dp, hs)
    hess = ca.jacobian(grad, hs)
    return ca.Function(f"tracopt_dpderiv_{mode.value}", [h, s, r, b, p],
                       [dp, grad[0], grad[1], hess[0, 0], hess[0, 1], hess[1, 1]],
                       ["h", "s", "r", "b", "soil"],
                       ["DP", "DP_h", "DP_s", "DP_hh", "DP_hs", "DP_ss"])


def drawbar_pull_slip_derivatives(mode: Mode | str = "general",
                                  quadrature: QuadratureOptions | None = DEFAULT_QUADRATURE
                                  ) -> ca.Function:
    """``casadi.Function`` (h, s, r, b, soil) -> ``DP``, ``DP_s``, ``DP_ss`` (exact AD).

    What the branch and bound over slip of :mod:`tracopt.limits.slip` needs at each of
    its points, at about 60 % of the cost of :func:`drawbar_pull_derivatives`.
    """
    return _drawbar_pull_slip_derivatives(Mode.of(mode), quadrature)


@cache
def _drawbar_pull_slip_derivatives(mode: Mode, quadrature: QuadratureOptions | None
                                   ) -> ca.Function:
    h, s, r, b, p, dp = _drawbar_pull_symbols(mode, quadrature)
    d_s = ca.gradient(dp, s)
    return ca.Function(f"tracopt_dpslip_{mode.value}", [h, s, r, b, p],
                       [dp, d_s, ca.jacobian(d_s, s)], ["h", "s", "r", "b", "soil"],
                       ["DP", "DP_s", "DP_ss"])


def drawbar_pull_gradient(mode: Mode | str = "general",
                          quadrature: QuadratureOptions | None = DEFAULT_QUADRATURE
                          ) -> ca.Function:
    """``casadi.Function`` (h, s, r, b, soil) -> ``DP``, ``DP_h``, ``DP_s`` (exact AD).

    DP and its gradient in (h, s), at about 30 % of the cost of
    :func:`drawbar_pull_derivatives`: what the branch and bound over slip needs at
    driving slips, and a Newton step in h at a fixed slip.
    """
    return _drawbar_pull_gradient(Mode.of(mode), quadrature)


@cache
def _drawbar_pull_gradient(mode: Mode, quadrature: QuadratureOptions | None) -> ca.Function:
    h, s, r, b, p, dp = _drawbar_pull_symbols(mode, quadrature)
    grad = ca.gradient(dp, ca.vertcat(h, s))
    return ca.Function(f"tracopt_dpgrad_{mode.value}", [h, s, r, b, p],
                       [dp, grad[0], grad[1]], ["h", "s", "r", "b", "soil"],
                       ["DP", "DP_h", "DP_s"])


def drawbar_pull_function(mode: Mode | str = "general",
                           quadrature: QuadratureOptions | None = DEFAULT_QUADRATURE
                           ) -> ca.Function:
    """``casadi.Function`` (h, s, r, b, soil) -> ``DP`` alone: the drawbar pull of
    :func:`tracopt.model.contact.force_function` without the instructions that only Fz,
    T and the angles need (~13 % fewer with the scans' quadrature), the same numbers."""
    return _drawbar_pull_function(Mode.of(mode), quadrature)


@cache
def _drawbar_pull_function(mode: Mode, quadrature: QuadratureOptions | None) -> ca.Function:
    h, s, r, b, p, dp = _drawbar_pull_symbols(mode, quadrature)
    return ca.Function(f"tracopt_dp_{mode.value}", [h, s, r, b, p], [dp],
                       ["h", "s", "r", "b", "soil"], ["DP"])


def drawbar_pull_kkt(mode: Mode | str = "general",
                     quadrature: QuadratureOptions | None = DEFAULT_QUADRATURE) -> ca.Function:
    """``casadi.Function`` (h, s, r, b, soil) -> ``DP``, ``DP_h``, ``DP_s``, ``DP_hs``,
    ``DP_ss`` (exact AD): the KKT Newton step of the limit polish
    (:func:`tracopt.limits.certify.polish`), :func:`drawbar_pull_derivatives` without
    d2DP/dh2 (one derivative sweep of the gradient instead of two)."""
    return _drawbar_pull_kkt(Mode.of(mode), quadrature)


@cache
def _drawbar_pull_kkt(mode: Mode, quadrature: QuadratureOptions | None) -> ca.Function:
    h, s, r, b, p, dp = _drawbar_pull_symbols(mode, quadrature)
    grad = ca.gradient(dp, ca.vertcat(h, s))
    d_s = ca.jacobian(grad, s)
    return ca.Function(f"tracopt_dpkkt_{mode.value}", [h, s, r, b, p],
                       [dp, grad[0], grad[1], d_s[0], d_s[1]], ["h", "s", "r", "b", "soil"],
                       ["DP", "DP_h", "DP_s", "DP_hs", "DP_ss"])


#: Kinds built for driving slips only: at braking layouts their outputs are these rows
#: of another kind's (the same numbers; their own kernels for the four braking layouts
#: would save a fraction of rarer calls for minutes of compilation each).
_DRIVING_ONLY = {"dp": ("forces", [0]), "dp_kkt": ("dp_derivatives", [0, 1, 2, 4, 5])}


#: kind -> (function factory (mode, quadrature), number of outputs)
_KINDS = {
    "layout": (lambda mode, quadrature: layout_function(), 1),
    "forces": (force_function, 5),
    "dp": (drawbar_pull_function, 1),
    "dp_kkt": (drawbar_pull_kkt, 5),
    "load": (load_function, 2),
    "dp_derivatives": (drawbar_pull_derivatives, 6),
    "dp_slip_derivatives": (drawbar_pull_slip_derivatives, 3),
    "dp_gradient": (drawbar_pull_gradient, 3),
}


def register_kind(kind: str, factory, n_outputs: int) -> None:
    """Add a kind to :func:`evaluate`: ``factory(mode, quadrature)`` returns a
    ``casadi.Function`` (SX) of (h, s, r, b, soil) with ``n_outputs`` scalar outputs
    (a higher layer's formula, e.g. :mod:`tracopt.limits.curvature`'s bound; the first
    input need not be a sinkage). A kind is registered once; a name already taken is a
    ValueError."""
    if kind in _KINDS:
        raise ValueError(f"engine kind {kind!r} exists")
    _KINDS[kind] = (factory, n_outputs)


def has_kind(kind: str) -> bool:
    """Whether :func:`evaluate` knows ``kind``."""
    return kind in _KINDS


def evaluate(kind: str, sinkage, slip, radius, width, soil,
             quadrature: QuadratureOptions | None = DEFAULT_QUADRATURE) -> list[np.ndarray]:
    """Evaluate the compiled model elementwise on broadcast arrays.

    Parameters
    ----------
    kind : str
        "forces", "dp", "load", "dp_derivatives", "dp_kkt", "dp_slip_derivatives",
        "dp_gradient" (or one added by :func:`register_kind`).
        Outputs (DP, Fz, T, theta_f, theta_m), (DP,), (Fz, dFz/dh), DP with its first and
        second derivatives in (h, s) (see :func:`drawbar_pull_derivatives`; "dp_kkt"
        without d2DP/dh2, :func:`drawbar_pull_kkt`), or DP with
        its first and second derivatives in s (:func:`drawbar_pull_slip_derivatives`),
        or DP with its gradient in (h, s) (:func:`drawbar_pull_gradient`).
    sinkage, slip, radius, width : array_like
        Broadcast together (and with ``soil``).
    soil : array_like, shape (..., len(SOIL_PARAMETERS))
        Soil parameters in :data:`tracopt.model.soil.SOIL_PARAMETERS` order (phi in rad);
        rows of the paper's 8 parameters (no n_slip_driving, n_slip_braking) are taken
        with zero slopes. Any other length is a ValueError (never read past).

    Returns
    -------
    list of ndarray
        One array per output, of the broadcast shape. No input is validated here.
    """
    soil = np.asarray(soil, dtype=float)
    n_soil = len(SOIL_PARAMETERS)
    if soil.ndim == 0 or soil.shape[-1] not in (n_soil, N_PAPER_PARAMETERS):
        # the kernels read exactly n_soil parameters: a shorter row would be read past
        raise ValueError(f"soil rows must have {n_soil} parameters (SOIL_PARAMETERS) or "
                         f"the paper's {N_PAPER_PARAMETERS}, got shape {soil.shape}")
    if soil.shape[-1] == N_PAPER_PARAMETERS:  # no slip-dependent exponent: n(s) = n
        soil = np.concatenate([soil, np.zeros(soil.shape[:-1] + (n_soil - soil.shape[-1],))],
                              axis=-1)
    shape = np.broadcast_shapes(np.shape(sinkage), np.shape(slip), np.shape(radius),
                                np.shape(width), soil.shape[:-1])
    total = int(np.prod(shape, dtype=int))
    n_par = soil.shape[-1]
    # an input with one value for every state (bitwise: -0.0 is not 0.0) stays a scalar
    # for the SIMD kernels: never materialised as ``total`` values, read by the kernel
    # with step 0 (the same numbers as the array would give)
    inputs = [np.asarray(x, dtype=float) for x in (sinkage, slip, radius, width)]
    const = [_one_value(x) for x in inputs]
    rows = soil.reshape(-1, n_par)  # the soil columns at once (a copy of the rows only)
    if rows.shape[0] > 1:
        bits = rows.view(np.int64)
        const += (bits == bits[:1]).all(axis=0).tolist()
    else:
        const += [rows.shape[0] == 1] * n_par
    cols = [float(x.flat[0]) if k else _flat(x, shape) for x, k in zip(inputs, const)]
    cols += [float(rows[0, j]) if k else _flat(soil[..., j], shape)
             for j, k in enumerate(const[4:])]
    n_out = _KINDS[kind][1]
    out = np.empty((n_out, total))
    columns = (cols, const)
    # NaN slip takes the driving branch
    braking = (np.flatnonzero(cols[1] < 0) if not const[1]
               else np.arange(total) if cols[1] < 0 else np.arange(0))
    if braking.size == 0:  # every state drives: no layouts to sort out
        _run(kind, Mode.DRIVING, quadrature, np.arange(total), columns, out)
        return [o.reshape(shape) for o in out]
    layout = np.full(total, -1)
    codes = np.empty((1, total))
    _run("layout", Mode.BRAKING, None, braking, columns, codes)
    c = codes[0, braking]
    # NaN states: any layout, NaN out
    layout[braking] = np.where(np.isfinite(c), c, Layout.NOROOT.code)
    _run(kind, Mode.DRIVING, quadrature, np.flatnonzero(layout < 0), columns, out)
    for lay in Layout:
        _run(kind, Mode.for_layout(lay), quadrature, np.flatnonzero(layout == lay.code), columns, out)
    return [o.reshape(shape) for o in out]


def _run(kind, mode, quadrature, idx, columns, out):
    """Evaluate ``kind`` of ``mode`` at the states ``idx`` into the columns ``out[:, idx]``."""
    if idx.size == 0:
        return
    if kind in _DRIVING_ONLY and mode is not Mode.DRIVING:
        other, rows = _DRIVING_ONLY[kind]
        full = np.empty((_KINDS[other][1], out.shape[1]))
        _run(other, mode, quadrature, idx, columns, full)
        out[:, idx] = full[rows][:, idx]
        return
    cols, const = columns
    n_out = out.shape[0]
    kern = _kernel(kind, mode, quadrature)
    if kern is not None:
        # consecutive states (all of them, when no state brakes) are taken as slices:
        # views instead of copies, the same numbers
        first = int(idx[0]) if idx[-1] - idx[0] == idx.size - 1 else None
        for start in range(0, idx.size, SIMD_CHUNK):
            sel = (idx[start:start + SIMD_CHUNK] if first is None
                   else slice(first + start, first + min(start + SIMD_CHUNK, idx.size)))
            args = [c if k else c[sel] for c, k in zip(cols, const)]
            with interrupts.deferred():  # Ctrl-C raised when the kernel returns
                out[:, sel] = kern(args, min(SIMD_CHUNK, idx.size - start))
        return
    for start in range(0, idx.size, CHUNK):
        sel = idx[start:start + CHUNK]
        m = sel.size
        chunk = _chunk_for(m)
        fun = _mapped(kind, mode, quadrature, chunk)
        pad = np.concatenate([sel, np.full(chunk - m, sel[0])]) if m < chunk else sel
        vals = [np.full(pad.size, c) if k else c[pad] for c, k in zip(cols, const)]
        args = [v[None, :] for v in vals[:4]] + [np.stack(vals[4:])]
        with interrupts.deferred():  # never unwind CasADi's C code: raised after the call
            res = fun.call(args)  # a list, also for one output
        for k in range(n_out):
            out[k, sel] = np.asarray(res[k]).ravel()[:m]


def _flat(x: np.ndarray, shape) -> np.ndarray:
    """``x`` broadcast to ``shape`` as a flat array (a view where it has that shape)."""
    return x.reshape(-1) if x.shape == shape else np.broadcast_to(x, shape).reshape(-1)


def _one_value(x: np.ndarray) -> bool:
    """Whether every element of ``x`` has the same bits as the first (an empty array
    has none)."""
    if x.size <= 1:
        return x.size == 1
    bits = x.view(np.int64)
    if bits.flat[1] != bits.flat[0]:  # most arrays that vary: no pass over all of them
        return False
    return bool((bits == bits.flat[0]).all())
