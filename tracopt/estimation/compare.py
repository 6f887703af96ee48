"""Model comparison: one data set fitted with each sinkage mode and optional terms.

:func:`compare_models` fits the same parameters with every sinkage model the data allow
("measured" needs a sinkage column, "load" a load column, "slip-sinkage" a sinkage
column or start values), each alone and with the optional terms: the slip-dependent
sinkage exponent n(s) (``n_slip_driving`` where the data have driving rows,
``n_slip_braking`` where they have braking rows, after Ding et al., 2011) and the
cohesion c. Each fit is an ordinary :func:`~tracopt.estimation.fit_soil` (linearised
intervals, for speed); a variant that cannot be fitted is a row with its reason.

The table gives, per variant: the parameters with their standard errors, the rms of
the residuals per signal, the lack-of-fit p-value against the repeated runs
(:mod:`~tracopt.estimation.replicates`), and AIC and BIC [1], [2]. The sinkage models
do not predict the same signals (with "measured" the sinkage is an input), so AIC and
BIC are computed on the signals every variant predicts, DP and T, as the Gaussian
log-likelihood of their residuals with one noise level per signal for all variants:
the scatter of the repeated runs (pooled pure error of the data), else the stated
noise, else (no replicates, no noise given) each variant's own maximum-likelihood
estimate RSS/m, which adds one parameter per signal. Lower is better; differences
below about 2 do not distinguish two variants [3].

References
----------
.. [1] H. Akaike, "A new look at the statistical model identification", IEEE Trans.
   Automatic Control 19(6), 716-723, 1974.
.. [2] G. Schwarz, "Estimating the dimension of a model", Annals of Statistics 6(2),
   461-464, 1978.
.. [3] K. P. Burnham, D. R. Anderson, *Model Selection and Multimodel Inference*, 2nd
   ed., Springer, 2002, Sec. 2.6.
.. [4] L. Ding, H. Gao, Z. Deng, K. Nagatani, K. Yoshida, "Experimental study and
   analysis on driving wheels' performance for planetary exploration rovers moving in
   deformable soil", Journal of Terramechanics 48(1), 27-45, 2011.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..common.errors import InputError, TracoptError
from ..model.soil import Soil
from ..model.wheel import Wheel
from .fit import FitResult, fit_soil
from .parameters import ALLOWED_RESIDUALS, SINKAGE_MODELS, check_parameters
from .replicates import pure_error, replicate_groups
from .rigdata import RigData

#: Optional terms of a comparison.
TERMS = ("n_slip", "cohesion")
#: The signals on which AIC and BIC are computed (those every sinkage model predicts).
COMMON_SIGNALS = ("drawbar_pull", "torque")


@dataclass(frozen=True)
class Variant:
    """One fitted variant of a comparison.

    Attributes
    ----------
    sinkage : str
    terms : tuple of str
        The optional terms added to the base parameters.
    parameters : tuple of str
    fit : FitResult or None
        None if the variant could not be fitted (``error`` says why).
    error : str
    aic, bic : float
        On :data:`COMMON_SIGNALS` (module docstring); NaN without a fit.
    log_likelihood : float
    count : int
        The residual values AIC and BIC count.
    """

    sinkage: str
    terms: tuple
    parameters: tuple
    fit: FitResult | None = None
    error: str = ""
    aic: float = math.nan
    bic: float = math.nan
    log_likelihood: float = math.nan
    count: int = 0

    @property
    def label(self) -> str:
        extra = {"n_slip": "n(s)", "cohesion": "c"}
        return self.sinkage + "".join(f" + {extra[t]}" for t in self.terms)


@dataclass(frozen=True)
class Comparison:
    """The variants of :func:`compare_models`, in the order fitted.

    Attributes
    ----------
    variants : tuple of Variant
    sigma : dict quantity -> float
        The noise level of AIC and BIC per signal (empty for "per-variant").
    sigma_source : str
        Where it comes from: "replicates", "given" or "per-variant".
    signals : tuple of str
        The signals of AIC and BIC.
    scatter : dict quantity -> float
        The pooled scatter of the repeated runs of each measured quantity (data, not
        residuals; for the figures).
    """

    variants: tuple
    sigma: dict
    sigma_source: str
    signals: tuple = field(default=COMMON_SIGNALS)
    scatter: dict = field(default_factory=dict)

    def best(self, criterion: str = "bic") -> Variant | None:
        """The fitted variant with the least AIC or BIC."""
        ok = [v for v in self.variants if v.fit is not None and math.isfinite(v.aic)]
        return min(ok, key=lambda v: getattr(v, criterion)) if ok else None

    def rows(self) -> list[dict]:
        """One dict per variant: label, k, estimates and standard errors, rms per signal
        (sinkage in mm), lack-of-fit p-value, AIC, BIC, identifiable, warnings."""
        out = []
        for v in self.variants:
            row = {"model": v.label, "k": len(v.parameters), "error": v.error}
            if v.fit is not None:
                f = v.fit
                row.update({p: (f.estimate[p], f.standard_error[p]) for p in v.parameters})
                rms = f.rms_residual
                row.update({"rms_" + q: rms.get(q, math.nan) * (1e3 if q == "sinkage" else 1)
                            for q in ("drawbar_pull", "torque", "sinkage")})
                lof = f.lack_of_fit
                row["lack_of_fit_p"] = lof.p_value if lof is not None else math.nan
                row.update({"aic": v.aic, "bic": v.bic, "identifiable": f.identifiable,
                            "warnings": len(f.warnings), "status": f.status})
            out.append(row)
        return out

    def table(self) -> str:
        """The comparison as a text table (one line per variant)."""
        names = []
        for v in self.variants:
            names += [p for p in v.parameters if p not in names]
        short = {"friction_angle": "phi [deg]", "shear_deformation_modulus": "K [m]",
                 "cohesion": "c [Pa]", "n_slip_driving": "n_drive", "n_slip_braking": "n_brake",
                 "base_sinkage": "h0 [m]", "slip_coefficient": "c3 [m]"}
        rows = self.rows()
        signals = [(q, label) for q, label in (("drawbar_pull", "rms DP [N]"),
                                               ("torque", "rms T [N m]"),
                                               ("sinkage", "rms h [mm]"))
                   if any(math.isfinite(r.get("rms_" + q, math.nan)) for r in rows)]
        head = (["model", "k"] + [short.get(p, p) for p in names]
                + [label for _, label in signals] + ["LOF p", "AIC", "BIC", "ident", "warn"])
        body = []
        for v, row in zip(self.variants, rows):
            if v.fit is None:
                body.append([row["model"], str(row["k"]), f"not fitted: {v.error}"])
                continue
            cells = [row["model"], str(row["k"])]
            for p in names:
                cells.append(_pm(*row[p]) if p in row else "-")
            cells += [_num(row["rms_" + q]) for q, _ in signals]
            cells += [_p(row["lack_of_fit_p"]), _num(row["aic"], 1), _num(row["bic"], 1),
                      "yes" if row["identifiable"] else "no", str(row["warnings"])]
            body.append(cells)
        widths = [max([len(head[i])] + [len(r[i]) for r in body if len(r) == len(head)])
                  for i in range(len(head))]
        lines = ["  ".join(h.ljust(w) for h, w in zip(head, widths)),
                 "  ".join("-" * w for w in widths)]
        for r in body:
            lines.append("  ".join(c.ljust(w) for c, w in zip(r, widths)) if len(r) == len(head)
                         else "  ".join(r))
        src = {"replicates": "the scatter of the repeated runs",
               "given": "the stated noise",
               "per-variant": "each variant's own RSS/m (one more parameter per signal)"}
        sig = ", ".join(f"{q} {self.sigma[q]:.3g}" for q in self.sigma)
        lines.append(f"AIC, BIC: Gaussian log-likelihood of the {' and '.join(self.signals)} "
                     f"residuals, noise from {src[self.sigma_source]}"
                     + (f" ({sig})" if sig else "") + "; lower is better")
        return "\n".join(lines)

    def as_dict(self) -> dict:
        """JSON-ready summary: the rows, the noise levels, and each fit's summary."""
        return {"rows": self.rows(), "sigma": self.sigma, "sigma_source": self.sigma_source,
                "signals": list(self.signals),
                "fits": [None if v.fit is None else v.fit.as_dict() for v in self.variants]}


