"""Operating points and linearisation of the closed loops in scaled coordinates.

The loops of :mod:`ehss_design.design.loops` have states from 1e-3 m to 1e6 Pa.
:func:`control.linearize` takes forward differences with one absolute step for
every state and input, which is below round-off for ``P_L`` under load; the
linearisation here (:func:`linearize_scaled`) applies :func:`control.linearize`
to the system in coordinates where every state and input has a natural size of
one, and transforms the result back to SI. :func:`operating_point` finds the
equilibrium at rest under a constant load with :func:`control.find_operating_point`
and then checks (and Newton-polishes) it, rather than trusting its flag.

The keyword names follow :func:`control.linearize`: ``xeq``, ``ueq``, ``eps``.
"""

import dataclasses
import math

import control
import numpy as np

from ehss_design.errors import ComputationError, InputError
from ehss_design.model import plant as plant_equations
from ehss_design.model.parameters import parse_number
from ehss_design.numerics import balancing_scales
from ehss_design.results import Result

__all__ = [
    "OperatingPoint", "operating_point", "linearize_scaled", "controllable_part", "conserved_directions", "state_scale", "input_scale",
    "check_load",
    "ROUNDOFF", "RESIDUAL_TOLERANCE",
]

#: Relative size below which an entry of a scaled linearisation may be round-off (see :func:`linearize_scaled`).
ROUNDOFF = 1e-10
#: Largest relative Newton correction of an accepted equilibrium (see :attr:`OperatingPoint.residual`).
RESIDUAL_TOLERANCE = 1e-9


@dataclasses.dataclass(frozen=True)
class OperatingPoint(Result):
    """Equilibrium of a closed loop at rest under a constant load force.

    Attributes
    ----------
    states : dict
        State name -> value (SI) at the equilibrium.
    inputs : dict
        Closed-loop input name -> value (``x_d = dx_d = ddx_d = dddx_d = 0``, ``f_d = f_d0``).
    control : float
        Valve command ``u0`` [V] holding the load.
    load_force : float
        ``f_d0`` [N].
    load_pressure : float
        ``P_L0`` [Pa].
    solver_success : bool
        The flag :func:`control.find_operating_point` returned.
    solver_message : str
        Its message, verbatim (scipy's).
    newton_steps : int
        Newton steps on the linearisation taken after the solver.
    residual : float
        Largest Newton correction ``|A^-1 f(x)|_i`` at the returned point,
        relative to the state's natural size (:func:`state_scale`).
    converged : bool
        ``residual <= RESIDUAL_TOLERANCE``.
    """

    states: dict
    inputs: dict
    control: float
    load_force: float
    load_pressure: float
    solver_success: bool
    solver_message: str
    newton_steps: int
    residual: float
    converged: bool

    @property
    def xeq(self) -> np.ndarray:
        """The state vector (python-control's ``xeq``)."""
        return np.array(list(self.states.values()), dtype=float)

    @property
    def ueq(self) -> np.ndarray:
        """The input vector (python-control's ``ueq``)."""
        return np.array(list(self.inputs.values()), dtype=float)


def check_load(load, plant) -> float:
    """``load`` [N] as a float with ``|load| < A P_s`` (the largest force the valve can hold)."""
    load = parse_number("load", load)
    limit = plant.A * plant.P_s
    if not math.isfinite(load) or abs(load) >= limit:
        raise InputError("load", load, f"must be finite with |load| < A P_s = {limit:.6g} N "
                                       "(the valve cannot hold a larger force)")
    return load


def input_scale(labels, ueq) -> np.ndarray:
    """Unit excitation per input: 1 N for the load ``f_d``, 1 mm (and 1 mm/s^k, 1 mV) otherwise, or ``|ueq|`` if larger."""
    return np.maximum(np.abs(np.asarray(ueq, dtype=float)), [1.0 if name == "f_d" else 1e-3 for name in labels])


