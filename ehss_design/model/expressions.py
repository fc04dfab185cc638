"""User expressions of the time ``t``: an explicit, bounded grammar of smooth functions.

The reference trajectory ``x_d(t)`` [m], the load force ``f_d(t)`` [N] and the
relative perturbation ``delta(t)`` [-] arrive as text (TOML ``[scenario]``
tables, ``--x-d "0.05*sin(pi*t)"``). The toolkit differentiates ``x_d`` four
times and ``f_d`` once and evaluates the results with :func:`sympy.lambdify`,
so a usable expression must be smooth, small and real. :func:`parse_expression`
does not hand the text to :func:`sympy.sympify` (which ``eval``\\ s it); it reads
Python's :mod:`ast` of the text (``^`` read as ``**``) and builds the sympy
expression itself from a whitelist:

* numbers (``int``/``float`` literals), the name ``t``, the constants ``pi`` and ``E``;
* unary ``+``/``-`` and the binary operators ``+ - * / **``;
* calls, by plain name and with positional arguments only, of the smooth
  functions in :data:`FUNCTIONS` (``sin cos tan exp log sqrt tanh sinh cosh
  atan asin acos``) and of the toolkit's smooth helpers :func:`smooth_step`
  and :func:`smooth_ramp`, as ``smooth_step(t, t0, duration)``; ``t0`` and
  ``duration`` must be constants (literals, or constant expressions such as
  ``1/20``), validated by the helpers.

Everything else (attributes and method calls such as ``t.subs(t, 1)``,
subscripts, keywords, ``*args``, lambdas, comprehensions, strings,
comparisons, ``and``/``or``, ``//``, ``%``, unknown names) is rejected, and
the non-smooth functions of :data:`NON_SMOOTH` (``Heaviside``, ``Abs``,
``sign``, ``Min``, ``Max``, ``Piecewise``, ``floor`` ...) are rejected with a
message that points to the smooth helpers. The size of the input and of every
constant is bounded *before* sympy computes anything, so ``9**9**9``,
``10**400`` or ``t**(10**9)`` fail at once; the limits are module constants:

==========================  ===========  ======================================================
limit                       value        reason
==========================  ===========  ======================================================
:data:`MAX_LENGTH`          2000 chars   the longest sensible hand-written reference; bounds
                                         the parser's work
:data:`MAX_NODES`           500 nodes    e.g. a 40-term Fourier series; bounds the build and
                                         the derivatives
:data:`MAX_DEPTH`           100 levels   far inside Python's recursion limit for sympy's
                                         recursive algorithms (a sum of n terms nests n deep)
:data:`MAX_CONSTANT`        1e12         every literal and every constant sub-expression
                                         sympy reduces to a number (``2**40``, ``1e6*1e6``,
                                         ``exp(30.0)``): SI values of this toolkit are far
                                         smaller, and it keeps ``b**e`` from running away
:data:`MAX_DIGITS`          100 digits   numerator/denominator of an exact constant: exact
                                         powers such as ``(1/3)**400`` stay cheap
:data:`MAX_EXPONENT`        20           ``|e|`` of a power ``f(t)**e``: covers polynomial
                                         references (minimum-jerk/snap of degree 5..9) and
                                         roots; ``t**(10**9)`` is rejected
:data:`MAX_DERIVATIVES`     4            the control law needs ``x_d'''``, the engine ``x_d''''``
:data:`TIME_LIMIT`          2 s of CPU   building, checking and differentiating together
:data:`MAX_TREE`            5000 nodes   size of each derivative: stops product-rule blow-up
                                         between two differentiations
==========================  ===========  ======================================================

Powers: ``f(t)**e`` needs a real constant exponent with ``|e| <= 20`` (also after
sympy combines ``(t**a)**b``); an exponent that depends on ``t`` needs a positive
constant base (``2**t``, ``E**(-50*t)``; write ``exp(g(t)*log(f(t)))`` otherwise);
a constant ``b**e`` is computed only if ``|b**e|`` stays within ``1e-300 .. 1e12``.
Constant sub-expressions are evaluated by sympy's own automatic evaluation, exactly as
:func:`sympy.sympify` does (``2^3*t`` gives ``8*t``; ``sin(1)`` stays exact), so
every valid input gives the same expression, bit for bit, as ``sympify``.

After the build, the expression must be real and finite at ``t = 0``, and so must
its first ``derivatives`` derivatives, which must also contain only smooth
functions (no ``DiracDelta``, ``Heaviside``, ``sign``, ``Abs``, ``Piecewise``).
Values are checked in double precision, as :func:`sympy.lambdify` will compute
them, with an evaluator whose every step takes bounded time (sympy's
arbitrary-precision ``N`` can hang on ``exp(exp(exp(exp(5))))``). The build,
the checks and the derivatives run in a daemon worker thread under
:data:`TIME_LIMIT`; a run past the limit is reported as too complex (the thread
is told to stop at its next step and is abandoned: a sympy step cannot be
interrupted, so it may compute on for a while, its input bounded by
:data:`MAX_TREE`). Successful parses are cached. Every failure is an
:class:`~ehss_design.errors.InputError` naming the field, the text and the
limit, name or construct at fault; no ``RecursionError``, ``MemoryError``,
``OverflowError`` or sympy exception escapes.
"""

