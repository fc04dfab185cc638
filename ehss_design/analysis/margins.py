"""Stability margins of a SISO loop ``L`` (negative feedback): python-control's, on the loop's transfer function.

Which function computes what, and why:

* the loop is handed to python-control as a :class:`control.TransferFunction`
  (:func:`as_transfer_function`). The loops of :mod:`ehss_design.design.loops`
  broken at the valve input have up to five poles at the origin (the piston
  and the CFO's integrator chain) and entries from 1e-3 to 1e14. There
  python-control's state-space frequency response, a solve with ``jw I - A``
  (condition ~ ``(|A|/w)^5``), is off by 30 % at 0.01 rad/s for the paper's
  CFO-BSMC and has the wrong sign of ``Im L`` for a 3000 kg piston, and
  :func:`control.nyquist_response` on the state space counts -4 encirclements
  for the paper's CFO-BSMC, whose closed loop is stable with no open-loop
  right-half-plane pole. The transfer function keeps the poles at the origin
  exactly and agrees with a 40-digit evaluation of the state space to 1e-8
  from 1e-2 to 1e6 rad/s (``tests/test_analysis_margins.py``);
* gain and phase margins and every crossover: :func:`control.stability_margins`
  (``returnall=True``), python-control's choice among several crossovers (the
  gain margin closest to 1 in log, the smallest ``|PM|``);
* delay margin: computed here from those crossovers (python-control has none);
* modulus margin ``min |1 + L(jw)|``: computed here. :func:`control.stability_margins`
  returns the smallest *stationary* minimum of ``|1 + L|`` and misses an
  infimum approached as ``w -> inf`` (the paper's CFO-BSMC: it reports 5.11 at
  982 rad/s, the infimum is 1); here its stationary points, a dense grid
  refined around its minimum and the limits at ``w -> 0`` and ``w -> inf`` are
  all candidates;
* balanced disk margin (skew 0): :func:`control.disk_margins` on the dense grid, and again on a
  fine grid around its minimum;
* Nyquist encirclements: :func:`control.nyquist_response` (on the transfer function).

Gains are ratios (not dB) unless named ``_db``; frequencies in rad/s; phases in deg.
"""

import dataclasses
import math
import warnings

import control
import numpy as np
import scipy.optimize

from ehss_design.analysis.transfer import evaluate, feedthrough
from ehss_design.errors import InputError
from ehss_design.results import Result, attached, vector_fields

__all__ = [
    "FREQUENCY_RANGE", "FREQUENCY_POINTS", "frequency_grid", "as_transfer_function",
    "LoopMargins", "loop_margins", "axis_poles", "delay_margin", "modulus_margin", "sampled_phase_margin",
    "sampled_phase_margin_of",
    "with_exact_delay", "disk_margin_curves",
]

#: Dense loop sweep [rad/s] and its number of (log-spaced) points.
FREQUENCY_RANGE = (1e-2, 1e6)
FREQUENCY_POINTS = 3000
#: Relative distance from the imaginary axis below which a pole counts as on it.
AXIS_TOLERANCE = 1e-6


def frequency_grid(low=FREQUENCY_RANGE[0], high=FREQUENCY_RANGE[1], points=FREQUENCY_POINTS) -> np.ndarray:
    """The dense log-spaced grid [rad/s] of the margins and the curves."""
    return np.logspace(math.log10(low), math.log10(high), points)


def as_transfer_function(loop) -> control.TransferFunction:
    """``loop`` as a SISO :class:`control.TransferFunction` (:func:`control.ss2tf` for a state space)."""
    if isinstance(loop, (control.TransferFunction, control.StateSpace)) and not loop.issiso():
        raise InputError("loop", f"{loop.ninputs} inputs, {loop.noutputs} outputs", "must be SISO")
    if isinstance(loop, control.TransferFunction):
        tf = loop
    elif isinstance(loop, control.StateSpace):
        tf = _trim_roundoff(_quiet(lambda: control.ss2tf(loop)), loop)
    else:
        raise InputError("loop", type(loop).__name__, "must be a control.StateSpace or control.TransferFunction")
    return tf


def axis_poles(poles) -> list:
    """The poles on the imaginary axis (within a relative :data:`AXIS_TOLERANCE`), sorted by imaginary part."""
    return sorted((complex(p) for p in poles if abs(p.real) <= AXIS_TOLERANCE * max(1.0, abs(p))),
                  key=lambda p: (p.imag, p.real))


