"""The designed controller as a language-neutral program: what the Python and C generators print.

:func:`build` turns a registered controller, its gains and a sample period
into a :class:`ControllerProgram`: the discrete controller of
:func:`ehss_design.design.discrete.discretize` written out as arithmetic,

* the output ``u_raw`` and the estimate ``f_hat`` from the controller's sympy
  trace (:func:`ehss_design.design.registry.symbolic_equations`) with the gains
  and the nominal model substituted, after common-subexpression elimination;
* the state update unrolled from ``Ad``, ``Bd`` (zero terms skipped), or, for a
  controller whose equations are not linear, the forward-Euler update
  ``z + Ts rates(z, y, r, u)`` from the traced rates;
* the saturation and the conditional-integration anti-windup of
  :meth:`~ehss_design.design.discrete.DiscreteController.step` (same signs,
  same test);
* the initial state (zeros, constants, or computed from the first sample when
  the controller's ``initial_state`` depends on it, as the engine does);
* a record of the design for the generated file's header.

The generated code evaluates exactly these expressions in exactly this order,
so a Python and a C build agree bit for bit in double precision.

Internal names (the generated code's locals): states ``z0..z{n-1}`` (in the
controller's state order), next states ``zn0..``, measurements ``x1, x2, x3``,
reference ``x_d, dx_d, ddx_d, dddx_d``, applied command ``u``, temporaries
``c0, c1, ...`` (output) and ``d0, d1, ...`` (Euler rates).
"""

import dataclasses
import math

import numpy as np
import sympy as sp

import ehss_design
from ehss_design.design import registry
from ehss_design.design.discrete import DEFAULT_METHOD, discretize
from ehss_design.errors import ComputationError, InputError
from ehss_design.model.parameters import PlantParameters

__all__ = ["ControllerProgram", "build", "count_operations", "MEASUREMENT_NAMES", "REFERENCE_NAMES",
           "INPUT_NAMES"]

MEASUREMENT_NAMES = tuple(registry.MEASUREMENTS)
REFERENCE_NAMES = tuple(registry.REFERENCES)
#: The discrete update's input vector ``w`` (the applied command last), as in ``Bd``.
INPUT_NAMES = MEASUREMENT_NAMES + REFERENCE_NAMES + ("u",)


def _real(name):
    return sp.Symbol(name, real=True)


