"""Linearised closed-loop verification: eigenvalues, loop margins, frequency responses, sampling.

A verification the paper does not do. For each closed loop of
:mod:`ehss_design.design.iosys` (CFO-BSMC, ESO-BSMC, PID):

1. the operating point at rest under a constant load force ``f_d0`` is found with
   :func:`control.find_operating_point` and then *checked* (its own success flag
   is not trusted: the state-derivative residual is measured, and a few Newton
   steps on the linearisation polish the point);
2. the loop is linearised with :func:`control.linearize`, applied in scaled
   coordinates (:func:`linearize`: its single absolute step is below round-off
   for ``P_L`` under load otherwise); its eigenvalues are
   set against the designed ones -- the observer poles (:mod:`ehss_design.design.observers`)
   together with the poles of the backstepping/sliding error dynamics
   ``[e1, e2, S]`` derived from the control law (:func:`ehss_design.design.bsmc.derive_bsmc`),
   or, for PID, the PID loop around the nominal jerk model (7);
3. the loop is broken at the plant input ``u`` (:func:`ehss_design.design.iosys.open_loop_at_input`):
   loop transfer function ``L``, gain/phase/delay margins, modulus margin
   (sensitivity peak ``Ms``), crossover frequencies, disk margins, the Nyquist
   encirclement count against the open-loop right-half-plane poles, and the
   minimum of ``|1 + L(jw)|`` over a dense grid; python-control's
   :func:`control.stability_margins` is checked against that sweep;
4. closed-loop frequency responses from the reference to ``x1`` and from the load
   force ``f_d`` to the tracking error ``e1 = x1 - x_d``;
5. a sampled-data check: observer and controller discretised with zero-order hold
   at ``Ts`` (:func:`control.sample_system`), plant discretised exactly (ZOH
   input), closed-loop stability and phase margin against ``Ts``.

Modelling choices: see :mod:`ehss_design.design.iosys`. The linearisation uses the
nominal plant (perturbation ``delta = 0``; ``delta(0) = 0`` in the paper's cases
anyway) and no valve saturation.
"""

import dataclasses
import functools
import math
import warnings

import control
import numpy as np
import scipy.linalg
import scipy.optimize
import sympy as sp

from ehss_design.model import dynamics, symbolic
from ehss_design.design import iosys
from ehss_design.design.bsmc import error_dynamics_matrix, theorem2
from ehss_design.errors import InputError
from ehss_design.design.observers import design_gains, error_statespace, check_bandwidth
from ehss_design.model.parameters import DEFAULT_BANDWIDTH, BSMCGains, PIDGains, PlantParameters, PATTERNS, check_choice, parse_number
from ehss_design.model.plant import jerk_coefficients
from ehss_design.results import Result, jsonable

__all__ = [
    "CONTROLLERS",
    "MODELLING_CHOICES",
    "OperatingPoint",
    "LoopMargins",
    "FrequencyCurves",
    "SamplingCheck",
    "ClosedLoopAnalysis",
    "operating_point",
    "linearize",
    "loop_margins",
    "sampling_check",
    "analyze_closed_loop",
    "analyze_all",
]

CONTROLLERS = iosys.CONTROLLERS

MODELLING_CHOICES = (
    "Controllers and observers know only the nominal f_k = R1 x2 and the constant nominal R2 at P_L = 0; "
    "x1, x2, x3 are measured exactly (x3 = acceleration of eq 1); the ESO uses the measured x2 in f_k and "
    "x1 only for its correction; ESO-BSMC uses the same law and gains as CFO-BSMC with the ESO's z4 as "
    "the estimate; the plant is eqs (1)-(3) with delta = 0 at the operating point; no valve saturation; "
    "the loop is broken at the plant input u (the observer keeps receiving the controller's own u)."
)

_FREQ_RANGE = (1e-2, 1e6)      # rad/s, dense loop sweep
_FREQ_POINTS = 3000
_PERIOD_RANGE = (1e-6, 1.0)    # s, sampling grid
_PERIOD_POINTS = 25


# ----------------------------------------------------------------------------- operating point

