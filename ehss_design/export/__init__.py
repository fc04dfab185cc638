"""Export layer: the designed controller as Python and C code for hardware.

:func:`export_controller` writes (or returns) the discrete controller of
:func:`ehss_design.design.discrete.discretize` as a dependency-free Python
module (:mod:`ehss_design.export.python_code`) or as a C99 header and source
(:mod:`ehss_design.export.c_code`), for every registered controller::

    from ehss_design.design import Design
    from ehss_design.export import export_controller

    result = export_controller(Design.paper(), "cfo", 1e-4, language="c", directory="build")
    result.paths          # (build/cfo_controller.h, build/cfo_controller.c)
    result.operations     # per step: the discrete controller's and the generated code's counts

The generated code runs exactly the controller that the engine's sampled
option runs (``EngineOptions(sample_period=Ts, discretization=method)``);
:mod:`ehss_design.export.closed_loop` has a python-control discrete plant and a
plain closed-loop driver to check it.
"""

import dataclasses
import math
from pathlib import Path

import numpy as np

from ehss_design.design import registry
from ehss_design.errors import InputError
from ehss_design.export import c_code, program as program_module, python_code
from ehss_design.export.stability import ExportStability, UnstableExport, check_export
from ehss_design.model.parameters import check_choice
from ehss_design.model.schema import atomic_write_files
from ehss_design.results import Result, vector_fields
from ehss_design.simulation.sampled_tracking import TrackingCheck, check_tracking
from ehss_design.threads import on_one_blas_thread

__all__ = ["export_controller", "ExportResult", "LANGUAGES", "PRECISIONS", "check_export", "ExportStability",
           "UnstableExport", "design_command_limit", "TrackingCheck", "check_tracking"]

LANGUAGES = ("c", "python")
PRECISIONS = c_code.PRECISIONS


@dataclasses.dataclass(frozen=True, eq=False)
class ExportResult(Result):
    """What :func:`export_controller` generated.

    Attributes
    ----------
    controller : str
    language : {"c", "python"}
    precision : {"double", "float"}
        The C arithmetic type (the Python module is always double).
    sources : dict
        File name -> generated text.
    paths : tuple of str
        The files written (empty when no directory was given).
    operations : dict
        Per step: ``discrete`` (:attr:`DiscreteController.operations`, from the
        matrices' non-zero entries) and ``generated`` (the printed code, see
        :meth:`~ehss_design.export.program.ControllerProgram.operations`:
        ``output`` -- ``u_raw`` and ``f_hat``, shared subexpressions once --,
        ``command`` -- ``u_raw`` alone, the C output expression's count --,
        ``state_update``, ``anti_windup``, ``comparisons``, ``total``), with
        multiplications, divisions, additions (incl. subtractions), negations
        and function calls. Unit coefficients of the update print without a
        product, so the generated update may count fewer multiplications.
    continuous_poles, discrete_poles, exact_poles : numpy.ndarray of complex
        Of the controller's own dynamics (empty when it is not linear).
    pole_error : float
        Largest ``|discrete - exp(p Ts)|`` (0 for zoh; NaN when not linear).
    settings : dict
        Everything that determined the output: design, controller, sample
        period, method, valve limit (and where it came from), language,
        precision, toolkit version, gains and their provenance.
    stability : ExportStability
        The sampled-data check (:func:`~ehss_design.export.stability.check_export`);
        ``stability.refused`` when the files were generated at an unstable
        period with ``allow_unstable=True`` (their header says so).
    tracking : TrackingCheck or None
        Whether the sampled controller keeps the continuous tracking
        (:func:`~ehss_design.simulation.sampled_tracking.check_tracking`; None
        when the loop is unstable, which the stability check already refuses);
        ``tracking.refused`` when written anyway with ``allow_inaccurate=True``
        (the header says so).
    """

    controller: str
    language: str
    precision: str
    sources: dict
    paths: tuple
    operations: dict
    continuous_poles: np.ndarray
    discrete_poles: np.ndarray
    exact_poles: np.ndarray
    pole_error: float
    settings: dict
    stability: ExportStability
    tracking: TrackingCheck = None

    def __post_init__(self):
        vector_fields(self, "continuous_poles", "discrete_poles", "exact_poles")

    @property
    def files(self) -> dict:
        """File name -> path written, or -> source text when nothing was written."""
        if self.paths:
            return {Path(p).name: Path(p) for p in self.paths}
        return dict(self.sources)