def delay_margin(gain_crossovers, phase_margins) -> float:
    """Smallest ``(PM_i mod 360 deg) / w_i`` over the gain crossovers [s]: the delay that first puts a crossing point on -1.

    A delay ``tau`` rotates the point ``L(j w_i)`` of the unit circle clockwise by
    ``w_i tau``; it reaches -1 after ``PM_i mod 360`` degrees.
    """
    delays = [math.radians(pm % 360.0) / w for w, pm in zip(gain_crossovers, phase_margins) if w > 0]
    return min(delays) if delays else math.inf


def _trim_roundoff(tf, ss):
    """Drop the round-off of :func:`control.ss2tf`: leading numerator coefficients, poles beside the origin.

    ``ss2tf`` forms the numerator as ``det(sI - A + BC) - det(sI - A)`` (plus ``D``),
    whose leading coefficients vanish exactly for a loop of relative degree
    > 1 but come out at round-off level. A leading term whose contribution at
    the system's fastest eigenvalue is below 1e-12 of the numerator's largest is dropped.
    """
    num, den = np.asarray(tf.num[0][0], dtype=float), np.asarray(tf.den[0][0], dtype=float)
    eig = np.abs(np.linalg.eigvals(np.asarray(ss.A))) if ss.nstates else np.zeros(0)
    top = max(1.0, float(eig.max()) if eig.size else 1.0)
    powers = np.arange(num.size - 1, -1, -1)
    size = np.abs(num) * top ** powers
    keep = np.nonzero(size > 1e-12 * size.max())[0] if size.max() > 0 else np.array([num.size - 1])
    num = num[keep[0]:]
    # Poles at the origin (the piston, integrators) come out of ss2tf at round-off distance from it,
    # sometimes on the right (+1e-14), where nyquist_response would count them as unstable and indent
    # its contour the wrong way: a pole within 1e-9 of the fastest eigenvalue is put exactly at 0.
    at_origin = int(np.sum(np.abs(np.roots(den)) <= 1e-9 * top)) if den.size > 1 else 0
    if at_origin:
        den = den.copy()
        den[den.size - at_origin:] = 0.0
    return control.tf(num, den, inputs=ss.input_labels, outputs=ss.output_labels, name=ss.name)


def modulus_margin(tf: control.TransferFunction, omega, stationary=()) -> tuple:
    """``inf_w |1 + L(jw)|`` and where: ``(value, frequency)``; frequency ``inf`` for the high-frequency limit.

    Candidates: ``stationary`` points (python-control's), the dense grid ``omega``
    refined by bounded minimisation around its minimum, and the limits at
    ``w -> 0`` (when ``L`` has no pole there) and ``w -> inf``.
    """
    omega = np.asarray(omega, dtype=float)
    rd = np.abs(1.0 + evaluate(tf, 1j * omega))
    k = int(np.nanargmin(rd))
    best, where = float(rd[k]), float(omega[k])
    lw = np.log(omega)
    lo, hi = lw[max(k - 1, 0)], lw[min(k + 1, lw.size - 1)]
    if hi > lo:
        res = scipy.optimize.minimize_scalar(lambda t: abs(1.0 + evaluate(tf, 1j * math.exp(t))), bounds=(lo, hi),
                                             method="bounded", options={"xatol": 1e-10})
        if res.fun < best:
            best, where = float(res.fun), math.exp(res.x)
    for w in stationary:
        if math.isfinite(w) and w > 0:
            value = abs(1.0 + evaluate(tf, 1j * w))
            if value < best:
                best, where = float(value), float(w)
    top = abs(1.0 + feedthrough(tf))
    if top <= best:
        best, where = float(top), math.inf
    if not any(abs(p) == 0 for p in tf.poles()):
        bottom = abs(1.0 + evaluate(tf, 0.0))
        if bottom < best:
            best, where = float(bottom), 0.0
    return best, where


