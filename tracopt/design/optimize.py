"""Solving the design NLP: starts, multi-start IPOPT, post-checks, infeasibility.

:class:`DesignNLP` holds one design problem (a :class:`DesignSpec` and its soils) and
the IPOPT solver of :mod:`tracopt.design.nlp` (built once per number of soils and
shared). :func:`design` is the one-call form.

The NLP is not convex (DP and Fz are nonlinear in r, b, s and h), so it is solved from
a grid of starts in (r, b) (log-spaced inside the bounds; the sinkage of each start
from :func:`tracopt.sinkage_for_load`, its limit point from a scan of DP), and the best
converged point is kept. The optimum is then checked against the numeric model and
the certified :func:`tracopt.tractive_limit` (see :class:`DesignResult` ``checks``).

A problem that IPOPT cannot solve from any start is diagnosed by phase-1 problems:
first whether the largest wheel carries the load at all; then, for each requirement
alone, the best margin reachable (maximise the drawbar pull, minimise the torque, ...,
under the load balance and the bounds only); if each is reachable alone, the best
margin of each with all the others imposed. A requirement with a negative best margin
is named in the result's ``infeasible`` and ``message``, with the best value reachable.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import optim
from ..common.errors import InputError
from ..limits.tractive import MAX_RATIO, SCAN_RATIOS, TractiveLimitError, scan, tractive_limit
from ..model.soil import Soil
from ..model.wheel import Wheel
from ..numeric.engine import evaluate
from ..numeric.forces import wheel_forces
from ..numeric.loadbalance import LoadNotCarriedError, sinkage_for_load
from ..parallel.pool import process_pool, resolve_workers
from . import nlp
from .result import DesignResult, OperatingPoint
from .spec import DesignSpec

#: The rule of :data:`tracopt.optim.CONVERGED` for a design solve: "acceptable" (every
#: optimum is post-checked against the numeric model before it is reported).
RULE = "acceptable"

#: Multi-starts of at least this many starts use all local cores by default
#: (``workers=None``): a worker process builds the design NLP once (~1 s, then kept for
#: the pool's life), while one start costs ~30 ms, so the 9 starts of one design are
#: faster serially; many starts, or many designs in one process, gain.
PARALLEL_STARTS = 24
#: A scaled inequality within this of its bound counts as active.
ACTIVE_TOL = 1e-7
#: Post-check tolerances: the NLP's sinkage against sinkage_for_load (relative; both
#: solve Fz = W to ~1e-10 on the same model, so 1e-7 only flags another root), forces
#: against wheel_forces (relative to Fz; the compiled model is accurate to 1e-9), and
#: the limit point against the certified limit (in h/r; certified to 1e-9, IPOPT's
#: constraint tolerance 1e-10 of DP/W maps to < 1e-7 in h/r).
SINKAGE_RTOL, FORCE_RTOL, LIMIT_TOL = 1e-7, 1e-7, 1e-7
#: Requirement names (the spec field that sets each).
REQUIREMENTS = ("drawbar_pull", "torque_max", "power_max", "mass_max", "tractive_limit")
_WEIGHT = {"mass": "w_mass", "torque": "w_torque", "power": "w_power",
           "drawbar_pull": "w_drawbar_pull", "tractive_limit": "w_limit",
           "torque_max": "w_torque", "power_max": "w_power", "mass_max": "w_mass"}


def _as_soils(soils) -> tuple:
    if isinstance(soils, Soil):
        return (soils,)
    try:
        soils = tuple(soils)
    except TypeError:
        raise InputError(f"soils must be a tracopt.Soil or a sequence of them, "
                         f"got {soils!r}") from None
    if not soils or not all(isinstance(s, Soil) for s in soils):
        raise InputError(f"soils must be a tracopt.Soil or a non-empty sequence of them, "
                         f"got {soils!r}")
    return soils


def soil_labels(soils) -> tuple:
    """Unique labels: the soil's name (or soil<k>), numbered where names repeat."""
    names = [s.name or f"soil{k + 1}" for k, s in enumerate(soils)]
    return tuple(n if names.count(n) == 1 else f"{n}#{k + 1}" for k, n in enumerate(names))