import ast
import cmath
import functools
import math
import numbers
import threading
import time

import numpy as np
import sympy as sp

from ehss_design.errors import InputError

__all__ = [
    "parse_expression", "smooth_step", "smooth_ramp", "logcosh", "T",
    "FUNCTIONS", "HELPERS", "NON_SMOOTH", "CONSTANTS",
    "MAX_LENGTH", "MAX_NODES", "MAX_DEPTH", "MAX_CONSTANT", "MAX_DIGITS", "MAX_EXPONENT",
    "MAX_DERIVATIVES", "TIME_LIMIT", "WALL_LIMIT", "MAX_TREE",
    "STEP_RESIDUAL", "MIN_DURATION", "MAX_DURATION", "MAX_START",
]

#: The time symbol [s] (equal to ``ehss_design.model.symbolic.t`` and to ``sympy.Symbol("t")``).
T = sp.Symbol("t")

#: Longest accepted text [characters].
MAX_LENGTH = 2000
#: Most expression nodes (numbers, names, operators, calls) in the text.
MAX_NODES = 500
#: Deepest nesting of expression nodes.
MAX_DEPTH = 100
#: Largest magnitude of a literal or of a constant sub-expression.
MAX_CONSTANT = 1e12
#: Most decimal digits in the numerator or denominator of an exact constant.
MAX_DIGITS = 100
#: Largest ``|e|`` in a power ``f(t)**e`` of an expression of ``t``.
MAX_EXPONENT = 20
#: Most derivatives :func:`parse_expression` computes and checks.
MAX_DERIVATIVES = 4
#: Limit for building, checking and differentiating one expression [s], in the worker thread's CPU time
#: where the platform gives it (so that the verdict does not depend on how loaded the machine is: as
#: wall-clock time it rejected the paper's Case 1 reference on a machine running 20 processes on 2
#: cores), else in wall-clock time.
TIME_LIMIT = 2.0
#: Wall-clock backstop [s]: a parse ends even when its thread gets almost no CPU.
WALL_LIMIT = 30.0
#: Largest expression tree (in sympy nodes) that is differentiated further.
MAX_TREE = 5000

#: Value of :func:`smooth_step` at its start ``t0`` (and ``1 -`` its value at ``t0 + duration``).
STEP_RESIDUAL = 1e-3
#: Shortest transition of :func:`smooth_step` / :func:`smooth_ramp` [s].
MIN_DURATION = 1e-6
#: Longest transition [s].
MAX_DURATION = 1e6
#: Largest ``|t0|`` [s].
MAX_START = 1e6

#: Named constants of the grammar.
CONSTANTS = {"pi": sp.pi, "E": sp.E}

#: Smooth functions of one argument allowed in expressions.
FUNCTIONS = {name: getattr(sp, name) for name in (
    "sin", "cos", "tan", "exp", "log", "sqrt", "tanh", "sinh", "cosh", "atan", "asin", "acos")}

#: Names that are not smooth, or not functions of ``t``; they get a pointer to the smooth helpers.
NON_SMOOTH = frozenset((
    "Heaviside", "heaviside", "DiracDelta", "Abs", "abs", "sign", "sgn", "Min", "Max", "min", "max",
    "Piecewise", "piecewise", "floor", "ceiling", "ceil", "frac", "round", "trunc", "Mod", "mod",
    "fmod", "re", "im", "arg", "conjugate", "step", "unit_step", "clip", "rect", "sawtooth", "square"))

_SMOOTH_HINT = ("x_d must be differentiable four times and f_d once; use the smooth helpers "
                "smooth_step(t, t0, duration) and smooth_ramp(t, t0, duration), or tanh, "
                "sqrt(x**2 + eps**2) for |x|")


class _Reject(Exception):
    """Internal: the reason an expression is rejected (becomes an InputError)."""

    def __init__(self, reason: str):
        super().__init__(reason)
        self.reason = " ".join(str(reason).split())  # one line


# -- smooth helpers -------------------------------------------------------------------------

# k * duration = 2 atanh(1 - 2 r) = ln((1 - r)/r) = ln(999) for r = 1e-3
_STEP_GAIN = math.log((1.0 - STEP_RESIDUAL) / STEP_RESIDUAL)
_LN2 = math.log(2.0)


def _logcosh_numeric(x):
    """``ln(cosh(x))`` for floats or numpy arrays, without overflow: ``|x| + log1p(exp(-2|x|)) - ln 2``."""
    if isinstance(x, numbers.Real):
        a = abs(float(x))
        return a + math.log1p(math.exp(-2.0 * a)) - _LN2
    if isinstance(x, numbers.Complex):
        return complex(cmath.log(cmath.cosh(x)))
    a = np.abs(x)
    return a + np.log1p(np.exp(-2.0 * a)) - _LN2