def _num(x, digits=3) -> str:
    if not math.isfinite(x):
        return "-"
    return f"{x:.{digits}f}" if digits == 1 else f"{x:.3g}"


def _p(x) -> str:
    return "-" if not math.isfinite(x) else f"{x:.2g}"


def _pm(value, se) -> str:
    return f"{value:.3g}" + (f"+-{se:.2g}" if math.isfinite(se) else "+-?")


def compare_models(data: RigData, wheel: Wheel, soil: Soil, parameters, *, sinkages=None,
                   terms=TERMS, noise=None, bounds=None, residuals=None, starts: int = 4,
                   seed: int = 0, confidence: float = 0.95, slip_tolerance: float = 0.005,
                   progress=None) -> Comparison:
    """Fit ``parameters`` with each sinkage model and each combination of ``terms``.

    Parameters
    ----------
    data, wheel, soil, parameters :
        As for :func:`~tracopt.estimation.fit_soil`; ``parameters`` is the base set
        (h0 and c3 are added for "slip-sinkage", and left out of the others).
    sinkages : sequence of str, optional
        The sinkage models to fit (default: every one the data allow).
    terms : sequence of str
        Optional terms from :data:`TERMS`: "n_slip" (the slopes of n(s) on the sides of
        slip the data cover) and "cohesion"; each variant without, with each and with
        all.
    noise, bounds, residuals, starts, seed, confidence, slip_tolerance :
        As for :func:`~tracopt.estimation.fit_soil`; bounds and residuals of a
        parameter or quantity a variant does not have are left out for it.
    progress : callable, optional
        Called with (index, count, label) before each fit.

    Returns
    -------
    Comparison

    Examples
    --------
    >>> import numpy as np, tracopt
    >>> from tracopt.estimation import rig_data
    >>> wheel, soil = tracopt.Wheel(0.1, 0.1), tracopt.soils.get("dry-sand")
    >>> s = np.repeat([0.1, 0.3, 0.5, 0.7], 2)
    >>> dp = tracopt.wheel_forces(wheel, soil, 0.02, s).drawbar_pull + np.tile([0.1, -0.1], 4)
    >>> cmp = compare_models(rig_data(s, dp, sinkage=np.full(8, 0.02)), wheel,
    ...                      soil.replace(friction_angle=33.0), ["friction_angle"],
    ...                      sinkages=["measured"], terms=["cohesion"], starts=1)
    >>> [v.label for v in cmp.variants], cmp.sigma_source
    (['measured', 'measured + c'], 'replicates')
    """
    if not isinstance(data, RigData):
        raise InputError(f"data must be a RigData (see read_rig_data), got {type(data).__name__}")
    base = check_parameters(parameters, "slip-sinkage")
    for t in terms:
        if t not in TERMS:
            raise InputError(f"unknown term {t!r}; allowed: {', '.join(TERMS)}")
    if sinkages is None:
        sinkages = [m for m in SINKAGE_MODELS if _applicable(data, m)]
    for m in sinkages:
        if m not in SINKAGE_MODELS:
            raise InputError(f"sinkage must be one of {SINKAGE_MODELS}, got {m!r}")
    if not sinkages:
        raise InputError("no sinkage model applies to these data: 'measured' and "
                         "'slip-sinkage' need a sinkage column, 'load' a load column")
    combos = [()]
    for t in terms:
        combos += [c + (t,) for c in combos]
    plans = []
    for m in sinkages:
        for combo in combos:
            params = _variant_parameters(base, m, combo, data)
            if combo and params == _variant_parameters(base, m, (), data):
                continue  # the term is in the base set already, or the data lack its side
            plans.append((m, combo, params))
    sigma, source = _common_sigma(data, wheel, noise, slip_tolerance)
    signals = tuple(q for q in COMMON_SIGNALS if data.available(q))
    variants = []
    for i, (m, combo, params) in enumerate(plans):
        if progress is not None:
            progress(i, len(plans), Variant(m, combo, params).label)
        try:
            fit = fit_soil(data, wheel, soil, params, sinkage=m,
                           bounds=_only(bounds, params), noise=_noise_for(noise, m),
                           residuals=_residuals_for(residuals, m), starts=starts, seed=seed,
                           confidence=confidence, intervals="wald",
                           slip_tolerance=slip_tolerance)
        except TracoptError as exc:
            variants.append(Variant(m, combo, params, error=str(exc).splitlines()[0]))
            continue
        variants.append(_scored(m, combo, params, fit, data, sigma))
    scatter = _scatter(data, wheel, slip_tolerance, ("drawbar_pull", "torque", "sinkage",
                                                      "load"))
    return Comparison(tuple(variants), sigma, source, signals, scatter)


