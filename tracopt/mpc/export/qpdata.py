"""The QP data of the exported controller with tabulated forces: generated stages, a C driver.

:func:`tracopt.mpc.codegen.qp_nonzeros_function` with ``prediction_forces="table"`` (what
the Python RTI evaluates) is an MX graph: per interval and RK4 stage a gather of the
cell's 16 numbers per force from the table (CasADi's checked parametric indexing) and
an SX stage in which CasADi's AD differentiates the bicubic polynomial of the forces
along with the model. The exported controller computes the same QP data in a cheaper
order (``csrc/tracopt_mpc_qpdata_table.c``, measured: 180 k instructions a step at N =
20 before, docs/mpc.md):

* the forces and their derivatives in the node units (X, Y) of the table, (F, dF/dX,
  dF/dY), by a hand-written evaluation of the spline's bicubic Hermite form in C (the
  formula of :mod:`tracopt.mpc.forcetable`: the same cell, the same 16 numbers, the same
  basis), with direct indexing into the table;
* per RK4 stage one generated SX function (:func:`stage_functions`): the model rates
  (:func:`tracopt.mpc.dynamics.rates`) given the forces, their Jacobian by the chain
  rule through the forces, dxdot/d(x, u) + dxdot/dF [dF/dX dF/dY] d(X, Y)/dx (the
  derivatives of (X, Y) by CasADi's AD of :func:`tracopt.mpc.forcetable` 's node units,
  clamps included), the sensitivity product of the variational RK4 scheme, and the node
  units of the next stage's argument (the last stage: the interval's end and its
  Jacobians A, B);
* the model-free assembly :func:`tracopt.mpc.codegen.qp_assembly_function` as before.

Mathematically the same function as the Python RTI's (the chain rule instead of AD
through the polynomial); the values agree to rounding (tests/test_mpc_export.py).
"""

from __future__ import annotations

import casadi as ca

from ..codegen import qp_assembly_function, qp_nonzeros_function
from ..dynamics import rates
from ..forcetable import KINDS, _state_units, table_layout
from ..integrator import rk4
from ..layout import NX, PARAMETERS, layout

#: The C driver of the table-mode QP data (package data, copied as tracopt_mpc_qpdata.c).
DRIVER = "tracopt_mpc_qpdata_table.c"
#: The generated functions' C file (without .c/.h).
STAGES = "tracopt_mpc_qpstages"
_PREFIX = "tracopt_mpc_qps_"


def _recorded_rk4(settings, K):
    """(x, stage arguments, result) of the variational RK4 of one interval with rates K.

    :func:`tracopt.mpc.integrator.rk4` on Z = (x, S), S = dx/d(x, u), with the rates of
    stage i read from the columns (NX + 2) i ... of the symbol K (the scheme is rk4's).
    """
    x = ca.SX.sym("x", NX)
    z0 = ca.horzcat(x, ca.DM.eye(NX), ca.DM.zeros(NX, 1))
    args = []

    def record(z):
        i = len(args)
        args.append(z)
        return K[:, (NX + 2) * i:(NX + 2) * (i + 1)]

    z = rk4(record, z0, settings.dt, settings.substeps)
    return x, args, z


