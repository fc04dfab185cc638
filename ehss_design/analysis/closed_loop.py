"""Linearised closed-loop verification of any registered controller: eigenvalues, margins, curves, sampling.

A verification the paper does not do. For one controller of a
:class:`~ehss_design.design.Design` (:func:`analyze_closed_loop`):

1. the closed loop of :func:`ehss_design.design.loops.closed_loop` (the physical
   plant, eqs 1-3, ``delta = 0``, no valve limit) is put at rest under a constant
   load ``f_d0`` (:func:`ehss_design.analysis.linearize.operating_point`: found,
   checked, Newton-polished) and linearised in scaled coordinates
   (:func:`~ehss_design.analysis.linearize.linearize_scaled`);
2. its eigenvalues are set against the designed ones: the eigenvalues of the
   same controller's loop around the nominal jerk model (7) with ``f_u = 0``
   (``closed_loop(..., plant_model="nominal")``, linearised at rest). For
   CFO-BSMC and ESO-BSMC these are the observer poles together with the
   tracking poles of the law (separation holds on that model); for PID and
   LADRC, whose design model differs from (7), they are what the nominal
   model gives. Each designed eigenvalue is matched with a linearised one;
   :class:`LumpedDisturbance` gives the numbers of the state dependence of
   ``f_u`` that moves them;
3. the loop broken at the plant input (:func:`ehss_design.design.loops.open_loop_at_input`)
   gives ``L``; :func:`ehss_design.analysis.margins.loop_margins` its margins;
4. closed-loop frequency responses: reference to ``x1``, load force to ``e1``;
5. the sampled-data check of :mod:`ehss_design.analysis.sampled` with the
   design's discrete controller, for every discretisation method;
6. the controller's own design conditions (``Controller.checks``, e.g. Theorem 2).
"""

import dataclasses
import functools
import math

import control
import numpy as np
import scipy.optimize
import sympy as sp

from ehss_design.analysis import linearize as lin_
from ehss_design.analysis import margins as margins_
from ehss_design.analysis import sampled as sampled_
from ehss_design.analysis.transfer import evaluate, statespace_response
from ehss_design.design import loops, registry
from ehss_design.errors import InputError
from ehss_design.model import plant as plant_equations
from ehss_design.model import symbolic
from ehss_design.model.jerk_form import jerk_coefficients
from ehss_design.model.parameters import PlantParameters, check_range
from ehss_design.numerics import canonical_roots
from ehss_design.results import Result, attached, jsonable, vector_fields
from ehss_design.threads import on_one_blas_thread

__all__ = [
    "LumpedDisturbance", "FrequencyCurves", "ClosedLoopAnalysis", "designed_eigenvalues", "lumped_disturbance",
    "analyze_closed_loop", "with_sampling_check", "analyze_all", "linearized_plant", "linearized_loop",
    "neutral_modes",
]


#: Modes below this fraction of the fastest are left out of the state scales of an actuator model's loop
#: (:func:`ehss_design.analysis.linearize.state_scale`): a neutral mode would make its state's scale unbounded.
#: The same fraction decides which singular values of ``[A, B]`` are zero in :func:`neutral_modes`.
NEUTRAL_MODE_RATIO = 1e-9

#: How near the origin, relative to the largest eigenvalue, a closed-loop eigenvalue must be to be taken for
#: a neutral mode the loop's structure says is there (:func:`neutral_modes`).
NEUTRAL_MATCH_RATIO = 1e-6


# ----------------------------------------------------------------------------- lumped disturbance

@dataclasses.dataclass(frozen=True)
class LumpedDisturbance(Result):
    """How the true lumped disturbance ``f_u`` depends on the state at the operating point (eqs 5-6, ``delta = 0``).

    ``f_u = phi P_L + (R2(P_L) - R2_nominal) u - (B/m) f_d + df_d``; with
    ``P_L = (m x3 + B x2 + f_d)/A`` in the measured states, ``f_u`` contains
    ``dfu_dx3 x3 + dfu_dx2 x2`` (state feedback the observers must track) and
    ``dfu_du u`` (the input-gain error, zero at ``P_L = 0``).

    Attributes
    ----------
    phi : float
        ``dF/dP_L`` [m/(s^3 Pa)].
    R1, R2_nominal, R2_at_operating_point : float
        [1/s^2], [m/(s^3 V)] at ``P_L = 0`` and at ``P_L0``.
    dfu_dPL : float
        ``phi + u0 dR2/dP_L`` [m/(s^3 Pa)].
    dfu_du : float
        ``R2(P_L0) - R2_nominal`` [m/(s^3 V)].
    dfu_dx3, dfu_dx2 : float
        [1/s], [1/s^2].
    """

    phi: float
    R1: float
    R2_nominal: float
    R2_at_operating_point: float
    dfu_dPL: float
    dfu_du: float
    dfu_dx3: float
    dfu_dx2: float


