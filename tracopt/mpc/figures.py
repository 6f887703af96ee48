"""Figures of closed-loop runs (matplotlib object API, no pyplot)."""

from __future__ import annotations


def closed_loop_figure(results, title: str = ""):
    """v, omega, s, h/r with the limit and the bound, and u over time, one line a controller.

    Parameters
    ----------
    results : sequence of ClosedLoopResult
    title : str

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    Not run here (the closed loop compiles the plant's force model on first use):

    >>> import tracopt
    >>> from tracopt.mpc import ConstantTorque, OCPSettings, Scenario, simulate
    >>> run = simulate(ConstantTorque(OCPSettings(), 12.0),
    ...                Scenario(tracopt.soils.get("lunar")))  # doctest: +SKIP
    >>> closed_loop_figure([run], "constant torque").savefig("loop.png")  # doctest: +SKIP
    """
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 9), layout="constrained")
    axs = fig.subplots(3, 2, sharex=True).ravel()
    panels = [("speed", "speed v [m/s]"), ("angular_speed", "angular speed ω [rad/s]"),
              ("slip", "slip s [-]"), ("sinkage_ratio", "sinkage ratio h/r [-]")]
    for res in results:
        for ax, (attr, _) in zip(axs, panels):
            ax.plot(res.time, getattr(res, attr), label=res.controller)
        axs[4].step(res.time[:-1], res.torque, where="post", label=res.controller)
    ref = results[0]
    axs[3].step(ref.time[:-1], ref.limit, "k--", where="post", lw=1, label="tractive limit")
    axs[3].step(ref.time[:-1], ref.bound, "k:", where="post", lw=1, label="(1 - margin) limit")
    axs[5].step(ref.time[:-1], ref.external_force, "k", where="post")
    axs[5].set_ylabel("external force F_ext [N]")
    for ax, (_, label) in zip(axs, panels):
        ax.set_ylabel(label)
    axs[4].set_ylabel("torque u [N m]")
    for ax in axs[4:]:
        ax.set_xlabel("time t [s]")
    axs[0].legend(fontsize=8)
    axs[3].legend(fontsize=8)
    fig.suptitle(title or "closed loop")
    return fig


def estimation_figure(results, title: str = ""):
    """Online estimates with their two-sigma bands against the truth; h/r with the limits.

    One panel per estimated parameter (the plant's true value, and each adaptive
    controller's estimate with its +-2 sigma band), and a last panel with each
    controller's h/r, the true soil's tractive limit and the estimated limit
    (the interpolated limit at the estimate) and the bound given to the OCP.

    Parameters
    ----------
    results : sequence of ClosedLoopResult
        Runs of adaptive controllers (``estimation`` not None), same scenario.
    title : str

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.figure import Figure

    runs = [r for r in results if r.estimation is not None]
    if not runs:
        raise ValueError("estimation_figure needs runs of adaptive controllers")
    names = runs[0].estimation.parameters
    units = {"friction_angle": "friction angle φ [deg]",
             "shear_deformation_modulus": "shear deformation modulus K [m]",
             "cohesion": "cohesion c [Pa]", "k_phi": "k_φ [N/m^(n+2)]", "k_c": "k_c [N/m^(n+1)]",
             "n": "n [-]"}
    fig = Figure(figsize=(10, 2.6 * (len(names) + 1)), layout="constrained")
    axs = fig.subplots(len(names) + 1, 1, sharex=True)
    colors = ("tab:blue", "tab:orange", "tab:green", "tab:red")
    for j, name in enumerate(names):
        ax = axs[j]
        ref = runs[0].estimation
        ax.step(ref.time, ref.truth[:, j], "k", where="post", lw=1.5, label="truth")
        for c, r in zip(colors, runs):
            e = r.estimation
            ax.plot(e.time, e.values[:, j], color=c, label=r.controller)
            ax.fill_between(e.time, e.lower[:, j], e.upper[:, j], color=c, alpha=0.2, lw=0,
                            label=f"{r.controller} ±2σ")
        ax.set_ylabel(units.get(name, name))
        if name in ("shear_deformation_modulus", "k_phi", "k_c"):
            ax.set_yscale("log")
    axs[0].legend(fontsize=8, ncol=2)
    ax = axs[-1]
    ref = runs[0]
    ax.step(ref.time[1:], ref.true_limit, "k--", where="pre", lw=1.2, label="true limit")
    for c, r in zip(colors, runs):
        e = r.estimation
        ax.plot(r.time, r.sinkage_ratio, color=c, label=f"{r.controller} h/r")
        ax.step(e.time, e.limit, ":", color=c, where="post", label=f"{r.controller} est. limit")
        ax.step(e.time, e.bound, "-", color=c, where="post", lw=0.6, alpha=0.7,
                label=f"{r.controller} bound")
    ax.set_ylabel("sinkage ratio h/r [-]")
    ax.set_xlabel("time t [s]")
    ax.legend(fontsize=8, ncol=2)
    fig.suptitle(title or "online soil estimation")
    return fig
