"""The designed controller as a dependency-free Python module (only :mod:`math`).

:func:`python_module` prints a :class:`~ehss_design.export.program.ControllerProgram`
as a module with one class (``CFOController`` for ``cfo``)::

    c = CFOController()
    u = c.step((x1, x2, x3), (x_d, dx_d, ddx_d, dddx_d))   # once per sample period
    c.estimate                                         # f_hat of the last step
    c.reset()

The output expression is the controller's sympy trace with the numbers
substituted, printed by sympy's Python code printer after common-subexpression
elimination; the state update is ``Ad``, ``Bd`` unrolled (zero terms skipped);
saturation and the conditional-integration anti-windup are those of
:meth:`ehss_design.design.discrete.DiscreteController.step`.
"""

from sympy.printing.pycode import PythonCodePrinter

from ehss_design.export import text

__all__ = ["python_module", "module_name", "PythonPrinter"]


class PythonPrinter(PythonCodePrinter):
    """sympy's Python printer with every number printed exactly (``repr`` of the double)."""

    def _print_Float(self, expr):
        return repr(float(expr))

    def _print_Rational(self, expr):
        return repr(float(expr))


def _printer():
    return PythonPrinter({"fully_qualified_modules": True, "strict": True})


def _print(printer, expr) -> str:
    return text.print_expression(printer, expr, "Python")


def module_name(program) -> str:
    """The Python module name of ``program``'s exported class (``NAME_controller``)."""
    return f"{program.controller}_controller"


def _docstring(lines) -> str:
    body = "\n".join(line.replace("\\", "/").replace('"""', "'''") for line in lines)
    return f'"""{body}\n"""'


def python_module(program) -> str:
    """The source of the generated module for ``program``."""
    p = _printer()
    num = (lambda v: repr(float(v)))
    cls = text.class_name(program.controller)
    n = program.n_states
    header = text.describe(program, "double")
    gains = ",\n".join(f"    {k!r}: {v!r}" for k, v in program.gains.values.items())
    states = ", ".join(repr(s) for s in program.states)
    initial = "[" + ", ".join(num(v) for v in program.initial) + "]" if not program.initial_from_sample \
        else "[" + ", ".join("0.0" for _ in range(n)) + "]"
    zs = [f"z{i}" for i in range(n)]

    body = []
    for i, name in enumerate(program.measurements_used):
        body.append(f"{name} = measurement[{('x1', 'x2', 'x3').index(name)}]")
    for name in program.references_used:
        body.append(f"{name} = reference[{('x_d', 'dx_d', 'ddx_d', 'dddx_d').index(name)}]")
    if program.initial_from_sample:
        body += ["if not self._started:",
                 "    self.z = [" + ", ".join(_print(p, e) for e in program.initial) + "]",
                 "    self._started = True"]
    if n:
        body.append(f"{', '.join(zs)}{',' if n == 1 else ''} = self.z")
    body.append("# output: the unsaturated command and the estimate (traced equations, numbers substituted)")
    for sym, expr in program.output_temps:
        body.append(f"{sym} = {_print(p, expr)}")
    body.append(f"u_raw = {_print(p, program.u_raw)}")
    body.append(f"f_hat = {_print(p, program.f_hat)}")
    if program.saturates:
        body.append("# saturation to the valve limit")
        body.append("u = min(max(u_raw, -U_MAX), U_MAX)")
    else:
        body.append("u = u_raw")
    if n:
        if program.linear:
            body.append(f"# state update z+ = Ad z + Bd [x1, x2, x3, x_d, dx_d, ddx_d, dddx_d, u] ({program.method})")
            for i, row in enumerate(program.update_rows):
                body.append(f"zn{i} = {text.linear_combination(row, num, '0.0')}")
        else:
            body.append("# state update: forward Euler of the traced rates, z+ = z + Ts * rates(z, y, r, u)")
            for sym, expr in program.rate_temps:
                body.append(f"{sym} = {_print(p, expr)}")
            for i, expr in enumerate(program.rates):
                body.append(f"zn{i} = z{i} + {num(program.sample_period)}*({_print(p, expr)})")
        if program.saturates and program.windup:
            body += ["# anti-windup: freeze an integrator while the command is saturated in its direction",
                     "if u != u_raw:"]
            for i, sign in program.windup:
                du = "(u_raw - u)" if sign > 0 else "(u - u_raw)"
                body += [f"    if {du}*(zn{i} - z{i}) > 0.0:", f"        zn{i} = z{i}"]
        body.append("self.z = [" + ", ".join(f"zn{i}" for i in range(n)) + "]")
    body += ["self.u = u", "self.u_raw = u_raw", "self.estimate = f_hat", "return u"]
    step_body = "\n".join("        " + line if line else "" for line in body)

    used_m = ", ".join(program.measurements_used) or "none"
    used_r = ", ".join(program.references_used) or "none"
    u_max = repr(program.u_max) if program.saturates else "math.inf"
    slots = '"z", "u", "u_raw", "estimate"' + (', "_started"' if program.initial_from_sample else "")
    reset_started = "\n        self._started = False" if program.initial_from_sample else ""
    return f'''{_docstring(header)}

import math

__all__ = ["{cls}", "SAMPLE_PERIOD", "U_MAX", "GAINS", "STATES"]

#: Sample period [s]: call :meth:`{cls}.step` once per period.
SAMPLE_PERIOD = {program.sample_period!r}
#: Valve command limit [V] (``math.inf``: none).
U_MAX = {u_max}
#: The design's gains (already folded into the arithmetic of :meth:`{cls}.step`).
GAINS = {{
{gains}
}}
#: The nominal model the controller knows: R1 [1/s^2], R2 [m/(s^3 V)].
R1 = {program.record["model"]["R1"]!r}
R2 = {program.record["model"]["R2"]!r}
#: Names of the controller states, in the order of :attr:`{cls}.z`.
STATES = ({states}{"," if n == 1 else ""})


class {cls}:
    """{text.ascii_text(program.label)} at Ts = {program.sample_period!r} s ({program.method}).

    ``step(measurement, reference) -> u`` once per sample period, with
    ``measurement = (x1, x2, x3)`` [m, m/s, m/s^2] (used: {used_m}) and
    ``reference = (x_d, dx_d, ddx_d, dddx_d)`` [m, m/s, m/s^2, m/s^3] (used: {used_r}).
    The returned command ``u`` [V] is held until the next step.

    Attributes
    ----------
    z : list of float
        The controller state ({", ".join(program.states) or "none"}).
    u, u_raw : float
        The last applied (saturated) and unsaturated command [V].
    estimate : float
        The last estimate of the lumped disturbance f_u [m/s^3] (0.0 without one).
    """

    __slots__ = ({slots})

    def __init__(self):
        self.reset()

    def reset(self):
        """Back to the initial state."""
        self.z = {initial}
        self.u = 0.0
        self.u_raw = 0.0
        self.estimate = 0.0{reset_started}

    def step(self, measurement, reference):
        """One sample: the command ``u`` [V] for ``measurement`` and ``reference``; advances the state."""
{step_body}
'''