def _applicable(data: RigData, model: str) -> bool:
    need = {"measured": "sinkage", "load": "load", "slip-sinkage": "sinkage"}[model]
    return data.available(need)


def _variant_parameters(base, model, combo, data) -> tuple:
    params = [p for p in base if model == "slip-sinkage"
              or p not in ("base_sinkage", "slip_coefficient")]
    if model == "slip-sinkage":
        params += [p for p in ("base_sinkage", "slip_coefficient") if p not in params]
    if "n_slip" in combo:
        if (data.slip > 0).any() and "n_slip_driving" not in params:
            params.append("n_slip_driving")
        if (data.slip < 0).any() and "n_slip_braking" not in params:
            params.append("n_slip_braking")
    if "cohesion" in combo and "cohesion" not in params:
        params.append("cohesion")
    return tuple(params)


def _only(bounds, params):
    return None if not bounds else {k: v for k, v in bounds.items() if k in params} or None


def _noise_for(noise, model):
    if not isinstance(noise, dict):
        return noise
    return {q: v for q, v in noise.items() if q in ALLOWED_RESIDUALS[model]} or None


def _residuals_for(residuals, model):
    if residuals is None:
        return None
    return [q for q in residuals if q in ALLOWED_RESIDUALS[model]] or None


def _scatter(data, wheel, tolerance, quantities) -> dict:
    """The pooled scatter of the repeated runs of each of ``quantities`` in the data
    (those without replicates left out; none for time samples of runs)."""
    if data.run is not None:
        return {}
    radius = data.radius if data.radius is not None else np.full(len(data), np.nan)
    width = data.width if data.width is not None else np.full(len(data), np.nan)
    r = np.where(np.isnan(radius), wheel.radius, radius)
    b = np.where(np.isnan(width), wheel.width, width)
    keys = [r, b] + ([data.load] if data.load is not None else [])
    groups = replicate_groups(data.slip, keys, tolerance)
    out = {}
    for q in quantities:
        x = getattr(data, q)
        if x is None:
            continue
        ok = np.isfinite(x)
        ss, dof, _ = pure_error(x[ok], groups[ok])
        if dof > 0 and ss > 0:
            out[q] = math.sqrt(ss / dof)
    return out


