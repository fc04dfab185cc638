"""A design: the plant, the controllers' settings, scenarios, options and requirements, as one bundle.

Every function of the toolkit that needs a plant, gains or options takes a
:class:`Design`. It holds every table of the design file, checked against the
one schema (:func:`schema`: the fixed tables of :mod:`ehss_design.model.schema`
and the tables of the registered controllers) and completed with defaults, so
a design saved with :meth:`Design.save` reproduces every result exactly.

The paper's design is :meth:`Design.paper` (also ``Design()``): Table 1, the
observers at 450 rad/s on the paper's pattern, the Section 4 BSMC and PID gains
and the paper's Cases 1 and 2. A design file leaves out what it does not
change; its controller gains then come from bandwidths (see each controller's
table) and its scenarios are sized for its actuator
(:func:`ehss_design.model.scenarios.sized_scenarios`).
"""

import dataclasses
import functools
from pathlib import Path

from ehss_design.design import registry
from ehss_design.design.bsmc import PAPER_GAINS as PAPER_BSMC, tracking_poles, BSMCGains
from ehss_design.design.pid import PAPER_GAINS as PAPER_PID
from ehss_design.errors import InputError
from ehss_design.model import actuators as actuator_models
from ehss_design.model import scenarios as scenario_model
from ehss_design.model.jerk_form import jerk_coefficients
from ehss_design.model.parameters import PlantParameters
from ehss_design.model.schema import FIXED_TABLES, _check_name, read_toml, write_toml
from ehss_design.model.sensors import check_served
from ehss_design.results import frozen, thawed

__all__ = ["Design", "schema", "gains_from_bandwidth", "bandwidth_key", "PAPER_NAME", "DEFAULT_SCENARIO"]

#: Name of the paper's design (and of its report directory, ``reports/paper``).
PAPER_NAME = "paper"
#: The scenario a single-scenario command (sweep, bench) runs by default for the paper's design.
DEFAULT_SCENARIO = "case2"


def schema() -> tuple:
    """Every table a design file may hold: the fixed ones, then the registered controllers' (once each)."""
    tables = {t.name: t for t in FIXED_TABLES + actuator_models.TABLES}
    for controller in registry.controllers():
        for table in controller.tables:
            if table.name in tables and tables[table.name] is not table:
                raise InputError("controller", controller.name,
                                 f"defines a table [{table.name}] that another part of the toolkit defines")
            tables.setdefault(table.name, table)
    return tuple(tables.values())


def _tables_by_name() -> dict:
    return {t.name: t for t in schema()}


def _paper_tables() -> dict:
    return {
        "design": {"name": PAPER_NAME},
        "bsmc": PAPER_BSMC.to_dict(),
        "pid": PAPER_PID.to_dict(),
        "scenario": {"case1": {"case": 1}, "case2": {"case": 2}},
    }


def _deprecated_call(value, old: str, new: str):
    import warnings

    warnings.warn(f"{old} is deprecated: it is a property now, {new}", DeprecationWarning, stacklevel=3)
    return value


class _CallableNominalModel(registry.NominalModel):
    """:class:`~ehss_design.design.registry.NominalModel` that the 0.2 form ``design.nominal_model()`` may call."""

    __slots__ = ()

    def __call__(self):
        return _deprecated_call(registry.NominalModel(*self), "design.nominal_model()", "design.nominal_model")


class _CallableNames(tuple):
    """A tuple of names that the 0.2 form ``design.scenario_names()`` may call."""

    __slots__ = ()

    def __call__(self):
        return _deprecated_call(tuple(self), "design.scenario_names()", "design.scenario_names")