@dataclasses.dataclass(frozen=True)
class OperatingPoint(Result):
    """Equilibrium of a closed loop at rest under a constant load force.

    Attributes
    ----------
    states : dict
        State name -> value (SI) at the equilibrium.
    inputs : dict
        Closed-loop input name -> value (``xd = dxd = ddxd = dddxd = 0``, ``f_d = f_d0``).
    control : float
        Valve command ``u0`` [V] holding the load.
    load_force : float
        ``f_d0`` [N].
    load_pressure : float
        ``P_L0`` [Pa].
    solver_success : bool
        The flag :func:`control.find_operating_point` returned.
    solver_message : str
    newton_steps : int
        Newton steps on the linearisation taken after the solver.
    residual : float
        Size of the state-derivative residual at the returned point, as the largest
        Newton correction ``|A^-1 f(x)|_i`` relative to the state's natural size
        (see :func:`_state_scale`).
    converged : bool
        ``residual <= 1e-9``.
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


def _check_load(load, plant):
    load = parse_number("load", load)
    limit = plant.A * plant.P_s
    if not math.isfinite(load) or abs(load) >= limit:
        raise InputError("load", load, f"must be finite with |load| < A P_s = {limit:.6g} N "
                                       "(the valve cannot hold a larger force)")
    return load


#: Relative size below which an entry of a scaled linearisation is round-off (see :func:`linearize`).
_ROUNDOFF = 1e-10


def linearize(system, x0, w0, eps=1e-6, scale=None):
    """:func:`control.linearize` in scaled coordinates, back-transformed to SI.

    ``control.linearize`` takes forward differences with one absolute step
    ``eps`` for every state and input; with states from 1e-3 m to 1e6 Pa that step
    is below round-off for ``P_L`` under load (relative errors ~1e-4 were
    measured). Here the system is wrapped in coordinates ``xi = x / s`` (and
    ``omega = w / r``) with ``s_i = max(|x0_i|, response of state i to unit
    inputs)``, linearised there with the relative step ``eps``, and transformed back:
    ``A = S A_xi S^-1``, ``B = S B_xi R^-1``, ``C = C_xi S^-1``, ``D = D_xi R^-1``.

    Entries of row ``i`` of ``A_xi`` below the round-off level of the differences --
    ``1e-10`` (``1e-16 / eps``) of the size of the terms of ``f_i`` at the point plus
    ``2e-13`` of the row's largest entry -- are set to zero: left in, they split the
    CFO controller's exact 4-fold pole at the origin into a ring of spurious poles.

    ``scale`` may give ``s`` explicitly (e.g. the closed loop's scales for the
    loop broken at ``u``, whose integrators make its own unit responses huge).

    Returns
    -------
    control.StateSpace
        With the signal and state names of ``system``.
    """
    x0 = np.asarray(x0, dtype=float).reshape(-1)
    w0 = np.asarray(w0, dtype=float).reshape(-1)
    n = x0.size
    r = _input_scale(system.input_labels, w0)
    if n and scale is not None:
        s = np.asarray(scale, dtype=float)
    elif n:
        rough = control.linearize(system, x0, w0)
        s = _state_scale(rough.A, rough.B, r, x0)
        s = np.where(s > 0, s, 1.0)
    else:
        s = np.zeros(0)

    def upd(t, xi, om, params):
        return system.dynamics(t, s * xi, r * om) / s

    def out(t, xi, om, params):
        return system.output(t, s * xi, r * om)

    if n:
        wrapped = control.nlsys(upd, out, inputs=system.ninputs, outputs=system.noutputs, states=n)
    else:
        wrapped = control.nlsys(None, out, inputs=system.ninputs, outputs=system.noutputs)
    lin = control.linearize(wrapped, x0 / s if n else [], w0 / r, eps=eps)
    Axi = np.array(lin.A, dtype=float)
    if n:
        # forward differences with relative step eps carry round-off ~ 1e-16/eps of the size of
        # the terms of f_i at the point, plus ~1e-16 of the perturbed terms themselves; entries
        # below that level are zeros (e.g. the CFO's exact integrator chain, whose 4-fold pole
        # at 0 would otherwise split into a ring of spurious poles)
        xi0, om0 = np.abs(x0 / s), np.abs(w0 / r)
        level = np.abs(Axi) @ xi0 + np.abs(np.asarray(lin.B)) @ om0
        tol = _ROUNDOFF * level + 1e3 * np.finfo(float).eps * np.abs(Axi).max(axis=1)
        Axi[np.abs(Axi) < tol[:, None]] = 0.0
    A = Axi * s[:, None] / s[None, :] if n else lin.A
    B = lin.B * s[:, None] / r[None, :] if n else lin.B
    C = lin.C / s[None, :] if n else lin.C
    D = lin.D / r[None, :]
    return control.ss(A, B, C, D, inputs=system.input_labels, outputs=system.output_labels,
                      states=system.state_labels if n else 0, name=f"{system.name}_linearised")


def _input_scale(labels, w):
    """Unit excitation per input: 1 N for the load, 1 mm (and 1 mm/s^k) otherwise, or ``|w|`` if larger."""
    return np.maximum(np.abs(np.asarray(w, dtype=float)), [1.0 if name == "f_d" else 1e-3 for name in labels])


def _state_scale(A, B, r, x):
    """A natural size for each state: ``|x_i|`` plus its largest response to the unit inputs ``r``
    at the system's own frequencies ``|lambda_k|`` (and 1 rad/s), ``max_w |((jw - A)^-1 B r)_i|``.

    Free of units (they span 1e-3 m to 1e6 Pa) and non-zero for states without a static response.
    """
    n = A.shape[0]
    freqs = {1.0} | {float(abs(z)) for z in np.linalg.eigvals(A) if abs(z) > 0}
    response = np.zeros(n)
    for om in freqs:
        try:
            response = np.maximum(response, np.abs(np.linalg.solve(1j * om * np.eye(n) - A, B @ r)))
        except np.linalg.LinAlgError:
            continue
    return np.abs(np.asarray(x, dtype=float)) + response


def _newton_residual(system, x, w):
    """Newton correction ``dx = A^-1 f(x)`` and its largest size relative to :func:`_state_scale`."""
    f = system.dynamics(0.0, x, w)
    lin = linearize(system, x, w)
    try:   # least squares: with ki = 0 (PID) the integrator state is not fixed by the equilibrium
        dx = np.linalg.lstsq(lin.A, f, rcond=None)[0]
    except np.linalg.LinAlgError:
        return math.inf, None
    scale = _state_scale(lin.A, lin.B, _input_scale(system.input_labels, w), x)
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.where(dx == 0.0, 0.0, np.abs(dx) / scale)
    return float(np.max(rel)) if rel.size else 0.0, dx


def operating_point(system, plant: PlantParameters = PlantParameters(), load=0.0) -> OperatingPoint:
    """Find and check the equilibrium of ``system`` (a closed loop of :mod:`iosys`) at rest.

    Parameters
    ----------
    system : control.InterconnectedSystem
        From :func:`ehss_design.design.iosys.closed_loop`.
    plant : PlantParameters
    load : float
        Constant load force ``f_d0`` [N].

    Returns
    -------
    OperatingPoint
        Raises ``RuntimeError`` if no equilibrium with a small residual is found.
    """
    load = _check_load(load, plant)
    labels = list(system.state_labels)
    x0 = np.zeros(system.nstates)
    x0[labels.index("plant_P_L")] = dynamics.load_pressure_at_rest(load, plant.A)
    w0 = np.zeros(system.ninputs)
    w0[list(system.input_labels).index("f_d")] = load
    op = control.find_operating_point(system, x0, w0, return_result=True)
    result = op.result
    x = np.array(op.states, dtype=float) if op.states is not None else x0
    if not np.all(np.isfinite(x)):
        x = x0
    residual, dx = _newton_residual(system, x, w0)
    steps = 0
    while dx is not None and residual > 1e-13 and steps < 8:
        trial = x - dx
        trial_residual, trial_dx = _newton_residual(system, trial, w0)
        if not trial_residual < residual:      # round-off floor reached
            break
        x, residual, dx = trial, trial_residual, trial_dx
        steps += 1
    converged = residual <= 1e-9
    if not converged:
        raise RuntimeError(f"no equilibrium found for {system.name} at load {load} N "
                           f"(relative residual {residual:.3g}; solver: {result.message})")
    u0 = float(system.output(0.0, x, w0)[list(system.output_labels).index("u")])
    return OperatingPoint(
        states=dict(zip(labels, map(float, x))), inputs=dict(zip(system.input_labels, map(float, w0))),
        control=u0, load_force=load, load_pressure=float(x[labels.index("plant_P_L")]),
        solver_success=bool(result.success), solver_message=str(result.message).strip(),
        newton_steps=steps, residual=residual, converged=converged,
    )


# ----------------------------------------------------------------------------- frequency tools

def _freqresp(A, B, C, D, s):
    """``C (s I - A)^-1 B + D`` at the points ``s`` (SISO: B n x 1, C 1 x n) -> complex array."""
    n = A.shape[0]
    s = np.atleast_1d(np.asarray(s, dtype=complex))
    if n == 0:
        return np.full(s.shape, complex(np.asarray(D).reshape(())), dtype=complex)
    # balance first (states span 1e-3 m to 1e6 Pa): keeps the solve accurate at low frequency
    _, (d, _) = scipy.linalg.matrix_balance(A, permute=False, separate=True)
    A, B, C = A * d[None, :] / d[:, None], np.asarray(B).reshape(n) / d, np.asarray(C).reshape(n) * d
    M = s[:, None, None] * np.eye(n)[None] - A[None]
    rhs = np.broadcast_to(B.reshape(1, n, 1), (s.size, n, 1)).astype(complex)
    X = np.linalg.solve(M, rhs)[:, :, 0]
    return X @ C.reshape(n) + complex(np.asarray(D).reshape(()))


class _Siso:
    """A SISO state-space system evaluated on the imaginary axis or the unit circle."""

    def __init__(self, A, B, C, D, dt=0.0):
        self.A, self.B, self.C, self.D = (np.atleast_2d(np.asarray(m, dtype=float)) for m in (A, B, C, D))
        if self.A.size == 0:
            self.A = np.zeros((0, 0))
        self.dt = dt

    @classmethod
    def from_ss(cls, sys, dt=0.0):
        return cls(sys.A, sys.B, sys.C, sys.D, dt)

    def __call__(self, w):
        w = np.asarray(w, dtype=float)
        s = np.exp(1j * w * self.dt) if self.dt else 1j * w
        return _freqresp(self.A, self.B, self.C, self.D, s)

    @property
    def strictly_proper(self):
        return not self.dt and not np.any(self.D)


def _refine(fun, a, b):
    """Root of ``fun(log w)`` between grid points ``a`` and ``b`` (log frequencies).

    The bracket comes from a sign change on the vectorised grid evaluation; where
    the scalar re-evaluation at the ends no longer changes sign (the crossing sits
    at round-off level on a grid point), the end with the smaller ``|fun|`` is the
    crossing to grid resolution.
    """
    fa, fb = fun(a), fun(b)
    if fa == 0.0 or fb == 0.0 or np.sign(fa) == np.sign(fb):
        return math.exp(a if abs(fa) <= abs(fb) else b)
    return math.exp(scipy.optimize.brentq(fun, a, b, xtol=1e-13, rtol=1e-13))


def _wrap_pm(angle_deg):
    """Phase margin ``180 + angle`` wrapped into (-180, 180] degrees."""
    return (angle_deg + 180.0 + 180.0) % 360.0 - 180.0


def _sweep_margins(L: _Siso, w):
    """Margins of ``L`` from a dense sweep refined by root finding.

    Returns a dict with the gain and phase crossovers, the classical margins in
    python-control's conventions (GM: the phase crossover whose ``|log gm|`` is
    smallest; PM: the smallest ``|pm|``), the delay margin, the minimum of
    ``|1 + L|`` and the balanced disk margin ``min 2|1 + L| / |1 - L|``.
    """
    Ljw = L(w)
    lw = np.log(w)
    mag = np.abs(Ljw)

    def logmag(t):
        return math.log(abs(L(math.exp(t))[0]))

    def imag(t):
        return L(math.exp(t))[0].imag

    gain_x = [_refine(logmag, lw[i], lw[i + 1]) for i in np.nonzero(np.diff(np.sign(np.log(mag))))[0]]
    phase_x = []
    for i in np.nonzero(np.diff(np.sign(Ljw.imag)))[0]:
        if Ljw.real[i] < 0 or Ljw.real[i + 1] < 0:
            wx = _refine(imag, lw[i], lw[i + 1])
            if L(wx)[0].real < 0:
                phase_x.append(wx)
    pms = [_wrap_pm(math.degrees(np.angle(L(wx)[0]))) for wx in gain_x]
    gms = [1.0 / abs(L(wx)[0]) for wx in phase_x]
    # a delay tau rotates each crossing point clockwise by w_i tau; the loop first fails when
    # one reaches -1, after rotating by (pm_i mod 360) degrees
    delays = [math.radians(pm % 360.0) / wx for wx, pm in zip(gain_x, pms)]
    i_gm = int(np.argmin(np.abs(np.log(gms)))) if gms else None
    i_pm = int(np.argmin(np.abs(pms))) if pms else None
    # modulus margin: min |1 + L|, refined around the grid minimum
    rd = np.abs(1.0 + Ljw)
    k = int(np.argmin(rd))
    lo, hi = lw[max(k - 1, 0)], lw[min(k + 1, lw.size - 1)]
    res = scipy.optimize.minimize_scalar(lambda t: abs(1.0 + L(math.exp(t))[0]), bounds=(lo, hi),
                                         method="bounded", options={"xatol": 1e-10})
    rd_min, w_rd = (float(res.fun), math.exp(res.x)) if res.fun < rd[k] else (float(rd[k]), float(w[k]))
    if k == w.size - 1 and rd_min > 1.0 and L.strictly_proper:
        # |1 + L| still falling at the top of the grid: its infimum is |1 + L(inf)| = 1
        rd_min, w_rd = 1.0, math.inf
    with np.errstate(divide="ignore"):
        dm_curve = 2.0 * rd / np.abs(1.0 - Ljw)
    j = int(np.argmin(dm_curve))
    return {
        "gain_crossovers": gain_x, "phase_crossovers": phase_x, "phase_margins": pms, "gain_margins": gms,
        "gain_margin": gms[i_gm] if gms else math.inf,
        "phase_crossover_frequency": phase_x[i_gm] if gms else math.nan,
        "phase_margin": pms[i_pm] if pms else math.inf,
        "gain_crossover_frequency": gain_x[i_pm] if pms else math.nan,
        "delay_margin": min(delays) if delays else math.inf,
        "min_return_difference": rd_min, "min_return_difference_frequency": w_rd,
        "disk_margin": float(dm_curve[j]), "disk_margin_frequency": float(w[j]),
    }


def _disk_from_alpha(alpha):
    """Balanced (skew 0) disk: gain margin ratio and phase margin [deg] for disk size ``alpha``."""
    if alpha >= 2.0:
        return math.inf, 90.0
    return (1 + alpha / 2) / (1 - alpha / 2), math.degrees(2 * math.atan(alpha / 2))


def _winding_count(L: _Siso, poles, w):
    """Clockwise encirclements of -1 by ``L`` on the Nyquist contour, indented right around
    the poles on the imaginary axis (so they count as stable); adaptive in frequency."""
    on_axis = [p for p in poles if abs(p.real) <= 1e-6 * max(1.0, abs(p))]
    others = [abs(p) for p in poles if p not in on_axis] or [1.0]
    r = 1e-4 * min(others)
    pts = []
    axis_w = sorted({round(p.imag, 12) for p in on_axis if p.imag >= -1e-12})
    at_origin = any(abs(p) <= 1e-6 for p in on_axis)
    grid = list(w[w > r]) if at_origin else [0.0] + list(w)
    if at_origin:
        pts.extend(r * np.exp(1j * np.linspace(0.0, math.pi / 2, 400)))
    detours = [wi for wi in axis_w if wi > 1e-6]
    for wi in grid:
        if any(abs(wi - wp) < r for wp in detours):
            continue
        pts.append(1j * wi)
    for wp in detours:   # half circles to the right around imaginary-axis poles
        pts.extend(1j * wp + r * np.exp(1j * np.linspace(-math.pi / 2, math.pi / 2, 400)))
    pts = np.array(sorted(pts, key=lambda s: s.imag), dtype=complex)

    def value(s):
        return 1.0 + _freqresp(L.A, L.B, L.C, L.D, s)

    vals = value(pts)
    for _ in range(12):  # refine where the angle jumps by more than 0.3 rad
        jump = np.abs(np.angle(vals[1:] / vals[:-1]))
        bad = np.nonzero(jump > 0.3)[0]
        if bad.size == 0:
            break
        mids = 0.5 * (pts[bad] + pts[bad + 1])
        pts = np.insert(pts, bad + 1, mids)
        vals = np.insert(vals, bad + 1, value(mids))
    total = np.sum(np.angle(vals[1:] / vals[:-1]))
    # the negative-frequency half mirrors the positive one: full change = 2 * total
    return int(round(-2.0 * total / (2.0 * math.pi)))


@dataclasses.dataclass(frozen=True)
class LoopMargins(Result):
    """Stability margins of the loop broken at the plant input ``u``.

    Gains are ratios (not dB) unless named ``_db``; frequencies in rad/s.

    Attributes
    ----------
    gain_margin, gain_margin_db : float
        Classical gain margin at the phase crossover whose ``|log gm|`` is smallest
        (python-control's convention); < 1 means a gain *reduction* by that factor
        destabilises (conditionally stable loop).
    phase_margin_deg : float
        Smallest ``|PM|`` over the gain crossovers [deg].
    delay_margin_s : float
        Smallest ``(PM_i mod 360 deg) / w_i`` over the gain crossovers [s]: the
        delay that first turns a crossing point of the unit circle onto -1.
    sensitivity_peak : float
        ``Ms = max |S(jw)| = 1 / min |1 + L(jw)|`` (modulus margin ``1/Ms``).
    modulus_margin : float
        ``min |1 + L(jw)|`` over the dense grid (refined).
    disk_margin : float
        Balanced disk margin ``alpha = min 2|1 + L| / |1 - L|`` (skew 0).
    disk_gain_margin, disk_gain_margin_db, disk_phase_margin_deg : float
        Gain and phase variations the balanced disk tolerates simultaneously.
    gain_crossover_frequency, phase_crossover_frequency : float
        Of the reported phase and gain margins.
    gain_crossover_frequencies, phase_crossover_frequencies : list of float
        All crossovers found on the grid (refined).
    sensitivity_peak_frequency : float
        Where ``|1 + L|`` is smallest; ``inf`` when it still falls at the top of the
        grid towards ``|1 + L(inf)| = 1`` (then ``Ms = 1``).
    open_loop_rhp_poles, open_loop_axis_poles : int
        Open-loop poles of ``L`` in the open right half-plane, and on the
        imaginary axis (within a relative 1e-6; the contour is indented to their right).
    nyquist_encirclements : int
        Clockwise encirclements of -1 (own adaptive contour).
    nyquist_encirclements_python_control : int
        The count from :func:`control.nyquist_response`.
    nyquist_stable : bool
        ``encirclements + open-loop RHP poles == 0``.
    python_control : dict
        :func:`control.stability_margins` (``gm, pm, sm, wpc, wgc, wms``) and
        :func:`control.disk_margins` for comparison, with any warnings or errors
        they raised (nan values then).
    agreement : dict
        Which of python-control's figures match the sweep (relative tol 1e-3, PM 0.1 deg).
    trust : str
        Which figures to trust, and why.
    """

    gain_margin: float
    gain_margin_db: float
    phase_margin_deg: float
    delay_margin_s: float
    sensitivity_peak: float
    modulus_margin: float
    disk_margin: float
    disk_gain_margin: float
    disk_gain_margin_db: float
    disk_phase_margin_deg: float
    gain_crossover_frequency: float
    phase_crossover_frequency: float
    gain_crossover_frequencies: list
    phase_crossover_frequencies: list
    sensitivity_peak_frequency: float
    open_loop_rhp_poles: int
    open_loop_axis_poles: int
    nyquist_encirclements: int
    nyquist_encirclements_python_control: int
    nyquist_stable: bool
    python_control: dict
    agreement: dict
    trust: str


def _db(x):
    return 20.0 * math.log10(x) if x > 0 and math.isfinite(x) else (math.inf if x == math.inf else -math.inf)


def _close(a, b, rel=1e-3, abs_=0.0):
    if math.isinf(a) and math.isinf(b):
        return True
    if not (math.isfinite(a) and math.isfinite(b)):
        return False
    return abs(a - b) <= max(rel * max(abs(a), abs(b)), abs_)


def loop_margins(loop: control.StateSpace, frequencies=None) -> LoopMargins:
    """Margins of a continuous SISO loop transfer function ``L`` (negative feedback).

    Parameters
    ----------
    loop : control.StateSpace
        ``L(s)``; the closed loop is ``1 / (1 + L)``.
    frequencies : array_like, optional
        Dense grid [rad/s] (default: 3000 points log-spaced over 1e-2..1e6).

    Returns
    -------
    LoopMargins
    """
    w = np.logspace(math.log10(_FREQ_RANGE[0]), math.log10(_FREQ_RANGE[1]), _FREQ_POINTS) \
        if frequencies is None else np.asarray(frequencies, dtype=float)
    L = _Siso.from_ss(loop)
    sw = _sweep_margins(L, w)
    poles = np.linalg.eigvals(L.A) if L.A.size else np.array([])
    axis = [p for p in poles if abs(p.real) <= 1e-6 * max(1.0, abs(p))]
    rhp = int(sum(1 for p in poles if p.real > 1e-6 * max(1.0, abs(p))))
    count = _winding_count(L, list(poles), w)
    pc_warnings = []
    nyq_count = _python_control(pc_warnings, lambda: int(control.nyquist_response(
        loop, warn_encirclements=False, warn_nyquist=False).count), -10 ** 9)
    gm, pm, sm, wpc, wgc, wms = _python_control(
        pc_warnings, lambda: tuple(float(v) for v in control.stability_margins(loop)), (math.nan,) * 6)
    dm_pc, dgm_pc_db, dpm_pc = _python_control(
        pc_warnings, lambda: tuple(float(v) for v in control.disk_margins(loop, w)), (math.nan,) * 3)
    alpha = sw["disk_margin"]
    dgm, dpm = _disk_from_alpha(alpha)
    agreement = {
        "gain_margin": _close(gm, sw["gain_margin"]),
        "phase_margin": _close(pm, sw["phase_margin"], rel=0.0, abs_=0.1),
        "stability_margin": _close(sm, sw["min_return_difference"]),
        "gain_crossover": _close(wgc, sw["gain_crossover_frequency"]),
        "disk_margin": _close(dm_pc, alpha, rel=1e-6),
        "nyquist_count": nyq_count == count,
    }
    trust = _trust_text(agreement, sw, (gm, pm, sm, wgc), len(axis), nyq_count, count)
    return LoopMargins(
        gain_margin=sw["gain_margin"], gain_margin_db=_db(sw["gain_margin"]),
        phase_margin_deg=sw["phase_margin"], delay_margin_s=sw["delay_margin"],
        sensitivity_peak=1.0 / sw["min_return_difference"], modulus_margin=sw["min_return_difference"],
        disk_margin=alpha, disk_gain_margin=dgm, disk_gain_margin_db=_db(dgm), disk_phase_margin_deg=dpm,
        gain_crossover_frequency=sw["gain_crossover_frequency"],
        phase_crossover_frequency=sw["phase_crossover_frequency"],
        gain_crossover_frequencies=sw["gain_crossovers"], phase_crossover_frequencies=sw["phase_crossovers"],
        sensitivity_peak_frequency=sw["min_return_difference_frequency"],
        open_loop_rhp_poles=rhp, open_loop_axis_poles=len(axis), nyquist_encirclements=count,
        nyquist_encirclements_python_control=nyq_count, nyquist_stable=(count + rhp == 0),
        python_control={"stability_margins": {"gm": gm, "pm": pm, "sm": sm, "wpc": wpc, "wgc": wgc, "wms": wms},
                        "disk_margins": {"disk_margin": dm_pc, "disk_gain_margin_db": dgm_pc_db,
                                         "disk_phase_margin_deg": dpm_pc},
                        "warnings": pc_warnings},
        agreement=agreement, trust=trust,
    )


def _python_control(messages, call, failed):
    """Run a python-control margin function, recording its warnings and errors in ``messages``."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            value = call()
        except Exception as exc:  # noqa: BLE001 - reported as data, the sweep figures stand
            messages.append(f"{type(exc).__name__}: {exc}")
            value = failed
    messages.extend(f"{w.category.__name__}: {w.message}" for w in caught)
    return value


def _trust_text(agreement, sw, pc, n_axis, nyq_pc, nyq_own):
    gm, pm, sm, wgc = pc
    parts = []
    if n_axis:
        parts.append(f"L has {n_axis} open-loop pole(s) on the imaginary axis (integrator chains of the plant "
                     "and the controller), so |L| is huge at low frequency and the classical margins "
                     "describe single crossings only.")
    bad = [k for k, ok in agreement.items() if not ok]
    if not bad:
        parts.append("python-control's stability_margins, disk_margins and nyquist_response agree with "
                     "the dense state-space sweep; all figures can be trusted.")
    else:
        details = []
        if not agreement["stability_margin"]:
            details.append(f"stability_margins gives sm = {sm:.4g} but the sweep finds min|1+L| = "
                           f"{sw['min_return_difference']:.4g} at {sw['min_return_difference_frequency']:.4g} rad/s")
        if not agreement["gain_margin"]:
            details.append(f"gm = {gm:.4g} against {sw['gain_margin']:.4g} from the sweep")
        if not agreement["phase_margin"]:
            details.append(f"pm = {pm:.4g} deg against {sw['phase_margin']:.4g} deg from the sweep")
        if not agreement["gain_crossover"]:
            details.append(f"wgc = {wgc:.4g} against {sw['gain_crossover_frequency']:.4g} rad/s")
        if not agreement["nyquist_count"]:
            details.append(f"nyquist_response counts {nyq_pc} encirclements, the adaptive contour {nyq_own}")
        if not agreement["disk_margin"]:
            details.append("disk_margins differs from min 2|1+L|/|1-L| on the same grid")
        parts.append("python-control disagrees with the sweep: " + "; ".join(details) + ". "
                     "stability_margins works on transfer-function polynomials, which are ill-conditioned "
                     "for this loop (coefficients spanning many decades); trust the sweep figures "
                     "(state-space evaluation, crossings refined by root finding), the disk margin and "
                     "the eigenvalue verdict.")
    parts.append("The modulus margin (1/Ms) and the disk margin bound simultaneous gain and phase "
                 "variations and are the figures to rely on; GM < 1 means a gain reduction destabilises.")
    return " ".join(parts)


# ----------------------------------------------------------------------------- sampled data

@dataclasses.dataclass(frozen=True)
class SamplingCheck(Result):
    """Closed-loop stability and phase margin with the controller sampled at ``Ts``.

    The observer (or the PID integrator) is discretised with zero-order hold
    (:func:`control.sample_system`; the measurements are held over a period),
    the static control law is evaluated at the sampling instants, and the plant
    is discretised exactly for a ZOH input.

    Attributes
    ----------
    periods : list of float
        ``Ts`` grid [s].
    spectral_radius : list of float
        Largest ``|z|`` of the sampled closed loop per ``Ts`` (< 1: stable).
    phase_margin_deg : list of float
        Phase margin of the sampled loop per ``Ts`` (nan where unstable).
    max_stable_period_s : float
        Longest ``Ts`` such that every ``Ts`` of the grid up to it is stable (bisection-refined).
    min_phase_margin_deg : float
        The required phase margin [deg].
    max_period_for_phase_margin_s : float or None
        Longest ``Ts`` keeping a stable loop with PM >= ``min_phase_margin_deg``
        (None when not even the continuous loop meets it).
    limited_by_grid : bool
        True when the loop is stable up to the longest grid period, so
        ``max_stable_period_s`` is only a lower bound.
    """

    periods: list
    spectral_radius: list
    phase_margin_deg: list
    max_stable_period_s: float
    min_phase_margin_deg: float
    max_period_for_phase_margin_s: object
    limited_by_grid: bool


def _balanced(sys):
    """The same continuous system in balanced state coordinates (eigenvalues and I/O unchanged).

    The plant and observer matrices span many decades (``4 beta_e / V_t ~ 1e14``,
    ``l3 ~ 1e9``); balancing keeps ``expm`` in :func:`control.sample_system`
    cheap and accurate.
    """
    if sys.nstates == 0:
        return sys
    _, (scale, perm) = scipy.linalg.matrix_balance(sys.A, permute=False, separate=True)
    T = np.diag(scale)
    Ti = np.diag(1.0 / scale)
    return control.ss(Ti @ sys.A @ T, Ti @ sys.B, sys.C @ T, sys.D)


class _SampledLoop:
    """Linear pieces of one loop for the sampled-data check, all at the operating point."""

    def __init__(self, plant_ss, dyn_ss, law_D, kind):
        self.plant = _balanced(plant_ss)   # inputs u; outputs x1, x2, x3 (continuous)
        self.dyn = _balanced(dyn_ss)       # observer (x1 x2 x3 u -> f_hat) or PID (x1 x2 x3 -> u)
        self.law = law_D                   # BSMC: u = law @ [x1, x2, x3, f_hat]; PID: None
        self.kind = kind
        self._cache = {}

    def discrete(self, Ts):
        """Controller (inputs y, output u) and plant matrices of the sampled loop."""
        if Ts in self._cache:
            return self._cache[Ts]
        P = control.sample_system(self.plant, Ts, method="zoh")
        K = control.sample_system(self.dyn, Ts, method="zoh")
        if self.kind == "pid":
            Ak, Bk, Ck, Dk = K.A, K.B, K.C, K.D
        else:
            Ao, Bo, Co, Do = K.A, K.B, K.C, K.D
            Ky, kf = self.law[:, :3], self.law[:, 3:4]
            Boy, Bou, Doy = Bo[:, :3], Bo[:, 3:4], Do[:, :3]
            if np.any(Do[:, 3] != 0):
                raise RuntimeError("observer output depends directly on u: algebraic loop")
            # u[k] = Ky y[k] + kf f_hat[k], f_hat[k] = Co z[k] + Doy y[k]; z[k+1] = Ao z + Boy y + Bou u
            Dk = Ky + kf @ Doy
            Ak = Ao + Bou @ kf @ Co
            Bk = Boy + Bou @ Dk
            Ck = kf @ Co
        out = (P.A, P.B, P.C, P.D), (Ak, Bk, Ck, Dk)
        self._cache[Ts] = out
        return out

    def closed(self, Ts):
        """State matrix of the sampled closed loop ``[x; xc][k+1]``."""
        (Ap, Bp, Cp, _), (Ak, Bk, Ck, Dk) = self.discrete(Ts)
        top = np.hstack([Ap + Bp @ Dk @ Cp, Bp @ Ck])
        bottom = np.hstack([Bk @ Cp, Ak])
        return np.vstack([top, bottom])

    def loop(self, Ts):
        """``L_d = -K_d P_d`` broken at the plant input, as a discrete ``_Siso``."""
        (Ap, Bp, Cp, _), (Ak, Bk, Ck, Dk) = self.discrete(Ts)
        n, m = Ap.shape[0], Ak.shape[0]
        A = np.block([[Ap, np.zeros((n, m))], [Bk @ Cp, Ak]])
        B = np.vstack([Bp, np.zeros((m, 1))])
        C = -np.hstack([Dk @ Cp, Ck])
        return _Siso(A, B, C, np.zeros((1, 1)), dt=Ts)

    def radius(self, Ts):
        """Spectral radius of the sampled closed loop (< 1: stable)."""
        return float(np.max(np.abs(np.linalg.eigvals(self.closed(Ts)))))

    def phase_margin(self, Ts, points=400):
        """Phase margin [deg] of the sampled loop (nan when the sampled loop is unstable)."""
        if self.radius(Ts) >= 1.0:
            return math.nan
        w = np.logspace(math.log10(_FREQ_RANGE[0]), math.log10(math.pi / Ts * (1 - 1e-9)), points)
        return _sweep_margins(self.loop(Ts), w)["phase_margin"]


def _bisect(ok, lo, hi, rtol=1e-3):
    """Largest Ts in [lo, hi] with ok(Ts), given ok(lo) and not ok(hi) (log bisection)."""
    while hi / lo > 1 + rtol:
        mid = math.sqrt(lo * hi)
        if ok(mid):
            lo = mid
        else:
            hi = mid
    return lo


def sampling_check(sampled: "_SampledLoop", min_phase_margin_deg=30.0, continuous_pm=None) -> SamplingCheck:
    """Stability and phase margin of the sampled loop over a ``Ts`` grid, refined by bisection.

    The grid is scanned from the shortest period up; the longest stable ``Ts`` is
    bisected between the last stable and the first unstable grid period (so a
    stable window beyond a first instability is not reported). The grid stops a
    few points past the first instability.
    """
    periods = np.logspace(math.log10(_PERIOD_RANGE[0]), math.log10(_PERIOD_RANGE[1]), _PERIOD_POINTS)
    radius, pms = [], []
    first_bad = first_low = None
    for i, Ts in enumerate(periods):
        r = sampled.radius(Ts)
        radius.append(r)
        pm = sampled.phase_margin(Ts) if r < 1.0 and first_low is None else math.nan
        pms.append(pm)
        if first_low is None and not (math.isfinite(pm) and pm >= min_phase_margin_deg):
            first_low = i
        if first_bad is None and r >= 1.0:
            first_bad = i
        if first_bad is not None and i >= first_bad + 3:
            break
    periods = periods[:len(radius)]

    def meets(Ts):
        pm = sampled.phase_margin(Ts)
        return math.isfinite(pm) and pm >= min_phase_margin_deg

    if first_bad is None:
        max_stable = float(periods[-1])
    elif first_bad == 0:
        max_stable = 0.0
    else:
        max_stable = _bisect(lambda Ts: sampled.radius(Ts) < 1.0, periods[first_bad - 1], periods[first_bad])
    if (continuous_pm is not None and not continuous_pm >= min_phase_margin_deg) or first_low == 0:
        max_pm = None
    elif first_low is None:
        max_pm = float(periods[-1])
    else:
        max_pm = _bisect(meets, periods[first_low - 1], periods[first_low])
    return SamplingCheck(
        periods=[float(p) for p in periods], spectral_radius=radius, phase_margin_deg=pms,
        max_stable_period_s=max_stable, min_phase_margin_deg=float(min_phase_margin_deg),
        max_period_for_phase_margin_s=max_pm, limited_by_grid=first_bad is None,
    )


# ----------------------------------------------------------------------------- the analysis

@dataclasses.dataclass(frozen=True)
class FrequencyCurves(Result):
    """Frequency-domain curves for the figures (not part of the JSON by default).

    Attributes
    ----------
    frequency : numpy.ndarray
        [rad/s].
    loop : numpy.ndarray
        ``L(jw)`` (complex).
    sensitivity : numpy.ndarray
        ``S = 1 / (1 + L)``.
    reference_to_position : numpy.ndarray
        ``x1 / x_d`` with the derivative inputs ``(jw)^k x_d`` (complex).
    load_to_error : numpy.ndarray
        ``e1 / f_d`` [m/N], ``e1 = x1 - x_d`` (complex).
    """

    frequency: np.ndarray
    loop: np.ndarray
    sensitivity: np.ndarray
    reference_to_position: np.ndarray
    load_to_error: np.ndarray


@dataclasses.dataclass(frozen=True)
class ClosedLoopAnalysis(Result):
    """The linearised verification of one closed loop.

    Attributes
    ----------
    controller : str
        ``"cfo"`` (CFO-BSMC), ``"eso"`` (ESO-BSMC) or ``"pid"``.
    settings : dict
        Everything needed to reproduce the analysis, with the modelling choices.
    operating_point : OperatingPoint
    eigenvalues : list of complex
        Of the linearised closed loop [1/s], sorted by real part.
    designed_eigenvalues : list of complex
        Observer poles plus the poles of the BSMC error dynamics ``[e1, e2, S]``
        (CFO/ESO), or the PID loop around the nominal jerk model (7).
    eigenvalue_pairs : list of dict
        Each designed eigenvalue matched with its nearest linearised one, and the shift.
    stable : bool
        All linearised eigenvalues in the open left half-plane.
    theorem2 : dict
        :func:`ehss_design.design.bsmc.theorem2` for the BSMC loops; for PID,
        ``{"applicable": False, ...}``.
    lumped_disturbance : dict
        How the true ``f_u`` depends on the state at the operating point.
    explanation : str
        Why the linearised eigenvalues differ from the designed ones.
    margins : LoopMargins
    sampling : SamplingCheck or None
    max_sampling_period_s : float or None
        Longest stable ``Ts`` of the sampled-data check [s] (None when not run).
    curves : FrequencyCurves
        Omitted from :meth:`to_dict` unless ``curves=True``.
    loop : control.StateSpace
        The loop transfer function ``L`` broken at ``u`` (negative-feedback
        convention), linearised in the closed loop's state scales; not serialised.
    """

    controller: str
    settings: dict
    operating_point: OperatingPoint
    eigenvalues: list
    designed_eigenvalues: list
    eigenvalue_pairs: list
    stable: bool
    theorem2: dict
    lumped_disturbance: dict
    explanation: str
    margins: LoopMargins
    sampling: SamplingCheck
    max_sampling_period_s: float
    curves: FrequencyCurves = dataclasses.field(repr=False, compare=False, default=None)
    loop: object = dataclasses.field(repr=False, compare=False, default=None)

    def to_dict(self, curves: bool = False) -> dict:
        """JSON-safe dictionary; the curves only with ``curves=True``, never the ``loop`` object."""
        saved = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name not in ("curves", "loop")}
        out = {k: jsonable(v) for k, v in saved.items()}
        if curves:
            out["curves"] = jsonable(self.curves)
        return out