def state_scale(A, B, r, xeq, *, min_frequency_ratio: float = 0.0) -> np.ndarray:
    """A natural size for each state: ``|xeq_i|`` plus its largest response to the unit inputs ``r``.

    The response is ``max_w |((jw I - A)^-1 B r)_i|`` over the system's own
    frequencies ``|lambda_k|`` (those above ``min_frequency_ratio`` of the largest) and 1 rad/s. Free of units (the states span 1e-3 m
    to 1e6 Pa) and non-zero for states without a static response; a state no
    input reaches and at rest (a slot a lower-order LADRC does not use) gets 1.
    """
    A = np.asarray(A, dtype=float)
    n = A.shape[0]
    magnitudes = [abs(z) for z in np.linalg.eigvals(A)]
    # a mode at (numerically) zero frequency -- a two-chamber actuator's pressure level behind a centred
    # ideal valve -- would make its state's scale unbounded: with min_frequency_ratio, frequencies below
    # that fraction of the fastest are left out (0, the default, keeps every non-zero one)
    floor = min_frequency_ratio * max(magnitudes, default=0.0)
    freqs = {1.0} | {float(z) for z in magnitudes if z > floor}
    response = np.zeros(n)
    for om in sorted(freqs):
        try:
            response = np.maximum(response, np.abs(np.linalg.solve(1j * om * np.eye(n) - A, np.asarray(B) @ r)))
        except np.linalg.LinAlgError:
            continue
    size = np.abs(np.asarray(xeq, dtype=float)) + response
    return np.where(size > 0.0, size, 1.0)


def _wrapped(system, s, r):
    n = s.size

    def upd(t, xi, om, params):
        return system.dynamics(t, s * xi, r * om) / s

    def out(t, xi, om, params):
        return system.output(t, s * xi, r * om)

    if n:
        return control.nlsys(upd, out, inputs=system.ninputs, outputs=system.noutputs, states=n)
    return control.nlsys(None, out, inputs=system.ninputs, outputs=system.noutputs)


def linearize_scaled(sys, xeq, ueq=None, *, eps: float = 1e-6, scale=None,
                     min_frequency_ratio: float = 0.0) -> control.StateSpace:
    """:func:`control.linearize` of ``sys`` at ``(xeq, ueq)`` in scaled coordinates, returned in SI.

    The system is wrapped in coordinates ``xi = x / s`` and ``omega = u / r``
    (``r`` from :func:`input_scale`, ``s`` from :func:`state_scale` of a first,
    unscaled linearisation, or ``scale``), linearised there with the step
    ``eps`` (now relative) and transformed back: ``A = S A_xi S^-1``, ``B = S
    B_xi R^-1``, ``C = C_xi S^-1``, ``D = D_xi R^-1``.

    Round-off: forward differences with a relative step ``eps`` carry
    round-off of ``1e-16 / eps`` of the size of the terms of ``f_i`` at the
    point, plus ``~1e-13`` of the perturbed terms. An entry of ``A_xi`` below
    that level (``ROUNDOFF`` times the row's terms at the point plus ``2e-13``
    times the row's largest entry) is set to zero when a second linearisation
    with the step ``eps * sqrt(2)`` does not reproduce it (a real entry is
    reproduced to 1e-3, round-off is not): left in, such entries split the
    CFO controller's exact 4-fold pole at the origin into a ring of spurious
    poles; a real small entry (the nominal CFO loop's ``z4 -> x3`` coupling,
    whose state has a tiny natural size) is kept.

    Parameters
    ----------
    sys : control.NonlinearIOSystem
    xeq, ueq : array_like
        The point (python-control's names).
    eps : float
        Relative step.
    scale : array_like, optional
        The state scales ``s`` (e.g. the closed loop's for the loop broken at
        ``u``, whose integrators make its own unit responses huge).

    Returns
    -------
    control.StateSpace
        With the signal and state names of ``sys``.
    """
    xeq = np.asarray(xeq, dtype=float).reshape(-1)
    ueq = np.zeros(sys.ninputs) if ueq is None else np.asarray(ueq, dtype=float).reshape(-1)
    n = xeq.size
    r = input_scale(sys.input_labels, ueq)
    if n and scale is not None:
        s = np.asarray(scale, dtype=float)
    elif n:
        rough = control.linearize(sys, xeq, ueq)
        s = state_scale(rough.A, rough.B, r, xeq, min_frequency_ratio=min_frequency_ratio)
        s = np.where(s > 0, s, 1.0)
    else:
        s = np.zeros(0)
    wrapped = _wrapped(sys, s, r)
    lin = control.linearize(wrapped, xeq / s if n else [], ueq / r, eps=eps)
    Axi = np.array(lin.A, dtype=float)
    if n:
        xi0, om0 = np.abs(xeq / s), np.abs(ueq / r)
        level = np.abs(Axi) @ xi0 + np.abs(np.asarray(lin.B)) @ om0
        tol = ROUNDOFF * level + 1e3 * np.finfo(float).eps * np.abs(Axi).max(axis=1)
        small = (np.abs(Axi) < tol[:, None]) & (Axi != 0.0)
        if small.any():
            again = np.asarray(control.linearize(wrapped, xeq / s, ueq / r, eps=eps * math.sqrt(2.0)).A)
            reproduced = np.abs(again - Axi) <= 1e-3 * np.abs(Axi)
            Axi[small & ~reproduced] = 0.0
    A = Axi * s[:, None] / s[None, :] if n else np.asarray(lin.A)
    B = np.asarray(lin.B) * s[:, None] / r[None, :] if n else np.asarray(lin.B)
    C = np.asarray(lin.C) / s[None, :] if n else np.asarray(lin.C)
    D = np.asarray(lin.D) / r[None, :]
    return control.ss(A, B, C, D, inputs=sys.input_labels, outputs=sys.output_labels,
                      states=sys.state_labels if n else 0, name=f"{sys.name}_linearised")


