"""The controller registry: each controller defined once, read by every layer above.

A :class:`Controller` is one complete definition: its states and their initial
values, its gains (names, validation, and how a :class:`~ehss_design.design.Design`
sets them), its two equations, its label and plot style, and the design-file
tables it reads. Everything else is produced from that one definition:

* the compiled engine kernel (:mod:`ehss_design.simulation.kernels` generates it
  from :attr:`Controller.output` and :attr:`Controller.rates`);
* the tight-tolerance scipy reference (:mod:`ehss_design.simulation.reference`);
* the python-control blocks and interconnections (:mod:`ehss_design.design.loops`);
* the symbolic and linear parts (:func:`symbolic_equations`, :func:`linear_part`)
  used by the discrete-time controller and the C and Python code generators.

The equations
-------------
``output(z, y, r, g, m) -> (u, f_hat)`` and ``rates(z, y, r, u, g, m) -> dz``
take the controller state ``z`` (a tuple, in :attr:`Controller.states` order),
the measurements ``y`` (:class:`Measurement`: ``x1`` [m], ``x2`` [m/s], ``x3``
[m/s^2]), the reference ``r`` (:class:`Reference`: ``x_d`` [m] and its first three
derivatives), the gains ``g`` (a namedtuple of :attr:`Controller.gain_names`), the
nominal model ``m`` (:class:`NominalModel`: ``R1`` [1/s^2], ``R2`` [m/(s^3 V)] of
eq 5 at ``P_L = 0``) and, for ``rates``, the applied (saturated) command ``u``
[V]. ``output`` returns the unsaturated command and the controller's estimate of
the lumped disturbance ``f_u`` [m/s^3] (0.0 if it has none). Both are written
with arithmetic and ``math`` functions only, without branches on their
arguments: then numba compiles them, sympy traces them, and C is generated from
them.

Registering
-----------
``register(Controller(...))`` adds a definition; the built-in ones are
registered when :mod:`ehss_design.design` is imported. Registering twice under
one name is an error unless ``replace=True``. Nothing depends on the order of
registration: listings are sorted by :attr:`Controller.order`, then name.

Free design parameters
----------------------
:attr:`Controller.tunables` declares the parameters of a controller's design
that an engineer (or ``ehss-design tune``) chooses: its bandwidths and the
pattern ratios it exposes, each a :class:`Tunable` naming a design-file key
(``"observer.bandwidth"``) that :meth:`~ehss_design.design.Design.with_values`
accepts, with its unit, a search range and a scale. :func:`tunables` lists
them; :func:`tunable_values` gives their values in a design.
"""

import collections
import dataclasses
import functools
import hashlib
import inspect
import math
import types
import warnings
from typing import Callable

from ehss_design.errors import InputError
from ehss_design.model.cache import disk_cached
from ehss_design.results import frozen
from ehss_design.results import Result

__all__ = [
    "Measurement",
    "Reference",
    "LegacyReference",
    "OLD_REFERENCE_NAMES",
    "reads_old_reference_names",
    "NominalModel",
    "MEASUREMENTS",
    "REFERENCES",
    "Controller",
    "ControllerGains",
    "Tunable",
    "tunables",
    "tunable_values",
    "NotLinear",
    "register",
    "unregister",
    "get",
    "names",
    "controllers",
    "symbolic_equations",
    "linear_part",
    "LinearPart",
    "symbolic_initial_state",
    "source_digest",
]

#: Measured plant signals a controller receives: position [m], velocity [m/s], acceleration [m/s^2].
Measurement = collections.namedtuple("Measurement", ["x1", "x2", "x3"])
#: 0.2's names of the reference fields -> their names now (the one spelling ``x_d`` of the paper and the design file).
OLD_REFERENCE_NAMES = {"xd": "x_d", "dxd": "dx_d", "ddxd": "ddx_d", "dddxd": "dddx_d"}


class Reference(collections.namedtuple("Reference", ["x_d", "dx_d", "ddx_d", "dddx_d"])):
    """Reference position ``x_d`` [m] and its first three time derivatives ``dx_d, ddx_d, dddx_d`` [m/s, m/s^2, m/s^3].

    The fields were ``xd, dxd, ddxd, dddxd`` until 0.2; those names still read the fields, with a
    :class:`DeprecationWarning`, for one release (a registered controller that reads them is told so at
    :func:`register`, and its compiled kernel gets a reference with those field names).
    """

    __slots__ = ()


def _old_reference_field(old, new):
    def read(self):
        warnings.warn(f"Reference.{old} is deprecated: it is Reference.{new} (x_d everywhere)", DeprecationWarning,
                      stacklevel=2)
        return getattr(self, new)

    read.__doc__ = f"Deprecated name of :attr:`{new}`."
    return property(read)


