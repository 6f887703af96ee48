"""The stuck-risk scenario with the public API: constant torque digs in, the MPC does not."""

import tracopt
from tracopt.mpc import RTI, ConstantTorque, OCPSettings, Scenario, simulate

settings = OCPSettings(horizon=20, dt=0.1, margin=0.1)  # lunar-soil slip-sinkage defaults
scenario = Scenario(tracopt.soils.get("lunar"), duration=6.0, speed_reference=0.1,
                    external_force=((0.0, 3.0),), initial_slip=0.2)
for controller in (ConstantTorque(settings, 12.0), RTI(settings)):
    run = simulate(controller, scenario)
    m = run.metrics()
    print(f"{run.controller:>8}: stuck={m['stuck']}, max h/r={m['max_sinkage_ratio']:.3f} "
          f"(limit {m['sinkage_ratio_limit']:.3f}), distance={m['distance']:.2f} m, "
          f"median step {m['solve_time_ms']['median']:.2f} ms")