def _sorted(values):
    return sorted((complex(v) for v in values), key=lambda z: (z.real, z.imag))


def _pairs(designed, actual):
    d, a = np.array(designed), np.array(actual)
    cost = np.abs(d[:, None] - a[None, :]) / np.maximum(np.abs(d)[:, None], 1.0)
    rows, cols = scipy.optimize.linear_sum_assignment(cost)
    out = []
    for i, j in sorted(zip(rows, cols), key=lambda rc: (d[rc[0]].real, d[rc[0]].imag)):
        out.append({"designed": complex(d[i]), "linearised": complex(a[j]),
                    "shift": complex(a[j] - d[i]), "relative_shift": float(cost[i, j])})
    return out


@functools.cache
def _dR2_dPL():
    form = symbolic.derive_plant()
    sign = sp.Symbol("sgn")
    R2 = form.R2.subs(sp.sign(symbolic.u), sign)
    names = [f.name for f in dataclasses.fields(PlantParameters)]
    args = [symbolic.SYMBOLS[n] for n in names] + [symbolic.P_L, sign]
    return names, sp.lambdify(args, [R2, sp.diff(R2, symbolic.P_L)], modules="math")


def _lumped_disturbance(plant, op):
    """Linear dependence of the true lumped disturbance f_u on P_L and u at the operating point."""
    jc = jerk_coefficients(plant)
    names, fn = _dR2_dPL()
    sgn = 1.0 if op.control >= 0 else -1.0
    R2_op, dR2 = fn(*(getattr(plant, n) for n in names), op.load_pressure, sgn)
    dfu_dPL = jc.phi + op.control * dR2
    # P_L in the measured states: x3 = (A P_L - B v - f_d)/m  ->  dP_L/dx3, dP_L/dx2
    dx3_dPL = dynamics.plant_acceleration(0.0, 1.0, 0.0, plant.m, plant.A, plant.B)
    dx3_dv = dynamics.plant_acceleration(1.0, 0.0, 0.0, plant.m, plant.A, plant.B)
    return {
        "phi": jc.phi, "R1": jc.R1, "R2_nominal": jc.R2, "R2_at_operating_point": float(R2_op),
        "dfu_dPL": float(dfu_dPL), "dfu_du": float(R2_op - jc.R2),
        "dfu_dx3": float(dfu_dPL / dx3_dPL), "dfu_dx2": float(-dfu_dPL * dx3_dv / dx3_dPL),
        "note": ("f_u = phi P_L + (R2(P_L) - R2_nominal) u - (B/m) f_d + df_d (eq 5-6, delta = 0): in the "
                 "measured states P_L = (m x3 + B x2 + f_d)/A, so f_u contains dfu_dx3 * x3 + dfu_dx2 * x2 "
                 "(state feedback the observer must track) and, away from P_L = 0, the input-gain error dfu_du * u."),
    }