for _old, _new in OLD_REFERENCE_NAMES.items():
    setattr(Reference, _old, _old_reference_field(_old, _new))

#: The reference with 0.2's field names, for the compiled kernel of a controller that still reads them.
LegacyReference = collections.namedtuple("LegacyReference", list(OLD_REFERENCE_NAMES))
#: The nominal model a controller knows: ``R1`` [1/s^2] and ``R2`` at ``P_L = 0`` [m/(s^3 V)] (eq 5).
NominalModel = collections.namedtuple("NominalModel", ["R1", "R2"])

MEASUREMENTS = Measurement._fields
REFERENCES = Reference._fields

_SCALES = ("log", "linear")
_KINDS = ("float", "int")
_ROLES = (None, "tracking_bandwidth", "observer_bandwidth")


@dataclasses.dataclass(frozen=True)
class Tunable(Result):
    """One free parameter of a controller's design: a design-file key, its unit and its search range.

    Parameters
    ----------
    key : str
        The design-file key, ``"table.key"`` (e.g. ``"observer.bandwidth"``),
        as :meth:`~ehss_design.design.Design.with_values` takes it; the table is
        one of the controller's :attr:`~Controller.tables`.
    label : str
        Display name with its symbol, e.g. ``"observer bandwidth omega_o"``.
    unit : str
        SI unit of the value (``""`` for a ratio).
    lower, upper : float
        The range searched by default (``[tune] bounds`` narrows or moves it),
        ``lower < upper``; both positive on a ``"log"`` scale.
    scale : {"log", "linear"}
        How the range is searched and drawn: bandwidths and ratios spread over
        decades are ``"log"``.
    kind : {"float", "int"}
        ``"int"`` for a count (e.g. an observer's order); searched on the integers.
    below : str, optional
        The key of another tunable of the same controller this one must stay
        below (LADRC's tracking bandwidth below its observer bandwidth).
    provenance : tuple of str
        Where the value is found in the gains' provenance when the design file
        leaves the key out (e.g. ``("law", "bandwidth")`` for a tracking
        bandwidth derived as a tenth of the observer's); see :func:`tunable_values`.
    role : str, optional
        What the parameter is, for a tuner's objective: ``"tracking_bandwidth"``
        (the one ``ehss-design tune`` maximises by default; at most one per
        controller), ``"observer_bandwidth"``, or None.

    Examples
    --------
    >>> t = Tunable("observer.bandwidth", "observer bandwidth omega_o", "rad/s", 30.0, 3.0e4)
    >>> t.table, t.name, t.contains(450.0), t.clip(1e5)
    ('observer', 'bandwidth', True, 30000.0)
    """

    key: str
    label: str
    unit: str
    lower: float
    upper: float
    scale: str = "log"
    kind: str = "float"
    below: str = None
    provenance: tuple = ()
    role: str = None

    def __post_init__(self):
        field = f"tunable {self.key}"
        if not isinstance(self.key, str) or self.key.count(".") != 1 or \
                not all(part.isidentifier() for part in self.key.split(".")):
            raise InputError("tunable.key", self.key, "must be table.key, e.g. observer.bandwidth")
        if self.scale not in _SCALES:
            raise InputError(f"{field}.scale", self.scale, f"must be one of {', '.join(_SCALES)}")
        if self.kind not in _KINDS:
            raise InputError(f"{field}.kind", self.kind, f"must be one of {', '.join(_KINDS)}")
        for name in ("lower", "upper"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise InputError(f"{field}.{name}", value, "must be a finite number")
            if self.scale == "log" and value <= 0:
                raise InputError(f"{field}.{name}", value, "must be positive on a log scale")
            object.__setattr__(self, name, int(value) if self.kind == "int" else float(value))
        if self.role not in _ROLES:
            raise InputError(f"{field}.role", self.role, f"must be one of {', '.join(map(str, _ROLES))}")
        if not self.lower < self.upper:
            raise InputError(f"{field}.upper", self.upper, f"must exceed the lower bound {self.lower:g}")
        object.__setattr__(self, "provenance", tuple(self.provenance))

    @property
    def table(self) -> str:
        """The design-file table of :attr:`key`."""
        return self.key.split(".")[0]

    @property
    def name(self) -> str:
        """The key's name inside its table."""
        return self.key.split(".")[1]

    def contains(self, value) -> bool:
        """Whether ``value`` lies in ``[lower, upper]``."""
        return self.lower <= value <= self.upper

    def clip(self, value):
        """``value`` moved into ``[lower, upper]`` (rounded for an ``"int"``)."""
        value = min(max(value, self.lower), self.upper)
        return int(round(value)) if self.kind == "int" else float(value)

    def with_bounds(self, lower=None, upper=None) -> "Tunable":
        """A copy with other bounds (each ``None`` keeps the current one), checked as at construction."""
        return dataclasses.replace(self, lower=self.lower if lower is None else lower,
                                   upper=self.upper if upper is None else upper)


@dataclasses.dataclass(frozen=True, eq=False)
class Controller:
    """One controller: observer and law, states, gains, label, style, design-file tables.

    Parameters
    ----------
    name : str
        Registry key, used in the CLI, the design file and every result
        (lower case letters, digits and ``_``).
    label : str
        Display name, e.g. ``"CFO-BSMC"``.
    description : str
        One line for listings and the design-file reference.
    states : tuple of str
        Names of the controller states ``z`` (may be empty).
    gain_names : tuple of str
        Names of the gains the equations read from ``g``, in order.
    output, rates : callable
        The equations (see the module docstring).
    design_gains : callable
        ``design_gains(design) -> (values, provenance)``: the gains for a
        :class:`~ehss_design.design.Design` as a ``{name: float}`` mapping (every
        name of :attr:`gain_names`, validated) and a JSON-safe mapping saying where
        they came from (e.g. ``{"observer": {"method": "pole placement",
        "bandwidth": 450.0, "pattern": "paper"}}``).
    tables : tuple of ehss_design.model.schema.Table
        The design-file tables the controller reads (shared tables, such as
        ``[observer]``, are named by the ones that define them).
    initial_state : callable, optional
        ``initial_state(y, r, g, m) -> tuple``; default all zeros.
    estimates_disturbance : bool
        Whether ``f_hat`` is a meaningful estimate of ``f_u`` (False for PID).
    observer : str, optional
        The observer of :mod:`ehss_design.design.observers` the controller
        uses (``"cfo"``, ``"eso"``), for the error-tracking analyses.
    integrators : tuple of str
        States that integrate the tracking error; their rate is frozen while
        the valve command is saturated in the direction they push it
        (conditional integration, the anti-windup of every layer).
    style : dict
        matplotlib line properties (``color``, ``linestyle``, ...).
    order : int
        Position in listings (ties broken by name).
    checks : callable, optional
        ``checks(gains: ControllerGains) -> {name: result}``, design conditions
        with ``.conditions`` and ``.satisfied`` (e.g. Theorem 2).
    tunables : tuple of Tunable
        The free parameters of the design (bandwidths, ratios, orders), each a
        key of one of :attr:`tables`; what ``ehss-design tune`` chooses and a
        user interface offers as sliders. Empty: nothing to tune.
    measurements : tuple of str
        The measurements ``output`` and ``rates`` read, among ``x1, x2, x3``
        (default all three). A design whose ``[sensors]`` give one of them as
        ``none`` cannot run the controller (:mod:`ehss_design.model.sensors`);
        the tests check each declaration against the equations.
    """

    name: str
    label: str
    description: str
    states: tuple
    gain_names: tuple
    output: Callable
    rates: Callable
    design_gains: Callable
    tables: tuple = ()
    initial_state: Callable = None
    estimates_disturbance: bool = True
    observer: str = None
    integrators: tuple = ()
    style: dict = dataclasses.field(default_factory=dict)
    order: int = 100
    checks: Callable = None
    tunables: tuple = ()
    measurements: tuple = ("x1", "x2", "x3")

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name.isidentifier() or self.name != self.name.lower():
            raise InputError("controller.name", self.name, "must be a lower-case identifier")
        for attr in ("states", "gain_names", "integrators"):
            object.__setattr__(self, attr, tuple(getattr(self, attr)))
            if not all(isinstance(v, str) and v.isidentifier() for v in getattr(self, attr)):
                raise InputError(f"controller.{attr}", getattr(self, attr), "must be identifiers")
        if len(set(self.gain_names)) != len(self.gain_names):
            raise InputError("controller.gain_names", self.gain_names, "must be distinct")
        unknown = set(self.integrators) - set(self.states)
        if unknown:
            raise InputError("controller.integrators", sorted(unknown), "must be states")
        for attr in ("output", "rates", "design_gains"):
            if not callable(getattr(self, attr)):
                raise InputError(f"controller.{attr}", getattr(self, attr), "must be callable")
        object.__setattr__(self, "tables", tuple(self.tables))
        object.__setattr__(self, "tunables", tuple(self.tunables))
        object.__setattr__(self, "measurements", tuple(self.measurements))
        if not self.measurements or not set(self.measurements) <= set(MEASUREMENTS) \
                or len(set(self.measurements)) != len(self.measurements):
            raise InputError("controller.measurements", self.measurements, f"must be distinct among {', '.join(MEASUREMENTS)}")
        self._check_tunables()

    def _check_tunables(self):
        tables = {t.name: t for t in self.tables}
        keys = [t.key for t in self.tunables if isinstance(t, Tunable)]
        for tunable in self.tunables:
            if not isinstance(tunable, Tunable):
                raise InputError(f"controller {self.name}.tunables", tunable, "must be Tunable definitions")
            table = tables.get(tunable.table)
            if table is None:
                raise InputError(f"controller {self.name}.tunables", tunable.key,
                                 f"names a table that is not one of the controller's ({', '.join(tables) or 'none'})")
            if tunable.name not in table.key_names():
                raise InputError(f"controller {self.name}.tunables", tunable.key,
                                 f"is not a key of [{table.name}] (known: {', '.join(table.key_names())})")
            if table.key(tunable.name).kind not in ("number", "integer"):
                raise InputError(f"controller {self.name}.tunables", tunable.key,
                                 f"is a {table.key(tunable.name).kind}, not a number")
            if tunable.below is not None and (tunable.below not in keys or tunable.below == tunable.key):
                raise InputError(f"controller {self.name}.tunables", tunable.below,
                                 f"({tunable.key} below) must be another tunable of the controller")
        if len(set(keys)) != len(keys):
            raise InputError(f"controller {self.name}.tunables", keys, "name a key twice")
        if sum(t.role == "tracking_bandwidth" for t in self.tunables) > 1:
            raise InputError(f"controller {self.name}.tunables", keys, "declare at most one tracking bandwidth")

    @functools.cached_property
    def gains_type(self):
        """The namedtuple of :attr:`gain_names` the equations receive as ``g``."""
        return collections.namedtuple(f"{self.name.title().replace('_', '')}Gains", self.gain_names)

    def gains(self, design) -> "ControllerGains":
        """The gains of this controller for ``design`` (see :attr:`design_gains`)."""
        values, provenance = self.design_gains(design)
        return ControllerGains.build(self, values, provenance)

    def initial_values(self, y, r, g, m) -> tuple:
        """The initial controller state for the first measurement and reference (zeros by default)."""
        if self.initial_state is None:
            return (0.0,) * len(self.states)
        return tuple(self.initial_state(y, r, g, m))

    def table_names(self) -> tuple:
        """Names of :attr:`tables`."""
        return tuple(t.name for t in self.tables)


@dataclasses.dataclass(frozen=True)
class ControllerGains(Result):
    """The gains of one controller and where they came from.

    Attributes
    ----------
    controller : str
    values : dict
        Gain name -> value, in the controller's :attr:`~Controller.gain_names` order.
    provenance : dict
        Per component, how the gains were obtained (method, bandwidth, table, ...).
    """

    controller: str
    values: dict
    provenance: dict = dataclasses.field(default_factory=dict)

    def __post_init__(self):
        # shared by the gains cache with every later equal design: read-only (dict(gains.values) to change a copy)
        object.__setattr__(self, "values", frozen(dict(self.values)))
        object.__setattr__(self, "provenance", frozen(dict(self.provenance)))

    @classmethod
    def build(cls, controller: Controller, values, provenance=None) -> "ControllerGains":
        """Validate ``values`` against ``controller``'s gain names (finite numbers, all present).

        ``values`` may be a mapping or a :class:`ControllerGains`, which must be ``controller``'s own.
        """
        if isinstance(values, ControllerGains):
            if values.controller != controller.name:
                raise InputError(f"{controller.name} gains", values.controller,
                                 f"are the gains of controller {values.controller!r}, not of {controller.name!r}")
            provenance = values.provenance if provenance is None else provenance
            values = values.values
        values = dict(values)
        missing = [n for n in controller.gain_names if n not in values]
        extra = [n for n in values if n not in controller.gain_names]
        if missing or extra:
            raise InputError(f"{controller.name} gains", ", ".join(missing or extra),
                             "missing" if missing else f"unknown (known: {', '.join(controller.gain_names)})")
        out = {}
        for name in controller.gain_names:
            value = values[name]
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise InputError(f"{controller.name}.{name}", value, "must be a finite number")
            out[name] = float(value)
        return cls(controller.name, out, dict(provenance or {}))

    def as_tuple(self, controller: Controller = None):
        """The namedtuple the equations receive (see :attr:`Controller.gains_type`)."""
        controller = controller or get(self.controller)
        return controller.gains_type(*(self.values[n] for n in controller.gain_names))

    def vector(self) -> list:
        """The values in order, as floats."""
        return list(self.values.values())


class NotLinear(ValueError):
    """A controller's equations are not linear in its states, measurements, reference and command."""


# ----------------------------------------------------------------------------- the registry

_REGISTRY: dict = {}


def register(controller: Controller, *, replace: bool = False) -> Controller:
    """Add ``controller`` to the registry (and return it).

    Raises
    ------
    InputError
        When the name is taken (unless ``replace``) or the definition's
        equations do not have the documented form (checked by tracing them
        with sympy once).
    """
    if not isinstance(controller, Controller):
        raise InputError("controller", controller, "must be a Controller")
    if controller.name in _REGISTRY and not replace:
        raise InputError("controller", controller.name, "is already registered (replace=True to redefine it)")
    if reads_old_reference_names(controller):
        warnings.warn(f"controller {controller.name!r} reads the reference as r.xd, r.dxd, r.ddxd or r.dddxd: these "
                      "names are deprecated, write r.x_d, r.dx_d, r.ddx_d, r.dddx_d", DeprecationWarning, stacklevel=2)
    with warnings.catch_warnings():     # told once above, not once per traced read
        warnings.filterwarnings("ignore", message="Reference\\.", category=DeprecationWarning)
        _check_shapes(controller)
    _REGISTRY[controller.name] = controller
    symbolic_equations.cache_clear()
    _linear_functions.cache_clear()
    return controller


def _names_read(code) -> set:
    names = set(code.co_names)
    for const in code.co_consts:
        if isinstance(const, types.CodeType):
            names |= _names_read(const)
    return names


def reads_old_reference_names(controller) -> bool:
    """Whether the controller's equations read the reference by 0.2's field names (``r.xd`` ...).

    Looks at the attribute names its ``output``, ``rates`` and ``initial_state`` functions (and the
    functions defined in them) read; such a controller gets :data:`LegacyReference` in its compiled kernel.
    """
    functions = (controller.output, controller.rates, controller.initial_state)
    codes = [getattr(f, "__code__", None) for f in functions if f is not None]
    return any(set(OLD_REFERENCE_NAMES) & _names_read(code) for code in codes if code is not None)


def unregister(name: str) -> None:
    """Remove controller ``name`` from the registry (for tests and interactive redefinition).

    Unknown names are ignored. A plugin file (``[design] plugins``) that
    registered it is run again by the next design that names the file.
    """
    _REGISTRY.pop(name, None)
    symbolic_equations.cache_clear()
    _linear_functions.cache_clear()


def get(name) -> Controller:
    """The registered controller ``name``; an :class:`InputError` lists the known ones."""
    if isinstance(name, Controller):
        return name
    try:
        return _REGISTRY[name]
    except (KeyError, TypeError):
        raise InputError("controller", name, f"must be one of {', '.join(names())}") from None


def controllers() -> tuple:
    """Every registered controller, sorted by (order, name)."""
    return tuple(sorted(_REGISTRY.values(), key=lambda c: (c.order, c.name)))


def names() -> tuple:
    """Names of :func:`controllers`."""
    return tuple(c.name for c in controllers())


def tunables(name) -> tuple:
    """The free design parameters of controller ``name`` (its :attr:`Controller.tunables`).

    Examples
    --------
    >>> [t.key for t in tunables("cfo")]
    ['observer.bandwidth', 'bsmc.bandwidth']
    """
    return get(name).tunables


def tunable_values(name, design) -> dict:
    """``{key: value}`` of controller ``name``'s tunables in ``design``.

    A tunable with a :attr:`Tunable.provenance` gives the value the gains
    were actually designed with, read there (the design file's, or the one the
    controller derived, e.g. a tracking bandwidth of a tenth of the observer's),
    or ``None`` when the design does not use the parameter (the paper's BSMC
    and PID gains are explicit, so they have no tracking bandwidth or integral
    ratio); one without gives the design file's value.

    Examples
    --------
    >>> from ehss_design.design import Design
    >>> tunable_values("cfo", Design.paper())
    {'observer.bandwidth': 450.0, 'bsmc.bandwidth': None}
    >>> tunable_values("pid", Design.paper())
    {'pid.bandwidth': None, 'pid.integral_ratio': None}
    >>> tunable_values("ladrc", Design.paper())   # LADRC's rule: 3 sqrt(-R1), above the resonance, and a tenth
    {'ladrc.observer_bandwidth': 5339.547308016425, 'ladrc.bandwidth': 533.9547308016425}
    """
    controller = get(name)
    values, provenance = {}, None
    for tunable in controller.tunables:
        value = design.table(tunable.table).get(tunable.name)
        if tunable.provenance:
            if provenance is None:
                provenance = design.gains(controller).provenance
            found = provenance
            for part in tunable.provenance:
                found = found.get(part) if isinstance(found, dict) else None
            value = found if isinstance(found, (int, float)) and not isinstance(found, bool) else None
        values[tunable.key] = value
    return values


# ----------------------------------------------------------------------------- tracing with sympy

def _sympy_math():
    """A stand-in for :mod:`math` whose functions accept sympy expressions."""
    import sympy as sp

    shim = types.ModuleType("math_for_sympy")
    for name in ("sin", "cos", "tan", "exp", "log", "sqrt", "tanh", "sinh", "cosh", "atan", "asin", "acos"):
        setattr(shim, name, getattr(sp, name))
    shim.atan2 = sp.atan2
    shim.fabs = sp.Abs
    shim.pi, shim.e, shim.inf = sp.pi, sp.E, sp.oo
    return shim


def traced(fn, replacements: dict, _done=None):
    """A copy of ``fn`` whose globals (and those of the functions it calls) are replaced.

    Module globals listed in ``replacements`` (by module name, e.g. ``"math"``)
    are swapped for the given objects; Python functions it calls are copied the
    same way, recursively (through module attributes too), so helpers in other
    modules see the replacements as well.
    """
    done = {} if _done is None else _done
    if fn in done:
        return done[fn]
    namespace = dict(fn.__globals__)
    copy = types.FunctionType(fn.__code__, namespace, fn.__name__, fn.__defaults__, fn.__closure__)
    done[fn] = copy
    for name in fn.__code__.co_names:
        value = namespace.get(name)
        if isinstance(value, types.ModuleType):
            if value.__name__ in replacements:
                namespace[name] = replacements[value.__name__]
            elif not value.__name__.startswith(("numpy", "numba", "builtins")):
                namespace[name] = _traced_module(value, replacements, done)
        elif isinstance(value, types.FunctionType):
            namespace[name] = traced(value, replacements, done)
    return copy


def _traced_module(module, replacements, done):
    shim = types.ModuleType(module.__name__)
    for key, value in vars(module).items():
        if isinstance(value, types.FunctionType):
            setattr(shim, key, traced(value, replacements, done))
        else:
            setattr(shim, key, value)
    return shim


@dataclasses.dataclass(frozen=True)
class SymbolicEquations:
    """A controller's equations as sympy expressions (:func:`symbolic_equations`)."""

    states: tuple
    measurements: tuple
    references: tuple
    command: object
    gains: tuple
    model: tuple
    output: object          # unsaturated command u
    estimate: object        # f_hat
    rates: tuple            # dz, with the applied command as the symbol `command`


@functools.lru_cache(maxsize=64)
def symbolic_equations(name: str) -> SymbolicEquations:
    """Trace controller ``name``'s equations with sympy symbols for every argument.

    The state symbols are the state names, the measurements ``x1, x2, x3``, the
    reference ``x_d, dx_d, ddx_d, dddx_d``, the applied command ``u``, the gains their
    names and the model ``R1, R2``. Cached on disk by the definition's
    :func:`source_digest`.
    """
    return _traced(get(name).name, source_digest(get(name)))


@disk_cached
def _traced(name: str, digest: str) -> SymbolicEquations:
    import sympy as sp

    controller = get(name)
    real = {"real": True}
    z = tuple(sp.Symbol(n, **real) for n in controller.states)
    y = Measurement(*(sp.Symbol(n, **real) for n in MEASUREMENTS))
    r = Reference(*(sp.Symbol(n, **real) for n in REFERENCES))
    u = sp.Symbol("u", real=True)
    g = controller.gains_type(*(sp.Symbol(n, real=True) for n in controller.gain_names))
    m = NominalModel(*(sp.Symbol(n, real=True) for n in NominalModel._fields))
    shim = {"math": _sympy_math()}
    command, estimate = traced(controller.output, shim)(z, y, r, g, m)
    rates = tuple(traced(controller.rates, shim)(z, y, r, u, g, m))
    return SymbolicEquations(z, tuple(y), tuple(r), u, tuple(g), tuple(m), sp.sympify(command),
                             sp.sympify(estimate), tuple(sp.sympify(e) for e in rates))


def _check_shapes(controller: Controller) -> None:
    """Call the equations once with numbers to check their shapes (a bad definition fails here)."""
    z = (0.0,) * len(controller.states)
    y, r, m = Measurement(0.0, 0.0, 0.0), Reference(0.0, 0.0, 0.0, 0.0), NominalModel(-1.0, 1.0)
    g = controller.gains_type(*(1.0,) * len(controller.gain_names))
    try:
        out = controller.output(z, y, r, g, m)
        rates = controller.rates(z, y, r, 0.0, g, m)
        initial = controller.initial_values(y, r, g, m)
    except Exception as exc:  # a user's definition: say which one and why
        raise InputError(f"controller {controller.name}", type(exc).__name__,
                         f"its equations fail on zero states and unit gains ({exc})") from None
    if not (isinstance(out, tuple) and len(out) == 2):
        raise InputError(f"controller {controller.name}.output", type(out).__name__, "must return (u, f_hat)")
    for what, value in (("rates", rates), ("initial_state", initial)):
        if not isinstance(value, tuple) or len(value) != len(controller.states):
            raise InputError(f"controller {controller.name}.{what}", value,
                             f"must return a tuple of {len(controller.states)} values (one per state)")


@dataclasses.dataclass(frozen=True)
class LinearPart(Result):
    """The controller's equations as matrices (they are linear for every built-in controller).

    ``dz = A z + B w`` and ``[u, f_hat] = C z + D v`` with ``w = [x1, x2, x3, x_d,
    dx_d, ddx_d, dddx_d, u]`` (the applied command last) and ``v = [x1, x2, x3, x_d,
    dx_d, ddx_d, dddx_d]``; ``u`` in the output is the unsaturated command.
    """

    controller: str
    A: object
    B: object
    C: object
    D: object
    states: tuple
    inputs: tuple


@functools.lru_cache(maxsize=64)
def _linear_functions(name: str):
    """The controller's Jacobians, derived once with symbolic gains and model, as numeric functions.

    Raises :class:`NotLinear` when the traced equations are not exactly ``A z +
    B w`` and ``C z + D v`` (checked with the gains and the model symbolic).
    """
    import sympy as sp

    found = _jacobians(name, source_digest(get(name)))
    if found is None:
        raise NotLinear(f"the equations of controller {name!r} are not linear")
    matrices, params, inputs = found
    functions = tuple(sp.lambdify(params, M, modules="numpy") for M in matrices)
    return functions, [str(g) for g in params[:len(params) - 2]], tuple(M.shape for M in matrices), inputs


@disk_cached
def _jacobians(name: str, digest: str):
    """``(matrices, parameters, inputs)`` of the linear part, or None when the equations are not linear."""
    import sympy as sp

    eq = symbolic_equations(name)
    w = list(eq.measurements) + list(eq.references) + [eq.command]
    v = w[:-1]
    rates = sp.Matrix([sp.expand(e) for e in eq.rates]) if eq.rates else sp.zeros(0, 1)
    outputs = sp.Matrix([sp.expand(eq.output), sp.expand(sp.sympify(eq.estimate))])
    z = sp.Matrix(eq.states) if eq.states else sp.zeros(0, 1)

    def jac(expr, args):
        if not args or expr.shape[0] == 0:
            return sp.zeros(expr.shape[0], len(args))
        return expr.jacobian(sp.Matrix(args))

    A, B = jac(rates, list(eq.states)), jac(rates, w)
    C, D = jac(outputs, list(eq.states)), jac(outputs, v)
    variables = set(eq.states) | set(w)
    residual = list(rates - A * z - B * sp.Matrix(w)) + list(outputs - C * z - D * sp.Matrix(v))
    constant = all(not (m.free_symbols & variables) for m in (A, B, C, D))
    if not constant or not _vanish_numerically(residual) or any(sp.simplify(e) != 0 for e in residual):
        return None
    return (A, B, C, D), list(eq.gains) + list(eq.model), tuple(str(x) for x in w)


def _vanish_numerically(expressions, trials: int = 3) -> bool:
    """A cheap screen before :func:`sympy.simplify`: every expression is ~0 at a few random points.

    A non-linear law (``tanh``, products of states) fails here in milliseconds
    instead of a long symbolic simplification; passing it is then confirmed
    exactly by ``simplify``.
    """
    import random

    import sympy as sp

    rng = random.Random(0)
    symbols = sorted(set().union(*(sp.sympify(e).free_symbols for e in expressions)), key=str)
    for _ in range(trials):
        point = {s: rng.uniform(0.5, 1.5) for s in symbols}
        for expr in expressions:
            try:
                value = complex(sp.sympify(expr).evalf(subs=point))
            except (TypeError, ValueError, ZeroDivisionError):
                return True   # undecided numerically: leave it to simplify
            scale = 1.0 + max((abs(complex(sp.sympify(t).evalf(subs=point))) for t in sp.Add.make_args(expr)),
                              default=0.0)
            if abs(value) > 1e-9 * scale:
                return False
    return True


def symbolic_initial_state(name: str) -> tuple:
    """The controller's initial state traced with sympy (zeros when it has no ``initial_state``).

    In the symbols of :func:`symbolic_equations`: measurements, reference, gains and model.
    """
    import sympy as sp

    controller = get(name)
    eq = symbolic_equations(controller.name)
    if controller.initial_state is None:
        return (sp.S.Zero,) * len(controller.states)
    g = controller.gains_type(*eq.gains)
    values = traced(controller.initial_state, {"math": _sympy_math()})(
        Measurement(*eq.measurements), Reference(*eq.references), g, NominalModel(*eq.model))
    return tuple(sp.sympify(v) for v in values)


def linear_part(name: str, gains, model) -> LinearPart:
    """The exact matrices of controller ``name``'s equations for numeric gains and model.

    Derived once per controller with sympy (gains symbolic), then evaluated.

    Raises
    ------
    NotLinear
        When an equation is not linear in the states, measurements, reference
        and command (affine terms are not allowed either).
    """
    import numpy as np

    controller = get(name)
    functions, gain_names, shapes, inputs = _linear_functions(controller.name)
    values = gains.values if isinstance(gains, ControllerGains) else dict(gains)
    args = [float(values[n]) for n in gain_names] + [float(x) for x in model]
    matrices = [np.array(f(*args), dtype=float).reshape(shape) for f, shape in zip(functions, shapes)]
    return LinearPart(controller.name, *matrices, controller.states, inputs)


def _frozen_value(item) -> str:
    """A stable text of a value as compiled code sees it: numbers, strings, containers and arrays by value."""
    import numpy as np

    if item is None or isinstance(item, (bool, int, float, complex, str, bytes)):
        return repr(item)
    if isinstance(item, (tuple, list)):
        return f"{type(item).__name__}({', '.join(_frozen_value(v) for v in item)})"
    if isinstance(item, dict):
        return "{" + ", ".join(f"{_frozen_value(k)}: {_frozen_value(v)}" for k, v in item.items()) + "}"
    if isinstance(item, (frozenset, set)):
        return "{" + ", ".join(sorted(_frozen_value(v) for v in item)) + "}"
    if isinstance(item, np.ndarray):
        return f"array({item.dtype.str}, {item.shape}, {hashlib.sha256(np.ascontiguousarray(item).tobytes()).hexdigest()})"
    if isinstance(item, np.generic):
        return f"{item.dtype.str}:{item!r}"
    if isinstance(item, type):
        return f"class {item.__module__}.{item.__qualname__}"
    if dataclasses.is_dataclass(item):
        return f"{type(item).__qualname__}({_frozen_value(dataclasses.astuple(item))})"
    return f"{type(item).__module__}.{type(item).__qualname__}"     # an object numba cannot freeze by value


def source_digest(controller: Controller) -> str:
    """A hash of everything the controller's compiled equations depend on.

    The source of ``output``, ``rates`` and ``initial_state`` and of every
    function they call, and the *values* of the globals they read (numba freezes
    a module-level number, string, tuple or array into the compiled code, so a
    changed constant with unchanged source must give a new kernel), of their
    default arguments and closure cells, and of the module attributes they read
    (``module.CONSTANT``). Part of the name of the generated engine kernel, so
    that a changed definition never reuses a stale compiled kernel.
    """
    digest = hashlib.sha256()
    seen = set()

    def names(code):
        out = set(code.co_names)
        for const in code.co_consts:              # nested functions, lambdas and comprehensions
            if isinstance(const, types.CodeType):
                out |= names(const)
        return out

    def value(name, item, used):
        if isinstance(item, types.FunctionType):
            visit(item)
        elif isinstance(item, types.ModuleType):
            if not item.__name__.startswith(("math", "numpy")):
                for attr in sorted(used & set(vars(item))):       # module.NAME read by the function
                    value(f"{name}.{attr}", vars(item)[attr], used)
        else:
            digest.update(f"{name}={_frozen_value(item)}".encode())

    def visit(fn):
        if not isinstance(fn, types.FunctionType) or fn in seen:
            return
        seen.add(fn)
        try:
            digest.update(inspect.getsource(fn).encode())
        except (OSError, TypeError):
            digest.update(fn.__code__.co_code)
        used = names(fn.__code__)
        for name in sorted(used):
            if name in fn.__globals__:
                value(name, fn.__globals__[name], used)
        digest.update(f"defaults={_frozen_value(fn.__defaults__)}|{_frozen_value(fn.__kwdefaults__)}".encode())
        for cell_name, cell in zip(fn.__code__.co_freevars, fn.__closure__ or ()):
            try:
                contents = cell.cell_contents
            except ValueError:                    # an empty cell
                continue
            value(cell_name, contents, used)

    for fn in (controller.output, controller.rates, controller.initial_state):
        if fn is not None:
            visit(fn)
    digest.update(repr((controller.states, controller.gain_names, controller.integrators)).encode())
    return digest.hexdigest()[:16]
