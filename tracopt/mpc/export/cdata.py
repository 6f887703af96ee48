"""The generated part of the exported C controller: CasADi's C code and the constant tables.

* :func:`generate_function`: a ``casadi.Function`` as C99 (``CodeGenerator`` with a header,
  ``casadi_int`` = int, no CasADi runtime, no main), renamed and made warning-free
  (``-Wall -Wextra``: CasADi leaves some work arguments unused), its ``fmax``/``fmin``
  written inline (the same values, without a call into libm); :func:`generate_functions`,
  several functions in one file for a caller that passes every pointer;
* :func:`data_sources`: ``tracopt_mpc_data.h`` / ``.c``, the sizes, the settings and the
  index tables of one step (the OCP's layout :func:`tracopt.mpc.layout.layout`, its
  shift :func:`tracopt.mpc.layout.shift_index`, the variable scales
  :func:`tracopt.mpc.codegen.variable_scale`, the one constraint matrix M of
  :class:`tracopt.mpc.rti.PersistentOSQP` and its gathers from the generated A, G, b,
  h), every soil count and name from :attr:`tracopt.Soil.parameter_names`;
* :func:`soil_documentation`: the soil entries with their units, for the header;
* :func:`scenario_source`: ``demo_scenario.h``, a closed-loop scenario as C constants.
"""

from __future__ import annotations

import os
import re
import tempfile
from pathlib import Path

import casadi as ca

from ...model.soil import Soil
from ..codegen import qp_nonzeros_function, variable_scale
from ..forcetable import GRID, table_layout
from ..layout import NP, NX, PARAMETERS, layout, shift_index
from ..rti import OSQP_OPTIONS, PersistentOSQP

#: A function definition of CasADi's generated C and its parameter list.
_DEFINITION = re.compile(r"^((?:static |CASADI_SYMBOL_EXPORT )?[A-Za-z_][\w ]*?\*?\s*\b\w+)"
                         r"\(([^()]*)\)\s*\{", re.M)


def _void_unused(code: str) -> str:
    """``(void)name;`` for each parameter of each function definition (no unused warning)."""

    def fix(match):
        params = [p.strip() for p in match.group(2).split(",")]
        names = [re.split(r"[\s\*]+", p)[-1] for p in params if p and p != "void"]
        casts = "".join(f" (void){n};" for n in names)
        return f"{match.group(1)}({match.group(2)}) {{{casts}"

    return _DEFINITION.sub(fix, code)


#: CasADi's C99 bodies of casadi_fmax / casadi_fmin (a call into libm each: without
#: -ffinite-math-only the compiler does not inline fmax) and their inline equivalents:
#: the larger (smaller) of x and y, and the number if one of them is NaN (C99 7.12.12).
_FMAX = (("  return fmax(x, y);", "  return (x > y || y != y) ? x : y;  /* fmax(x, y) */"),
         ("  return fmin(x, y);", "  return (x < y || y != y) ? x : y;  /* fmin(x, y) */"))


def _inline_fmax(code: str) -> str:
    """CasADi's ``casadi_fmax``/``casadi_fmin`` without the libm call (same results)."""
    for old, new in _FMAX:
        code = code.replace(old, new)
    return code


def generate_function(fn: ca.Function, name: str, folder: Path) -> tuple:
    """Write ``fn`` as ``<name>.c`` and ``<name>.h`` into ``folder``; (sz_arg, sz_res, sz_iw, sz_w).

    The C function is called ``name`` (a thin wrapper around ``fn``), with CasADi's
    calling convention ``int name(const double** arg, double** res, int* iw, double* w,
    int mem)`` and the work sizes as macros ``<name>_SZ_ARG`` ... in the header.
    """
    return _generate({name: fn}, name, folder, every_pointer=False)[name]


#: CasADi's reads of an input entry and writes of an output entry, each with a test for
#: a null pointer (CasADi's "input absent: zeros" and "output not wanted").
_NULL_READ = re.compile(r"\barg\[(\d+)\]\? arg\[\1\]\[(\d+)\] : 0")
_NULL_WRITE = re.compile(r"\bif \(res\[(\d+)\]!=0\) (res\[\1\]\[\d+\]=\w+;)")


def _no_null_tests(code: str) -> str:
    """``code`` without the null-pointer tests of single entries (every pointer given)."""
    return _NULL_WRITE.sub(r"\2", _NULL_READ.sub(r"arg[\1][\2]", code))