def _explanation(controller, pairs, lumped, stable, margins, load):
    worst = max(pairs, key=lambda p: p["relative_shift"])
    lines = [
        f"Linearised closed loop {'stable' if stable else 'UNSTABLE'}; designed and linearised eigenvalues "
        f"differ by up to {100 * worst['relative_shift']:.3g} % (designed {_c(worst['designed'])} -> "
        f"{_c(worst['linearised'])})."
    ]
    if controller == "pid":
        lines.append(
            "The designed PID poles are those of the loop around the nominal jerk model (7) with f_u = 0; the "
            f"physical plant adds f_u = phi P_L, i.e. {lumped['dfu_dx3']:.4g} * x3 + {lumped['dfu_dx2']:.4g} * x2 "
            "(hydraulic damping from leakage C_t and friction B), which PID does not cancel.")
        if any(p["designed"].real >= 0 for p in pairs):
            lines.append(
                "The nominal jerk model has no damping of the hydraulic mode (poles 0 and +-j sqrt(-R1)), and PID "
                "around it is unstable; it is the state-dependent part phi P_L of the lumped disturbance that "
                "damps the hydraulic mode of the physical plant and makes the PID loop stable.")
    else:
        lines.append(
            "The design assumes separation: the observer error [e1..e4] evolves on its own (eigenvalues = "
            "observer poles) and only drives the tracking errors [e1, e2, S] through e_c4. That holds only if "
            "f_u does not depend on the state. In the physical plant f_u = phi P_L + ... contains "
            f"{lumped['dfu_dx3']:.4g} * x3 + {lumped['dfu_dx2']:.4g} * x2 (phi = {lumped['phi']:.4g}), so df_u "
            "depends on the jerk and thus on u and on the estimate; the observer error is fed back into itself "
            "and into the tracking errors, which moves both sets of poles. The fast observer poles move most "
            "because the state-dependent part of f_u changes at their rate.")
        if load != 0.0:
            ratio = lumped["R2_at_operating_point"] / lumped["R2_nominal"]
            lines.append(
                f"Under load, R2(P_L0) = {ratio:.4g} x nominal R2 and u0 dR2/dP_L adds to dfu_dPL: the P_L-dependent "
                "input gain is a further state/input dependence of f_u.")
    if margins.open_loop_axis_poles:
        lines.append(f"The open loop has {margins.open_loop_axis_poles} poles on the imaginary axis; see the "
                     "margins' trust note.")
    return " ".join(lines)