class logcosh(sp.Function):  # named like sympy's functions: it prints as logcosh(x)
    """``ln(cosh(x))`` as one analytic function, whose derivative is ``tanh(x)``.

    :func:`smooth_ramp` needs ``ln(cosh(k x))``, but ``cosh`` overflows in double
    precision for ``|x| > 710`` and every algebraically stable rewriting makes
    sympy's fourth derivative thousands of operations long. This function keeps the
    derivatives those of ``tanh`` (so ``smooth_ramp' == smooth_step`` up to the
    factor ordering) and evaluates as ``|x| + log1p(exp(-2|x|)) - ln 2``: the
    implementation is attached as ``_imp_``, which :func:`sympy.lambdify` uses
    with any module (``"numpy"``, ``"math"``, ...); :meth:`evalf` uses mpmath.
    ``logcosh(x).rewrite(sympy.log)`` gives ``log(cosh(x))``.
    """

    nargs = 1
    _imp_ = staticmethod(_logcosh_numeric)

    @classmethod
    def eval(cls, x):
        """Automatic simplification: ``logcosh(0) = 0`` and ``logcosh(-x) = logcosh(x)``."""
        if x.is_zero:
            return sp.S.Zero
        if x.could_extract_minus_sign():
            return cls(-x)
        return None

    def fdiff(self, argindex=1):
        """d/dx log(cosh x) = tanh x (sympy's derivative hook)."""
        if argindex != 1:
            raise sp.ArgumentIndexError(self, argindex)
        return sp.tanh(self.args[0])

    def _eval_evalf(self, prec):
        x = self.args[0]._eval_evalf(prec)
        if x is None or not x.is_Float:
            return None
        import mpmath

        with mpmath.workprec(prec):
            value = mpmath.log(mpmath.cosh(x._to_mpmath(prec)))
        return sp.Float._new(value._mpf_, prec)

    def _eval_is_extended_real(self):
        return self.args[0].is_extended_real

    def _eval_is_nonnegative(self):
        return True if self.args[0].is_extended_real else None

    def _eval_rewrite_as_log(self, x, **kwargs):
        return sp.log(sp.cosh(x))

    _eval_rewrite_as_cosh = _eval_rewrite_as_log


def _transition(name: str, t0, duration):
    """Validated ``(t0, duration)`` as floats, else InputError naming the helper and the parameter."""
    values = []
    for param, value in (("t0", t0), ("duration", duration)):
        try:
            number = float(value)
        except (TypeError, ValueError, OverflowError):
            raise InputError(f"{name}({param})", value, "must be a real number [s]") from None
        if isinstance(value, bool) or not math.isfinite(number):
            raise InputError(f"{name}({param})", value, "must be a finite real number [s]")
        values.append(number)
    t0, duration = values
    if abs(t0) > MAX_START:
        raise InputError(f"{name}(t0)", t0, f"must satisfy |t0| <= {MAX_START:g} s")
    if not MIN_DURATION <= duration <= MAX_DURATION:
        raise InputError(f"{name}(duration)", duration,
                         f"must be > 0, between {MIN_DURATION:g} s and {MAX_DURATION:g} s")
    return t0, duration


def _shifted(name: str, t, t0: float, duration: float):
    """``(k, k (t - t0 - duration/2))`` of the helpers, ``t`` checked."""
    try:
        expr = sp.sympify(t, strict=True)
    except (sp.SympifyError, TypeError, ValueError):
        raise InputError(f"{name}(t)", t, "must be a sympy expression or a number") from None
    if not isinstance(expr, sp.Expr):
        raise InputError(f"{name}(t)", t, "must be a scalar sympy expression")
    k = sp.Float(_STEP_GAIN / duration)
    return k, k * (expr - sp.Float(t0 + duration / 2.0))


def smooth_step(t, t0, duration) -> sp.Expr:
    """Analytic step from 0 to 1 that starts at ``t0`` and takes ``duration`` seconds.

    ``S(t) = (1 + tanh(k (t - t0 - duration/2))) / 2`` with ``k = ln((1 - r)/r) / duration
    = ln(999) / duration`` and ``r =`` :data:`STEP_RESIDUAL` ``= 1e-3``: ``S(t0) = r`` and
    ``S(t0 + duration) = 1 - r``.

    The form is analytic (``tanh`` is analytic on the real line), hence infinitely
    differentiable: unlike a smoothstep polynomial, it has no pieces and no
    ``Heaviside`` in its derivatives, and its derivatives are polynomials in
    ``tanh``, which stay finite in floating point for any ``t``. It never reaches
    exactly 0 or 1: the residual is ``r`` at ``t0`` and ``t0 + duration`` and about
    ``r**(1 + 2 n)`` (``1e-9`` for ``n = 1``) ``n`` durations before ``t0`` or after
    ``t0 + duration``. The largest slope, at the midpoint, is
    ``k/2 = 3.45/duration`` (a linear ramp has ``1/duration``).

    Parameters
    ----------
    t : sympy.Expr or float
        The time [s], usually :data:`T` (any expression of it may be given).
    t0 : float
        Start of the transition [s], ``|t0| <=`` :data:`MAX_START`.
    duration : float
        Length of the transition [s], :data:`MIN_DURATION` ``..`` :data:`MAX_DURATION`.

    Returns
    -------
    sympy.Expr

    Raises
    ------
    InputError
        When ``t0`` or ``duration`` is not finite, out of range, or ``duration <= 0``.

    Examples
    --------
    >>> round(float(smooth_step(T, 0.5, 0.05).subs(T, 0.5)), 9)
    0.001
    """
    t0, duration = _transition("smooth_step", t0, duration)
    _, z = _shifted("smooth_step", t, t0, duration)
    return (1 + sp.tanh(z)) / 2