def generate_functions(fns: dict, name: str, folder: Path) -> dict:
    """Write the functions ``fns`` ({C name: casadi.Function}) as one ``<name>.c`` / ``.h``.

    As :func:`generate_function` (each function renamed to its key, a header with the
    work sizes ``<key>_SZ_ARG`` ...), but for a caller that passes every input and every
    output: the generated code's tests for null input and output pointers are left out
    (a comment at the top of the file says so). Returns {key: (sz_arg, sz_res, sz_iw,
    sz_w)}.
    """
    return _generate(fns, name, folder, every_pointer=True)


def _generate(fns: dict, name: str, folder: Path, every_pointer: bool) -> dict:
    """The functions ``fns`` as ``<name>.c`` / ``.h`` (see :func:`generate_functions`)."""
    sizes = {}
    with tempfile.TemporaryDirectory() as tmp:
        gen = ca.CodeGenerator(f"{name}.c", {"with_header": True, "casadi_int": "int",
                                             "casadi_real": "double"})
        for key, fn in fns.items():
            sym = fn.mx_in() if fn.is_a("MXFunction") else fn.sx_in()
            renamed = ca.Function(key, sym, fn.call(sym), fn.name_in(), fn.name_out())
            gen.add(renamed)
            sizes[key] = (renamed.sz_arg(), renamed.sz_res(), renamed.sz_iw(), renamed.sz_w())
        gen.generate(f"{tmp}{os.sep}")
        code = _inline_fmax(_void_unused((Path(tmp) / f"{name}.c").read_text()))
        header = (Path(tmp) / f"{name}.h").read_text()
    if every_pointer:
        code = ("/* tracopt: the functions of this file need every input and every output "
                "pointer (no NULL: CasADi's tests for them are left out). */\n"
                + _no_null_tests(code))
    (folder / f"{name}.c").write_text(code)
    (folder / f"{name}.h").write_text(header)
    return sizes


def _soil_units() -> dict:
    """{parameter: unit of its entry of the parameter vector}, from the Soil docstring.

    The units of the numpydoc Parameters of :class:`tracopt.Soil` (``name : float
    [unit]``); the vector is SI, so an angle in degrees there is in radians here.
    """
    units = {}
    for names, unit in re.findall(r"^\s{4}([\w, ]+) : \w+ \[([^\]]*)\]", Soil.__doc__ or "",
                                  re.M):
        for name in names.split(","):
            units[name.strip()] = "rad" if unit.strip() == "deg" else unit.strip()
    return units


def soil_documentation() -> list:
    """(index, name, unit) of each entry of the soil vector (:attr:`tracopt.Soil.parameter_names`).

    Examples
    --------
    >>> soil_documentation()[:2]
    [(0, 'n', '-'), (1, 'k_c', 'N/m^(n+1)')]
    """
    units = _soil_units()
    return [(i, name, units.get(name, "see tracopt.Soil"))
            for i, name in enumerate(Soil.parameter_names)]


def _c_array(ctype: str, name: str, values) -> tuple:
    """(declaration, definition) of a constant C array."""
    values = list(values)
    if ctype == "double":
        text = ", ".join(repr(float(v)) for v in values)
    else:
        text = ", ".join(str(int(v)) for v in values)
    lines, line = [], "  "
    for item in text.split(", "):
        if len(line) + len(item) > 96:
            lines.append(line.rstrip())
            line = "  "
        line += item + ", "
    lines.append(line.rstrip().rstrip(","))
    body = "\n".join(lines)
    return (f"extern const {ctype} {name}[{len(values)}];",
            f"const {ctype} {name}[{len(values)}] = {{\n{body}\n}};")