@functools.cache
def _dR2_dPL():
    form = symbolic.derive_plant()
    sign = sp.Symbol("sgn")
    R2 = form.R2.subs(sp.sign(symbolic.u), sign)
    names = [f.name for f in dataclasses.fields(PlantParameters) if f.name in symbolic.SYMBOLS]
    args = [symbolic.SYMBOLS[n] for n in names] + [symbolic.P_L, sign]
    return names, sp.lambdify(args, [R2, sp.diff(R2, symbolic.P_L)], modules="math")


def lumped_disturbance(plant: PlantParameters, op) -> LumpedDisturbance:
    """:class:`LumpedDisturbance` of ``plant`` at the operating point ``op``."""
    jc = jerk_coefficients(plant)
    names, fn = _dR2_dPL()
    sgn = 1.0 if op.control >= 0 else -1.0
    R2_op, dR2 = fn(*(getattr(plant, n) for n in names), op.load_pressure, sgn)
    dfu_dPL = jc.phi + op.control * dR2
    # x3 = (A P_L - B v - f_d)/m: dP_L/dx3 at fixed v, and dP_L/dv at fixed x3
    dx3_dPL = plant_equations.plant_acceleration(0.0, 1.0, 0.0, plant.m, plant.A, plant.B)
    dx3_dv = plant_equations.plant_acceleration(1.0, 0.0, 0.0, plant.m, plant.A, plant.B)
    return LumpedDisturbance(
        phi=jc.phi, R1=jc.R1, R2_nominal=jc.R2, R2_at_operating_point=float(R2_op),
        dfu_dPL=float(dfu_dPL), dfu_du=float(R2_op - jc.R2),
        dfu_dx3=float(dfu_dPL / dx3_dPL), dfu_dx2=float(-dfu_dPL * dx3_dv / dx3_dPL))


# ----------------------------------------------------------------------------- curves

@dataclasses.dataclass(frozen=True)
class FrequencyCurves(Result):
    """Frequency-domain curves for the figures (not part of the JSON unless asked).

    ``loop`` is evaluated on the loop's transfer function (exact poles at the
    origin); the closed-loop curves on the linearised closed loop's state space
    (:func:`control.frequency_response`). Where a closed-loop response is below
    ~1e-18 of its input's unit (CFO-BSMC's ``e1/f_d`` below ~1 rad/s, a type-4
    rejection) its value is round-off.

    Attributes
    ----------
    frequency : numpy.ndarray
        [rad/s].
    loop : numpy.ndarray
        ``L(jw)``.
    sensitivity : numpy.ndarray
        ``S = 1 / (1 + L)``.
    reference_to_position : numpy.ndarray
        ``x1 / x_d`` with the derivative inputs ``(jw)^k x_d``.
    load_to_error : numpy.ndarray
        ``e1 / f_d`` [m/N], ``e1 = x1 - x_d``.
    """

    frequency: np.ndarray
    loop: np.ndarray
    sensitivity: np.ndarray
    reference_to_position: np.ndarray
    load_to_error: np.ndarray

    def data(self, which: str = "loop", name: str = None) -> control.FrequencyResponseData:
        """One curve as :class:`control.FrequencyResponseData` (for :func:`control.bode_plot` and friends)."""
        if which not in ("loop", "sensitivity", "reference_to_position", "load_to_error"):
            raise InputError("which", which, "must be loop, sensitivity, reference_to_position or load_to_error")
        return control.FrequencyResponseData(getattr(self, which), self.frequency, name=name or which)