def _c(z):
    return f"{z.real:.5g}{z.imag:+.5g}j"


def _pid_designed(plant, pid):
    nominal = iosys.closed_loop("pid", plant, pid=pid, plant_model="nominal")
    lin = linearize(nominal, np.zeros(nominal.nstates), np.zeros(nominal.ninputs))
    return _sorted(np.linalg.eigvals(lin.A))


def _curves(cl_lin, L: _Siso, w):
    A, B, C, D = (np.asarray(m, dtype=float) for m in (cl_lin.A, cl_lin.B, cl_lin.C, cl_lin.D))
    outs = list(cl_lin.output_labels)
    ins = list(cl_lin.input_labels)
    i_x1 = outs.index("x1")
    s = 1j * w
    ref = np.zeros(w.shape, dtype=complex)
    for k, name in enumerate(iosys.REFERENCE_INPUTS):
        j = ins.index(name)
        ref += s ** k * _freqresp(A, B[:, j:j + 1], C[i_x1:i_x1 + 1], D[i_x1, j], s)
    j = ins.index("f_d")
    load = _freqresp(A, B[:, j:j + 1], C[i_x1:i_x1 + 1], D[i_x1, j], s)
    Ljw = L(w)
    return FrequencyCurves(frequency=w, loop=Ljw, sensitivity=1.0 / (1.0 + Ljw),
                           reference_to_position=ref, load_to_error=load)