def smooth_ramp(t, t0, duration) -> sp.Expr:
    """Integral of :func:`smooth_step`: a ramp of slope 1 that starts smoothly at ``t0``.

    With ``x = t - t0 - duration/2`` and ``k`` of :func:`smooth_step`,
    ``R(t) = x/2 + (logcosh(k x) + ln 2) / (2 k)`` (:class:`logcosh` is ``ln(cosh)``,
    evaluated without overflow), so ``R' = S`` exactly, ``R -> 0`` before ``t0`` and
    ``R -> x`` (slope 1) after ``t0 + duration``. It is analytic, hence infinitely
    differentiable, and its derivatives are those of :func:`smooth_step`.

    After the transition ``R(t) ≈ t - t0 - duration/2`` (a ramp from the midpoint, as
    ``max(0, t - t0 - duration/2)`` but smooth). Residuals: ``R(t0)`` and
    ``R(t0 + duration) - duration/2`` are ``ln(1/(1 - r))/(2 k) = 7.2e-5 duration``
    (``r =`` :data:`STEP_RESIDUAL`) and shrink by ``r**2`` per further duration.

    Parameters
    ----------
    t : sympy.Expr or float
        The time [s], usually :data:`T`.
    t0 : float
        Start of the transition [s].
    duration : float
        Length of the transition [s] (that of :func:`smooth_step`).

    Returns
    -------
    sympy.Expr

    Raises
    ------
    InputError
        As :func:`smooth_step`.

    Examples
    --------
    >>> round(float(smooth_ramp(T, 1, 0.1).subs(T, 3.05)), 9)  # 2 s after the midpoint 1.05 s
    2.0
    """
    t0, duration = _transition("smooth_ramp", t0, duration)
    k, z = _shifted("smooth_ramp", t, t0, duration)
    return (z + logcosh(z) + sp.Float(_LN2)) / (2 * k)


#: Smooth helpers of three arguments ``(expression of t, t0, duration)`` allowed in expressions.
HELPERS = {"smooth_step": smooth_step, "smooth_ramp": smooth_ramp}


# -- double-precision evaluation in bounded time -------------------------------------------

def _reciprocal(fn):
    return lambda z: 1.0 / fn(z)


# every function sympy may produce from FUNCTIONS and HELPERS by evaluation or differentiation
# (tan(t + pi/2) -> -cot(t), sin(I*t) -> I*sinh(t), atan(I*t) -> I*atanh(t), ...)
_COMPLEX = {
    sp.sin: cmath.sin, sp.cos: cmath.cos, sp.tan: cmath.tan, sp.exp: cmath.exp, sp.log: cmath.log,
    sp.tanh: cmath.tanh, sp.sinh: cmath.sinh, sp.cosh: cmath.cosh, sp.atan: cmath.atan,
    sp.asin: cmath.asin, sp.acos: cmath.acos, sp.atanh: cmath.atanh, sp.asinh: cmath.asinh,
    sp.acosh: cmath.acosh, sp.cot: _reciprocal(cmath.tan), sp.sec: _reciprocal(cmath.cos),
    sp.csc: _reciprocal(cmath.sin), sp.coth: _reciprocal(cmath.tanh),
    sp.sech: _reciprocal(cmath.cosh), sp.csch: _reciprocal(cmath.sinh),
    sp.acot: lambda z: cmath.atan(1.0 / z), sp.acoth: lambda z: cmath.atanh(1.0 / z),
    logcosh: lambda z: complex(_logcosh_numeric(z.real) if z.imag == 0 else cmath.log(cmath.cosh(z))),
}
_SMOOTH_CLASSES = frozenset(_COMPLEX)
_NOT_FINITE = (ArithmeticError, ValueError)  # ZeroDivisionError, OverflowError, math domain errors


class _NotFinite(Exception):
    """Internal: a double-precision evaluation overflowed, divided by zero or left a domain."""


def _evaluate(expr, at: float = 0.0) -> complex:
    """``expr`` at ``t = at`` in complex double precision; _NotFinite or _Reject on failure."""
    try:
        return _eval(expr, complex(at))
    except _NOT_FINITE:
        raise _NotFinite() from None


def _eval(expr, at: complex) -> complex:
    if expr.is_Symbol:
        if expr == T:
            return at
        raise _Reject(f"uses unknown name {expr}")
    if expr.is_Integer:
        return complex(int(expr))
    if expr.is_Rational:
        return complex(expr.p / expr.q)
    if expr.is_Float:
        value = float(expr)
        if not math.isfinite(value):
            raise _NotFinite()
        return complex(value)
    if expr is sp.pi:
        return complex(math.pi)
    if expr is sp.E:
        return complex(math.e)
    if expr is sp.I:
        return 1j
    if expr in (sp.zoo, sp.nan, sp.oo, sp.S.NegativeInfinity):
        raise _NotFinite()
    if expr.is_Add:
        return sum((_eval(a, at) for a in expr.args), 0j)
    if expr.is_Mul:
        value = 1 + 0j
        for a in expr.args:
            value *= _eval(a, at)
        return value
    if expr.is_Pow:
        base, exponent = expr.args
        b = _eval(base, at)
        if exponent.is_Integer and abs(exponent) <= 1000:
            return b ** int(exponent)
        return b ** _eval(exponent, at)
    fn = _COMPLEX.get(expr.func)
    if fn is not None and len(expr.args) == 1:
        return complex(fn(_eval(expr.args[0], at)))
    raise _Reject(f"contains {expr.func.__name__}, which is not one of the smooth functions")