def _curves(closed: control.StateSpace, loop_tf, w) -> FrequencyCurves:
    outs, ins = list(closed.output_labels), list(closed.input_labels)
    i = outs.index("x1")

    names = list(loops.REFERENCE_INPUTS) + ["f_d"]
    # one frequency response of the 1 x 5 subsystem: a single solve per frequency for all inputs
    sub = closed[[i], [ins.index(n) for n in names]]
    response = statespace_response(sub, 1j * w).reshape(len(names), w.size)
    s = 1j * w
    ref = sum(s ** k * response[k] for k in range(len(loops.REFERENCE_INPUTS)))
    Ljw = evaluate(loop_tf, s)
    return FrequencyCurves(frequency=w, loop=Ljw, sensitivity=1.0 / (1.0 + Ljw), reference_to_position=ref,
                           load_to_error=response[-1])


# ----------------------------------------------------------------------------- the result

@dataclasses.dataclass(frozen=True, eq=False)
class ClosedLoopAnalysis(Result):
    """The linearised verification of one closed loop (numbers and settings only).

    Attributes
    ----------
    controller : str
        Registry name.
    settings : dict
        Everything needed to reproduce the analysis (gains, plant, load, grids, options).
    operating_point : OperatingPoint
    eigenvalues : numpy.ndarray of complex
        Of the linearised closed loop [1/s], sorted by real part.
    stable : bool
        All in the open left half-plane, but for the :attr:`neutral_modes`.
    designed_eigenvalues : numpy.ndarray of complex
        Of the loop around the nominal jerk model (7) (:func:`designed_eigenvalues`).
    designed_stable : bool
        All designed eigenvalues in the open left half-plane.
    eigenvalue_pairs : list of dict
        Each designed eigenvalue with its matched linearised one: ``designed``,
        ``linearised``, ``shift``, ``relative_shift`` (``|shift| / max(|designed|, 1)``).
    worst_shift : dict
        The pair with the largest relative shift.
    checks : dict
        The controller's design conditions (``Controller.checks``), by name
        (e.g. ``{"theorem2": Theorem2Check}``); empty when it defines none.
    lumped_disturbance : LumpedDisturbance
    margins : LoopMargins
    sampling : dict or None
        Discretisation method -> :class:`~ehss_design.analysis.sampled.SamplingCheck`
        (None when not run, or for a controller whose equations are not linear).
    sampling_method : str
        The design's ``[simulation] discretization``, the method of :attr:`max_sampling_period_s`.
    max_sampling_period_s : float or None
        Longest stable ``Ts`` of that method [s].
    noise_gain : float
        Peak gain from position-sensor noise ``n1`` to the valve command ``u``
        over the frequency grid [V/m] (the linearised closed loop with the
        sensor noise added to the controller's ``x1``).
    noise_gain_frequency : float
        Where it peaks [rad/s].
    curves : FrequencyCurves
        Omitted from :meth:`to_dict` unless ``curves=True``.
    loop : control.TransferFunction
        The loop transfer function ``L`` broken at ``u`` (negative feedback): the object to
        give python-control (``control.bode_plot(res.loop)``, ``control.nyquist_response``,
        ``res.loop(1j * w)``); the same object as ``margins.loop``. Not serialised.
    loop_state_space : control.StateSpace
        The same loop as a state space, linearised in the closed loop's state scales; not
        serialised. Its five poles at the origin make ``(jw I - A)^-1 B`` lose digits below
        about 1 rad/s, so evaluate ``loop`` instead.
    closed : control.StateSpace
        The linearised closed loop; not serialised.
    neutral_modes : list of complex
        Eigenvalues at the origin of modes the valve command does not reach (one per
        :func:`~ehss_design.analysis.linearize.conserved_directions` of the loop): a line of equilibria of the actuator that no controller moves, such as the
        pressure level of a two-chamber cylinder behind a centred valve. The loop is stable when
        every other eigenvalue is in the open left half-plane; an unreached mode off the origin
        counts like any other. Empty for the paper's model.
    """

    controller: str
    settings: dict
    operating_point: lin_.OperatingPoint
    eigenvalues: np.ndarray
    stable: bool
    designed_eigenvalues: np.ndarray
    designed_stable: bool
    eigenvalue_pairs: list
    worst_shift: dict
    checks: dict
    lumped_disturbance: LumpedDisturbance
    margins: margins_.LoopMargins
    sampling: dict
    sampling_method: str
    max_sampling_period_s: float
    noise_gain: float = None
    noise_gain_frequency: float = None
    neutral_modes: list = ()
    curves: FrequencyCurves = attached()
    loop: object = attached()
    loop_state_space: object = attached()
    closed: object = attached()

    def __post_init__(self):
        vector_fields(self, "eigenvalues", "designed_eigenvalues")
        object.__setattr__(self, "neutral_modes", [complex(z) for z in self.neutral_modes])

    def to_dict(self, curves: bool = False) -> dict:
        """JSON-safe dictionary; the curves only with ``curves=True``, never the python-control objects."""
        out = super().to_dict()
        if curves:
            out["curves"] = jsonable(self.curves)
        return out

    @property
    def slowest_eigenvalue(self) -> complex:
        """The eigenvalue with the largest real part, the :attr:`neutral_modes` set aside [1/s]."""
        rest = _without_neutral(self.eigenvalues, self.neutral_modes)
        return complex(max(rest, key=lambda z: z.real)) if rest else complex("nan")

    @property
    def theorem2(self):
        """``checks["theorem2"]`` (the BSMC controllers' Theorem 2), or None."""
        return self.checks.get("theorem2")

    def frequency_data(self, which: str = "loop") -> control.FrequencyResponseData:
        """A curve as :class:`control.FrequencyResponseData` (see :meth:`FrequencyCurves.data`)."""
        return self.curves.data(which, name=f"{self.controller} {which}")

    def plot(self, which: str = "loop", **kwargs):
        """:func:`control.bode_plot` of :meth:`frequency_data` (python-control's ``ControlPlot``)."""
        return control.bode_plot(self.frequency_data(which), **kwargs)


