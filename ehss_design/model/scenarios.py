"""Simulation scenarios: the paper's Cases 1 and 2 and user expressions of ``t``.

A :class:`Scenario` is the desired position ``x_d(t)`` [m], the load force
``f_d(t)`` [N] and the relative parameter perturbation ``delta(t)`` [-] of
Section 4 (``Delta R1 = delta R1``, ``Delta R2 = delta R2``), each a sympy
expression of the time ``t`` [s]. The derivatives the controllers need
(``dx_d .. d4x_d``) and the rate of the load force ``df_d`` (part of the true
lumped disturbance, eq 5) are computed symbolically and evaluated with
numpy-vectorised :func:`sympy.lambdify` functions.

Cases (Section 4):

* Case 1: ``x_d = 0.005 (1 - exp(-50 t))`` m, ``f_d = 350 sin(pi t)`` N;
* Case 2: ``x_d = 0.05 sin(pi t)`` m, ``f_d = 1000 + 3500 sin(pi t)`` N;

both with ``delta = 0.1 sin(pi t)``.
"""

import dataclasses
import functools

import numpy as np
import sympy as sp

from ehss_design.errors import InputError
from ehss_design.model import expressions
from ehss_design.results import Result
from ehss_design.model.symbolic import t as T_SYMBOL

__all__ = ["Scenario", "SIGNALS", "CASES", "case", "from_mapping", "from_args",
           "parse_expression", "resolve"]

#: Names of the evaluated signals, in the order :meth:`Scenario.signals` returns them.
SIGNALS = ("xd", "dxd", "ddxd", "dddxd", "ddddxd", "f_d", "df_d", "delta")

#: The paper's perturbation of Section 4.
PAPER_PERTURBATION = "0.1*sin(pi*t)"

#: Derivatives each field must have: the control law and the engine use x_d up to d4x_d, and df_d.
_DERIVATIVES = {"x_d": 4, "f_d": 1}


def parse_expression(field: str, text) -> sp.Expr:
    """Parse ``text`` as a real, smooth expression of ``t`` alone.

    Delegates to :func:`ehss_design.model.expressions.parse_expression` (explicit
    grammar, bounded size, smooth functions only, ``smooth_step``/``smooth_ramp``),
    asking for four derivatives when ``field`` ends in ``x_d`` and one for ``f_d``.

    Parameters
    ----------
    field : str
        Name used in the error message (e.g. ``"scenario.x_d"``).
    text : str or number
        The expression, e.g. ``"0.05*sin(pi*t)"``; ``^`` is read as a power.

    Raises
    ------
    InputError
        When the text does not parse, uses names other than ``t`` and the
        elementary functions, is not smooth, or is not finite at ``t = 0``.
    """
    derivatives = _DERIVATIVES.get(str(field).rsplit(".", 1)[-1], 0)
    return expressions.parse_expression(field, text, derivatives=derivatives)


@dataclasses.dataclass(frozen=True)
class Scenario(Result):
    """Reference trajectory, load force and parameter perturbation as expressions of ``t``.

    Parameters
    ----------
    name : str
        ``"case1"``, ``"case2"`` or a user name.
    x_d : str
        Desired piston position ``x_d(t)`` [m].
    f_d : str
        Load force / external disturbance ``f_d(t)`` [N] (eq 1).
    perturbation : str
        Relative perturbation ``delta(t)`` of ``R1`` and ``R2`` [-]
        (Section 4: ``0.1 sin(pi t)``).

    The strings are parsed by :func:`parse_expression` on construction; a bad
    expression raises :class:`~ehss_design.errors.InputError`.
    """

    name: str
    x_d: str
    f_d: str
    perturbation: str = PAPER_PERTURBATION

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name:
            raise InputError("scenario.name", self.name, "must be a non-empty string")
        for field in ("x_d", "f_d", "perturbation"):
            expr = parse_expression(f"scenario.{field}", getattr(self, field))
            object.__setattr__(self, field, sp.sstr(expr) if not isinstance(getattr(self, field), str)
                               else getattr(self, field))

    # -- symbolic --------------------------------------------------------------------------
    def expressions(self) -> dict:
        """Sympy expressions of every signal in :data:`SIGNALS` (derivatives symbolic)."""
        return dict(zip(SIGNALS, _expressions(self.x_d, self.f_d, self.perturbation)))

    # -- numeric ---------------------------------------------------------------------------
    def signals(self, times) -> np.ndarray:
        """Evaluate every signal of :data:`SIGNALS` at ``times`` [s].

        Returns
        -------
        numpy.ndarray, shape (8, len(times))
            Rows ``xd [m], dxd [m/s], ddxd [m/s^2], dddxd [m/s^3], ddddxd [m/s^4],
            f_d [N], df_d [N/s], delta [-]``.

        Raises
        ------
        InputError
            When a signal is not finite somewhere on ``times``.
        """
        times = np.asarray(times, dtype=float)
        with np.errstate(all="ignore"):  # non-finite values are reported below
            values = _vector_function(self.x_d, self.f_d, self.perturbation)(times)
        out = np.empty((len(SIGNALS), times.size))
        for row, value in enumerate(values):
            out[row] = np.broadcast_to(np.asarray(value, dtype=float), times.shape)
        bad = ~np.isfinite(out)
        if bad.any():
            row, col = np.argwhere(bad)[0]
            raise InputError(f"scenario {self.name}: {SIGNALS[row]}", float(times[col]),
                             "is not finite at this time [s]")
        return out

    def scalar_functions(self):
        """Scalar functions ``t -> float`` (``math`` module) of every signal, for reference solvers."""
        return _scalar_functions(self.x_d, self.f_d, self.perturbation)

    def to_dict(self) -> dict:
        return {"name": self.name, "x_d": self.x_d, "f_d": self.f_d,
                "perturbation": self.perturbation}