def _is_real_finite(value: complex) -> bool:
    return (math.isfinite(value.real) and math.isfinite(value.imag)
            and abs(value.imag) <= 1e-12 * max(1.0, abs(value.real)))


def _real_constant(expr, what: str) -> float:
    """Double value of a constant sub-expression, which must be real and finite."""
    try:
        value = _evaluate(expr)
    except _NotFinite:
        raise _Reject(f"{what} is not finite in double precision") from None
    if not _is_real_finite(value):
        raise _Reject(f"{what} is not real")
    return value.real


# -- the grammar -----------------------------------------------------------------------------

_BINARY = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/", ast.Pow: "**"}
_BAD_BINARY = {ast.FloorDiv: "// (floor division, not smooth)", ast.Mod: "% (modulo, not smooth)",
               ast.MatMult: "@", ast.LShift: "<<", ast.RShift: ">>", ast.BitOr: "|",
               ast.BitAnd: "&", ast.BitXor: "^"}
_CONSTRUCTS = {
    ast.Attribute: "attribute access and method calls (.name)", ast.Subscript: "subscripts ([...])",
    ast.Lambda: "lambda", ast.Compare: "comparisons", ast.BoolOp: "and/or",
    ast.IfExp: "conditional expressions (if/else)", ast.NamedExpr: "assignments (:=)",
    ast.Starred: "starred arguments (*args)", ast.Tuple: "tuples (a, b)", ast.List: "lists",
    ast.Set: "sets", ast.Dict: "dicts", ast.ListComp: "comprehensions", ast.SetComp: "comprehensions",
    ast.DictComp: "comprehensions", ast.GeneratorExp: "generator expressions",
    ast.JoinedStr: "strings", ast.FormattedValue: "strings", ast.Slice: "slices",
    ast.Await: "await", ast.Yield: "yield", ast.YieldFrom: "yield",
}
_ALLOWED_NAMES = ", ".join(["t", *CONSTANTS, *FUNCTIONS, *HELPERS])


def _check_syntax(tree: ast.Expression, source: str) -> None:
    """Whitelist, size and depth checks on the AST, before any sympy work."""
    count = 0
    stack = [(tree.body, 1)]
    while stack:
        node, depth = stack.pop()
        count += 1
        if count > MAX_NODES:
            raise _Reject(f"has more than {MAX_NODES} terms (limit MAX_NODES)")
        if depth > MAX_DEPTH:
            raise _Reject(f"nests deeper than {MAX_DEPTH} levels (limit MAX_DEPTH)")
        children = []
        if isinstance(node, ast.Constant):
            _check_literal(node)
        elif isinstance(node, ast.Name):
            if node.id not in ("t", *CONSTANTS):
                raise _Reject(_name_reason(node.id, called=False))
        elif isinstance(node, ast.UnaryOp):
            if not isinstance(node.op, (ast.UAdd, ast.USub)):
                op = {ast.Not: "not", ast.Invert: "~"}.get(type(node.op), type(node.op).__name__)
                raise _Reject(f"uses the operator {op}; only + - * / ** (or ^) are allowed")
            children = [node.operand]
        elif isinstance(node, ast.BinOp):
            if type(node.op) not in _BINARY:
                op = _BAD_BINARY.get(type(node.op), type(node.op).__name__)
                raise _Reject(f"uses the operator {op}; only + - * / ** (or ^) are allowed")
            children = [node.left, node.right]
        elif isinstance(node, ast.Call):
            children = _check_call(node)
        else:
            what = _CONSTRUCTS.get(type(node), type(node).__name__)
            raise _Reject(f"uses {what}, which is not allowed in an expression of t")
        stack.extend((child, depth + 1) for child in children)


def _check_literal(node: ast.Constant) -> None:
    value = node.value
    if isinstance(value, bool) or value is None or value is Ellipsis:
        raise _Reject(f"uses {value!r}, which is not a number")
    if isinstance(value, (str, bytes)):
        raise _Reject("uses a string; give the expression itself, e.g. 0.05*sin(pi*t)")
    if isinstance(value, complex):
        raise _Reject("uses a complex number; the expression must be real")
    if isinstance(value, int):
        if abs(value) > MAX_CONSTANT:
            raise _Reject(f"uses a number above the limit {MAX_CONSTANT:g} in magnitude (MAX_CONSTANT)")
    elif isinstance(value, float):
        if not math.isfinite(value) or abs(value) > MAX_CONSTANT:
            raise _Reject(f"uses a number above the limit {MAX_CONSTANT:g} in magnitude (MAX_CONSTANT)")
    else:
        raise _Reject(f"uses the constant {type(value).__name__}, which is not a number")


def _name_reason(name: str, called: bool) -> str:
    if name in NON_SMOOTH:
        return f"uses {name}, which is not differentiable: {_SMOOTH_HINT}"
    if name in FUNCTIONS or name in HELPERS:
        return f"uses the function {name} without calling it; write {name}(...)"
    if name in ("t", *CONSTANTS) and called:
        return f"calls {name}, which is not a function"
    return f"uses the unknown name {name!r}; allowed: {_ALLOWED_NAMES}"