def neutral_modes(loop, eigenvalues) -> list:
    """The closed loop's eigenvalues at the origin that the valve command does not reach.

    Parameters
    ----------
    loop : control.StateSpace
        The loop broken at the valve command ``u`` (its input).
    eigenvalues : array_like of complex
        The closed loop's eigenvalues.

    Returns
    -------
    list of complex
        Per conserved direction of the loop (:func:`~ehss_design.analysis.linearize.conserved_directions`
        at :data:`NEUTRAL_MODE_RATIO`), the closed-loop eigenvalue nearest the origin, when it lies
        within :data:`NEUTRAL_MATCH_RATIO` of the largest modulus: the linearised closed loop
        computes the exact zero to about that accuracy, its chamber-pressure rows being differences
        of flows some 1e7 times larger. No feedback through ``u`` moves these modes.
    """
    count = len(lin_.conserved_directions(loop, NEUTRAL_MODE_RATIO))
    values = sorted((complex(z) for z in np.asarray(eigenvalues, dtype=complex)), key=abs)
    if not count or not values:
        return []
    tolerance = NEUTRAL_MATCH_RATIO * abs(values[-1])
    return _sorted([z for z in values[:count] if abs(z) <= tolerance])


def _without_neutral(eigenvalues, neutral) -> list:
    """``eigenvalues`` with, for each neutral mode, the one nearest it set aside."""
    rest = list(np.asarray(eigenvalues, dtype=complex))
    for z in neutral:
        rest.pop(int(np.argmin([abs(r - z) for r in rest])))
    return rest


def _stable_but_neutral(eigenvalues, neutral) -> bool:
    """Every eigenvalue in the open left half-plane once the neutral modes are set aside."""
    return bool(all(r.real < 0 for r in _without_neutral(eigenvalues, neutral)))


def _sorted(values):
    return [complex(v) for v in canonical_roots(values)]


def _pairs(designed, actual):
    d, a = np.array(designed, dtype=complex), np.array(actual, dtype=complex)
    cost = np.abs(d[:, None] - a[None, :]) / np.maximum(np.abs(d)[:, None], 1.0)
    rows, cols = scipy.optimize.linear_sum_assignment(cost)
    out = []
    key = (lambda rc: (d[rc[0]].real, d[rc[0]].imag, a[rc[1]].real, a[rc[1]].imag))  # repeated designed roots too
    for i, j in sorted(zip(rows, cols), key=key):
        out.append({"designed": complex(d[i]), "linearised": complex(a[j]),
                    "shift": complex(a[j] - d[i]), "relative_shift": float(cost[i, j])})
    return out