def disk_margin_curves(response) -> tuple:
    """Balanced (skew 0) disk margins at each point of a SISO loop's frequency response ``L(jw)``.

    The formulas of :func:`control.disk_margins` (Seiler, Packard and Gahinet 2020), vectorised
    over the response: ``alpha = 1 / |S - 1/2|`` with ``S = 1 / (1 + L)``, the gains
    ``gamma_min, gamma_max = (1 -+ alpha/2) / (1 +- alpha/2)``, the disk gain margin
    ``min(1/gamma_min, gamma_max)`` and the disk phase margin
    ``arccos((1 + gamma_min gamma_max) / (gamma_min + gamma_max))``.

    Returns
    -------
    alpha, gain margin [dB], phase margin [deg] : numpy.ndarray
        ``inf`` where python-control gives ``inf`` (and 90 deg where ``gamma_max`` is infinite).
    """
    L = np.asarray(response, dtype=complex)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        alpha = 1.0 / np.abs(1.0 / (1.0 + L) - 0.5)
        gamma_min = (1.0 - 0.5 * alpha) / (1.0 + 0.5 * alpha)
        gamma_max = (1.0 + 0.5 * alpha) / (1.0 - 0.5 * alpha)
        gain_db = 20.0 * np.log10(np.minimum(1.0 / gamma_min, gamma_max))
        gain_db = np.where(np.isnan(gain_db), np.inf, gain_db)
        cosine = (1.0 + gamma_min * gamma_max) / (gamma_min + gamma_max)
        phase = np.where(np.abs(cosine) >= 1.0, np.inf, np.degrees(np.arccos(np.clip(cosine, -1.0, 1.0))))
        phase = np.where(np.isinf(gamma_max), 90.0, phase)
    return alpha, gain_db, phase


def _disk_margins(tf, w):
    """:func:`disk_margin_curves` on the grid ``w``, then twice on 101 points between the
    neighbours of the minimum so far (a lightly damped loop's dip is narrower than the grid):
    ``(frequency, alpha, gain margin [dB], phase margin [deg])`` at the smallest ``alpha``."""
    best, previous = None, w
    for grid in (w, None, None):
        if grid is None:
            k = int(np.searchsorted(previous, best[0]))
            lo, hi = previous[max(k - 1, 0)], previous[min(k + 1, previous.size - 1)]
            if not hi > lo:
                break
            grid = previous = np.geomspace(lo, hi, 101)
        dm, dgm_db, dpm = disk_margin_curves(evaluate(tf, 1j * grid))
        j = int(np.argmin(dm))
        if best is None or dm[j] < best[1]:
            best = (float(grid[j]), float(dm[j]), float(dgm_db[j]), float(dpm[j]))
    return best


def _db(x):
    if x == math.inf:
        return math.inf
    return 20.0 * math.log10(x) if x > 0 else -math.inf