@dataclasses.dataclass(frozen=True)
class ControllerProgram:
    """One step of the discrete controller as expressions and terms (see the module docstring).

    Attributes
    ----------
    controller, label, description : str
    states : tuple of str
        The controller's state names (``z{i}`` in the code is ``states[i]``).
    sample_period : float
    method : str
    u_max : float
        ``inf``: no saturation code.
    output_temps : tuple of (sympy.Symbol, sympy.Expr)
        Common subexpressions of the output, in evaluation order.
    u_raw, f_hat : sympy.Expr
        The unsaturated command and the estimate in the internal names.
    linear : bool
    update_rows : tuple of tuple of (float, str)
        Linear update: per state, the non-zero ``(coefficient, input)`` terms of
        ``Ad z + Bd w`` (``input`` an internal name).
    rate_temps : tuple of (sympy.Symbol, sympy.Expr)
    rates : tuple of sympy.Expr
        Non-linear update: ``zn_i = z_i + Ts * rates[i]``.
    windup : tuple of (int, float)
        ``(state index, sign of du/dz_i)`` of the integrators with a non-zero sign.
    initial : tuple of sympy.Expr
        Initial state (numbers, or expressions of the first sample's ``y``, ``r``).
    initial_from_sample : bool
        The initial state depends on the first sample.
    measurements_used, references_used : tuple of str
    discrete : DiscreteController
    gains : ControllerGains
    record : dict
        Design record for the header (design, plant, model, gains, provenance, settings, version).
    """

    controller: str
    label: str
    description: str
    states: tuple
    sample_period: float
    method: str
    u_max: float
    output_temps: tuple
    u_raw: object
    f_hat: object
    linear: bool
    update_rows: tuple
    rate_temps: tuple
    rates: tuple
    windup: tuple
    initial: tuple
    initial_from_sample: bool
    measurements_used: tuple
    references_used: tuple
    discrete: object
    gains: object
    record: dict

    @property
    def n_states(self) -> int:
        """Number of controller states."""
        return len(self.states)

    @property
    def saturates(self) -> bool:
        """True when the output is clipped (finite, positive ``u_max``)."""
        return math.isfinite(self.u_max) and self.u_max > 0

    def operations(self) -> dict:
        """Operations per step of the generated code.

        ``output`` (``u_raw`` and ``f_hat``, shared subexpressions once),
        ``command`` (``u_raw`` alone), ``state_update``, ``anti_windup`` (when
        the command is saturated: ``u_raw - u`` once, then per integrator a
        difference and a product), ``comparisons`` (saturation: 2; anti-windup:
        1 plus 1 per integrator) and ``total``.
        """
        out_all = count_operations([e for _, e in self.output_temps] + [self.u_raw, self.f_hat])
        command = count_operations(_needed(self.output_temps, [self.u_raw]) + [self.u_raw])
        if self.linear:
            mul = sum(1 for row in self.update_rows for c, _ in row if c not in (1.0, -1.0))
            add = sum(max(len(row) - 1, 0) for row in self.update_rows)
            update = {"multiplications": mul, "additions": add}
        else:
            update = count_operations([e for _, e in self.rate_temps] + list(self.rates))
            update["multiplications"] += len(self.rates)          # Ts * rate
            update["additions"] += len(self.rates)                # z + ...
        windup = self.windup if self.saturates else ()
        anti_windup = {"multiplications": len(windup), "additions": (1 + len(windup)) if windup else 0}
        comparisons = (2 if self.saturates else 0) + ((1 + len(windup)) if windup else 0)
        total = sum(v for part in (out_all, update, anti_windup) for v in part.values()) + comparisons
        return {"output": out_all, "command": command, "state_update": update, "anti_windup": anti_windup,
                "comparisons": comparisons, "total": total}


def count_operations(expressions) -> dict:
    """Multiplications, divisions, additions (incl. subtractions), negations and function calls of ``expressions``.

    Counted with :func:`sympy.count_ops` on the expressions as printed (a
    subtraction ``a - 2.0*b`` is one addition and one multiplication).
    """
    counts = {"multiplications": 0, "divisions": 0, "additions": 0, "negations": 0, "functions": 0}
    for expr in expressions:
        visual = sp.count_ops(expr, visual=True)
        if visual == 0:
            continue
        for term in sp.Add.make_args(visual):
            coeff, symbol = term.as_coeff_Mul()
            name, n = str(symbol), int(coeff)
            if name in ("MUL",):
                counts["multiplications"] += n
            elif name == "DIV":
                counts["divisions"] += n
            elif name in ("ADD", "SUB"):
                counts["additions"] += n
            elif name == "NEG":
                counts["negations"] += n
            else:
                counts["functions"] += n
    return counts


def _needed(temps, expressions) -> list:
    """The temporaries ``expressions`` depend on (transitively), in order."""
    need = set().union(*(e.free_symbols for e in expressions)) if expressions else set()
    out = []
    for sym, expr in reversed(temps):
        if sym in need:
            out.append(expr)
            need |= expr.free_symbols
    return out[::-1]