@dataclasses.dataclass(frozen=True, eq=False)
class Design:
    """One complete design, checked against the design-file schema.

    Parameters
    ----------
    tables : dict, optional
        Design-file tables (``{"plant": {...}, "observer": {...}, ...}``);
        missing tables and keys take their defaults. Default: the paper's design.
    source : str, optional
        Where the tables came from (a file name), quoted in error messages.

    Attributes
    ----------
    defaulted_plant_keys : tuple of str
        The ``[plant]`` keys the given tables leave out, which take the paper's
        Table 1 values (empty for :meth:`paper` and for ``[design] extends =
        "paper"``); the report lists them and warns (``plant_default_used``).

    Examples
    --------
    >>> d = Design.paper()
    >>> d.name, d.plant.m, d.table("observer")["bandwidth"]
    ('paper', 30.0, 450.0)
    >>> d.gains("cfo").values["filter_gain"]
    360.0
    """

    tables: dict = None
    source: str = None
    allow_plugins: bool = dataclasses.field(default=None, compare=False, repr=False)

    def __post_init__(self):
        given = _paper_tables() if self.tables is None else self.tables
        if not isinstance(given, dict):
            raise InputError("design", type(given).__name__, "must be a mapping of tables")
        where = self.source or "design"
        plugins = given.get("design", {}).get("plugins") if isinstance(given.get("design"), dict) else None
        plugin_files = FIXED_TABLES[0].key("plugins").check(f"{where}: design.plugins", plugins) if plugins else ()
        # everything the toolkit itself defines is checked before any plugin runs; only the tables a
        # plugin defines (unknown until it ran) and the controller it registers are checked after it
        known = _tables_by_name()
        complete, after_plugins = {}, []
        for name, table in given.items():
            if name in known:
                if table == {} and known[name] in actuator_models.TABLES:
                    continue                                   # an empty optional table is an absent one
                complete[name] = known[name].parse(table, self.source or "", complete=not known[name].named)
            elif plugin_files:
                after_plugins.append(name)
            else:
                raise InputError(f"{where}: [{name}]", name, f"unknown table (known: {', '.join(known)})")
        for name, table in known.items():
            if name not in complete:
                # the actuator tables stay absent when not given: the paper's model, and an unchanged to_dict
                optional = table.named or table in actuator_models.TABLES
                complete[name] = {} if optional else table.parse({}, complete=True)
        if complete["design"].get("name") is None:
            complete["design"]["name"] = _name_from_source(self.source)
        _check_name(f"{where}: design.name", complete["design"]["name"])   # it names reports/NAME
        PlantParameters(**{k: v for k, v in complete["plant"].items()})   # the plant's own checks
        for name, table in complete["scenario"].items():                   # every scenario parses
            scenario_model.from_mapping(dict(table, name=name),
                                        source=f"{self.source + ': ' if self.source else ''}scenario.{name}")
        if plugin_files:
            from ehss_design.design.plugins import load_plugins, plugin_path

            base = Path(self.source).parent if self.source else None
            load_plugins(plugin_files, base, allow=self.allow_plugins, field=f"{where}: design.plugins")
            # absolute from here on: a saved copy (a report's design.toml) names the same files from anywhere
            complete["design"]["plugins"] = tuple(str(plugin_path(entry, base)) for entry in plugin_files)
            known = _tables_by_name()
            for name in after_plugins:
                if name not in known:
                    raise InputError(f"{where}: [{name}]", name, f"unknown table (known: {', '.join(known)})")
                complete[name] = known[name].parse(given[name], self.source or "", complete=not known[name].named)
            for name, table in known.items():      # the tables of controllers the plugins registered
                if name not in complete:
                    complete[name] = {} if table.named else table.parse({}, complete=True)
        if complete["design"]["controller"] not in registry.names():
            raise InputError(f"{where}: design.controller", complete["design"]["controller"],
                             f"must be a registered controller ({', '.join(registry.names())})")
        extends = complete["design"].get("extends")
        if extends is not None and extends != PAPER_NAME:
            raise InputError(f"{where}: design.extends", extends, f"must be \"{PAPER_NAME}\" (the paper's design)")
        plant_given = given.get("plant") if isinstance(given.get("plant"), dict) else {}
        defaulted = () if self.tables is None or extends == PAPER_NAME else \
            tuple(k for k in complete["plant"] if k not in plant_given)
        object.__setattr__(self, "defaulted_plant_keys", defaulted)
        object.__setattr__(self, "tables", frozen(complete))   # read-only: equal designs share cached results
        self.true_plant                                                    # the true plant's own checks
        for name in complete["scenario"]:                                  # every scenario parses
            self.scenario(name)
        if any(complete[t.name] for t in actuator_models.TABLES):
            self.actuator                                                  # the actuator model's own checks
            try:                                                           # the sensors serve the design's controller
                check_served(registry.get(complete["design"]["controller"]), self.actuator.sensor_filter)
            except InputError as exc:
                raise InputError(f"{where}: {exc.field}", exc.value, exc.reason) from None

    # -- construction ---------------------------------------------------------------------

    @classmethod
    def paper(cls) -> "Design":
        """The paper's design (Table 1, Section 4 gains, Cases 1 and 2)."""
        return cls(None, source=None)

    @classmethod
    def from_dict(cls, data: dict, source: str = None, allow_plugins: bool = None) -> "Design":
        """A design from parsed TOML tables; unknown tables and keys are errors (``allow_plugins``: see :meth:`load`)."""
        return cls(dict(data), source=source, allow_plugins=allow_plugins)

    @classmethod
    def load(cls, path, allow_plugins: bool = None) -> "Design":
        """Read a design file (TOML, UTF-8). Without ``[design] name`` the name is the file's stem.

        A design file runs its ``[design] plugins`` (Python files) only with
        ``allow_plugins=True`` or the environment variable
        ``EHSS_DESIGN_ALLOW_PLUGINS=1`` (:mod:`ehss_design.design.plugins`);
        otherwise such a file is an :class:`InputError` and nothing runs. A file
        without a ``[plant]`` table is refused unless it says ``[design]
        extends = "paper"``: its actuator would silently be the paper's.
        """
        path = Path(path)
        data = read_toml(path)
        design = cls(data, source=str(path), allow_plugins=allow_plugins)
        if "plant" not in data and design.tables["design"].get("extends") != PAPER_NAME:
            raise InputError(f"{path}: [plant]", None, "missing: a design file describes an actuator; give its "
                             "[plant] (m, A, P_s, V_t, beta_e, k_t, C_t, B, stroke), or write [design] "
                             f"extends = \"{PAPER_NAME}\" to start from the paper's design")
        return design

    def save(self, path) -> None:
        """Write the complete design as TOML (atomically); loading it gives an equal design."""
        write_toml(path, self.to_dict())

    def to_dict(self) -> dict:
        """Every table with every value used (derived defaults left out as ``None``)."""
        out = {}
        for name, table in self.tables.items():
            if table:
                out[name] = thawed({k: (list(v) if isinstance(v, tuple) else v) for k, v in table.items()})
        return out

    def with_values(self, values: dict) -> "Design":
        """A copy with ``{"table.key": value}`` changed (checked like the file), e.g. ``{"observer.bandwidth": 300}``.

        Where a table offers alternative ways to give the same thing (the
        ``exclusive`` key groups of its schema, e.g. ``[bsmc]``'s five gains or
        its bandwidth), setting a key of one group clears the others, so sweeps
        over either work from any base design.

        Examples
        --------
        >>> faster = Design.paper().with_values({"observer.bandwidth": 600.0})
        >>> faster.observer_bandwidth, faster.gains("cfo").values["l1"]   # l1 = 10 omega (eq 22)
        (600.0, 6000.0)
        """
        tables = {k: dict(v) for k, v in self.tables.items()}
        for dotted, value in values.items():
            if "." not in dotted:
                raise InputError("design value", dotted, "must be table.key, e.g. observer.bandwidth")
            table, key = dotted.split(".", 1)
            if table not in tables:
                raise InputError(dotted, value, f"unknown table (known: {', '.join(tables)})")
            if table == "scenario":
                raise InputError(dotted, value, "scenarios are changed as whole tables")
            tables[table][key] = value
            for group in _tables_by_name()[table].exclusive:
                if key not in group:
                    continue
                for other in _tables_by_name()[table].exclusive:
                    if other is not group:
                        for name in other:
                            tables[table][name] = None
        return Design({k: {kk: vv for kk, vv in v.items() if vv is not None} if not _tables_by_name()[k].named
                       else v for k, v in tables.items()}, source=self.source, allow_plugins=self.allow_plugins)

    # -- views ------------------------------------------------------------------------------

    @property
    def name(self) -> str:
        """The design's name (``[design] name``; also its report directory, ``reports/NAME``)."""
        return self.tables["design"]["name"]

    def table(self, name: str) -> dict:
        """A copy of table ``name`` (complete: every key with its value or ``None`` when derived)."""
        if name not in self.tables:
            raise InputError("table", name, f"unknown table (known: {', '.join(self.tables)})")
        return thawed(self.tables[name])

    @functools.cached_property
    def plant(self) -> PlantParameters:
        """The plant parameters [SI]."""
        return PlantParameters(**self.tables["plant"])

    @functools.cached_property
    def true_plant(self) -> PlantParameters:
        """The plant the loop is verified on [SI]: :attr:`plant` with ``[true_plant]``'s values.

        The controllers are designed on :attr:`plant` and know only it
        (:meth:`nominal_model`); simulations and the linearised and sampled
        analyses run on this one. Without ``[true_plant]`` it is :attr:`plant`.

        Examples
        --------
        >>> corner = Design.paper().with_values({"true_plant.m": 36.0})
        >>> corner.true_plant.m, corner.plant.m, corner.nominal_model == Design.paper().nominal_model
        (36.0, 30.0, True)
        """
        values = self.tables["true_plant"]
        if not values:
            return self.plant
        try:
            return self.plant.replace(**values)
        except InputError as exc:
            raise InputError(f"{self.source + ': ' if self.source else ''}true_plant.{exc.field.rsplit('.', 1)[-1]}",
                             exc.value, exc.reason) from None

    @functools.cached_property
    def actuator(self) -> "actuator_models.Actuator":
        """The actuator model the controllers are verified on (``[actuator]``; the paper's lumped model by default).

        The controllers are designed on the jerk form of :attr:`plant` (:meth:`nominal_model`) whatever
        the actuator; simulations and the linearised analyses run on this model.
        """
        # built from the true plant's values: the actuator is what the loop is verified on ([true_plant])
        return actuator_models.actuator_of({**self.tables, "plant": self.true_plant.to_dict()})

    @property
    def controller(self) -> str:
        """The controller being designed (``[design] controller``, CFO-BSMC by default)."""
        return self.tables["design"]["controller"]

    @property
    def observer_bandwidth(self) -> float:
        """``[observer] bandwidth`` [rad/s]."""
        return self.tables["observer"]["bandwidth"]

    @property
    def pattern(self) -> str:
        """``[observer] pattern``."""
        return self.tables["observer"]["pattern"]

    @property
    def nominal_model(self) -> "registry.NominalModel":
        """The model the controllers know: ``R1`` and ``R2`` at ``P_L = 0`` of the design's plant.

        A property since 0.3 (data, like :attr:`plant`); calling it, the 0.2 form
        ``design.nominal_model()``, still works with a :class:`DeprecationWarning`.
        """
        jc = jerk_coefficients(self.plant)
        return _CallableNominalModel(jc.R1, jc.R2)

    def gains(self, controller) -> "registry.ControllerGains":
        """The gains of ``controller`` (a name or a Controller) for this design."""
        controller = registry.get(controller)
        return _gains(self, controller.name, controller)

    @property
    def tracking_bandwidth(self) -> float:
        """The slowest designed tracking pole of the BSMC law, ``|p|`` [rad/s] (sizes the default scenarios)."""
        from ehss_design.design import bsmc

        gains, _ = bsmc.design_gains(self)
        return min(abs(p) for p in tracking_poles(BSMCGains(**gains.to_dict())))

    # -- scenarios ------------------------------------------------------------------------

    @property
    def scenario_names(self) -> tuple:
        """The names of the design's scenarios: its ``[scenario.NAME]`` tables, or the sized defaults.

        A property since 0.3 (data, like :attr:`scenarios`); calling it, the 0.2 form
        ``design.scenario_names()``, still works with a :class:`DeprecationWarning`.
        """
        if self.tables["scenario"]:
            return _CallableNames(self.tables["scenario"])
        return _CallableNames(s.name for s in self.scenarios)

    def scenario(self, name: str) -> "scenario_model.Scenario":
        """Scenario ``name`` of the design (also ``case1``/``case2``, the paper's, for any design)."""
        table = self.tables["scenario"].get(name)
        if table is None:
            if name in ("case1", "case2", "1", "2"):
                return scenario_model.case(name)
            for s in self.scenarios:
                if s.name == name:
                    return s
            raise InputError("scenario", name, f"unknown scenario (known: {', '.join(self.scenario_names)})")
        return scenario_model.from_mapping(dict(table, name=name),
                                           source=f"{self.source + ': ' if self.source else ''}scenario.{name}")

    @functools.cached_property
    def scenarios(self) -> tuple:
        """Every scenario the report simulates, as :class:`~ehss_design.model.scenarios.Scenario` objects."""
        if self.tables["scenario"]:
            return tuple(self.scenario(n) for n in self.tables["scenario"])
        sizing = {}
        if not self.actuator.is_paper:   # the actuator's own capacity in each direction and its spring
            q = self.actuator.parameters
            if hasattr(q, "A2") and hasattr(q, "P_s"):
                sizing["retraction_capacity"] = q.P_s * q.A2
            sizing["stiffness"] = float(getattr(q, "k_s", 0.0))
        return tuple(scenario_model.sized_scenarios(self.plant, self.tracking_bandwidth,
                                                    load=self.tables["analysis"]["load"],
                                                    u_max=self.tables["simulation"]["u_max"], **sizing))

    @property
    def is_paper(self) -> bool:
        """True for the paper's design (its name and every table equal :meth:`paper`'s)."""
        return self == Design.paper()

    def __eq__(self, other):
        return isinstance(other, Design) and self.to_dict() == other.to_dict()

    def __hash__(self):
        return hash(repr(sorted(self.to_dict().items(), key=lambda kv: kv[0])))

    def __repr__(self):
        return f"Design(name={self.name!r}, source={self.source!r})"