def controllable_part(sys, rtol: float = 1e-9) -> control.StateSpace:
    """The part of ``sys`` its inputs reach (a Kalman controllability decomposition; same transfer function).

    The controllable subspace is built by Arnoldi steps (``B``, ``A B``, ...,
    each orthogonalised against the previous and kept when its norm exceeds
    ``rtol`` of the largest) in balanced coordinates
    (:func:`scipy.linalg.matrix_balance`). A two-chamber actuator behind a
    centred ideal valve has such a mode: the pressure level ``A2 P1 + A1 P2``
    that no flow changes at rest, an eigenvalue at zero that would otherwise sit on
    the unit circle of every sampled loop.
    """
    A, B = np.asarray(sys.A, dtype=float), np.asarray(sys.B, dtype=float)
    n = A.shape[0]
    if n == 0:
        return sys
    scale = balancing_scales(A)
    T, Ti = np.diag(scale), np.diag(1.0 / scale)
    Ab, Bb = Ti @ A @ T, Ti @ B
    basis = []
    block = Bb
    reference = None
    for _ in range(n):
        for column in block.T:
            v = column.copy()
            for q in basis:
                v -= (q @ v) * q
            for q in basis:          # twice: classical Gram-Schmidt re-orthogonalised
                v -= (q @ v) * q
            size = float(np.linalg.norm(v))
            reference = max(reference or 0.0, float(np.linalg.norm(column)))
            if size > rtol * reference and len(basis) < n:
                basis.append(v / size)
        if len(basis) == n or not basis:
            break
        block = Ab @ np.array(basis[-min(len(basis), Bb.shape[1]):]).T
    if len(basis) == n:
        return sys
    Q = T @ np.array(basis).T              # back to the original coordinates
    Qi = np.array(basis) @ Ti
    return control.ss(Qi @ A @ Q, Qi @ B, np.asarray(sys.C) @ Q, sys.D)


def conserved_directions(sys, rtol: float = 1e-9) -> np.ndarray:
    """The quantities ``w^T x`` of ``sys`` that neither its dynamics nor its inputs change (rows ``w``).

    The left null space of ``[A, B]`` (the PBH test at ``s = 0``): each ``w`` is a left
    eigenvector of ``A`` at the origin that the inputs do not reach, so it stays one of every
    closed loop fed back through those inputs, and ``x`` has a line of equilibria along it.
    A two-chamber cylinder at rest behind a centred valve has one: the chamber pressure level.
    Computed in balanced coordinates (:func:`scipy.linalg.matrix_balance`) with ``B`` scaled to
    ``||A||``; a singular value below ``rtol`` of the largest counts as zero.

    Returns
    -------
    numpy.ndarray
        ``(k, n)``, orthonormal rows in ``x``'s own coordinates (normalised there), ``k`` = 0 when none.
    """
    A, B = np.asarray(sys.A, dtype=float), np.asarray(sys.B, dtype=float)
    n = A.shape[0]
    if n == 0:
        return np.zeros((0, 0))
    scale = balancing_scales(A)
    Ab, Bb = A * (1.0 / scale)[:, None] * scale[None, :], B / scale[:, None]
    size = np.linalg.norm(Ab, 2)
    if np.linalg.norm(Bb) > 0.0:
        Bb = Bb * (size / np.linalg.norm(Bb))
    U, sv, _ = np.linalg.svd(np.hstack([Ab, Bb]))
    k = int(np.sum(sv <= rtol * sv[0])) if sv[0] > 0.0 else n
    W = U[:, n - k:].T / scale[None, :]      # w_b^T x_b = w_b^T (x / scale): w = w_b / scale
    return W / np.linalg.norm(W, axis=1, keepdims=True) if k else np.zeros((0, n))


