"""Writing ``tracopt report``: compute, draw, judge the claims, then results.json and the page.

:func:`write_report` runs the steps of the report in order — the numbers
(:func:`tracopt.app.report.data.compute`), the figures
(:mod:`tracopt.app.report.figures`), the claims (:func:`tracopt.app.report.claims.evaluate`)
— and writes ``results.json`` (:func:`results`) and ``index.html``
(:func:`tracopt.app.report.page.page`) last, into a temporary folder that replaces the
output folder at the end (:func:`tracopt.common.io.output_folder`): an interrupted or
failed report leaves the previous one as it was.
"""

from __future__ import annotations

import time
from pathlib import Path

from ...common.io import atomic_write_json, atomic_write_text, jsonable, output_folder
from ...common.progress import Progress
from . import claims as rc
from . import data as rd
from . import figures as rf
from .page import fmt, page

__all__ = ["results", "write_report"]


def results(D: dict, rows: list[dict], figures: list[str], timings: dict) -> dict:
    """The content of ``results.json``.

    Parameters
    ----------
    D : dict
        The report data, JSON-ready.
    rows : list of dict
        The claims (:func:`tracopt.app.report.claims.evaluate`).
    figures : list of str
        The figure files written.
    timings : dict
        Seconds per step.

    Returns
    -------
    dict
        Every number of the claims table (``claims``), the prediction coefficient
        ``k_p`` (s = 1, both soils) and its values per definition of the limit and per
        soil (``k_p_per_definition``), the side-by-side limits, the critical load against
        r and b (``critical_load``: per wheel the load, critical slip, sinkage ratio and
        status), the figures, the data of the figures (``data``) and the timings.
    """
    from ...common.version import __version__

    f11 = D["fig11"]
    k_p_table = {k: {"both": f11[k]["k_p"], **f11[k]["per_soil"], "rms": f11[k]["rms"],
                     "max_abs_residual": f11[k]["max_abs_residual"],
                     "residuals": f11[k]["residuals"], "points": f11[k]["points"]}
                 for k in rd.DEFINITIONS}
    return {
        "generated_by": f"tracopt {__version__}",
        "paper": "Nagaoka, Mizukami & Kubota (2012), Prediction of Tractive Limitations of a "
                 "Rigid Wheel on Loose Soil",
        "wheel": {"radius": rd.NOMINAL_WHEEL.radius, "width": rd.NOMINAL_WHEEL.width},
        "soils": rd.soil_table(),
        "k_p": f11["s=1"]["k_p"],
        "k_p_paper": rd.PAPER_K_P,
        "k_p_per_definition": k_p_table,
        "critical_c3": D["fig08"]["critical_c3"],
        "ratio_at_45deg": D["fig03"]["ratio_at_45deg"],
        "claims": rows,
        "side_by_side_limits": D["side_by_side"]["rows"],
        "critical_load": D["critical_load"],
        "figures": figures,
        "data": D,
        "timings": jsonable(timings),
    }