def _quiet(call):
    """Run a python-control function, keeping its warnings (e.g. about the contour) out of the user's output."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return call()


@dataclasses.dataclass(frozen=True, eq=False)
class LoopMargins(Result):
    """Stability margins of the loop broken at the plant input ``u``.

    Attributes
    ----------
    gain_margin, gain_margin_db : float
        At the phase crossover whose ``|log gm|`` is smallest (python-control's
        convention); < 1: a gain *reduction* by that factor destabilises.
    phase_margin_deg : float
        Smallest ``|PM|`` over the gain crossovers.
    delay_margin_s : float
        :func:`delay_margin` [s].
    sensitivity_peak : float
        ``Ms = 1 / modulus_margin``.
    modulus_margin : float
        ``inf_w |1 + L(jw)|`` (:func:`modulus_margin`).
    sensitivity_peak_frequency : float
        Where it is reached; ``inf`` for the high-frequency limit.
    stationary_modulus_margin : float
        The smallest stationary minimum of ``|1 + L|`` (python-control's ``sm``;
        ``inf`` when there is none); larger than :attr:`modulus_margin` when the
        infimum is a limit.
    stationary_modulus_margin_frequency : float
        Where python-control found it [rad/s] (``wms``).
    disk_margin : float
        Balanced disk margin ``alpha = min 2|1 + L| / |1 - L|`` over the grid,
        refined around its minimum.
    disk_margin_frequency : float
    disk_gain_margin, disk_gain_margin_db, disk_phase_margin_deg : float
        Gain and phase variations the disk tolerates simultaneously.
    gain_crossover_frequency, phase_crossover_frequency : float
        Of the reported phase and gain margins (nan when there is none).
    gain_crossover_frequencies, phase_margins_deg : numpy.ndarray of float
        Every gain crossover (``|L| = 1``) and its phase margin.
    phase_crossover_frequencies, gain_margins : numpy.ndarray of float
        Every phase crossover (``L`` real negative, ``w > 0``) and its gain margin.
    open_loop_rhp_poles : int
        Poles of ``L`` in the open right half-plane.
    axis_poles : numpy.ndarray of complex
        Poles of ``L`` on the imaginary axis (:func:`axis_poles`).
    open_loop_axis_poles : int
        ``len(axis_poles)``.
    nyquist_encirclements : int
        Clockwise encirclements of -1 (:func:`control.nyquist_response`, indented
        around the axis poles).
    nyquist_stable : bool
        ``encirclements + open_loop_rhp_poles == 0``.
    frequency_grid : dict
        ``min``, ``max``, ``points`` of the dense grid.
    """

    gain_margin: float
    gain_margin_db: float
    phase_margin_deg: float
    delay_margin_s: float
    sensitivity_peak: float
    modulus_margin: float
    sensitivity_peak_frequency: float
    stationary_modulus_margin: float
    stationary_modulus_margin_frequency: float
    disk_margin: float
    disk_margin_frequency: float
    disk_gain_margin: float
    disk_gain_margin_db: float
    disk_phase_margin_deg: float
    gain_crossover_frequency: float
    phase_crossover_frequency: float
    gain_crossover_frequencies: np.ndarray
    phase_margins_deg: np.ndarray
    phase_crossover_frequencies: np.ndarray
    gain_margins: np.ndarray
    open_loop_rhp_poles: int
    axis_poles: np.ndarray
    open_loop_axis_poles: int
    nyquist_encirclements: int
    nyquist_stable: bool
    frequency_grid: dict
    loop: object = attached()

    def __post_init__(self):
        vector_fields(self, "gain_crossover_frequencies", "phase_margins_deg", "phase_crossover_frequencies", "gain_margins", "axis_poles")


def loop_margins(loop, omega=None) -> LoopMargins:
    """Margins of a continuous SISO loop transfer function ``L`` (negative feedback; see the module docstring).

    Parameters
    ----------
    loop : control.StateSpace or control.TransferFunction
        ``L(s)``; the closed loop is ``1 / (1 + L)``.
    omega : array_like, optional
        Dense grid [rad/s] of the modulus and disk margins (default :func:`frequency_grid`).

    Returns
    -------
    LoopMargins
        Its ``loop`` is the transfer function the figures were computed on.

    Examples
    --------
    ``L = 1 / (s (s + 1))`` crosses 0 dB at ``w^2 = (sqrt(5) - 1) / 2`` with a
    phase margin of ``90 deg - atan(w)``; its phase never reaches -180 deg:

    >>> m = loop_margins(control.tf([1], [1, 1, 0]))
    >>> w = math.sqrt((math.sqrt(5) - 1) / 2)
    >>> bool(math.isclose(m.gain_crossover_frequency, w, rel_tol=1e-6))
    True
    >>> bool(math.isclose(m.phase_margin_deg, 90 - math.degrees(math.atan(w)), rel_tol=1e-6))
    True
    >>> m.gain_margin, m.nyquist_stable
    (inf, True)
    """
    tf = as_transfer_function(loop)
    if not tf.isctime():
        raise InputError("loop", "discrete time", "must be continuous (see sampled_phase_margin)")
    w = frequency_grid() if omega is None else np.asarray(omega, dtype=float)
    gms, pms, sms, wpcs, wgcs, wmss = (np.atleast_1d(np.asarray(v, dtype=float)) for v in
                                       _quiet(lambda: control.stability_margins(tf, returnall=True)))
    keep = np.isfinite(wpcs) & (wpcs > 0) & np.isfinite(gms)
    gms, wpcs = gms[keep], wpcs[keep]
    order = np.argsort(wpcs)
    gms, wpcs = gms[order], wpcs[order]
    order = np.argsort(wgcs)
    pms, wgcs = pms[order], wgcs[order]
    with np.errstate(divide="ignore"):
        i_gm = int(np.argmin(np.abs(np.log(gms)))) if gms.size else None
    i_pm = int(np.argmin(np.abs(pms))) if pms.size else None
    mm, w_mm = modulus_margin(tf, w, wmss)
    dm_w, dm, dgm_db, dpm = _disk_margins(tf, w)
    poles = tf.poles()
    rhp = int(sum(1 for p in poles if p.real > AXIS_TOLERANCE * max(1.0, abs(p))))
    on_axis = axis_poles(poles)
    count = int(_quiet(lambda: control.nyquist_response(tf, warn_encirclements=False, warn_nyquist=False)).count)
    gm = float(gms[i_gm]) if i_gm is not None else math.inf
    return LoopMargins(
        gain_margin=gm, gain_margin_db=_db(gm),
        phase_margin_deg=float(pms[i_pm]) if i_pm is not None else math.inf,
        delay_margin_s=delay_margin(wgcs, pms),
        sensitivity_peak=1.0 / mm if mm > 0 else math.inf, modulus_margin=mm, sensitivity_peak_frequency=w_mm,
        stationary_modulus_margin=float(np.min(sms)) if sms.size else math.inf,
        stationary_modulus_margin_frequency=float(wmss[int(np.argmin(sms))]) if sms.size else math.nan,
        disk_margin=dm, disk_margin_frequency=dm_w,
        disk_gain_margin=10 ** (dgm_db / 20) if math.isfinite(dgm_db) else math.inf,
        disk_gain_margin_db=dgm_db, disk_phase_margin_deg=dpm,
        gain_crossover_frequency=float(wgcs[i_pm]) if i_pm is not None else math.nan,
        phase_crossover_frequency=float(wpcs[i_gm]) if i_gm is not None else math.nan,
        gain_crossover_frequencies=[float(v) for v in wgcs], phase_margins_deg=[float(v) for v in pms],
        phase_crossover_frequencies=[float(v) for v in wpcs], gain_margins=[float(v) for v in gms],
        open_loop_rhp_poles=rhp, axis_poles=on_axis, open_loop_axis_poles=len(on_axis),
        nyquist_encirclements=count, nyquist_stable=(count + rhp == 0),
        frequency_grid={"min": float(w[0]), "max": float(w[-1]), "points": int(w.size)},
        loop=tf,
    )


# ----------------------------------------------------------------------------- a pure delay in the loop

def _roots_on_grid(fun, omega):
    """Every sign change of ``fun`` between neighbours of the grid ``omega``, refined by :func:`scipy.optimize.brentq`."""
    values = np.array([fun(w) for w in omega])
    roots = []
    for k in np.nonzero(np.sign(values[:-1]) * np.sign(values[1:]) < 0)[0]:
        roots.append(float(scipy.optimize.brentq(fun, omega[k], omega[k + 1], xtol=1e-14, rtol=1e-13)))
    return roots


def with_exact_delay(margins: LoopMargins, delay: float, approximant=None, omega=None) -> LoopMargins:
    """``margins`` of ``L`` with the gain, phase, delay and modulus margins of ``L(s) e^{-s delay}``, exactly.

    ``margins.loop`` is ``L`` without the delay, or with the rational
    ``approximant`` of it in series (a Pade all-pass, divided out exactly on the
    imaginary axis). On ``s = jw`` the delay is the unit-modulus factor
    ``e^{-j w delay}``: the gain crossovers stay where they are, the phase
    margin at each drops by ``w delay`` (in degrees), the phase crossovers are
    the roots of ``Im L(jw) e^{-j w delay} = 0`` with a negative real part
    (sign changes on the grid, refined), the modulus margin is ``inf |1 +
    L e^{-j w delay}|`` over the grid (refined around its minimum). The disk
    margins, the poles and the Nyquist count stay those of ``margins.loop``
    (the approximant's, where one is given).
    """
    tf = margins.loop
    w = frequency_grid() if omega is None else np.asarray(omega, dtype=float)

    def L(freq):
        value = complex(evaluate(tf, 1j * freq)) * complex(np.exp(-1j * freq * delay))
        return value / complex(evaluate(approximant, 1j * freq)) if approximant is not None else value

    wgcs = [float(v) for v in margins.gain_crossover_frequencies]
    pms = [float((math.degrees(np.angle(L(f))) + 180.0 + 180.0) % 360.0 - 180.0) for f in wgcs]
    i_pm = int(np.argmin(np.abs(pms))) if pms else None
    wpcs = [f for f in _roots_on_grid(lambda f: L(f).imag, w) if L(f).real < 0]
    gms = [1.0 / abs(L(f)) for f in wpcs]
    with np.errstate(divide="ignore"):
        i_gm = int(np.argmin(np.abs(np.log(gms)))) if gms else None
    rd = np.array([abs(1.0 + L(f)) for f in w])
    k = int(np.argmin(rd))
    mm, w_mm = float(rd[k]), float(w[k])
    lw = np.log(w)
    lo, hi = lw[max(k - 1, 0)], lw[min(k + 1, lw.size - 1)]
    if hi > lo:
        res = scipy.optimize.minimize_scalar(lambda t: abs(1.0 + L(math.exp(t))), bounds=(lo, hi), method="bounded",
                                             options={"xatol": 1e-10})
        if res.fun < mm:
            mm, w_mm = float(res.fun), math.exp(res.x)
    gm = float(gms[i_gm]) if i_gm is not None else math.inf
    return dataclasses.replace(
        margins, gain_margin=gm, gain_margin_db=_db(gm),
        phase_margin_deg=float(pms[i_pm]) if i_pm is not None else math.inf,
        delay_margin_s=delay_margin(wgcs, pms), modulus_margin=mm,
        sensitivity_peak=1.0 / mm if mm > 0 else math.inf, sensitivity_peak_frequency=w_mm,
        stationary_modulus_margin=mm, stationary_modulus_margin_frequency=w_mm,
        phase_crossover_frequency=float(wpcs[i_gm]) if i_gm is not None else math.nan,
        phase_margins_deg=pms, phase_crossover_frequencies=wpcs, gain_margins=gms)


# ----------------------------------------------------------------------------- discrete loops

def _refine(fun, a, b):
    """Root of ``fun`` between grid points ``a`` and ``b``; the end with the smaller ``|fun|`` when the ends no longer bracket."""
    fa, fb = fun(a), fun(b)
    if fa == 0.0 or fb == 0.0 or np.sign(fa) == np.sign(fb):
        return a if abs(fa) <= abs(fb) else b
    return scipy.optimize.brentq(fun, a, b, xtol=1e-13, rtol=1e-13)


def sampled_phase_margin(loop: control.StateSpace, points: int = 400) -> float:
    """Phase margin [deg] of a discrete SISO loop ``L(z)`` (``dt > 0``), smallest ``|PM|`` over its gain crossovers.

    Computed here on the unit circle from the state space, ``|L(e^{jw dt})| = 1``
    located on a log grid from ``FREQUENCY_RANGE[0]`` to just below Nyquist
    ``pi/dt`` and refined by root finding. :func:`control.stability_margins`
    works on the polynomials of ``L(z)``, whose poles crowd at ``z = 1`` for a
    short period: for the paper's sampled CFO-BSMC loop at ``Ts = 1e-5`` s it
    finds no gain crossover (``tests/test_analysis_sampled.py``). ``inf`` when
    ``|L|`` never crosses 1.
    """
    dt = float(loop.dt)
    if not dt > 0:
        raise InputError("loop", loop.dt, "must be a discrete-time system (dt > 0)")
    A, B, C, D = (np.asarray(m, dtype=float) for m in (loop.A, loop.B, loop.C, loop.D))
    n = A.shape[0]

    def L(w):
        z = np.exp(1j * np.atleast_1d(w) * dt)
        M = z[:, None, None] * np.eye(n)[None] - A[None]
        X = np.linalg.solve(M, np.broadcast_to(B.reshape(1, n, 1), (z.size, n, 1)).astype(complex))[:, :, 0]
        return X @ C.reshape(n) + D[0, 0]

    return sampled_phase_margin_of(L, dt, points)


def sampled_phase_margin_of(L, dt: float, points: int = 400) -> float:
    """:func:`sampled_phase_margin` of a discrete loop given by its frequency function ``L(w) = L(e^{j w dt})``
    (``w`` an array [rad/s]): for loops whose state space is long (a transport delay of many samples)."""
    lw = np.linspace(math.log(FREQUENCY_RANGE[0]), math.log(math.pi / dt * (1 - 1e-9)), points)
    values = L(np.exp(lw))
    with np.errstate(divide="ignore"):             # |L| = 0: log |L| = -inf, below 1
        logmag = np.log(np.abs(values))
    pms = []
    for i in np.nonzero(np.diff(np.sign(logmag)))[0]:
        t = _refine(lambda x: math.log(abs(L(math.exp(x))[0])), lw[i], lw[i + 1])
        angle = math.degrees(np.angle(L(math.exp(t))[0]))
        pms.append((angle + 360.0) % 360.0 - 180.0)
    return min(pms, key=abs) if pms else math.inf