def _check_call(node: ast.Call) -> list:
    if not isinstance(node.func, ast.Name):
        if isinstance(node.func, ast.Attribute):
            raise _Reject(f"calls the method .{node.func.attr}(); attribute access and method calls "
                          "are not allowed")
        what = _CONSTRUCTS.get(type(node.func), "an expression")
        raise _Reject(f"calls {what} instead of a function name; write e.g. sin(t)")
    name = node.func.id
    if name not in FUNCTIONS and name not in HELPERS:
        raise _Reject(_name_reason(name, called=True))
    if node.keywords:
        raise _Reject(f"passes keyword arguments to {name}; give them by position")
    if any(isinstance(a, ast.Starred) for a in node.args):
        raise _Reject(f"passes starred arguments (*args) to {name}")
    arity = 3 if name in HELPERS else 1
    if len(node.args) != arity:
        usage = f"{name}(t, t0, duration)" if name in HELPERS else f"{name}(x)"
        raise _Reject(f"calls {name} with {len(node.args)} argument(s); write {usage}")
    return list(node.args)


# -- building the sympy expression ----------------------------------------------------------

class _Builder:
    """Builds the sympy expression of a checked AST, bounding every constant on the way."""

    def __init__(self, source: str, cancel: threading.Event):
        self.source = source
        self.cancel = cancel

    def text(self, node) -> str:
        segment = ast.get_source_segment(self.source, node)
        if segment is None:  # pragma: no cover - every node of a parsed source has a position
            segment = "<sub-expression>"
        return segment if len(segment) <= 60 else segment[:57] + "..."

    def build(self, node) -> sp.Expr:
        if self.cancel.is_set():
            raise _Reject("was abandoned (time limit)")
        if isinstance(node, ast.Constant):
            if isinstance(node.value, int):
                return sp.Integer(node.value)
            segment = ast.get_source_segment(self.source, node) or repr(node.value)
            try:
                return sp.Float(segment)  # what sympify's auto_number does: Float('0.05')
            except (ValueError, TypeError):
                return sp.Float(node.value)
        if isinstance(node, ast.Name):
            return T if node.id == "t" else CONSTANTS[node.id]
        if isinstance(node, ast.UnaryOp):
            operand = self.build(node.operand)
            return self.constant(-operand if isinstance(node.op, ast.USub) else +operand, node)
        if isinstance(node, ast.BinOp):
            left, right = self.build(node.left), self.build(node.right)
            if isinstance(node.op, ast.Pow):
                return self.power(left, right, node)
            op = type(node.op)
            value = (left + right if op is ast.Add else left - right if op is ast.Sub
                     else left * right if op is ast.Mult else left / right)
            return self.constant(value, node)
        if isinstance(node, ast.Call):
            name = node.func.id
            args = [self.build(a) for a in node.args]
            if name in HELPERS:
                return self.helper(name, args, node)
            return self.constant(FUNCTIONS[name](args[0]), node)
        raise _Reject(f"uses {type(node).__name__}")  # pragma: no cover - _check_syntax rejects it

    def constant(self, value, node) -> sp.Expr:
        """``value`` if it depends on ``t`` or is a bounded constant."""
        if not isinstance(value, sp.Expr):
            raise _Reject(f"{self.text(node)} is not a scalar expression")
        if value.is_Number:
            if value is sp.nan or value.is_infinite:
                raise _Reject(f"{self.text(node)} is not finite (division by zero?)")
            if abs(value) > MAX_CONSTANT:
                raise _Reject(f"the constant {self.text(node)} exceeds {MAX_CONSTANT:g} in magnitude "
                              "(limit MAX_CONSTANT)")
            if value.is_Rational and max(abs(value.p), value.q) >= 10**MAX_DIGITS:
                raise _Reject(f"the exact constant {self.text(node)} has more than {MAX_DIGITS} digits "
                              "(limit MAX_DIGITS)")
        elif value in (sp.zoo, sp.nan):
            raise _Reject(f"{self.text(node)} is not finite (division by zero?)")
        return value

    def power(self, base, exponent, node) -> sp.Expr:
        where = self.text(node)
        base_t, exp_t = T in base.free_symbols, T in exponent.free_symbols
        if exp_t:
            if base_t:
                raise _Reject(f"{where}: a power whose base and exponent both depend on t is not "
                              "allowed; write exp(g(t)*log(f(t)))")
            b = _real_constant(base, f"the base of {where}")
            if not 0 < b <= MAX_CONSTANT:
                raise _Reject(f"{where}: a power with an exponent that depends on t needs a positive "
                              f"constant base up to {MAX_CONSTANT:g}; use exp(...)")
            return base**exponent
        e = _real_constant(exponent, f"the exponent of {where}")
        if base_t:
            if abs(e) > MAX_EXPONENT:
                raise _Reject(f"{where}: the exponent {e:g} of an expression of t exceeds "
                              f"{MAX_EXPONENT} in magnitude (limit MAX_EXPONENT)")
            return self.powers_of_t(base**exponent, node)
        # both constant: compute only when the result stays a modest number
        try:
            b = abs(_evaluate(base))
        except _NotFinite:
            raise _Reject(f"the base of {where} is not finite in double precision") from None
        if not math.isfinite(b):
            raise _Reject(f"the base of {where} is not finite in double precision")
        if b == 0.0:
            if e < 0:
                raise _Reject(f"{where} divides by zero")
        elif b != 1.0:
            magnitude = e * math.log10(b)
            if magnitude > math.log10(MAX_CONSTANT):
                raise _Reject(f"the constant {where} exceeds {MAX_CONSTANT:g} in magnitude "
                              "(limit MAX_CONSTANT)")
            if magnitude < -300:
                raise _Reject(f"the constant {where} underflows double precision (below 1e-300)")
        # sympy computes powers of exact numbers exactly, also inside roots: sqrt(r)**n -> r**(n/2)
        digits = abs(e) * max((math.log10(max(abs(r.p), r.q)) for r in base.atoms(sp.Rational)),
                              default=0.0)
        if digits > MAX_DIGITS:
            raise _Reject(f"the exact constant {where} would have more than {MAX_DIGITS} digits "
                          "(limit MAX_DIGITS)")
        return self.constant(base**exponent, node)

    def powers_of_t(self, value, node) -> sp.Expr:
        """Check the exponents sympy produced by combining powers, e.g. ``(t**20)**20``."""
        for sub in sp.preorder_traversal(value):
            if sub.is_Pow and T in sub.base.free_symbols and sub.exp.is_Number \
                    and abs(sub.exp) > MAX_EXPONENT:
                raise _Reject(f"{self.text(node)} gives the power t-exponent {sub.exp}, above "
                              f"{MAX_EXPONENT} in magnitude (limit MAX_EXPONENT)")
        return value

    def helper(self, name, args, node) -> sp.Expr:
        first, t0, duration = args
        for label, value in (("t0", t0), ("duration", duration)):
            if T in value.free_symbols:
                raise _Reject(f"{name}: {label} must be a number, not an expression of t; "
                              f"write {name}(t, t0, duration)")
        t0 = _real_constant(t0, f"{name}: t0")
        duration = _real_constant(duration, f"{name}: duration")
        try:
            return HELPERS[name](first, t0, duration)
        except InputError as exc:
            raise _Reject(f"{exc.field} = {exc.value!r}: {exc.reason}") from None