def _sampled_pieces(controller, plant, op, bandwidth, pattern, bsmc, pid):
    names = op.states
    xp = [names["plant_x_p"], names["plant_v"], names["plant_P_L"]]
    psys = iosys.plant_system(plant)
    plin = linearize(psys, xp, [op.control, op.load_force])
    plant_ss = control.ss(plin.A, plin.B[:, :1], plin.C[:3], plin.D[:3, :1])
    y0 = psys.output(0.0, xp, [op.control, op.load_force])[:3]
    refs = [0.0, 0.0, 0.0, 0.0]
    if controller == "pid":
        ctl = iosys.pid_system(pid)
        lin = linearize(ctl, [names["pid_integral"]], [*y0, *refs])
        return _SampledLoop(plant_ss, control.ss(lin.A, lin.B[:, :3], lin.C, lin.D[:, :3]), None, "pid")
    gains = design_gains(controller, bandwidth, pattern)
    obs = iosys.cfo_system(gains, plant) if controller == "cfo" else iosys.eso_system(gains, plant)
    z0 = [names[f"{controller}_z{i}"] for i in range(1, 5)]
    olin = linearize(obs, z0, [*y0, op.control])
    obs_ss = control.ss(olin.A, olin.B, olin.C[:1], olin.D[:1])
    f_hat0 = float(obs.output(0.0, z0, [*y0, op.control])[0])
    law = linearize(iosys.bsmc_system(bsmc, plant), [], [*y0, *refs, f_hat0])
    D = np.asarray(law.D)
    law_D = np.hstack([D[:, :3], D[:, 7:8]])
    return _SampledLoop(plant_ss, obs_ss, law_D, controller)