def stage_functions(settings) -> dict:
    """{C name: function} of the table-mode QP data, in calling order.

    ``..._locate``: x -> (X, Y), the node units of the forces at the interval's start;
    ``..._stage<i>`` (i < n_stages - 1): (x, K, u, f_ext, ff) -> (k_i, (X, Y) of stage i + 1);
    the last stage: (x, K, u, f_ext, ff) -> (x_next, A, B). K (NX x (NX + 2) n_stages)
    holds the stages' rates k_i = (f, J [S_i; du/d(x, u)]), ff = (F, dF/dX, dF/dY),
    one entry a force each (the forces of :attr:`tracopt.mpc.forcetable.TableLayout.forces`);
    ``..._assemble``: :func:`tracopt.mpc.codegen.qp_assembly_function`.
    """
    dyn = settings.dynamics
    lay = table_layout(dyn)
    nf = len(lay.forces)
    n_stages = 4 * settings.substeps
    K = ca.SX.sym("K", NX, (NX + 2) * n_stages)
    x, args, zn = _recorded_rk4(settings, K)
    if len(args) != n_stages:  # rk4's scheme has four stages a step
        raise AssertionError(f"{len(args)} RK4 stages, expected {n_stages}")
    u, fe, ff = ca.SX.sym("u"), ca.SX.sym("f_ext"), ca.SX.sym("ff", 3 * nf)
    zs, fs = ca.SX.sym("z", NX), ca.SX.sym("F", nf)
    forces = tuple(fs[i] for i in range(nf)) + (0.0,) * (3 - nf)
    xdot = rates(dyn, zs, u, fe, forces)
    xy = ca.vertcat(*_state_units(dyn, zs))
    dF = ca.horzcat(ff[nf:2 * nf], ff[2 * nf:])  # dF/d(X, Y), nf x 2
    jac = (ca.jacobian(xdot, ca.vertcat(zs, u))
           + ca.horzcat(ca.mtimes([ca.jacobian(xdot, fs), dF, ca.jacobian(xy, zs)]),
                        ca.DM.zeros(NX, 1)))
    rates_jac = ca.Function("rates_jac", [zs, u, fe, fs, ff], [xdot, jac])
    du = ca.DM([[0.0] * NX + [1.0]])
    fns = {f"{_PREFIX}locate": ca.Function(
        f"{_PREFIX}locate", [x], [ca.densify(ca.vertcat(*_state_units(dyn, x)))], ["x"], ["xy"])}
    names_in = ["x", "K", "u", "f_ext", "ff"]
    for i, zi in enumerate(args):
        kz, jz = rates_jac(zi[:, 0], u, fe, ff[:nf], ff)
        k = ca.horzcat(kz, ca.mtimes(jz, ca.vertcat(zi[:, 1:], du)))
        block = K[:, (NX + 2) * i:(NX + 2) * (i + 1)]
        if i + 1 < n_stages:
            nxt = ca.substitute(args[i + 1], block, k)
            outs, names_out = [k, ca.vertcat(*_state_units(dyn, nxt[:, 0]))], ["k", "xy"]
        else:
            zf = ca.substitute(zn, block, k)
            outs, names_out = [zf[:, 0], zf[:, 1:1 + NX], zf[:, 1 + NX]], ["xf", "A", "B"]
        fns[f"{_PREFIX}stage{i}"] = ca.Function(  # dense outputs: the driver's arrays
            f"{_PREFIX}stage{i}", [x, K, u, fe, ff], [ca.densify(o) for o in ca.cse(outs)],
            names_in, names_out)
    assemble = qp_assembly_function(settings)
    reference = qp_nonzeros_function(settings)
    for i in range(assemble.n_out()):  # the sparsity of the QP data the step expects
        if assemble.sparsity_out(i) != reference.sparsity_out(i):
            raise AssertionError(f"output {assemble.name_out(i)}: sparsity differs")
    fns[f"{_PREFIX}assemble"] = assemble
    return fns