def _numeric(expr):
    """``expr`` with every numeric subexpression that is not a Float or an Integer as a (double) Float.

    Constants such as ``pi`` or ``sqrt(2)`` become numbers (C99 has no ``M_PI``);
    a complex or non-finite number is an error.
    """
    expr = sp.sympify(expr)

    def convert(e):
        value = complex(e)
        if value.imag != 0 or not math.isfinite(value.real):
            raise ComputationError(f"a constant of the generated code is not a finite real number: {e}")
        return sp.Float(value.real)

    expr = expr.replace(lambda e: e.is_number and not isinstance(e, (sp.Float, sp.Integer)), convert)
    for atom in expr.atoms(sp.Number):
        if not math.isfinite(float(atom)):
            raise ComputationError(f"a constant of the generated code is not finite: {atom}")
    return expr


def _check_names(controller, eq):
    names = {}
    groups = (("state", eq.states), ("measurement", eq.measurements), ("reference", eq.references),
              ("command", (eq.command,)), ("gain", eq.gains), ("model", eq.model))
    for kind, symbols in groups:
        for sym in symbols:
            if str(sym) in names and names[str(sym)] != kind:
                raise InputError(f"controller {controller.name}", str(sym),
                                 f"is both a {names[str(sym)]} and a {kind} name; the equations cannot be exported")
            names[str(sym)] = kind


def _provenance_bandwidths(provenance) -> dict:
    out = {}
    for part, info in (provenance or {}).items():
        if isinstance(info, dict) and isinstance(info.get("bandwidth"), (int, float)):
            out[part] = float(info["bandwidth"])
    return out


def _record(design, controller, gains, discrete, plant, model) -> dict:
    return {
        "toolkit": "ehss-design",
        "version": ehss_design.__version__,
        "design": getattr(design, "name", None),
        "controller": controller.name,
        "label": controller.label,
        "description": controller.description,
        "source_digest": registry.source_digest(controller),
        "plant": [(f.name, float(getattr(plant, f.name)), f.metadata.get("unit", ""), f.metadata.get("doc", ""))
                  for f in dataclasses.fields(PlantParameters)],
        "model": {"R1": float(model.R1), "R2": float(model.R2)},
        "gains": dict(gains.values),
        "provenance": dict(gains.provenance),
        "bandwidths": _provenance_bandwidths(gains.provenance),
        "sample_period": discrete.sample_period,
        "method": discrete.method,
        "u_max": discrete.u_max,
        "continuous_poles": list(discrete.continuous_poles),
        "discrete_poles": list(discrete.discrete_poles),
        "estimates_disturbance": bool(controller.estimates_disturbance),
    }