def designed_eigenvalues(design, controller) -> list:
    """Eigenvalues of ``controller``'s loop around the nominal jerk model (7), ``f_u = 0``, linearised at rest [1/s].

    For the observer-based BSMC controllers they are the observer poles and the
    law's tracking poles (separation holds on that model).
    """
    nominal = loops.closed_loop(design, controller, plant_model="nominal")
    lin = lin_.linearize_scaled(nominal, np.zeros(nominal.nstates), np.zeros(nominal.ninputs))
    return _sorted(np.linalg.eigvals(lin.A))


def _check_min_pm(value):
    return check_range("min_phase_margin_deg", value, 0.0, 180.0)


def _methods(sampling):
    if sampling is True:
        return tuple(sampled_.METHODS)
    if sampling is False or sampling is None:
        return ()
    methods = (sampling,) if isinstance(sampling, str) else tuple(sampling)
    for m in methods:
        if m not in sampled_.METHODS:
            raise InputError("sampling", m, f"must be True, False or methods among {', '.join(sampled_.METHODS)}")
    return methods


def _is_linear(c, design) -> bool:
    try:
        registry.linear_part(c.name, design.gains(c), design.nominal_model)
    except registry.NotLinear:
        return False
    return True


def _noise_gain(design, c, op, scale, w):
    """Peak gain [V/m] (and its frequency) from position-sensor noise ``n1`` to the valve command ``u``.

    From the closed loop with measurement-noise inputs, linearised at the same
    operating point and in the same state scales as the loop itself.
    """
    noisy = loops.closed_loop(design, c, measurement_noise=True)
    ueq = np.concatenate([op.ueq, np.zeros(3)])
    lin = lin_.linearize_scaled(noisy, op.xeq, ueq, scale=scale)
    i, j = list(noisy.output_labels).index("u"), list(noisy.input_labels).index("n1")
    sys = control.ss(lin.A, lin.B[:, j:j + 1], lin.C[i:i + 1], lin.D[i:i + 1, j:j + 1])
    response = np.abs(statespace_response(sys, 1j * w).reshape(-1))
    k = int(np.argmax(response))
    return float(response[k]), float(w[k])


def _load(design, load) -> float:
    return lin_.check_load(design.table("analysis")["load"] if load is None else load, design.true_plant)


def _linearised(design, c, load):
    """Operating point, state scales, linearised closed loop and loop state space of controller ``c``."""
    cl = loops.closed_loop(design, c)
    actuator = design.actuator
    guess = None if actuator.is_paper else dict(zip((f"plant_{n}" for n in actuator.loop_state_names),
                                                    actuator.loop_initial_state(load)))
    # a two-chamber actuator's pressure level is a neutral mode at rest: left out of the state scales
    ratio = 0.0 if actuator.is_paper else NEUTRAL_MODE_RATIO
    op = lin_.operating_point(cl, design.true_plant, load, guess=guess, min_frequency_ratio=ratio)
    x0, w0 = op.xeq, op.ueq
    rough = control.linearize(cl, x0, w0)
    scale = lin_.state_scale(rough.A, rough.B, lin_.input_scale(cl.input_labels, w0), x0,
                             min_frequency_ratio=ratio)
    closed = lin_.linearize_scaled(cl, x0, w0, scale=scale)
    ol = loops.open_loop_at_input(design, c)
    ol_lin = lin_.linearize_scaled(ol, x0, np.concatenate([[op.control], w0]), scale=scale)
    iu = list(ol.output_labels).index("u")
    loop = control.ss(ol_lin.A, ol_lin.B[:, :1], -ol_lin.C[iu:iu + 1], -ol_lin.D[iu:iu + 1, :1],
                      inputs=["u_p"], outputs=["-u"], states=list(ol.state_labels), name=f"{c.name}_loop")
    return op, scale, closed, loop