# -- parse_expression -----------------------------------------------------------------------

_ORDINAL = {1: "first", 2: "second", 3: "third", 4: "fourth"}


def _tree_size(expr, limit: int) -> int:
    size = 0
    for _ in sp.preorder_traversal(expr):
        size += 1
        if size > limit:
            break
    return size


def _check_smooth(expr, what: str) -> None:
    bad = sorted({f.func.__name__ for f in expr.atoms(sp.Function) if f.func not in _SMOOTH_CLASSES})
    if bad:
        raise _Reject(f"{what} contains {', '.join(bad)}, which is not differentiable: {_SMOOTH_HINT}")


def _check_at_zero(expr, what: str, hint: str = "") -> None:
    try:
        value = _evaluate(expr, 0.0)
    except _NotFinite:
        value = complex(math.nan, 0.0)
    if not _is_real_finite(value):
        raise _Reject(f"{what} is not real and finite at t = 0{hint}")


def _process(tree: ast.Expression, source: str, derivatives: int, cancel: threading.Event) -> sp.Expr:
    """Build and check the expression (runs in the worker thread)."""
    expr = _Builder(source, cancel).build(tree.body)
    if not isinstance(expr, sp.Expr):  # pragma: no cover - every construct builds an Expr
        raise _Reject("is not a scalar expression of t")
    extra = expr.free_symbols - {T}
    if extra:  # pragma: no cover - the grammar has no other names
        raise _Reject(f"uses unknown name(s) {', '.join(sorted(map(str, extra)))}; only t is allowed")
    _check_smooth(expr, "the expression")
    _check_at_zero(expr, "the expression")
    current = expr
    for order in range(1, derivatives + 1):
        if cancel.is_set():
            raise _Reject("was abandoned (time limit)")
        if _tree_size(current, MAX_TREE) > MAX_TREE:
            raise _Reject(f"is too complex: its derivative of order {order - 1} has more than "
                          f"{MAX_TREE} nodes (limit MAX_TREE)")
        current = sp.diff(current, T)
        what = f"its {_ORDINAL.get(order, f'{order}th')} derivative"
        _check_smooth(current, what)
        _check_at_zero(current, what, f" ({derivatives} derivatives are needed; "
                                      "x_d must be differentiable four times and f_d once)")
    return expr


def _cpu_seconds(thread):
    """A function giving ``thread``'s CPU time [s] (infinity once it has ended; its wall time where the
    platform has no per-thread clock, so that the limit is then the wall-clock one)."""
    started = time.monotonic() - TIME_LIMIT   # called after the first join of TIME_LIMIT
    try:
        clock = time.pthread_getcpuclockid(thread.ident)
    except (AttributeError, OSError, TypeError):
        return lambda: time.monotonic() - started

    def seconds():
        try:
            return time.clock_gettime(clock)
        except OSError:                        # the thread has just ended
            return math.inf
    return seconds