@functools.lru_cache(maxsize=64)
def _expressions(x_d: str, f_d: str, perturbation: str):
    xd = parse_expression("scenario.x_d", x_d)
    fd = parse_expression("scenario.f_d", f_d)
    delta = parse_expression("scenario.perturbation", perturbation)
    derivs = [xd]
    for _ in range(4):
        derivs.append(sp.diff(derivs[-1], T_SYMBOL))
    return (*derivs, fd, sp.diff(fd, T_SYMBOL), delta)


@functools.lru_cache(maxsize=64)
def _vector_function(x_d: str, f_d: str, perturbation: str):
    # one function for all signals, common subexpressions (sin(pi t), ...) evaluated once
    return sp.lambdify(T_SYMBOL, list(_expressions(x_d, f_d, perturbation)), modules="numpy", cse=True)


@functools.lru_cache(maxsize=64)
def _scalar_functions(x_d: str, f_d: str, perturbation: str):
    return tuple(sp.lambdify(T_SYMBOL, e, modules="math") for e in _expressions(x_d, f_d, perturbation))


#: The paper's two cases (Section 4.1 and 4.2).
CASES = {
    1: Scenario("case1", "0.005*(1 - exp(-50*t))", "350*sin(pi*t)", PAPER_PERTURBATION),
    2: Scenario("case2", "0.05*sin(pi*t)", "1000 + 3500*sin(pi*t)", PAPER_PERTURBATION),
}


def case(number) -> Scenario:
    """The paper's Case 1 or Case 2 (``number`` may be ``1``, ``"2"``, ``"case1"``)."""
    key = str(number).strip().lower().removeprefix("case")
    if key not in ("1", "2"):
        raise InputError("case", number, "must be 1 or 2")
    return CASES[int(key)]


def from_mapping(table: dict, source: str = "scenario") -> Scenario:
    """A scenario from a TOML ``[scenario]`` table.

    Keys: ``x_d`` and ``f_d`` (required, expressions of ``t``), ``perturbation``
    (default ``0.1*sin(pi*t)``), ``name`` (default ``"user"``), or ``case = 1|2``
    to start from a paper case and override some of its expressions.
    """
    if not isinstance(table, dict):
        raise InputError(source, table, "must be a TOML table")
    known = ("name", "case", "x_d", "f_d", "perturbation")
    for key in table:
        if key not in known:
            raise InputError(f"{source}.{key}", table[key], f"unknown key (known: {', '.join(known)})")
    base = case(table["case"]) if "case" in table else None
    values = {}
    for key in ("x_d", "f_d"):
        if key in table:
            values[key] = table[key]
        elif base is not None:
            values[key] = getattr(base, key)
        else:
            raise InputError(f"{source}.{key}", None, "missing (an expression of t)")
    values["perturbation"] = table.get("perturbation", base.perturbation if base else PAPER_PERTURBATION)
    name = table.get("name", base.name if base and set(table) <= {"case", "name"} else "user")
    return Scenario(name=name, **{k: v if isinstance(v, str) else repr(v) for k, v in values.items()})


def from_args(x_d=None, f_d=None, perturbation=None, base=None) -> Scenario:
    """A scenario from command-line expressions, starting from ``base`` (a case or scenario)."""
    start = resolve(base) if base is not None else None
    table = {}
    if start is not None:
        table = {"name": start.name, "x_d": start.x_d, "f_d": start.f_d,
                 "perturbation": start.perturbation}
    for key, value in (("x_d", x_d), ("f_d", f_d), ("perturbation", perturbation)):
        if value is not None:
            table[key] = value
            table["name"] = "user"
    return from_mapping(table, source="--scenario")


def resolve(case_or_scenario) -> Scenario:
    """A :class:`Scenario` from a case number/name, a ``[scenario]`` mapping or a scenario."""
    if isinstance(case_or_scenario, Scenario):
        return case_or_scenario
    if isinstance(case_or_scenario, dict):
        return from_mapping(case_or_scenario)
    return case(case_or_scenario)