def data_sources(settings, soil: Soil) -> tuple:
    """(tracopt_mpc_data.h, tracopt_mpc_data.c) of ``settings``; ``soil`` documents the export.

    The sizes of the OCP and of its QP, the layout of p, the constants of a step (torque
    bounds, rate bound, control period) and the index tables of one step.
    """
    st, dyn = settings, settings.dynamics
    fn = qp_nonzeros_function(st)
    names = fn.name_out()
    sparsity = {k: fn.sparsity_out(names.index(k)) for k in ("P", "G", "A")}
    qp = PersistentOSQP(st, sparsity, OSQP_OPTIONS)
    lay = layout(st)
    table = st.prediction_forces == "table"
    n_soil = len(Soil.parameter_names)
    P = sparsity["P"]
    m = qp.matrix
    macros = {
        "N": (st.horizon, "horizon: shooting intervals"),
        "NX": (NX, "states (v [m/s], omega [rad/s], h [m])"),
        "NW": (lay.n_w, "decision vector w (x_0, u_0, ..., x_{N-1}, u_{N-1}, x_N, slacks)"),
        "NP": (NP, "OCP parameter vector p"),
        "N_SOIL": (n_soil, "soil parameters (tracopt.Soil.parameter_names)"),
        "NXALL": (lay.x.size, "states in w"),
        "NE": (lay.e.size, "slacks in w"),
        "NB": (lay.eq.size, "equality rows of the QP (initial state, gaps)"),
        "NH": (sparsity["G"].size1(), "rows of G (inequalities as generated)"),
        "NM": (m.shape[0], "rows of M (the QP as l <= M z <= u)"),
        "NNZ_P": (P.nnz(), "nonzeros of P (upper triangle)"),
        "NNZ_A": (sparsity["A"].nnz(), "nonzeros of A"),
        "NNZ_G": (sparsity["G"].nnz(), "nonzeros of G"),
        "NNZ_M": (m.nnz, "nonzeros of M"),
        "U0_INDEX": (int(lay.u[0]), "index of u_0 in w"),
        "U1_INDEX": (int(lay.u[1]) if st.horizon > 1 else int(lay.u[0]), "index of u_1 in w"),
        "TABLE": (int(table), "1: tabulated prediction forces (tracopt_mpc_set_soil builds "
                              "the table)"),
        "NTAB": (table_layout(dyn).size if table else 0, "entries of the force table"),
        "TABLE_NODES": (GRID[0] * GRID[1] if table else 0, "nodes of the force table"),
    }
    for key, value in (("STATE", PARAMETERS.state.start), ("TORQUE", PARAMETERS.torque),
                       ("SPEED_REFERENCE", PARAMETERS.speed_reference),
                       ("EXTERNAL_FORCE", PARAMETERS.external_force),
                       ("SOIL", PARAMETERS.soil.start), ("BOUND", PARAMETERS.bound)):
        macros[f"P_{key}"] = (int(value), f"index of {key.lower()} in p")
    for i, name, unit in soil_documentation():
        macros[f"SOIL_{name.upper()}"] = (i, f"{name} [{unit}]")
    reals = {
        "DT": (st.dt, "control period and shooting interval [s]"),
        "TORQUE_MIN": (st.torque_min, "torque bounds [N m]"),
        "TORQUE_MAX": (st.torque_max, ""),
        "MAX_STEP": (st.max_step, "largest torque change per interval du_max dt [N m]"),
        "RADIUS": (dyn.radius, "wheel radius r [m]"),
        "WIDTH": (dyn.wheel.width, "wheel width b [m]"),
        "MARGIN": (st.margin, "sinkage margin of the bound (1 - margin) limit [-]"),
    }
    tables = [
        ("int", "tracopt_mpc_w_shift", shift_index(st)),
        ("int", "tracopt_mpc_x_index", lay.x.ravel()),
        ("int", "tracopt_mpc_u_index", lay.u),
        ("int", "tracopt_mpc_e_index", lay.e.ravel()),
        ("double", "tracopt_mpc_scale", variable_scale(st)),
        ("int", "tracopt_mpc_m_perm", qp.permutation),
        ("int", "tracopt_mpc_i_u", qp.i_u),
        ("int", "tracopt_mpc_i_l", qp.i_l),
        ("double", "tracopt_mpc_sign_l", qp.sign_l),
        ("int", "tracopt_mpc_m_colptr", m.indptr),
        ("int", "tracopt_mpc_m_rowind", m.indices),
        ("int", "tracopt_mpc_p_colptr", P.colind()),
        ("int", "tracopt_mpc_p_rowind", P.row()),
        ("double", "tracopt_mpc_export_soil", soil.parameter_vector()),
    ]
    arrays = [_c_array(*t) for t in tables]
    settings_doc = "\n".join(f" *   {line}" for line in _wrap(repr(st), 86))
    head = [
        "/* tracopt_mpc_data.h: sizes, settings and index tables of the exported controller.",
        " * Generated by tracopt.mpc.export_c; do not edit (export again instead).",
        " *",
        " * Compiled in (export again to change them): the OCP settings",
        settings_doc,
        " * Run time: the soil (tracopt_mpc_set_soil), v_ref, F_ext and the bound",
        " * (tracopt_mpc_params).",
        " *",
        f" * tracopt_mpc_export_soil: the soil the export was made with ({soil.name or 'unnamed'}),",
        " * in the order of TRACOPT_MPC_SOIL_* (SI, friction angle in rad).",
        " */",
        "#ifndef TRACOPT_MPC_DATA_H", "#define TRACOPT_MPC_DATA_H", "",
    ]
    for key, (value, doc) in macros.items():
        head.append(f"#define TRACOPT_MPC_{key} {value}" + (f"  /* {doc} */" if doc else ""))
    for key, (value, doc) in reals.items():
        head.append(f"#define TRACOPT_MPC_{key} {float(value)!r}" + (f"  /* {doc} */" if doc else ""))
    head += ["", "/* index tables of a step (tracopt_mpc_data.c) */"]
    head += [decl for decl, _ in arrays]
    head += ["", "#endif", ""]
    body = ["/* tracopt_mpc_data.c: the constant tables of tracopt_mpc_data.h (generated). */",
            '#include "tracopt_mpc_data.h"', ""] + [d + "\n" for _, d in arrays]
    return "\n".join(head), "\n".join(body)


