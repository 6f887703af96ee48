"""Figures of single-wheel tests and fits (matplotlib's object API, no pyplot).

* :func:`data_figure`: the s–DP, s–T and s–h curves of the data (raw rows, averages of
  repeated runs with their scatter), and the fitted model's prediction;
* :func:`residual_figure`: residuals of a fit against slip, with the +-2 sigma band of
  the weights and the scatter of the repeated runs (group means +- their standard
  deviation);
* :func:`comparison_figure`: the residuals of the variants of a model comparison per
  signal against slip, with the scatter of the repeated runs.

Both return a ``matplotlib.figure.Figure``; save it with
:func:`tracopt.common.io.atomic_savefig`.
"""

from __future__ import annotations

import textwrap

import numpy as np

from .analysis import RunAverages, average_runs
from .parameters import UNITS
from .result import FitResult
from .rigdata import RigData

_PANELS = (("drawbar_pull", "drawbar pull DP [N]"), ("torque", "torque T [N m]"),
           ("sinkage", "sinkage h [mm]"))
_SCALE = {"sinkage": 1e3}


def data_figure(data: RigData, averages: RunAverages | None = None,
                fit: FitResult | None = None, title: str = ""):
    """The data's s–DP, s–T and s–h curves, with averages and the fitted model.

    Examples
    --------
    >>> from tracopt.estimation import rig_data
    >>> fig = data_figure(rig_data([0.1, 0.1, 0.5], [-9.0, -9.4, -0.1],
    ...                            sinkage=[0.02, 0.021, 0.02]))
    >>> [ax.get_ylabel() for ax in fig.axes]
    ['drawbar pull DP [N]', 'torque T [N m]', 'sinkage h [mm]']
    """
    from matplotlib.figure import Figure

    if averages is None:
        averages = average_runs(data)
    fig = Figure(figsize=(13, 4), layout="constrained")
    axs = fig.subplots(1, 3)
    curve = _model_curve(data, fit) if fit is not None else None
    for ax, (name, label) in zip(axs, _PANELS):
        k = _SCALE.get(name, 1.0)
        y = getattr(data, name)
        if y is not None:
            ax.plot(data.slip, k * y, ".", color="0.6", ms=4, label="rows")
        if name in averages.mean:
            ax.errorbar(averages.slip, k * averages.mean[name], yerr=k * averages.std[name],
                        fmt="o", ms=4, capsize=2, color="C0", label="mean +- std of runs")
        if fit is not None:
            ax.plot(fit.slip, k * fit.predicted[name], "x", color="C3", ms=5,
                    label=f"fitted model ({fit.sinkage_model} sinkage)")
            if curve is not None:
                ax.plot(curve["slip"], k * curve[name], "-", color="C3", lw=1)
        if name == "drawbar_pull":
            ax.axhline(0.0, color="k", lw=0.6)
        ax.set_xlabel("slip s [-]")
        ax.set_ylabel(label)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    fig.suptitle(title or f"single-wheel test {data.source}", fontsize=10)
    return fig


def _model_curve(data, fit):
    """The fitted model over the data's slip range (load / slip-sinkage models only)."""
    if fit.sinkage_model == "measured":
        return None
    s = np.linspace(data.slip.min(), data.slip.max(), 81)
    load = None
    if fit.sinkage_model == "load":
        load = float(np.nanmean(data.load))  # the curve at the mean load of the data
    try:
        out = fit.predict(s, load=load)
    except ValueError:  # e.g. a load the fitted soil cannot carry at some slip
        return None
    return {"slip": s, **out}


def residual_figure(fit: FitResult, title: str = ""):
    """Residuals (model - data) of each fitted quantity against slip, +-2 sigma band.

    Examples
    --------
    >>> import tracopt
    >>> from tracopt.estimation import fit_soil, rig_data
    >>> data = rig_data([0.1, 0.3, 0.5, 0.7], [-9.170, -3.802, -0.136, 2.351],
    ...                 sinkage=[0.02] * 4)
    >>> fit = fit_soil(data, tracopt.Wheel(0.1, 0.1), tracopt.soils.get("dry-sand"),
    ...                "friction_angle", starts=1)
    >>> [ax.get_ylabel() for ax in residual_figure(fit).axes]
    ['drawbar pull residual [N]']
    """
    from matplotlib.figure import Figure

    names = list(fit.residuals)
    fig = Figure(figsize=(4.2 * len(names) + 0.5, 3.8), layout="constrained")
    axs = np.atleast_1d(fig.subplots(1, len(names)))
    for ax, q in zip(axs, names):
        k = _SCALE.get(q, 1.0)
        unit = "mm" if q == "sinkage" else UNITS[q]
        source = fit.noise_source.get(q, "")
        ax.axhspan(-2 * k * fit.noise[q], 2 * k * fit.noise[q], color="C0", alpha=0.12,
                   label=f"+-2 sigma ({source})" if source else "+-2 sigma")
        ax.axhline(0.0, color="k", lw=0.6)
        ax.plot(fit.slip, k * fit.residuals[q], "o", ms=3, color="C3", alpha=0.6,
                label="rows")
        if fit.groups is not None:
            _replicate_bars(ax, fit.slip, fit.residuals[q], fit.groups, k)
        ax.set_xlabel("slip s [-]")
        ax.set_ylabel(f"{q.replace('_', ' ')} residual [{unit}]")
        ax.legend(fontsize=7)
    est = ", ".join(f"{p} = {fit.estimate[p]:.4g}" for p in fit.parameters)
    lof = fit.lack_of_fit
    test = (f"; lack of fit p = {lof.p_value:.2g}" if lof is not None and lof.available
            else "")
    width = max(60, int(22 * (4.2 * len(names) + 0.5)))  # characters that fit at 9 pt
    fig.suptitle(title or textwrap.fill(f"residuals of the fit ({est}{test})", width),
                 fontsize=9)
    return fig