@dataclass(frozen=True)
class _Scales:
    m: float
    T: float
    P: float


class DesignNLP:
    """A design problem with its built IPOPT solver.

    Parameters
    ----------
    spec : DesignSpec
    soils : Soil or sequence of Soil
        The wheel must meet every requirement on each soil (robust design, see
        :mod:`tracopt.design.robust`), each with its own operating slip and sinkage.

    Examples
    --------
    >>> import tracopt
    >>> from tracopt.design import DesignNLP, DesignSpec
    >>> problem = DesignNLP(DesignSpec(load=50.0, drawbar_pull_fraction=0.15),
    ...                     tracopt.soils.get("lunar"))
    >>> problem.requirements(), len(problem.starts(4))
    (('drawbar_pull',), 4)
    """

    def __init__(self, spec: DesignSpec, soils, *, workers: int | None = 1):
        if not isinstance(spec, DesignSpec):
            raise InputError(f"spec must be a DesignSpec, got {spec!r}")  # noqa: TRY004
        self.spec = spec
        self.soils = _as_soils(soils)
        self.labels = soil_labels(self.soils)
        self.n = len(self.soils)
        self._solver = nlp.solver(self.n)
        self._quantities = nlp.quantities(self.n)
        resolve_workers(workers)  # checked here, resolved per multi-start
        self.workers = workers

    # ------------------------------------------------------------------ set-up
    def requirements(self) -> tuple:
        """The requirements this spec imposes (always the drawbar pull)."""
        sp = self.spec
        given = {"drawbar_pull": True, "torque_max": sp.torque_max is not None,
                 "power_max": sp.power_max is not None, "mass_max": sp.mass_max is not None,
                 "tractive_limit": sp.limit_margin is not None}
        return tuple(r for r in REQUIREMENTS if given[r])

    def scales(self) -> _Scales:
        sp = self.spec
        r_ref = math.sqrt(sp.radius[0] * sp.radius[1])
        b_ref = math.sqrt(sp.width[0] * sp.width[1])
        return _Scales(sp.mass_model.mass(r_ref, b_ref), sp.load * r_ref,
                       sp.load * (sp.speed or 1.0))

    def parameters(self, minimise: str | None = None) -> np.ndarray:
        """The parameter vector p (see :data:`tracopt.design.nlp.PARAMETERS`)."""
        sp, sc = self.spec, self.scales()
        q = dict.fromkeys(nlp.PARAMETERS, 0.0)
        q.update(load=sp.load, dp_abs=sp.drawbar_pull, dp_fraction=sp.drawbar_pull_fraction,
                 speed=sp.speed or 1.0, keep=1.0 - (sp.limit_margin or 0.0), m_ref=sc.m,
                 T_ref=sc.T, P_ref=sc.P, density=sp.mass_model.density,
                 rim_thickness=sp.mass_model.rim_thickness,
                 side_thickness=sp.mass_model.side_thickness)
        q[_WEIGHT[minimise or sp.objective]] = 1.0
        soil = [x for s in self.soils for x in s.parameter_vector()]
        return np.array([q[k] for k in nlp.PARAMETERS] + soil)

    def bounds(self, x0, active, limit_free: bool):
        """(lbx, ubx, lbg, ubg) with the requirements in ``active`` imposed."""
        sp, sc = self.spec, self.scales()
        inf = np.inf
        lbx = np.full(nlp.n_variables(self.n), -inf)
        ubx = np.full(nlp.n_variables(self.n), inf)
        lbx[:2] = sp.radius[0], sp.width[0]
        ubx[:2] = sp.radius[1], sp.width[1]
        lo, hi = sp.limit_slip
        g_lo, g_hi = [], []
        for k in range(self.n):
            i = nlp.variable_index("slip", k)
            lbx[i:i + 4] = sp.slip_min, nlp.MIN_RATIO, nlp.MIN_RATIO, lo
            ubx[i:i + 4] = sp.slip_max, MAX_RATIO, MAX_RATIO, hi
            if not limit_free:  # the limit point is unused: fix it
                lbx[i + 2:i + 4] = ubx[i + 2:i + 4] = x0[i + 2:i + 4]
            g_lo += [0.0, 0.0 if "drawbar_pull" in active else -inf, -inf, -inf, -inf,
                     0.0 if limit_free else -inf, 0.0]
            g_hi += [0.0, inf, sp.torque_max / sc.T if "torque_max" in active else inf,
                     sp.power_max / sc.P if "power_max" in active else inf,
                     0.0 if "tractive_limit" in active else inf, inf, inf]
        g_lo.append(-inf)
        g_hi.append(sp.mass_max / sc.m if "mass_max" in active else inf)
        return lbx, ubx, np.array(g_lo), np.array(g_hi)

    def starts(self, count: int = 9) -> list[np.ndarray]:
        """Initial points: a log-spaced grid of (r, b) inside the bounds (count ~ m^2)."""
        sp = self.spec
        m = max(1, round(math.sqrt(count)))
        pos = [0.5] if m == 1 else np.linspace(0.15, 0.85, m)
        rs = [sp.radius[0] * (sp.radius[1] / sp.radius[0]) ** t for t in pos]
        bs = [sp.width[0] * (sp.width[1] / sp.width[0]) ** t for t in pos]
        wheels = [(r, b) for r in rs for b in bs]
        lo, hi = sp.limit_slip
        slips = np.array([lo]) if lo == hi else np.linspace(lo, hi, 17)
        s0 = sp.slip_max
        out = []
        R = np.array([w[0] for w in wheels])
        B = np.array([w[1] for w in wheels])
        limits = []
        for soil in self.soils:
            P = np.tile(soil.parameter_vector(), (len(wheels), 1))
            dp = scan(R, B, P, SCAN_RATIOS, slips).max(axis=-1)  # (N, M): max over slips
            limits.append(dp)
        for j, (r, b) in enumerate(wheels):
            x0 = np.zeros(nlp.n_variables(self.n))
            x0[:3] = r, b, 0.0
            for k, soil in enumerate(self.soils):
                try:
                    hr = float(sinkage_for_load(Wheel(r, b), soil, sp.load, s0)) / r
                except LoadNotCarriedError:
                    hr = 0.9
                nonneg = np.flatnonzero(limits[k][j] >= 0)
                hl = float(SCAN_RATIOS[nonneg[-1]]) if nonneg.size else 0.5
                i = nlp.variable_index("slip", k)
                x0[i:i + 4] = s0, min(max(hr, nlp.MIN_RATIO), MAX_RATIO), hl, hi
            out.append(x0)
        return out

    # ------------------------------------------------------------------ solving
    def _run(self, x0, p, bounds, warm=None) -> optim.Solution:
        """One IPOPT solve from ``x0`` (warm: the multipliers ``(lam_x, lam_g)``)."""
        lbx, ubx, lbg, ubg = bounds
        x0 = np.clip(x0, lbx, ubx)
        if warm is None:
            return optim.solve(self._solver, RULE, x0=x0, p=p, lbx=lbx, ubx=ubx, lbg=lbg,
                               ubg=ubg)
        return optim.solve(nlp.solver(self.n, warm=True), RULE, x0=x0, p=p, lbx=lbx,
                           ubx=ubx, lbg=lbg, ubg=ubg, lam_x0=warm[0], lam_g0=warm[1])

    def _multistart(self, starts, active, minimise=None, limit_free=None):
        """:func:`tracopt.optim.multistart`: the converged run of least objective."""
        p = self.parameters(minimise)
        if limit_free is None:
            limit_free = "tractive_limit" in active or minimise == "tractive_limit"
        starts = list(starts)
        workers = resolve_workers(self.workers, len(starts), PARALLEL_STARTS)
        if workers > 1 and len(starts) > 1:  # one task a start, in start order
            bounds = [self.bounds(x0, active, limit_free) for x0 in starts]
            pool = process_pool(min(workers, len(starts)))
            runs = list(pool.map(solve_start, [self.n] * len(starts), starts,
                                 [p] * len(starts), bounds))
            ms = optim.multistart(lambda run: run, runs)
        else:
            ms = optim.multistart(
                lambda x0: self._run(x0, p, self.bounds(x0, active, limit_free)), starts)
        return ms.best, list(ms.runs), p, limit_free

    def solve(self, starts: int | list = 9, *, warm: DesignResult | None = None) -> DesignResult:
        """Solve the design NLP.

        Parameters
        ----------
        starts : int or list of ndarray
            Number of starts of the (r, b) grid, or explicit initial points x.
        warm : DesignResult, optional
            A solution of a neighbouring problem (same soils): one warm-started solve
            from its primal-dual point (falls back to the starts if it fails).

        Returns
        -------
        DesignResult
        """
        active = self.requirements()
        limit_free = "tractive_limit" in active
        runs, best, warm_run = [], None, None
        if warm is not None and warm.x:
            p = self.parameters()
            x0 = np.asarray(warm.x)
            warm_run = self._run(x0, p, self.bounds(x0, active, limit_free),
                                 warm=(np.asarray(warm.lam_x), np.asarray(warm.lam_g)))
            runs.append(warm_run)
            best = warm_run if warm_run.converged else None
        if best is None:
            x_starts = self.starts(starts) if isinstance(starts, int) else list(starts)
            best, more, p, _ = self._multistart(x_starts, active)
            runs += more
        if best is None:
            return self._diagnose(runs)
        best = self._refine_limit(best, active, runs)
        return self._result(best, runs, active, warm_started=best is warm_run)

    def _refine_limit(self, best, active, runs):
        """Where the limit constraint binds below the certified limit, re-solve from it.

        A limit point (h_lim, s_lim) on a lower local maximum of DP is feasible but
        conservative; starting the limit variables at the certified limit removes that.
        """
        if "tractive_limit" not in active:
            return best
        x0, moved = best.x.copy(), False
        for k in range(len(self.soils)):
            if best.g[nlp.constraint_index("tractive_limit", k)] < -ACTIVE_TOL:
                continue  # the limit constraint does not bind on this soil
            lim = self._limit(best.x, k)
            i = nlp.variable_index("limit_ratio", k)
            if not isinstance(lim, TractiveLimitError) and x0[i] < lim.sinkage_ratio - LIMIT_TOL:
                x0[i], x0[i + 1], moved = lim.sinkage_ratio, lim.slip, True
        if not moved:
            return best
        again, more, _, _ = self._multistart([x0], active)
        runs += more
        if again is not None and again.f <= best.f:
            return again
        return best

    def _limit(self, x, k):
        lo, hi = self.spec.limit_slip
        try:
            return tractive_limit(Wheel(float(x[0]), float(x[1])), self.soils[k],
                                  slip=lo if lo == hi else (lo, hi))
        except TractiveLimitError as exc:
            return exc

    # ------------------------------------------------------------------ results
    def _values(self, x, p):
        q = np.asarray(self._quantities(x, p), float).ravel()
        return q[0], q[1:].reshape(self.n, 5)  # mass; (DP, Fz, T, P, DP_lim) per soil

    def _result(self, best, runs, active, warm_started: bool = False) -> DesignResult:
        sp, sc = self.spec, self.scales()
        x, p = best.x, self.parameters()
        mass, per = self._values(x, p)
        r, b = float(x[0]), float(x[1])
        points = []
        for k, label in enumerate(self.labels):
            s, hr, hl, sl = (float(x[nlp.variable_index(v, k)]) for v in nlp.SOIL_VARIABLES)
            dp, fz, T, P, _ = (float(v) for v in per[k])
            points.append(OperatingPoint(label, s, hr * r, hr, dp, fz, T,
                                         P if sp.speed is not None else None, hl, sl))
        obj_scale = {"mass": sc.m, "torque": sc.T, "power": sc.P}[sp.objective]
        value = {"mass": float(mass), "torque": max(pt.torque for pt in points),
                 "power": max(pt.power or 0.0 for pt in points)}[sp.objective]
        active_names, multipliers = self._active(best, active, obj_scale)
        sens = self._sensitivities(best.lam_p, obj_scale)
        checks, ok = self._checks(r, b, points, active)
        status = "optimal" if ok else "check-failed"
        unit = {"mass": "kg", "torque": "N m", "power": "W"}[sp.objective]
        message = (f"{sp.objective} {value:.6g} {unit} at r = {r:.6g} m, b = {b:.6g} m; "
                   f"active: {', '.join(active_names) or 'none'}")
        if not ok:
            message = "post-check failed: " + "; ".join(
                f"{k}: {v['failed']}" for k, v in checks.items() if v.get("failed"))
        return DesignResult(
            status, message, sp.objective, value if ok else None, r if ok else None,
            b if ok else None, float(mass) if ok else None, tuple(points) if ok else (),
            tuple(active_names), multipliers, sens, checks, (),
            self._stats(runs, best, warm_started), tuple(map(float, x)),
            tuple(map(float, best.lam_x)), tuple(map(float, best.lam_g)))

    def _stats(self, runs, best, warm_started: bool = False) -> dict:
        times = [r.time for r in runs]
        return {"return_status": best.status if best else runs[-1].status,
                "iterations": best.iterations if best else None,
                "starts": len(runs), "converged": sum(r.converged for r in runs),
                "warm_started": bool(best is not None and warm_started),
                "time_total": float(sum(times)), "time_per_nlp": float(np.mean(times)),
                "starts_detail": [(r.status, r.f, r.iterations) for r in runs]}

    def _suffix(self, name, k):
        return name if self.n == 1 else f"{name}[{self.labels[k]}]"

    def _active(self, best, active, obj_scale):
        """Names of the constraints at a bound and d(objective)/d(bound) for each."""
        sp, sc = self.spec, self.scales()
        x, g, lam_x, lam_g = best.x, best.g, best.lam_x, best.lam_g
        lbx, ubx, lbg, ubg = self.bounds(x, active, "tractive_limit" in active)
        names, mult = [], {}

        def add(name, lam, scale):
            names.append(name)
            # CasADi's multipliers: d f*/d(bound) = -lam (f scaled by obj_scale)
            mult[name] = float(-lam * obj_scale / scale)

        g_scale = {"drawbar_pull": sp.load, "torque_max": sc.T, "power_max": sc.P}
        for k in range(self.n):
            for name in ("drawbar_pull", "torque_max", "power_max", "tractive_limit"):
                i = nlp.constraint_index(name, k)
                if name not in active:
                    continue
                bound = lbg[i] if name == "drawbar_pull" else ubg[i]
                if abs(g[i] - bound) <= ACTIVE_TOL:
                    if name == "tractive_limit":
                        # bound: h/r <= (1 - margin) h_lim/r; d(objective)/d(margin)
                        lam = lam_g[i] * x[nlp.variable_index("limit_ratio", k)]
                        add(self._suffix(name, k), -lam, 1.0)
                    else:
                        add(self._suffix(name, k), lam_g[i], g_scale[name])
            i = nlp.variable_index("slip", k)
            for side, bnd in (("slip_min", lbx[i]), ("slip_max", ubx[i])):
                if abs(x[i] - bnd) <= ACTIVE_TOL and lbx[i] < ubx[i]:
                    add(self._suffix(side, k), lam_x[i], 1.0)
        if "mass_max" in active and abs(g[-1] - ubg[-1]) <= ACTIVE_TOL:
            add("mass_max", lam_g[-1], sc.m)
        for j, name in enumerate(("radius", "width")):
            for side, bnd in (("min", lbx[j]), ("max", ubx[j])):
                if abs(x[j] - bnd) <= ACTIVE_TOL * max(1.0, abs(bnd)):
                    add(f"{name}_{side}", lam_x[j], 1.0)
        return names, mult

    def _sensitivities(self, lam_p, obj_scale) -> dict:
        """d(optimal objective)/d(parameter), physical units.

        By the envelope theorem d f*/dp = d L/dp at the optimum; CasADi returns lam_p =
        -dL/dp (checked against finite differences of re-solved optima in the tests).
        """
        from ..model.soil import SOIL_PARAMETERS

        out = {name: float(-lam_p[nlp.parameter_index(name)] * obj_scale)
               for name in ("load", "density", "rim_thickness", "side_thickness")}
        soils = {}
        for k, label in enumerate(self.labels):
            d = {}
            for name in SOIL_PARAMETERS:
                val = float(-lam_p[nlp.parameter_index(name, k)] * obj_scale)
                d[name] = val * math.pi / 180 if name == "friction_angle" else val
            soils[label] = d
        out["soil"] = soils
        return out

    def _checks(self, r, b, points, active):
        """Compare the optimum with the numeric model and the certified limit."""
        sp = self.spec
        wheel = Wheel(r, b)
        checks, ok = {}, True
        keep = 1.0 - (sp.limit_margin or 0.0)
        for k, (soil, pt) in enumerate(zip(self.soils, points)):
            c, failed = {}, []
            try:
                h = float(sinkage_for_load(wheel, soil, sp.load, pt.slip))
                c["sinkage_for_load"] = h
                c["sinkage_rel_diff"] = abs(h - pt.sinkage) / h
                if c["sinkage_rel_diff"] > SINKAGE_RTOL:
                    failed.append(f"NLP sinkage {pt.sinkage:.9g} m is not the load-balance "
                                  f"sinkage {h:.9g} m (another root of Fz = W)")
            except LoadNotCarriedError as exc:
                failed.append(str(exc))
            f = wheel_forces(wheel, soil, pt.sinkage, pt.slip)
            c["force_rel_diff"] = float(max(abs(f.drawbar_pull - pt.drawbar_pull),
                                            abs(f.vertical_force - pt.vertical_force),
                                            abs(f.torque - pt.torque) / r)
                                        / abs(f.vertical_force))
            if c["force_rel_diff"] > FORCE_RTOL:
                failed.append(f"forces differ from wheel_forces by {c['force_rel_diff']:.2e}")
            lim = self._limit((r, b), k)
            if isinstance(lim, TractiveLimitError):
                c["limit_status"] = lim.status
                c["limit"] = None
                if lim.status != "no-limit" and "tractive_limit" in active:
                    failed.append(f"tractive limit: {lim}")
            else:
                c["limit_status"] = lim.status
                c["limit"] = lim.sinkage_ratio
                c["limit_worst_slip"] = lim.slip
                c["nlp_limit_point"] = pt.limit_ratio
                c["limit_margin"] = 1.0 - pt.sinkage_ratio / lim.sinkage_ratio
                if "tractive_limit" in active:
                    c["nlp_limit_diff"] = pt.limit_ratio - lim.sinkage_ratio
                    if pt.limit_ratio > lim.sinkage_ratio + LIMIT_TOL:
                        failed.append(f"NLP limit point h/r = {pt.limit_ratio:.9g} above the "
                                      f"certified limit {lim.sinkage_ratio:.9g}")
                    if pt.sinkage_ratio > keep * lim.sinkage_ratio + LIMIT_TOL:
                        failed.append(f"h/r = {pt.sinkage_ratio:.9g} exceeds (1 - margin) x "
                                      f"limit = {keep * lim.sinkage_ratio:.9g}")
            if failed:
                c["failed"] = "; ".join(failed)
                ok = False
            checks[self.labels[k]] = c
        return checks, ok

    # ------------------------------------------------------------------ infeasibility
    def _diagnose(self, runs) -> DesignResult:
        sp = self.spec
        stats = self._stats(runs, None)
        # 1. can the largest wheel carry the load at all (Fz grows with r and b at fixed h/r)?
        slips = np.linspace(sp.slip_min, sp.slip_max, 7)
        for soil, label in zip(self.soils, self.labels):
            fz = evaluate("forces", MAX_RATIO * sp.radius[1], slips, sp.radius[1],
                          sp.width[1], soil.parameter_vector())[1]
            if fz.max() < sp.load:
                msg = (f"infeasible: the load W = {sp.load:g} N cannot be carried on "
                       f"{label}: the largest wheel (r = {sp.radius[1]:g} m, b = "
                       f"{sp.width[1]:g} m) carries at most {fz.max():.6g} N below h/r = "
                       f"{MAX_RATIO:g}")
                return DesignResult("infeasible", msg, sp.objective, infeasible=("load",),
                                    solver=stats)
        starts = self.starts()
        required = self.requirements()
        found, margins = [], {}
        for stage, others in (("alone", False), ("with the others", True)):
            for req in required:
                act = tuple(r for r in required if r != req) if others else ()
                best, more, _, _ = self._multistart(starts, act, minimise=req,
                                                    limit_free=True)
                runs += more
                if best is None:
                    margins[req] = None
                    continue
                margin, text = self._margin(req, best)
                margins[req] = margin
                if margin < -1e-9:
                    found.append((req, f"{text} ({stage})"))
            if found:
                break
        stats = self._stats(runs, None)
        if not found:
            msg = (f"IPOPT failed from every start ({runs[0].status}); no single "
                   f"requirement is infeasible (best margins {margins})")
            return DesignResult("solver-failed", msg, sp.objective, solver=stats)
        msg = "infeasible: " + "; ".join(t for _, t in found)
        return DesignResult("infeasible", msg, sp.objective,
                            infeasible=tuple(r for r, _ in found), solver=stats)

    def _margin(self, req, best):
        """Margin of requirement ``req`` at a phase-1 optimum (>= 0: met) and its text."""
        sp = self.spec
        mass, per = self._values(best.x, self.parameters())
        at = f"r = {best.x[0]:.4g} m, b = {best.x[1]:.4g} m"
        if req == "drawbar_pull":
            dp = per[:, 0].min()
            need = sp.required_drawbar_pull
            return (dp - need) / sp.load, (f"drawbar_pull >= {need:g} N cannot be met: at "
                                           f"most {dp:.6g} N at slip <= {sp.slip_max:g} ({at})")
        if req == "torque_max":
            t = per[:, 2].max()
            return (sp.torque_max - t) / sp.torque_max, (
                f"torque_max = {sp.torque_max:g} N m cannot be met: at least {t:.6g} N m ({at})")
        if req == "power_max":
            pw = per[:, 3].max()
            return (sp.power_max - pw) / sp.power_max, (
                f"power_max = {sp.power_max:g} W cannot be met: at least {pw:.6g} W ({at})")
        if req == "mass_max":
            return (sp.mass_max - mass) / sp.mass_max, (
                f"mass_max = {sp.mass_max:g} kg cannot be met: at least {mass:.6g} kg ({at})")
        ratio = max(best.x[nlp.variable_index("sinkage_ratio", k)]
                    / best.x[nlp.variable_index("limit_ratio", k)] for k in range(self.n))
        keep = 1.0 - sp.limit_margin
        return keep - ratio, (f"tractive_limit (h/r <= {keep:g} x limit) cannot be met: "
                              f"h/r is at least {ratio:.6g} x limit ({at})")