@on_one_blas_thread
def linearized_plant(design, controller=None, *, load=None) -> control.StateSpace:
    """The plant, eqs (1)-(3) with ``delta = 0``, linearised at the closed loop's operating point.

    The operating point is the closed loop of ``controller`` at rest under the constant load
    ``f_d0``: ``v = 0``, ``P_L = f_d0 / A`` and the valve command ``u0`` the controller holds
    there (:func:`ehss_design.analysis.linearize.operating_point`), the same point
    :func:`analyze_closed_loop` linearises at.

    Parameters
    ----------
    design : Design
    controller : str or Controller, optional
        Whose closed loop sets the operating point (default the design's ``[design] controller``).
    load : float, optional
        ``f_d0`` [N] (default ``[analysis] load``).

    Returns
    -------
    control.StateSpace
        States ``x_p`` [m], ``v`` [m/s], ``P_L`` [Pa] (a design with an ``[actuator]``: that
        model's states); inputs ``u`` [V], ``f_d`` [N]; outputs ``x1, x2, x3, P_L`` (SI).
    """
    c = registry.get(design.controller if controller is None else controller)
    load = _load(design, load)
    op, _, _, _ = _linearised(design, c, load)
    plant = loops.design_plant_system(design)
    x0 = np.array([op.states[f"plant_{name}"] for name in plant.state_labels])
    u0 = np.array([op.control if name == "u" else load for name in plant.input_labels])
    return lin_.linearize_scaled(plant, x0, u0)


@on_one_blas_thread
def linearized_loop(design, controller=None, *, load=None) -> control.TransferFunction:
    """The loop transfer function ``L`` of ``controller``, broken at the valve input, at the operating point.

    The same object as :attr:`ClosedLoopAnalysis.loop` (negative feedback: the closed loop is
    ``1 / (1 + L)``), without the rest of the analysis.

    Parameters
    ----------
    design : Design
    controller : str or Controller, optional
        Default the design's ``[design] controller``.
    load : float, optional
        ``f_d0`` [N] (default ``[analysis] load``).

    Returns
    -------
    control.TransferFunction
    """
    c = registry.get(design.controller if controller is None else controller)
    _, _, _, loop = _linearised(design, c, _load(design, load))
    return margins_.as_transfer_function(loop)


@on_one_blas_thread
def analyze_closed_loop(design, controller, *, load=None, min_phase_margin_deg=None,
                        sampling=True) -> ClosedLoopAnalysis:
    """Linearised verification of one registered controller of ``design`` (see the module docstring).

    Parameters
    ----------
    design : Design
    controller : str or Controller
    load : float, optional
        Constant load force ``f_d0`` [N] of the operating point (default ``[analysis] load``).
    min_phase_margin_deg : float, optional
        Phase margin the sampled loop must keep [deg] (default ``[analysis] min_phase_margin_deg``).
    sampling : bool or sequence of str
        Run the sampled-data check for every method (True), none (False) or
        the methods given (e.g. ``("zoh",)``).

    Returns
    -------
    ClosedLoopAnalysis
    """
    c = registry.get(controller)
    options = design.table("analysis")
    load = _load(design, load)
    min_pm = _check_min_pm(options["min_phase_margin_deg"] if min_phase_margin_deg is None
                           else min_phase_margin_deg)
    methods = _methods(sampling)
    gains = design.gains(c)
    op, scale, closed, loop = _linearised(design, c, load)
    computed = np.linalg.eigvals(closed.A)
    eig = _sorted(computed)  # reported in canonical form; the verdict is on the computed values
    neutral = [] if design.actuator.is_paper else neutral_modes(loop, computed)
    designed = designed_eigenvalues(design, c)
    pairs = _pairs(designed, eig)
    w = margins_.frequency_grid()
    margins = margins_.loop_margins(loop, w)
    delay = design.actuator.transport_delay
    if delay > 0.0:      # the loop has the delay's Pade approximant: its margins with the exact delay instead
        from ehss_design.model.actuators import pade_state_space

        margins = margins_.with_exact_delay(margins, delay, control.ss2tf(control.ss(*pade_state_space(delay))), w)
    curves = _curves(closed, margins.loop, w)

    noise_gain, noise_frequency = _noise_gain(design, c, op, scale, w)
    linear = _is_linear(c, design)
    primary = design.table("simulation")["discretization"]
    settings = {
        "controller": c.name, "label": c.label, "design": design.name, "load": load,
        "plant": design.plant.to_dict(), "nominal_model": design.nominal_model._asdict(),
        "gains": dict(gains.values), "provenance": gains.provenance,
        "plant_model": "physical", "perturbation": 0.0, "u_max": math.inf, "loop_broken_at": "u",
        "linearisation": {"eps": 1e-6, "roundoff": lin_.ROUNDOFF, "residual_tolerance": lin_.RESIDUAL_TOLERANCE},
        "frequency_grid": margins.frequency_grid,
        "sampling_grid": {"min": sampled_.PERIOD_RANGE[0], "max": sampled_.PERIOD_RANGE[1],
                          "points": sampled_.PERIOD_POINTS, "bisection_rtol": sampled_.BISECTION_RTOL},
        "sampling_methods": [], "controller_linear": linear,
        "min_phase_margin_deg": min_pm, "python_control": control.__version__,
    }
    if design.true_plant != design.plant:     # verified on another plant than the one designed on
        settings["true_plant"] = design.true_plant.to_dict()
    if not design.actuator.is_paper:   # (the paper's model is implied, so its results stay as they were)
        settings["actuator"] = design.actuator.to_dict()
    if delay > 0.0:
        from ehss_design.model.actuators import PADE_ORDER

        settings["transport_delay"] = {
            "delay_s": delay, "pade_order": PADE_ORDER,
            "exact": ["gain_margin", "phase_margin_deg", "delay_margin_s", "modulus_margin", "sensitivity_peak",
                      "sampling"],
            "pade": ["eigenvalues", "disk margins", "nyquist", "curves"]}
    analysis = ClosedLoopAnalysis(
        controller=c.name, settings=settings, operating_point=op, eigenvalues=eig,
        stable=_stable_but_neutral(computed, neutral), designed_eigenvalues=designed,
        designed_stable=all(z.real < 0 for z in designed), eigenvalue_pairs=pairs,
        worst_shift=max(pairs, key=lambda p: p["relative_shift"]) if pairs else {},
        checks=dict(c.checks(gains)) if c.checks is not None else {},
        lumped_disturbance=lumped_disturbance(design.plant, op), margins=margins,
        sampling=None, sampling_method=primary, noise_gain=noise_gain, noise_gain_frequency=noise_frequency,
        max_sampling_period_s=None, neutral_modes=neutral, curves=curves, loop=margins.loop,
        loop_state_space=loop, closed=closed,
    )
    return with_sampling_check(design, analysis, methods) if methods else analysis