def build(design, controller, sample_period: float, method: str = DEFAULT_METHOD, u_max: float = math.inf
          ) -> ControllerProgram:
    """The program of ``controller`` (a name or a registered Controller) for ``design`` at ``sample_period``.

    Raises
    ------
    InputError
        For a bad sample period, method or limit, or ``method != "euler"`` for a
        controller whose equations are not linear.
    """
    controller = registry.get(controller)
    gains = design.gains(controller)
    model = design.nominal_model
    discrete = discretize(design, controller, sample_period, method, gains=gains, u_max=u_max)
    eq = registry.symbolic_equations(controller.name)
    _check_names(controller, eq)

    numbers = {sym: sp.Float(gains.values[str(sym)]) for sym in eq.gains}
    numbers.update({sym: sp.Float(float(v)) for sym, v in zip(eq.model, model)})
    z = tuple(_real(f"z{i}") for i in range(len(eq.states)))
    rename = dict(zip(eq.states, z))
    internal = set(z) | {_real(n) for n in INPUT_NAMES}

    def prepare(expr, allowed):
        out = _numeric(sp.sympify(expr).xreplace(numbers).xreplace(rename))
        stray = {str(s) for s in out.free_symbols} - {str(s) for s in allowed}
        if stray:
            raise InputError(f"controller {controller.name}", sorted(stray),
                             "its equations use names that are not states, measurements, reference, command, "
                             "gains or model")
        # the internal symbols are the registry's (real=True, same names), so sets compare equal
        return out

    no_u = internal - {_real("u")}
    u_raw = prepare(eq.output, no_u)
    f_hat = prepare(eq.estimate, no_u)
    corrected = _corrected_states(discrete, z)
    if corrected:      # foh, tustin: the output at the corrected state xi + K v (design.discrete)
        u_raw, f_hat = u_raw.xreplace(corrected), f_hat.xreplace(corrected)
    temps, (u_raw, f_hat) = sp.cse([u_raw, f_hat], symbols=sp.numbered_symbols("c", real=True),
                                   optimizations=None, order="canonical")
    output_temps = tuple(temps)

    rows, rate_temps, rates = (), (), ()
    if discrete.linear:
        rows = tuple(tuple((float(c), name) for c, name in
                           zip(list(discrete.Ad[i]) + list(discrete.Bd[i]), [f"z{j}" for j in range(len(z))]
                               + list(INPUT_NAMES)) if c != 0.0)
                     for i in range(len(z)))
    else:
        exprs = [prepare(e, internal) for e in eq.rates]
        if exprs:
            rate_temps, exprs = sp.cse(exprs, symbols=sp.numbered_symbols("d", real=True), optimizations=None,
                                       order="canonical")
        rate_temps, rates = tuple(rate_temps), tuple(exprs)

    windup = tuple((i, float(s)) for i, s in enumerate(discrete.windup) if s != 0.0)
    initial, from_sample = _initial(controller, eq, numbers, prepare, internal)
    if corrected:      # the stored state starts at xi_0 = z_0 - K v_0
        initial = tuple(sp.Float(0.0) + e - (corrected[zi] - zi) for zi, e in zip(z, initial))
        from_sample = any(e.free_symbols for e in initial)

    used = set()
    for expr in [e for _, e in output_temps] + [u_raw, f_hat] + [e for _, e in rate_temps] + list(rates) \
            + list(initial):
        used |= {str(s) for s in expr.free_symbols}
    for row in rows:
        used |= {name for _, name in row}
    measurements = tuple(n for n in MEASUREMENT_NAMES if n in used)
    references = tuple(n for n in REFERENCE_NAMES if n in used)
    return ControllerProgram(
        controller=controller.name, label=controller.label, description=controller.description,
        states=tuple(controller.states), sample_period=discrete.sample_period, method=discrete.method,
        u_max=discrete.u_max, output_temps=output_temps, u_raw=u_raw, f_hat=f_hat, linear=discrete.linear,
        update_rows=rows, rate_temps=rate_temps, rates=rates, windup=windup, initial=initial,
        initial_from_sample=from_sample, measurements_used=measurements, references_used=references,
        discrete=discrete, gains=gains, record=_record(design, controller, gains, discrete, design.plant, model))


def _corrected_states(discrete, z) -> dict:
    """``{z_i: z_i + sum_j K_ij v_j}`` of a predictor-corrector method (empty when ``K`` is zero)."""
    K = discrete.correction
    if K is None or not np.any(K):
        return {}
    names = [_real(n) for n in MEASUREMENT_NAMES + REFERENCE_NAMES]
    return {zi: zi + sum((sp.Float(float(c)) * v for c, v in zip(K[i], names) if c != 0.0), sp.Integer(0))
            for i, zi in enumerate(z)}


def _initial(controller, eq, numbers, prepare, internal):
    n = len(eq.states)
    if controller.initial_state is None:
        return tuple(sp.Float(0.0) for _ in range(n)), False
    values = registry.symbolic_initial_state(controller.name)
    allowed = {_real(name) for name in MEASUREMENT_NAMES + REFERENCE_NAMES}
    exprs = tuple(prepare(v, allowed) for v in values)
    return exprs, any(e.free_symbols for e in exprs)


def float32(value: float) -> float:
    """``value`` rounded to single precision (an error when it overflows)."""
    single = np.float32(value)
    if math.isfinite(value) and not np.isfinite(single):
        raise InputError("precision", "float", f"the constant {value!r} overflows single precision")
    return float(single)
