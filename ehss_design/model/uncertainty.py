"""Uncertainty of the plant parameters: per-parameter distributions and seeded draws.

A Monte Carlo study draws ``N`` plants from distributions of Table 1's
parameters. Draw ``j`` uses ``numpy.random.default_rng(SeedSequence(seed,
spawn_key=(j,)))``, so a plant depends only on ``(seed, j)``: results are the
same whatever the execution order, chunking or backend, and the same draw is
used at every grid point and for every controller (common random numbers).
"""

import dataclasses
import itertools
import math

import numpy as np

from ehss_design.errors import InputError
from ehss_design.model.parameters import PlantParameters, parse_number

__all__ = ["Distribution", "Uncertainty", "parse_distribution", "MAX_DRAWS", "NORMAL_CORNER_SD",
           "MAX_CORNER_PARAMETERS"]

_PLANT_NAMES = tuple(f.name for f in dataclasses.fields(PlantParameters))

#: Largest number of draws per grid point.
MAX_DRAWS = 1_000_000
#: The box of a normal distribution: this many standard deviations either side of the nominal value.
NORMAL_CORNER_SD = 3.0
#: Up to this many uncertain parameters every corner of the box is taken (2^k); beyond, one at a time (2k).
MAX_CORNER_PARAMETERS = 6


@dataclasses.dataclass(frozen=True)
class Distribution:
    """Distribution of one plant parameter of Table 1.

    Parameters
    ----------
    parameter : str
        Field of :class:`~ehss_design.model.parameters.PlantParameters` (``m``, ``beta_e``, ...).
    kind : {"uniform", "normal"}
        ``uniform``: ``nominal (1 + p U(-1, 1))`` with ``p = spread / 100``
        (``spread`` is a +/- percentage). ``normal``: ``nominal + sd N(0, 1)``.
    spread : float
        Percentage (uniform; normal with ``relative``) or the absolute standard
        deviation in the parameter's SI unit (normal, not ``relative``).
    relative : bool
        Whether ``spread`` is a percentage of the nominal value.
    """

    parameter: str
    kind: str
    spread: float
    relative: bool = True

    def __post_init__(self):
        field = f"uncertainty.{self.parameter}"
        if self.parameter not in _PLANT_NAMES:
            raise InputError("uncertainty", self.parameter,
                             f"unknown plant parameter (known: {', '.join(_PLANT_NAMES)})")
        if self.kind not in ("uniform", "normal"):
            raise InputError(field, self.kind, "distribution must be uniform or normal")
        spread = parse_number(field, self.spread)
        if not (math.isfinite(spread) and spread >= 0):
            raise InputError(field, self.spread, "spread must be finite and >= 0")
        if self.kind == "uniform" and not self.relative:
            raise InputError(field, self.spread, "a uniform spread is a +/- percentage")
        if self.kind == "uniform" and spread >= 100:
            raise InputError(field, self.spread, "a uniform +/- percentage must be < 100")
        object.__setattr__(self, "spread", spread)

    def sample(self, nominal: float, variate: float) -> float:
        """The parameter value for a standard variate (``U(-1, 1)`` or ``N(0, 1)``)."""
        if self.kind == "uniform":
            return nominal * (1.0 + self.spread / 100.0 * variate)
        sd = nominal * self.spread / 100.0 if self.relative else self.spread
        return nominal + sd * variate

    def bounds(self, nominal: float) -> tuple:
        """``(low, high)`` of the parameter's box: ``nominal (1 +- p)`` for ``uniform:p``, ``+-`` :data:`NORMAL_CORNER_SD` sd for a normal.

        The low end is kept at or above ``1e-3 nominal`` (a physical parameter stays positive).

        Examples
        --------
        >>> parse_distribution("m", "uniform:20%").bounds(30.0)
        (24.0, 36.0)
        >>> parse_distribution("m", "normal:1").bounds(30.0)
        (27.0, 33.0)
        """
        spread = nominal * self.spread / 100.0 if self.relative else self.spread
        if self.kind == "normal":
            spread *= NORMAL_CORNER_SD
        return max(nominal - spread, 1e-3 * nominal), nominal + spread

    def describe(self) -> str:
        """Canonical text form, as :func:`parse_distribution` reads it."""
        unit = "%" if self.relative else ""
        return f"{self.kind}:{self.spread:g}{unit}"

    def to_dict(self) -> dict:
        """JSON-safe dictionary: the distribution and its spread (``percent`` or ``sd``)."""
        return {"distribution": self.kind,
                ("percent" if self.relative else "sd"): self.spread}