def _summary_lines(out: Path, D: dict, rows: list[dict], figures: list, total: float) -> list:
    n = rc.count_verdicts(rows)
    sbs = {(r["soil"], r["radius"]): r for r in D["side_by_side"]["rows"]}
    f11 = D["fig11"]
    lines = [(f"tracopt report written to {out}/: index.html, results.json and "
              f"{len(figures)} figures ({total:.1f} s)"),
             f"  Fig. 3: h/r at theta_f = 45 deg: {D['fig03']['ratio_at_45deg']:.4f} (paper 0.29)",
             f"  Fig. 8: critical c3* = {D['fig08']['critical_c3']:.5f} m (h0 = 5 mm)"]
    for soil in rd.SOILS:
        r5 = sbs[(soil, 0.5)]
        lines.append(f"  limit at r = 0.5 m, {soil:8s}: h/r = {fmt(r5['s=1']['sinkage_ratio'])} "
                     f"(s = 1), {fmt(r5['all-slip']['sinkage_ratio'])} (all slips, worst s = "
                     f"{fmt(r5['all-slip']['worst_slip'], 3)})")
    nom = D["critical_load"]["nominal"]
    lines.append("  critical load at r = b = 0.1 m, s in [0, 1]: " + ", ".join(
        f"{soil} W* = {fmt(c['load'], 2)} N (critical slip {fmt(c['slip'], 3)})"
        for soil, c in nom.items()))
    for k in rd.DEFINITIONS:
        ps = ", ".join(f"{s} {fmt(v)}" for s, v in f11[k]["per_soil"].items())
        lines.append(f"  k_p ({k}): {fmt(f11[k]['k_p'])} (paper 0.9; {ps}; rms "
                     f"{fmt(f11[k]['rms'], 3)})")
    lines.append(f"  claims: {n[rc.AGREE]} agree, {n[rc.PARTLY]} partly, {n[rc.DISAGREE]} "
                 f"disagree, {n[rc.INCONSISTENT]} inconsistent in the paper")
    for c in rows:
        if c["verdict"] != rc.AGREE:
            lines.append(f"    {c['verdict']:12s} {c['where']}: {c['paper']}")
    return lines


def write_report(out="report", progress: bool | None = None) -> dict:
    """Compute and write the report into ``out``; return a summary dict.

    The analysis of Nagaoka, Mizukami & Kubota (2012) on dry sand and lunar soil (see
    :mod:`tracopt.app.report`): one PNG per figure, four limit surfaces,
    ``results.json`` and ``index.html``. Takes about 10 s with a warm compile cache.

    Parameters
    ----------
    out : str or os.PathLike
        Output folder (created if needed). The report is written into a temporary
        sibling that replaces it at the end: until then ``out`` keeps the previous
        report (:func:`tracopt.common.io.output_folder`).
    progress : bool, optional
        A progress bar on stderr (default: when stderr is a terminal).

    Returns
    -------
    dict
        ``out`` (folder), ``files`` (names written), ``text`` (a short human summary),
        ``k_p``, ``verdicts`` (claim id -> verdict), ``timings`` (seconds).

    Raises
    ------
    tracopt.common.errors.OutputError
        ``out`` cannot be written (a file, an unwritable parent, ...).

    Examples
    --------
    >>> summary = write_report("report", progress=False)  # doctest: +SKIP
    >>> summary["verdicts"]["fig08_critical_c3"]  # doctest: +SKIP
    'agree'
    """
    with output_folder(out) as folder:  # inside tracopt run's own folder: that one
        return _write(folder, Path(out), progress)


def _write(folder: Path, out: Path, progress) -> dict:
    """Compute the report and write its files into ``folder``; ``out`` names it."""
    start = time.perf_counter()
    total = rd.STEPS + rd.N_SURFACES + len(rf.FIGURES)
    with Progress(total, "tracopt report", enabled=progress) as bar:
        D, timings = rd.compute(bar=bar)
        D = jsonable(D)
        t0 = time.perf_counter()
        figures = []
        for key, draw in rf.FIGURES:
            figures.append(draw(D[key], folder))
            bar.update(1)
        for s in D["surfaces"].values():
            figures.append(rf.surface(s, folder, rf.surface_name(s["soil"], s["axis"])))
            bar.update(1)
        timings["figures"] = time.perf_counter() - t0
    rows = jsonable(rc.evaluate(D))
    timings["total"] = time.perf_counter() - start
    content = results(D, rows, figures, timings)
    atomic_write_json(folder / "results.json", content)
    atomic_write_text(folder / "index.html", page(D, rows, figures))
    lines = _summary_lines(out, D, rows, figures, timings["total"])
    return {"out": str(out), "files": ["index.html", "results.json", *figures],
            "text": "\n".join(lines), "k_p": content["k_p"],
            "verdicts": {c["id"]: c["verdict"] for c in rows},
            "timings": content["timings"]}