def _run_limited(tree, source: str, derivatives: int) -> sp.Expr:
    """:func:`_process` in a daemon thread, abandoned after :data:`TIME_LIMIT` s of its CPU time (:data:`WALL_LIMIT` at most)."""
    outcome = {}
    cancel = threading.Event()

    def work():
        try:
            outcome["value"] = _process(tree, source, derivatives, cancel)
        except _Reject as exc:
            outcome["reject"] = exc
        except RecursionError:
            outcome["reject"] = _Reject("nests too deeply for the symbolic engine (RecursionError)")
        except MemoryError:
            outcome["reject"] = _Reject("is too large: the symbolic engine ran out of memory")
        except BaseException as exc:  # noqa: BLE001 - sympy raises many types; none may escape
            outcome["reject"] = _Reject(f"could not be processed ({type(exc).__name__})")

    worker = threading.Thread(target=work, name="ehss-expression", daemon=True)
    started = time.monotonic()
    worker.start()
    worker.join(TIME_LIMIT)      # most parses end here; a slow one is judged by its own CPU time
    cpu = _cpu_seconds(worker)
    while worker.is_alive() and cpu() < TIME_LIMIT and time.monotonic() - started < WALL_LIMIT:
        worker.join(0.05)
    if worker.is_alive():
        cancel.set()
        raise _Reject(f"is too complex: building and differentiating it took longer than "
                      f"{TIME_LIMIT:g} s (limit TIME_LIMIT)")
    if "reject" in outcome:
        raise outcome["reject"]
    return outcome["value"]


@functools.lru_cache(maxsize=256)
def _parse(source: str, derivatives: int) -> sp.Expr:
    if not source:
        raise _Reject("is empty; give an expression of t, e.g. 0.05*sin(pi*t)")
    if len(source) > MAX_LENGTH:
        raise _Reject(f"is longer than {MAX_LENGTH} characters (limit MAX_LENGTH)")
    for char in source:
        if not (" " <= char <= "~" or char == "\t"):
            raise _Reject(f"contains the character {char!r} (U+{ord(char):04X}); "
                          "only printable ASCII is allowed")
    code = source.replace("^", "**")
    try:
        tree = ast.parse(code, mode="eval")
    except SyntaxError as exc:
        where = f" at column {exc.offset}" if exc.offset else ""
        message = (exc.msg or "invalid syntax").splitlines()[0] if exc.msg else "invalid syntax"
        raise _Reject(f"is not a valid expression of t ({message}{where})") from None
    except (ValueError, RecursionError, MemoryError, OverflowError) as exc:
        raise _Reject(f"is not a valid expression of t ({type(exc).__name__})") from None
    try:
        _check_syntax(tree, code)
    except (RecursionError, MemoryError):  # pragma: no cover - the walk is iterative
        raise _Reject("is too large to check") from None
    return _run_limited(tree, code, derivatives)


def parse_expression(field: str, text, *, derivatives: int = 0) -> sp.Expr:
    """Parse ``text`` as a real, smooth expression of ``t`` alone.

    Parameters
    ----------
    field : str
        Name used in the error message (e.g. ``"scenario.x_d"``).
    text : str, int or float
        The expression, e.g. ``"0.05*sin(pi*t)"`` or ``"0.01*smooth_step(t, 0.5, 0.05)"``;
        ``^`` is read as a power. A number stands for a constant.
    derivatives : int, optional
        How many derivatives (0 .. :data:`MAX_DERIVATIVES`) must exist: they are
        computed under :data:`TIME_LIMIT` and each must be smooth and real and
        finite at ``t = 0`` (4 for ``x_d``, 1 for ``f_d``).

    Returns
    -------
    sympy.Expr
        The expression, equal to ``sympy.sympify`` of the same text for every
        valid input; its only free symbol is :data:`T`.

    Raises
    ------
    InputError
        For anything outside the grammar (see the module docstring), a limit
        exceeded (the reason names it), a non-smooth function, an expression that
        is not real and finite at ``t = 0``, a derivative that is not, or a run
        past :data:`TIME_LIMIT`. Nothing else is raised.

    Examples
    --------
    >>> parse_expression("scenario.x_d", "0.05*sin(pi*t)", derivatives=4)
    0.05*sin(pi*t)
    >>> parse_expression("scenario.f_d", "2^3*t")
    8*t
    """
    if isinstance(derivatives, bool) or not isinstance(derivatives, int) \
            or not 0 <= derivatives <= MAX_DERIVATIVES:
        raise InputError("derivatives", derivatives, f"must be an integer in 0..{MAX_DERIVATIVES}")
    if isinstance(text, bool) or not isinstance(text, (str, int, float)):
        raise InputError(field, text, "must be an expression of t (string or number)")
    if isinstance(text, float) and not math.isfinite(text):
        raise InputError(field, text, "must be finite")
    try:
        source = str(text).strip()
    except (ValueError, MemoryError):  # int too large to convert to str
        raise InputError(field, text, f"is longer than {MAX_LENGTH} characters (limit MAX_LENGTH)") from None
    try:
        return _parse(source, derivatives)
    except _Reject as exc:
        raise InputError(field, text, exc.reason) from None
    except RecursionError:  # pragma: no cover - defensive
        raise InputError(field, text, "nests too deeply (RecursionError)") from None
    except MemoryError:  # pragma: no cover - defensive
        raise InputError(field, text, "is too large (MemoryError)") from None
