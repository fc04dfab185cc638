"""The designed controller as C99: one header, one source file, no dynamic memory, only ``<math.h>``.

:func:`c_sources` prints a :class:`~ehss_design.export.program.ControllerProgram`
as ``<name>_controller.h`` and ``<name>_controller.c`` (``cfo`` below)::

    cfo_state s;
    cfo_init(&s);
    /* every Ts: */
    u = cfo_step(&s, y, r);      /* y = {x1, x2, x3}, r = {x_d, dx_d, ddx_d, dddx_d} */
    f_hat = cfo_estimate(&s);

The arithmetic type is ``cfo_real``: ``double``, or ``float`` with
``precision="float"`` (then every constant carries the ``f`` suffix and the
math functions are the float ones, ``sinf``...). The gains are ``static
const`` constants (``cfo_gains()`` copies them out); the output expression is
the controller's sympy trace with the numbers substituted, printed by sympy's
C99 printer after common-subexpression elimination; ``Ad``, ``Bd`` are
unrolled with zero terms skipped. Saturation and the conditional-integration
anti-windup are those of :meth:`ehss_design.design.discrete.DiscreteController.step`.
The files compile warning-free with ``cc -std=c99 -Wall -Wextra -Werror -pedantic``.
"""

import numpy as np
from sympy.codegen.ast import float32, real
from sympy.printing.c import C99CodePrinter

from ehss_design.export import text
from ehss_design.export.program import MEASUREMENT_NAMES, REFERENCE_NAMES, float32 as to_float32
from ehss_design.model.parameters import check_choice

__all__ = ["c_sources", "file_names", "c_number", "CPrinter", "PRECISIONS"]

PRECISIONS = ("double", "float")


def c_number(value: float, single: bool) -> str:
    """A C floating constant of ``value``: exact for double (``repr``), the nearest float with ``f`` otherwise."""
    if single:
        s = str(np.float32(to_float32(value)))
    else:
        s = repr(float(value))
    if not any(ch in s for ch in ".e"):
        s += ".0"
    return s + ("f" if single else "")


class CPrinter(C99CodePrinter):
    """sympy's C99 printer: exact double constants (or ``f``-suffixed floats), no ``M_PI``-style macros."""

    def __init__(self, precision: str = "double"):
        settings = {"math_macros": {}, "strict": True}
        if precision == "float":
            settings["type_aliases"] = {real: float32}
        super().__init__(settings)
        self._single = precision == "float"

    def _get_literal_suffix(self, type_):
        return "f" if self._single else ""

    def _print_Float(self, flt):
        return c_number(float(flt), self._single)

    def _print_Rational(self, expr):
        return c_number(float(expr), self._single)


def file_names(program) -> tuple:
    """The header's and the source's file names of ``program``: ``(NAME_controller.h, NAME_controller.c)``."""
    stem = f"{program.controller}_controller"
    return f"{stem}.h", f"{stem}.c"


def _comment(lines) -> str:
    safe = [line.replace("*/", "* /").replace("/*", "/ *") for line in lines]
    return "/*\n" + "\n".join(f" * {line}".rstrip() for line in safe) + "\n */"


def _print(printer, expr) -> str:
    return text.print_expression(printer, expr, "C")


def _used_states(program) -> set:
    used = set()
    exprs = [e for _, e in program.output_temps] + [program.u_raw, program.f_hat] + \
        [e for _, e in program.rate_temps] + list(program.rates)
    for e in exprs:
        used |= {str(s) for s in e.free_symbols if str(s).startswith("z")}
    for row in program.update_rows:
        used |= {name for _, name in row if name.startswith("z")}
    used |= {f"z{i}" for i, _ in program.windup} if program.saturates else set()
    if not program.linear:
        used |= {f"z{i}" for i in range(program.n_states)}
    return used