def driver_header(settings, sizes: dict) -> str:
    """``tracopt_mpc_qpdata.h`` of the table mode: the driver's API, sizes and constants.

    ``sizes``: {name: (sz_arg, sz_res, sz_iw, sz_w)} of the generated functions
    (:func:`tracopt.mpc.export.cdata.generate_functions`).
    """
    dyn, n = settings.dynamics, settings.horizon
    lay = table_layout(dyn)
    nf, n_stages = len(lay.forces), 4 * settings.substeps
    stage_names = list(sizes)
    arg = max(s[0] for s in sizes.values())
    res = max(s[1] for s in sizes.values())
    iw = max(s[2] for s in sizes.values())
    w = max(s[3] for s in sizes.values())
    own = (NX + 9 + NX) * n + NX * (NX + 2) * n_stages + 3 * nf + 2 + NX
    offsets = [lay.offset(f, k) for f in lay.forces for k in KINDS]
    if offsets != [b * lay.block for b in range(len(offsets))]:
        raise AssertionError("table layout: blocks of n_angle n_slip by force and kind")
    lines = [
        "/* tracopt_mpc_qpdata.h: the QP data of a step, table forces (generated by",
        " * tracopt.mpc.export_c; the driver tracopt_mpc_qpdata.c, the generated stages",
        f" * {STAGES}.c). */",
        "#ifndef TRACOPT_MPC_QPDATA_H", "#define TRACOPT_MPC_QPDATA_H",
        f'#include "{STAGES}.h"', "",
        "/* (w, p, tab) -> (P, q, G, h, A, b): CasADi's calling convention and sparsity, as",
        " * tracopt.mpc.codegen.qp_nonzeros_function(settings) (table mode), but with the",
        " * table tab in the order of tracopt_mpc_qpdata_layout; 0 ok, 1 failed */",
        "int tracopt_mpc_qpdata(const double **arg, double **res, int *iw, double *w, int mem);",
        "/* out: the table tab of tracopt_mpc_table (by force, kind, node:",
        " * tracopt.mpc.forcetable.TableLayout) in the driver's order, the 4 TRACOPT_QPD_NF",
        " * numbers of a node together: out[(4 node + kind) NF + force]; both",
        f" * {lay.size} entries */",
        "void tracopt_mpc_qpdata_layout(const double *tab, double *out);",
        "#define tracopt_mpc_qpdata_SZ_ARG 3",
        "#define tracopt_mpc_qpdata_SZ_RES 6",
        f"#define tracopt_mpc_qpdata_SZ_IW {iw}",
        f"#define tracopt_mpc_qpdata_SZ_W {own + w}",
        "",
        "/* the driver's constants */",
        f"#define TRACOPT_QPD_N {n}  /* intervals */",
        f"#define TRACOPT_QPD_NST {n_stages}  /* RK4 stages an interval */",
        f"#define TRACOPT_QPD_NF {nf}  /* tabulated forces */",
        f"#define TRACOPT_QPD_NA {lay.n_angle}  /* table nodes in theta_f */",
        f"#define TRACOPT_QPD_NS {lay.n_slip}  /* table nodes in s */",
        f"#define TRACOPT_QPD_DTH {float(lay.angle[1] - lay.angle[0])!r}  /* node step [rad] */",
        f"#define TRACOPT_QPD_DS {float(lay.slip[1] - lay.slip[0])!r}  /* node step in s */",
        f"#define TRACOPT_QPD_P_FEXT {int(PARAMETERS.external_force)}  /* F_ext in p */",
        f"#define TRACOPT_QPD_SZ_ARG {arg}",
        f"#define TRACOPT_QPD_SZ_RES {res}",
        f"#define TRACOPT_QPD_SZ_W {w}",
        f"#define TRACOPT_QPD_LOCATE {stage_names[0]}",
        "/* stage i < NST - 1 (a conditional chain: no table of function pointers) */",
        "#define TRACOPT_QPD_STAGE(i, a, r, iw, w) \\",
        "  (" + " : ".join(f"(i) == {i} ? {f}(a, r, iw, w, 0)"
                         for i, f in enumerate(stage_names[1:n_stages - 1]))
        + (" : " if n_stages > 2 else "") + f"{stage_names[n_stages - 1]}(a, r, iw, w, 0))",
        f"#define TRACOPT_QPD_LAST {stage_names[n_stages]}",
        f"#define TRACOPT_QPD_ASSEMBLE {stage_names[n_stages + 1]}",
        "", "#endif", "",
    ]
    if len(layout(settings).u) != n:
        raise AssertionError("one torque an interval")
    return "\n".join(lines)