def solve_start(n_soils: int, x0, p, bounds) -> optim.Solution:
    """One start of a design multi-start (a task of a worker process): the solve of
    :meth:`DesignNLP._run` without warm start, on the NLP of ``n_soils`` soils."""
    lbx, ubx, lbg, ubg = bounds
    return optim.solve(nlp.solver(n_soils), RULE, x0=np.clip(x0, lbx, ubx), p=p, lbx=lbx,
                       ubx=ubx, lbg=lbg, ubg=ubg)


def design(spec: DesignSpec, soils, *, starts: int = 9,
           workers: int | None = None) -> DesignResult:
    """Optimal wheel (radius, width, operating slip) for ``spec`` on ``soils``.

    Parameters
    ----------
    spec : DesignSpec
        Objective, requirements, bounds, mass model.
    soils : Soil or sequence of Soil
        Every requirement holds on each soil (see :mod:`tracopt.design.robust`).
    starts : int
        Starts of the multi-start (a grid of about ``starts`` wheels).
    workers : int, optional
        Local worker processes for the starts (1: serially); default all local cores
        for multi-starts of at least :data:`PARALLEL_STARTS` starts, else 1. The result
        is the same (the runs are collected in start order).

    Returns
    -------
    DesignResult
        Check ``.status``: only "optimal" carries an optimum.

    Examples
    --------
    >>> import tracopt
    >>> from tracopt.design import DesignSpec, design
    >>> spec = DesignSpec(load=50.0, drawbar_pull_fraction=0.15, slip_max=0.3)
    >>> res = design(spec, tracopt.soils.get("lunar"), starts=1)
    >>> res.status, round(res.radius, 4), round(res.width, 4), round(res.mass, 4)
    ('optimal', 0.1811, 0.03, 0.7406)
    >>> res.active_constraints  # the drawbar pull, the slip bound and the smallest width
    ('drawbar_pull', 'slip_max', 'width_min')
    """
    return DesignNLP(spec, soils, workers=workers).solve(starts)