def _common_sigma(data, wheel, noise, tolerance) -> tuple[dict, str]:
    """The noise level of each common signal for AIC and BIC, and its source."""
    signals = [q for q in COMMON_SIGNALS if data.available(q)]
    if isinstance(noise, dict) and all(q in noise for q in signals):
        return {q: float(noise[q]) for q in signals}, "given"
    scatter = _scatter(data, wheel, tolerance, signals)
    if all(q in scatter for q in signals):
        return scatter, "replicates"
    return {}, "per-variant"


def _scored(model, combo, params, fit: FitResult, data, sigma: dict) -> Variant:
    """The variant with its log-likelihood, AIC and BIC on the common signals."""
    k = len(params)
    loglik, count = 0.0, 0
    for q in COMMON_SIGNALS:
        if q not in fit.residuals:
            continue
        r = fit.residuals[q]
        r = r[np.isfinite(r)]
        if r.size == 0:
            continue
        if sigma:
            s2 = sigma[q] ** 2
        else:
            s2 = float(r @ r) / r.size
            k += 1  # the noise level is estimated by this variant
        loglik += -0.5 * (float(r @ r) / s2 + r.size * math.log(2 * math.pi * s2))
        count += r.size
    aic = 2 * k - 2 * loglik
    bic = k * math.log(count) - 2 * loglik if count else math.nan
    return Variant(model, combo, params, fit, "", aic, bic, loglik, count)


__all__ = ["COMMON_SIGNALS", "TERMS", "Comparison", "Variant", "compare_models"]