def _wrap(text: str, width: int) -> list:
    """``text`` cut into lines of at most ``width`` characters at ", "."""
    lines, line = [], ""
    for part in text.split(", "):
        if line and len(line) + len(part) + 2 > width:
            lines.append(line + ",")
            line = part
        else:
            line = f"{line}, {part}" if line else part
    return lines + [line]


def scenario_source(settings, scenario, title: str) -> str:
    """``demo_scenario.h``: ``scenario`` as C constants for the demo.

    As :func:`tracopt.mpc.simulate`: the initial state and input
    (:func:`tracopt.mpc.simulate.initial_state`, :func:`~tracopt.mpc.simulate.initial_torque`),
    the schedules of F_ext and of the soil, per soil the model's bound (1 - margin)
    limit and the plant's limit (:func:`tracopt.mpc.simulate.sinkage_limit`: IPOPT,
    here, once per soil; the controller gets the bound as a run-time parameter).
    """
    from ..simulate import initial_state, initial_torque, sinkage_limit

    dyn = settings.dynamics
    soils = [(0.0, scenario.soil)] + list(scenario.soil_changes)
    x0 = initial_state(settings, scenario)
    steps = round(scenario.duration / settings.dt)

    def arr(values):
        return "{" + ", ".join(repr(float(v)) for v in values) + "}"

    def mat(rows):
        return "{" + ", ".join(arr(r) for r in rows) + "}"

    model = [s for _, s in soils]
    plant = [scenario.plant_soil(s) for s in model]
    title = title.replace("\\", "/").replace('"', "'")
    lines = [
        "/* demo_scenario.h: the closed loop of the demo (generated by tracopt.mpc.export_c). */",
        "#ifndef DEMO_SCENARIO_H", "#define DEMO_SCENARIO_H", '#include "tracopt_mpc_data.h"',
        f'#define DEMO_TITLE "{title}"',
        f"#define DEMO_STEPS {steps}",
        f"#define DEMO_SPEED_REFERENCE {float(scenario.speed_reference)!r}",
        f"#define DEMO_STUCK_SPEED {float(scenario.stuck_speed)!r}",
        f"#define DEMO_INFORMED {int(scenario.informed)}",
        f"static const double demo_x0[3] = {arr(x0)};",
        f"#define DEMO_U0 {initial_torque(settings, scenario)!r}",
        f"#define DEMO_N_FORCES {len(scenario.external_force)}",
        "static const double demo_force_time[DEMO_N_FORCES] = "
        f"{arr(t for t, _ in scenario.external_force)};",
        "static const double demo_force[DEMO_N_FORCES] = "
        f"{arr(f for _, f in scenario.external_force)};",
        f"#define DEMO_N_SOILS {len(soils)}",
        f"static const double demo_soil_time[DEMO_N_SOILS] = {arr(t for t, _ in soils)};",
        "static const double demo_model_soil[DEMO_N_SOILS][TRACOPT_MPC_N_SOIL] = "
        f"{mat(s.parameter_vector() for s in model)};",
        "static const double demo_plant_soil[DEMO_N_SOILS][TRACOPT_MPC_N_SOIL] = "
        f"{mat(s.parameter_vector() for s in plant)};",
        "static const double demo_bound[DEMO_N_SOILS] = "
        f"{arr((1.0 - settings.margin) * sinkage_limit(dyn.wheel, s) for s in model)};",
        "static const double demo_limit[DEMO_N_SOILS] = "
        f"{arr(sinkage_limit(dyn.wheel, s) for s in plant)};",
        "#endif", "",
    ]
    return "\n".join(lines)