def analyze_closed_loop(controller: str, plant: PlantParameters = PlantParameters(), bandwidth=DEFAULT_BANDWIDTH,
                        pattern="paper", bsmc: BSMCGains = BSMCGains(), pid: PIDGains = PIDGains(),
                        load=0.0, *, min_phase_margin_deg=30.0, sampling=True) -> ClosedLoopAnalysis:
    """Linearised verification of one closed loop (see the module docstring).

    Parameters
    ----------
    controller : {"cfo", "eso", "pid"}
    plant : PlantParameters
    bandwidth : float
        Observer bandwidth ``omega`` [rad/s].
    pattern : {"paper", "equal", "butterworth"}
    bsmc, pid : BSMCGains, PIDGains
    load : float
        Constant load force ``f_d0`` [N] of the operating point.
    min_phase_margin_deg : float
        Phase margin the sampled-data check must keep [deg].
    sampling : bool
        Run the sampled-data check (about half the cost); when False,
        ``sampling`` and ``max_sampling_period_s`` are None.

    Returns
    -------
    ClosedLoopAnalysis
    """
    check_choice("controller", controller, CONTROLLERS)
    check_choice("pattern", pattern, PATTERNS)
    bandwidth = check_bandwidth(bandwidth)
    min_pm = parse_number("min_phase_margin_deg", min_phase_margin_deg)
    if not (math.isfinite(min_pm) and 0 < min_pm < 180):
        raise InputError("min_phase_margin_deg", min_phase_margin_deg, "must be in (0, 180)")
    load = _check_load(load, plant)
    kw = dict(bandwidth=bandwidth, pattern=pattern, bsmc=bsmc, pid=pid)
    cl = iosys.closed_loop(controller, plant, **kw)
    op = operating_point(cl, plant, load)
    x0 = np.array(list(op.states.values()))
    w0 = np.array(list(op.inputs.values()))
    rough = control.linearize(cl, x0, w0)
    scale = _state_scale(rough.A, rough.B, _input_scale(cl.input_labels, w0), x0)
    lin = linearize(cl, x0, w0, scale=scale)
    eig = _sorted(np.linalg.eigvals(lin.A))
    stable = all(z.real < 0 for z in eig)
    if controller == "pid":
        designed = _pid_designed(plant, pid)
        t2 = {"applicable": False, "conditions": [], "alpha0": None,
              "note": "Theorem 2 concerns the BSMC law (37); the PID baseline has no such conditions."}
    else:
        gains = design_gains(controller, bandwidth, pattern)
        designed = _sorted(list(error_statespace(gains).poles()) +
                           list(np.linalg.eigvals(error_dynamics_matrix(bsmc))))
        t2 = {"applicable": True, **theorem2(bsmc).to_dict()}
    pairs = _pairs(designed, eig)

    ol = iosys.open_loop_at_input(controller, plant, **kw)
    ol_lin = linearize(ol, x0, np.concatenate([[op.control], w0]), scale=scale)
    iu = list(ol.output_labels).index("u")
    loop = control.ss(ol_lin.A, ol_lin.B[:, :1], -ol_lin.C[iu:iu + 1], -ol_lin.D[iu:iu + 1, :1])
    w = np.logspace(math.log10(_FREQ_RANGE[0]), math.log10(_FREQ_RANGE[1]), _FREQ_POINTS)
    margins = loop_margins(loop, w)
    curves = _curves(lin, _Siso.from_ss(loop), w)
    if sampling:
        sampled = _sampled_pieces(controller, plant, op, bandwidth, pattern, bsmc, pid)
        check = sampling_check(sampled, min_pm, continuous_pm=margins.phase_margin_deg)
    else:
        check = None
    lumped = _lumped_disturbance(plant, op)
    settings = {
        "controller": controller, "bandwidth": bandwidth, "pattern": pattern, "load": load,
        "plant": plant.to_dict(), "bsmc": bsmc.to_dict(), "pid": pid.to_dict(),
        "observer_gains": None if controller == "pid" else design_gains(controller, bandwidth, pattern).to_dict(),
        "modelling_choices": MODELLING_CHOICES,
        "linearisation": "control.find_operating_point (checked, Newton-polished) + control.linearize "
                         "in scaled coordinates (forward differences, relative step 1e-6)",
        "frequency_grid": {"min": _FREQ_RANGE[0], "max": _FREQ_RANGE[1], "points": _FREQ_POINTS, "spacing": "log"},
        "sampling_grid": {"min": _PERIOD_RANGE[0], "max": _PERIOD_RANGE[1], "points": _PERIOD_POINTS,
                          "spacing": "log", "refinement": "log bisection, relative 1e-3"},
        "min_phase_margin_deg": min_pm,
        "perturbation": "delta = 0 at the operating point",
        "python_control": control.__version__,
    }
    return ClosedLoopAnalysis(
        controller=controller, settings=settings, operating_point=op, eigenvalues=eig,
        designed_eigenvalues=designed, eigenvalue_pairs=pairs, stable=stable, theorem2=t2,
        lumped_disturbance=lumped, explanation=_explanation(controller, pairs, lumped, stable, margins, load),
        margins=margins, sampling=check, max_sampling_period_s=check.max_stable_period_s if check else None,
        curves=curves, loop=loop,
    )


def analyze_all(plant: PlantParameters = PlantParameters(), bandwidth=DEFAULT_BANDWIDTH, pattern="paper",
                bsmc: BSMCGains = BSMCGains(), pid: PIDGains = PIDGains(), load=0.0, *,
                controllers=CONTROLLERS, min_phase_margin_deg=30.0, sampling=True) -> dict:
    """:func:`analyze_closed_loop` for several controllers -> ``{name: ClosedLoopAnalysis}``."""
    return {c: analyze_closed_loop(c, plant, bandwidth, pattern, bsmc, pid, load,
                                   min_phase_margin_deg=min_phase_margin_deg, sampling=sampling)
            for c in controllers}
