"""The lightest wheel for a 50 N wheel load on lunar soil, and its trade-off curve.

Minimise the thin-shell aluminium mass m = rho (2 pi r b t_rim + 2 pi r^2 t_side) over
r in [0.05, 0.4] m, b in [0.03, 0.3] m and the operating slip s <= 0.3, with the sinkage
from Fz(h, s) = W, subject to DP >= 0.15 W (the canonical problem of
problems/design-lunar-wheel.toml); then a robust wheel for dry sand and lunar soil with
a 20 % margin to the tractive limit, and the Pareto front mass vs drawbar pull.

Run: ``python examples/design_lunar_wheel.py [OUT_DIR]`` (writes pareto.png there).
"""

import sys
from pathlib import Path

import tracopt
from tracopt.design import DesignSpec, MassModel, design, pareto_front

lunar = tracopt.soils.get("lunar")          # paper, Table 2
spec = DesignSpec(load=50.0, objective="mass", radius=(0.05, 0.4), width=(0.03, 0.3),
                  slip_max=0.3, drawbar_pull_fraction=0.15,
                  mass_model=MassModel(density=2700.0, rim_thickness=0.002,
                                       side_thickness=0.001))
res = design(spec, lunar)
print(res.status, "-", res.message)
if res.ok:
    pt = res.points[0]
    print(f"  r = {res.radius:.4f} m, b = {res.width:.4f} m, mass = {res.mass:.4f} kg, "
          f"s = {pt.slip:.3f}, h = {1e3 * pt.sinkage:.2f} mm, DP = {pt.drawbar_pull:.3f} N, "
          f"T = {pt.torque:.3f} N m")
    print(f"  d(mass)/dW = {res.sensitivities['load']:.3e} kg/N, "
          f"d(mass)/d(DP required) = {res.multipliers['drawbar_pull']:.3e} kg/N")
    c = res.checks["lunar"]
    print(f"  certified tractive limit h/r = {c['limit']:.4f}: margin {c['limit_margin']:.2f}")

# one wheel for both soils of the paper, 20 % below the tractive limit on each
robust = design(spec.replace(limit_margin=0.2), [tracopt.soils.get("dry-sand"), lunar])
print("robust:", robust.status, "-", robust.message)

# a requirement that no wheel in the bounds meets is reported, by name
print("DP >= 0.6 W:", design(spec.replace(drawbar_pull_fraction=0.6), lunar, starts=4).message)

front = pareto_front(spec, lunar, second="drawbar_pull", points=7)
for row in front.rows():
    print(f"  DP >= {row['epsilon']:7.3f} N: mass {row['mass']:.4f} kg "
          f"(r = {row['radius']:.4f}, b = {row['width']:.4f}) {row['status']}")
out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(".")
front.save_png(out / "pareto.png", "lunar soil, W = 50 N",
               requirement=spec.required_drawbar_pull)
print(f"wrote {out / 'pareto.png'}")