def _name_from_source(source) -> str:
    if not source:
        return "design"
    stem = Path(source).stem
    cleaned = "".join(c if c.isalnum() or c in "-_" else "_" for c in stem).strip("_") or "design"
    return cleaned[:64]


@functools.lru_cache(maxsize=1024)
def _gains_cached(key, name):
    design, controller = key
    return controller.gains(design)


def _gains(design, name, controller):
    try:
        return _gains_cached((design, controller), name)
    except TypeError:  # an unhashable user definition
        return controller.gains(design)


def bandwidth_key(controller) -> str:
    """The design-file key of ``controller``'s tracking bandwidth: ``TABLE.bandwidth`` of its own table.

    ``bsmc.bandwidth`` for CFO-BSMC and ESO-BSMC, ``pid.bandwidth``, ``ladrc.bandwidth``.

    Raises
    ------
    InputError
        For a controller whose tables (other than ``[observer]``) have no ``bandwidth`` key.
    """
    c = registry.get(controller)
    for table in c.tables:
        if table.name != "observer" and "bandwidth" in table.key_names():
            return f"{table.name}.bandwidth"
    raise InputError("controller", c.name, "has no tracking bandwidth key (no [TABLE] bandwidth)")


def gains_from_bandwidth(design: Design, controller, bandwidth: float) -> "registry.ControllerGains":
    """The gains of ``controller`` for ``design`` with its tracking bandwidth set to ``bandwidth``.

    One type for every controller: the :class:`~ehss_design.design.registry.ControllerGains`
    that ``design.gains`` gives (values and provenance), from ``design`` with
    :func:`bandwidth_key` set (``design.with_values({key: bandwidth}).gains(controller)``), so each
    controller's own rule places the poles (eq 37 for the BSMC law, the velocity-gain rule for
    the PID, Gao's bandwidths for LADRC) and the observer keeps the design's bandwidth.

    Parameters
    ----------
    design : Design
    controller : str or Controller
    bandwidth : float
        The tracking bandwidth omega_c [rad/s].

    Returns
    -------
    ControllerGains

    Examples
    --------
    >>> g = gains_from_bandwidth(Design.paper(), "cfo", 40.0)
    >>> g.values["k3"], g.provenance["law"]["bandwidth"]
    (160.0, 40.0)
    """
    return design.with_values({bandwidth_key(controller): bandwidth}).gains(controller)