def _replicate_bars(ax, slip, residual, groups, k, color="k", label="repeated runs: mean +- std"):
    """Mean +- sample standard deviation of the residuals of each replicate group."""
    xs, ys, es = [], [], []
    for g in np.unique(groups):
        sel = (groups == g) & np.isfinite(residual)
        if sel.sum() < 2:
            continue
        xs.append(float(np.mean(slip[sel])))
        ys.append(k * float(np.mean(residual[sel])))
        es.append(k * float(np.std(residual[sel], ddof=1)))
    if xs:
        ax.errorbar(xs, ys, yerr=es, fmt="s", ms=3, capsize=3, color=color, lw=1,
                    label=label)


def comparison_figure(comparison, title: str = ""):
    """Residuals of each fitted variant of a comparison against slip, per signal (group
    means, lines), with the +-2 std band of the repeated runs' scatter around zero.

    Examples
    --------
    >>> import numpy as np, tracopt
    >>> from tracopt.estimation import rig_data
    >>> from tracopt.estimation.compare import compare_models
    >>> wheel, soil = tracopt.Wheel(0.1, 0.1), tracopt.soils.get("dry-sand")
    >>> s = np.repeat([0.1, 0.3, 0.5, 0.7], 2)
    >>> dp = tracopt.wheel_forces(wheel, soil, 0.02, s).drawbar_pull + np.tile([0.1, -0.1], 4)
    >>> cmp = compare_models(rig_data(s, dp, sinkage=np.full(8, 0.02)), wheel, soil,
    ...                      ["friction_angle"], sinkages=["measured"], terms=[], starts=1)
    >>> [ax.get_ylabel() for ax in comparison_figure(cmp).axes]
    ['drawbar pull residual [N]']
    """
    import matplotlib
    from matplotlib.figure import Figure

    fitted = [v for v in comparison.variants if v.fit is not None]
    names = []
    for v in fitted:
        names += [q for q in v.fit.residuals if q not in names]
    names = names or ["drawbar_pull"]
    fig = Figure(figsize=(4.6 * len(names) + 1.5, 4.0), layout="constrained")
    axs = np.atleast_1d(fig.subplots(1, len(names)))
    cmap = matplotlib.colormaps["viridis"]
    for ax, q in zip(axs, names):
        k = _SCALE.get(q, 1.0)
        unit = "mm" if q == "sinkage" else UNITS[q]
        sd = comparison.scatter.get(q, np.nan)
        if np.isfinite(sd):
            ax.axhspan(-2 * k * sd, 2 * k * sd, color="0.85", label="+-2 std of repeated runs")
        ax.axhline(0.0, color="k", lw=0.6)
        colors = cmap(np.linspace(0.0, 1.0, max(len(fitted), 2)))
        for i, v in enumerate(fitted):
            if q not in v.fit.residuals:
                continue
            f = v.fit
            groups = f.groups if f.groups is not None else np.arange(f.slip.size)
            xs, ys = [], []
            for g in np.unique(groups):
                sel = (groups == g) & np.isfinite(f.residuals[q])
                if sel.any():
                    xs.append(float(np.mean(f.slip[sel])))
                    ys.append(k * float(np.mean(f.residuals[q][sel])))
            order = np.argsort(xs)
            ax.plot(np.array(xs)[order], np.array(ys)[order], "os^vD"[i % 5] + "-", ms=3,
                    lw=1, color=colors[i], label=v.label)
        ax.set_xlabel("slip s [-]")
        ax.set_ylabel(f"{q.replace('_', ' ')} residual [{unit}]")
    handles, labels = axs[0].get_legend_handles_labels()
    if handles:
        fig.legend(handles, labels, loc="outside right upper", fontsize=7)
    fig.suptitle(title or "residuals of the compared models (means of the repeated runs)",
                 fontsize=9)
    return fig