@on_one_blas_thread
def with_sampling_check(design, analysis: ClosedLoopAnalysis, sampling=True) -> ClosedLoopAnalysis:
    """``analysis`` (of ``design``, run with ``sampling=False``) with the sampled-data check of step 5 added.

    What :func:`analyze_closed_loop` returns with the same ``sampling``, in two
    steps: the interactive page shows the continuous loop first and adds the
    slower sampled-data check after it. The check uses the analysis's own
    operating point and ``min_phase_margin_deg``; a controller whose equations
    are not linear gets none (``sampling`` stays None).

    Parameters
    ----------
    design : Design
        The design ``analysis`` was computed for.
    analysis : ClosedLoopAnalysis
    sampling : bool or sequence of str
        As in :func:`analyze_closed_loop`.
    """
    methods = _methods(sampling)
    if not methods or not analysis.settings["controller_linear"]:
        return analysis
    c = registry.get(analysis.controller)
    min_pm = analysis.settings["min_phase_margin_deg"]
    checks = {}
    for method in methods:
        loop_k = sampled_.sampled_loop(design, c, analysis.operating_point, method)
        checks[method] = sampled_.sampling_check(loop_k, min_pm, continuous_pm=analysis.margins.phase_margin_deg)
    primary = analysis.sampling_method
    return dataclasses.replace(
        analysis, settings={**analysis.settings, "sampling_methods": list(methods)}, sampling=checks,
        max_sampling_period_s=checks[primary].max_stable_period_s if primary in checks else None)


@on_one_blas_thread
def analyze_all(design, controllers=None, *, load=None, min_phase_margin_deg=None, sampling=True) -> dict:
    """:func:`analyze_closed_loop` for ``controllers`` (default: every registered one) -> ``{name: ClosedLoopAnalysis}``."""
    names = registry.names() if controllers is None else tuple(registry.get(c).name for c in controllers)
    return {name: analyze_closed_loop(design, name, load=load, min_phase_margin_deg=min_phase_margin_deg,
                                      sampling=sampling) for name in names}