def c_sources(program, precision: str = "double") -> dict:
    """``{file name: text}`` of the header and the source for ``program`` in ``precision``."""
    check_choice("precision", precision, PRECISIONS)
    single = precision == "float"
    p = CPrinter(precision)
    num = (lambda v: c_number(v, single))
    name = program.controller
    up = name.upper()
    real_t = f"{name}_real"
    state_t = f"{name}_state"
    header_name, source_name = file_names(program)
    guard = f"{up}_CONTROLLER_H"
    n = program.n_states
    record = text.describe(program, precision)
    gain_names = list(program.gains.values)

    state_fields = [f"    {real_t} z[{max(n, 1)}];{'' if n else '  /* no states: unused */'}",
                    f"    {real_t} u;        /* last applied (saturated) command [V] */",
                    f"    {real_t} u_raw;    /* last unsaturated command [V] */",
                    f"    {real_t} f_hat;    /* last estimate of the lumped disturbance f_u [m/s^3] */"]
    if program.initial_from_sample:
        state_fields.append("    int started;     /* 0 until the first step set the initial state */")
    state_doc = ", ".join(f"z[{i}] = {s}" for i, s in enumerate(program.states)) or "none"
    macros = [f"#define {up}_N_STATES {n}", f"#define {up}_N_GAINS {len(gain_names)}",
              f"#define {up}_SAMPLE_PERIOD {num(program.sample_period)}  /* [s] */"]
    if program.saturates:
        macros.append(f"#define {up}_U_MAX {num(program.u_max)}  /* valve command limit [V] */")
    header = f"""{_comment([f"{header_name}: " + record[0]] + record[1:])}
#ifndef {guard}
#define {guard}

#ifdef __cplusplus
extern "C" {{
#endif

/* The arithmetic type of every signal and constant. */
typedef {"float" if single else "double"} {real_t};

{chr(10).join(macros)}
/* Gains, in the order {name}_gains() writes them: {", ".join(gain_names) or "none"} */

/* The controller's memory; states: {text.ascii_text(state_doc)}. */
typedef struct {{
{chr(10).join(state_fields)}
}} {state_t};

/* Set the initial state. */
void {name}_init({state_t} *s);

/* One sample: y = {{x1 [m], x2 [m/s], x3 [m/s^2]}} (used: {", ".join(program.measurements_used) or "none"}),
 * r = {{x_d [m], dx_d [m/s], ddx_d [m/s^2], dddx_d [m/s^3]}} (used: {", ".join(program.references_used) or "none"}).
 * Returns the command u [V] to hold until the next sample; advances the state. */
{real_t} {name}_step({state_t} *s, const {real_t} y[3], const {real_t} r[4]);

/* The estimate f_hat of the lumped disturbance f_u [m/s^3] computed by the last step (0 without one). */
{real_t} {name}_estimate(const {state_t} *s);

/* Copy the design's gains (folded into the arithmetic of {name}_step) to g. */
void {name}_gains({real_t} g[{max(len(gain_names), 1)}]);

#ifdef __cplusplus
}}
#endif

#endif /* {guard} */
"""

    gains_decl = [f"static const {real_t} {up}_GAIN_{g.upper()} = {num(v)};"
                  for g, v in program.gains.values.items()]
    gains_fn = [f"    g[{i}] = {up}_GAIN_{g.upper()};" for i, g in enumerate(gain_names)] or ["    g[0] = 0;"]

    zero = num(0.0)
    init = [f"    s->z[{i}] = {num(float(v)) if not program.initial_from_sample else zero};"
            for i, v in enumerate(program.initial)] or [f"    s->z[0] = {zero};"]
    init += [f"    s->u = {zero};", f"    s->u_raw = {zero};", f"    s->f_hat = {zero};"]
    if program.initial_from_sample:
        init.append("    s->started = 0;")

    step = []
    used_m = program.measurements_used
    used_r = program.references_used
    step += [f"    const {real_t} {m} = y[{MEASUREMENT_NAMES.index(m)}];" for m in used_m]
    step += [f"    const {real_t} {r} = r[{REFERENCE_NAMES.index(r)}];" for r in used_r]
    if not used_m:
        step.append("    (void)y;")
    if not used_r:
        step.append("    (void)r;")
    if program.initial_from_sample:
        step.append("    if (!s->started) {")
        step += [f"        s->z[{i}] = {_print(p, e)};" for i, e in enumerate(program.initial)]
        step += ["        s->started = 1;", "    }"]
    used_z = _used_states(program)
    step += [f"    const {real_t} z{i} = s->z[{i}];" for i in range(n) if f"z{i}" in used_z]
    step.append("    /* output: the unsaturated command and the estimate (traced equations, numbers substituted) */")
    step += [f"    const {real_t} {sym} = {_print(p, e)};" for sym, e in program.output_temps]
    step.append(f"    const {real_t} u_raw = {_print(p, program.u_raw)};")
    step.append(f"    const {real_t} f_hat = {_print(p, program.f_hat)};")
    if program.saturates:
        step += ["    /* saturation to the valve limit */", f"    {real_t} u = u_raw;",
                 f"    if (u < -{up}_U_MAX) {{", f"        u = -{up}_U_MAX;", "    }",
                 f"    if (u > {up}_U_MAX) {{", f"        u = {up}_U_MAX;", "    }"]
    else:
        step.append(f"    const {real_t} u = u_raw;")
    if n:
        windup = program.windup if program.saturates else ()
        frozen = {i for i, _ in windup}
        if program.linear:
            step.append("    /* state update z+ = Ad z + Bd [x1, x2, x3, x_d, dx_d, ddx_d, dddx_d, u] "
                        f"({program.method}) */")
            for i, row in enumerate(program.update_rows):
                qualifier = "" if i in frozen else "const "
                step.append(f"    {qualifier}{real_t} zn{i} = {text.linear_combination(row, num, zero)};")
        else:
            step.append("    /* state update: forward Euler of the traced rates, z+ = z + Ts * rates(z, y, r, u) */")
            step += [f"    const {real_t} {sym} = {_print(p, e)};" for sym, e in program.rate_temps]
            for i, e in enumerate(program.rates):
                qualifier = "" if i in frozen else "const "
                step.append(f"    {qualifier}{real_t} zn{i} = z{i} + {num(program.sample_period)}*({_print(p, e)});")
        if windup:
            step += ["    /* anti-windup: freeze an integrator while the command is saturated in its direction */",
                     "    if (u != u_raw) {"]
            for i, sign in windup:
                du = "(u_raw - u)" if sign > 0 else "(u - u_raw)"
                step += [f"        if ({du}*(zn{i} - z{i}) > {zero}) {{", f"            zn{i} = z{i};",
                         "        }"]
            step.append("    }")
        step += [f"    s->z[{i}] = zn{i};" for i in range(n)]
    step += ["    s->u = u;", "    s->u_raw = u_raw;", "    s->f_hat = f_hat;", "    return u;"]

    source = f"""{_comment([f"{source_name}: {program.label} controller, generated by ehss-design "
                             f"{program.record['version']}; see {header_name} for the design record."])}
#include "{header_name}"

#include <math.h>

/* The design's gains (already folded into the arithmetic of {name}_step). */
{chr(10).join(gains_decl) or "/* none */"}

void {name}_gains({real_t} g[{max(len(gain_names), 1)}])
{{
{chr(10).join(gains_fn)}
}}

void {name}_init({state_t} *s)
{{
{chr(10).join(init)}
}}

{real_t} {name}_step({state_t} *s, const {real_t} y[3], const {real_t} r[4])
{{
{chr(10).join(step)}
}}

{real_t} {name}_estimate(const {state_t} *s)
{{
    return s->f_hat;
}}
"""
    return {header_name: header, source_name: source}