@on_one_blas_thread
def export_controller(design, controller, sample_period: float, method: str = "euler", language: str = "c",
                      precision: str = "double", u_max: float = None, directory=None, *,
                      allow_unstable: bool = False, allow_inaccurate: bool = False) -> ExportResult:
    """Generate the discrete controller of ``design`` as C or Python code.

    Parameters
    ----------
    design : Design
        The plant, the gains and their provenance.
    controller : str or Controller
        Any registered controller.
    sample_period : float
        ``Ts`` [s].
    method : {"euler", "foh", "tustin", "zoh"}
        Discretisation (:mod:`ehss_design.design.discrete`: what each assumes between samples; ``euler``
        tracks the continuous design best, and is the only one for a controller whose equations are not
        linear).
    language : {"c", "python"}
    precision : {"double", "float"}
        The C arithmetic type; must be ``"double"`` for Python.
    u_max : float, optional
        Valve command limit [V] (``inf``: no saturation); ``None``: the
        design's, ``[export] u_max`` when finite, else the ``[simulation]
        u_max`` its simulations use.
    directory : str or Path, optional
        Where to write the files (atomically); ``None``: return the text only.
    allow_unstable : bool
        Generate (and write) the code even when the sampled loop is unstable
        at ``sample_period``; the header then says so. Otherwise such a period
        raises :class:`~ehss_design.export.stability.UnstableExport` and
        nothing is written. The check is
        :func:`~ehss_design.export.stability.check_export`, the one the CLI's
        ``export`` and the report apply.
    allow_inaccurate : bool
        Generate the code even when the controller sampled at
        ``sample_period`` by ``method`` misses the continuous design's mean
        tracking error by more than 2x on the design's tracking scenario
        (:func:`~ehss_design.simulation.sampled_tracking.check_tracking`, two
        simulations); the header then says so. Otherwise such a method raises
        an InputError naming ``method``, the ratio and the method that keeps
        the design, and nothing is written.

    Returns
    -------
    ExportResult

    Raises
    ------
    InputError
        For a bad argument, an unknown controller, or a method that does not
        apply to the controller.
    UnstableExport
        The sampled loop is unstable at ``sample_period`` (a ComputationError;
        its ``stability`` holds the verdict), unless ``allow_unstable``.
    InputError
        ``method`` does not keep the continuous tracking within 2x at
        ``sample_period``, unless ``allow_inaccurate``.
    """
    check_choice("language", language, LANGUAGES)
    check_choice("precision", precision, PRECISIONS)
    if language == "python" and precision != "double":
        raise InputError("precision", precision, "the Python module computes in double precision")
    limit, limit_from = design_command_limit(design) if u_max is None else (u_max, "argument")
    c = registry.get(controller)
    prog = program_module.build(design, c, sample_period, method, limit)
    stability = check_export(design, c, prog.discrete.sample_period, prog.discrete.method)
    if stability.refused and not allow_unstable:
        raise UnstableExport(stability.refusal(c.label) + "; nothing written (allow_unstable=True, or "
                             "--allow-unstable, writes it anyway)", stability)
    tracking = None
    if not stability.refused:
        tracking = check_tracking(design, c, prog.discrete.sample_period, prog.discrete.method)
        if tracking.refused and not allow_inaccurate:
            raise InputError("method", prog.discrete.method, tracking.refusal(c.label) + "; nothing written "
                             "(allow_inaccurate=True, or --allow-inaccurate, writes it anyway)")
    prog.record["u_max_from"] = limit_from
    prog.record["stability"] = stability.to_dict()
    prog.record["tracking"] = None if tracking is None else tracking.to_dict()
    if language == "python":
        sources = {f"{python_code.module_name(prog)}.py": python_code.python_module(prog)}
    else:
        sources = c_code.c_sources(prog, precision)
    paths = ()
    if directory is not None:
        folder = Path(directory)
        if folder.exists() and not folder.is_dir():
            raise InputError("directory", str(directory), "is not a directory")
        # the header and the source (or the module) change together: all new, or all as before
        atomic_write_files({folder / name: source for name, source in sources.items()})
        paths = tuple(str(folder / name) for name in sources)
    d = prog.discrete
    settings = {
        "design": getattr(design, "name", None),
        "controller": c.name,
        "sample_period_s": d.sample_period,
        "method": d.method,
        "u_max_V": d.u_max,
        "u_max_from": limit_from,
        "language": language,
        "precision": precision,
        "linear": d.linear,
        "toolkit_version": prog.record["version"],
        "source_digest": prog.record["source_digest"],
        "gains": dict(prog.gains.values),
        "provenance": dict(prog.gains.provenance),
        "measurements_used": list(prog.measurements_used),
        "references_used": list(prog.references_used),
    }
    return ExportResult(
        controller=c.name, language=language, precision=precision, sources=sources, paths=paths,
        operations={"discrete": d.operations, "generated": prog.operations()},
        continuous_poles=list(d.continuous_poles), discrete_poles=list(d.discrete_poles),
        exact_poles=list(d.exact_poles), pole_error=d.pole_error, settings=settings, stability=stability,
        tracking=tracking)


def design_command_limit(design) -> tuple:
    """``(u_max, where)``: the valve limit [V] the design uses, ``[export] u_max`` when finite, else ``[simulation] u_max``."""
    exported = design.table("export")["u_max"]
    if math.isfinite(exported):
        return float(exported), "export.u_max"
    return float(design.table("simulation")["u_max"]), "simulation.u_max"