def parse_distribution(parameter: str, spec) -> Distribution:
    """Parse one entry of the ``[uncertainty]`` table or of ``--uncertainty``.

    Forms: ``"uniform:10%"`` (or ``"uniform:10"``: +/- 10 %), ``"normal:5%"``
    (sd 5 % of nominal), ``"normal:3.5e7"`` (absolute sd, SI), or a table
    ``{distribution = "uniform", percent = 10}`` /
    ``{distribution = "normal", sd = 3.5e7}`` / ``{distribution = "normal", percent = 5}``.
    """
    field = f"uncertainty.{parameter}"
    if isinstance(spec, dict):
        table = dict(spec)
        kind = table.pop("distribution", None)
        if kind is None:
            raise InputError(field, spec, "missing 'distribution' (uniform or normal)")
        keys = set(table)
        if keys == {"percent"}:
            return Distribution(parameter, kind, table["percent"], True)
        if keys == {"sd"}:
            return Distribution(parameter, kind, table["sd"], False)
        raise InputError(field, spec, "give exactly one of 'percent' or 'sd'")
    if not isinstance(spec, str) or ":" not in spec:
        raise InputError(field, spec, "expected uniform:P% or normal:SD or normal:P%")
    kind, _, value = (p.strip() for p in spec.partition(":"))
    relative = value.endswith("%") or kind == "uniform"
    return Distribution(parameter, kind, value.rstrip("%").strip(), relative)


@dataclasses.dataclass(frozen=True)
class Uncertainty:
    """Monte Carlo set-up: distributions, number of draws and seed.

    Parameters
    ----------
    distributions : tuple of Distribution
        At most one per plant parameter.
    draws : int
        Number of plants drawn per grid point ``N``. With no distributions (or
        ``draws == 0``) every grid point runs once, on the nominal plant.
    seed : int
        Root seed of ``numpy.random.SeedSequence``.
    """

    distributions: tuple = ()
    draws: int = 0
    seed: int = 0

    def __post_init__(self):
        names = [d.parameter for d in self.distributions]
        if len(set(names)) != len(names):
            raise InputError("uncertainty", ", ".join(names), "a parameter is given twice")
        for name, value, high in (("uncertainty.draws", self.draws, MAX_DRAWS), ("uncertainty.seed", self.seed, 2**63 - 1)):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not 0 <= value <= high:
                raise InputError(name, value, f"must be an integer in 0..{high}")
        if self.distributions and self.draws == 0:
            raise InputError("uncertainty.draws", self.draws, "must be >= 1 when distributions are given")
        if self.draws and not self.distributions:
            raise InputError("uncertainty.draws", self.draws,
                             "no plant parameter has a distribution to draw from; give one "
                             "(e.g. m = \"uniform:10%\") or leave draws out")
        object.__setattr__(self, "distributions",
                           tuple(sorted(self.distributions, key=lambda d: _PLANT_NAMES.index(d.parameter))))
        object.__setattr__(self, "draws", int(self.draws))
        object.__setattr__(self, "seed", int(self.seed))

    @property
    def count(self) -> int:
        """Runs per grid point: ``draws``, or 1 (the nominal plant) without distributions."""
        return self.draws if self.distributions else 1

    @classmethod
    def from_table(cls, table: dict, source: str = "uncertainty") -> "Uncertainty":
        """Build from a TOML ``[uncertainty]`` table (keys ``seed``, ``draws`` and parameters)."""
        table = dict(table or {})
        seed = table.pop("seed", 0)
        draws = table.pop("draws", None)
        dists = tuple(parse_distribution(k, v) for k, v in table.items())
        if draws is None:
            draws = 100 if dists else 0
        return cls(dists, draws, seed)

    def draw(self, index: int, nominal: PlantParameters) -> dict:
        """Drawn values of the uncertain parameters for draw ``index``.

        Uses ``default_rng(SeedSequence(seed, spawn_key=(index,)))``; one standard
        variate per uncertain parameter, in Table 1 order. Returns
        ``{name: value}`` (empty without distributions).
        """
        if not self.distributions:
            return {}
        rng = np.random.default_rng(np.random.SeedSequence(self.seed, spawn_key=(int(index),)))
        out = {}
        for dist in self.distributions:
            variate = rng.uniform(-1.0, 1.0) if dist.kind == "uniform" else rng.standard_normal()
            out[dist.parameter] = float(dist.sample(getattr(nominal, dist.parameter), variate))
        return out

    def box(self, nominal: PlantParameters) -> dict:
        """``{parameter: (low, high)}``: the uncertainty box around ``nominal`` (:meth:`Distribution.bounds`)."""
        return {d.parameter: d.bounds(getattr(nominal, d.parameter)) for d in self.distributions}

    def corners(self, nominal: PlantParameters) -> list:
        """The corners of :meth:`box` as ``{parameter: value}`` mappings (none without distributions).

        Every corner (``2^k``) for up to :data:`MAX_CORNER_PARAMETERS`
        parameters, one parameter at a time at either end (``2k``) beyond.

        Examples
        --------
        >>> u = Uncertainty.from_table({"m": "uniform:20%", "beta_e": "uniform:10%"})
        >>> [sorted(c.items()) for c in u.corners(PlantParameters())][:2]
        [[('beta_e', 630000000.0), ('m', 24.0)], [('beta_e', 770000000.0), ('m', 24.0)]]
        """
        box = self.box(nominal)
        names = list(box)
        if not names:
            return []
        if len(names) <= MAX_CORNER_PARAMETERS:
            return [dict(zip(names, values)) for values in itertools.product(*(box[n] for n in names))]
        return [{name: value} for name in names for value in box[name]]

    def to_dict(self) -> dict:
        """JSON-safe dictionary: the seed, the number of draws and each parameter's distribution."""
        return {"seed": self.seed, "draws": self.draws,
                "distributions": {d.parameter: d.to_dict() for d in self.distributions}}