def _newton_residual(system, x, w, ratio=0.0):
    """Newton correction ``dx = A^-1 f(x)`` and its largest size relative to :func:`state_scale`."""
    f = system.dynamics(0.0, x, w)
    lin = linearize_scaled(system, x, w, min_frequency_ratio=ratio)
    try:   # least squares: with ki = 0 (PID) the integrator state is not fixed by the equilibrium
        dx = np.linalg.lstsq(lin.A, f, rcond=None)[0]
    except np.linalg.LinAlgError:
        return math.inf, None
    scale = state_scale(lin.A, lin.B, input_scale(system.input_labels, w), x, min_frequency_ratio=ratio)
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.where(dx == 0.0, 0.0, np.abs(dx) / scale)
    return float(np.max(rel)) if rel.size else 0.0, dx


def operating_point(system, plant, load: float = 0.0, *, guess: dict = None,
                    min_frequency_ratio: float = 0.0) -> OperatingPoint:
    """Find and check the equilibrium at rest of a closed loop of :func:`ehss_design.design.loops.closed_loop`.

    Parameters
    ----------
    system : control.InterconnectedSystem
        Inputs ``x_d, dx_d, ddx_d, dddx_d, f_d``; an output ``u``; the plant state ``plant_P_L``.
    plant : PlantParameters
        The design's plant (``A``, ``P_s`` for the initial guess and the load's range).
    load : float
        Constant load force ``f_d0`` [N].
    guess : dict, optional
        Starting values by state label (e.g. an actuator model's state at rest,
        ``{"plant_P1": ..., "plant_P2": ...}``); default ``plant_P_L = f_d0 / A``.
    min_frequency_ratio : float
        Passed to :func:`state_scale` (an actuator model with a neutral mode needs ``1e-9``).

    Returns
    -------
    OperatingPoint

    Raises
    ------
    ComputationError
        When no equilibrium with a relative residual <= ``RESIDUAL_TOLERANCE`` is found.
    """
    load = check_load(load, plant)
    labels = list(system.state_labels)
    x0 = np.zeros(system.nstates)
    if guess is not None:
        for label, value in guess.items():
            x0[labels.index(label)] = value
    elif "plant_P_L" in labels:
        x0[labels.index("plant_P_L")] = plant_equations.load_pressure_at_rest(load, plant.A)
    w0 = np.zeros(system.ninputs)
    w0[list(system.input_labels).index("f_d")] = load
    op = control.find_operating_point(system, x0, w0, return_result=True)
    result = op.result
    x = np.array(op.states, dtype=float) if op.states is not None else x0
    if not np.all(np.isfinite(x)):
        x = x0
    residual, dx = _newton_residual(system, x, w0, min_frequency_ratio)
    steps = 0
    while dx is not None and residual > 1e-13 and steps < 8:
        trial = x - dx
        trial_residual, trial_dx = _newton_residual(system, trial, w0, min_frequency_ratio)
        if not trial_residual < residual:      # round-off floor reached
            break
        x, residual, dx = trial, trial_residual, trial_dx
        steps += 1
    converged = residual <= RESIDUAL_TOLERANCE
    if not converged:
        raise ComputationError(f"no equilibrium found for {system.name} at load {load} N "
                               f"(relative residual {residual:.3g}; solver: {result.message})")
    u0 = float(system.output(0.0, x, w0)[list(system.output_labels).index("u")])
    if "plant_P_L" in labels:
        pressure = float(x[labels.index("plant_P_L")])
    elif "P_L" in system.output_labels:   # an actuator model's load pressure P1 - (A2/A1) P2
        pressure = float(system.output(0.0, x, w0)[list(system.output_labels).index("P_L")])
    else:
        pressure = math.nan
    return OperatingPoint(
        states=dict(zip(labels, map(float, x))), inputs=dict(zip(system.input_labels, map(float, w0))),
        control=u0, load_force=load, load_pressure=pressure,
        solver_success=bool(result.success), solver_message=str(result.message).strip(),
        newton_steps=steps, residual=residual, converged=converged,
    )
