"""Sampled-data check: the designed controller in discrete time around the exactly sampled plant.

The controller is the one discrete controller of
:func:`ehss_design.design.discrete.discretize` (its ``Ad, Bd, C, D``; the same
the engine's sampled option and the exported code run): at each sample it
reads ``y_k = [x1, x2, x3]``, outputs ``u_k = C_u z_k + D_u y_k`` (held over the
period) and updates ``z_{k+1} = Ad z_k + Bd [y_k, r_k, u_k]``, its own command
fed back as an implementation does. The plant is linearised at the operating
point and discretised exactly for the held input (zero-order hold,
:func:`control.sample_system`). A valve transport delay ``tau_d``
(``[valve] transport_delay``) is discretised exactly too, with the plant
(:func:`zoh_with_input_delay`, Astrom and Wittenmark, Computer-Controlled
Systems, sec. 2.3): ``tau_d = d Ts + tau'`` with ``0 <= tau' < Ts``; over
``[k Ts, (k + 1) Ts)`` the valve sees ``u[k-d-1]`` for ``tau'`` and ``u[k-d]``
after it, so ``x[k+1] = Phi x[k] + Gamma1 u[k-d-1] + Gamma0 u[k-d]`` with
shift states holding the past commands (the continuous analyses use the
exact ``e^{-j w tau_d}`` in the margins and a Pade approximant in the poles;
the sampled ones use neither). References are zero (deviations at rest).

For a period grid ``Ts`` and each method (``zoh``, ``tustin``, ``euler``) the
check gives the spectral radius of the sampled closed loop, the phase margin
of the sampled loop broken at the plant input, the longest stable period and
the longest period keeping the required phase margin (both refined by
bisection).

Over the operating envelope (:mod:`ehss_design.analysis.envelope`: the
scenarios' points, both valve directions, the corners of ``[uncertainty]``)
:func:`analyze_sampled` gives the largest stable period at rest, as the
worst case over the envelope, and over the envelope with the design's
computation delay (``[analysis] computation_delay``, whole samples, default
one: the command computed from ``y_k`` reaches the valve at sample ``k + 1``),
with the operating point where it is decided (:class:`EnvelopeSampled`).
"""

import dataclasses
import functools
import math

import control
import numpy as np

from ehss_design.analysis.linearize import controllable_part, linearize_scaled
from ehss_design.analysis.margins import sampled_phase_margin, sampled_phase_margin_of
from ehss_design.design import discrete, registry
from ehss_design.design.loops import design_plant_system
from ehss_design.errors import InputError
from ehss_design.numerics import balancing_scales, stacked_expm
from ehss_design.results import Result, vector_fields
from ehss_design.threads import on_one_blas_thread

__all__ = ["PERIOD_RANGE", "PERIOD_POINTS", "METHODS", "DEFAULT_DELAY", "split_delay", "zoh_with_input_delay",
           "delayed_plant_matrices", "sample_with_input_delay", "SampledLoop", "SamplingCheck", "sampling_check",
           "sampled_loop", "EnvelopeSampled", "EnvelopeLimit", "envelope_limit", "SampledEnvelope", "analyze_sampled"]

#: Sampling-period grid [s] and its number of (log-spaced) points.
PERIOD_RANGE = (1e-6, 1.0)
PERIOD_POINTS = 25
#: Discretisation methods checked (those of :mod:`ehss_design.design.discrete`).
METHODS = discrete.METHODS
#: Relative resolution of the bisections.
BISECTION_RTOL = 1e-3


def _balanced(sys):
    """The same continuous system in balanced state coordinates (eigenvalues and I/O unchanged).

    The plant matrices span many decades (``4 beta_e / V_t ~ 1e14``); balancing
    keeps the matrix exponential of :func:`control.sample_system` accurate.
    """
    if sys.nstates == 0:
        return sys
    scale = balancing_scales(sys.A)
    T, Ti = np.diag(scale), np.diag(1.0 / scale)
    return control.ss(Ti @ sys.A @ T, Ti @ sys.B, sys.C @ T, sys.D)


#: A fraction ``tau' / Ts`` of the transport delay within this of 0 or 1 counts as a whole number of samples.
WHOLE_SAMPLE_RTOL = 1e-9


def split_delay(delay: float, Ts: float) -> tuple:
    """``(d, tau')`` with ``delay = d Ts + tau'``, ``d`` a whole number of samples and ``0 <= tau' < Ts``.

    A fraction within :data:`WHOLE_SAMPLE_RTOL` of a whole sample is rounded to it
    (``tau' = 0``), so that ``delay = 3 Ts`` computed in floating point is three
    samples, not two and a fraction of almost one.
    """
    ratio = float(delay) / float(Ts)
    whole = round(ratio)
    if abs(ratio - whole) <= WHOLE_SAMPLE_RTOL * max(1.0, ratio):
        return int(whole), 0.0
    whole = math.floor(ratio)
    return int(whole), float(delay) - whole * float(Ts)


def zoh_with_input_delay(A, B, Ts: float, delay: float) -> tuple:
    """Exact zero-order-hold discretisation of ``dx/dt = A x + B u(t - delay)``, for stacks of plants.

    Astrom and Wittenmark, Computer-Controlled Systems, sec. 2.3: with
    ``delay = d Ts + tau'`` (:func:`split_delay`) the held command ``u[k-d-1]``
    acts over the first ``tau'`` of ``[k Ts, (k + 1) Ts)`` and ``u[k-d]`` over
    the rest, so ``x[k+1] = Phi x[k] + Gamma1 u[k-d-1] + Gamma0 u[k-d]`` with
    ``Phi = e^{A Ts}``, ``Gamma0 = int_0^{Ts - tau'} e^{A s} ds B`` and
    ``Gamma1 = e^{A (Ts - tau')} int_0^{tau'} e^{A s} ds B``; each integral is the
    corner of the block exponential ``expm([[A, B], [0, 0]] t)``
    (:func:`ehss_design.numerics.stacked_expm`).

    Parameters
    ----------
    A : array_like
        ``(N, n, n)`` (or ``(n, n)``): state matrices.
    B : array_like
        ``(N, n)`` (or ``(n,)``, ``(n, 1)``): command columns.
    Ts, delay : float
        Sampling period and delay [s].

    Returns
    -------
    Phi, Gamma0, Gamma1 : numpy.ndarray
        ``(N, n, n)``, ``(N, n)``, ``(N, n)`` (``Gamma1 = 0`` when ``tau' = 0``).
    d : int
    fraction : float
        ``tau'`` [s].
    """
    A = np.asarray(A, dtype=float)
    single = A.ndim == 2
    A = A[None] if single else A
    N, n = A.shape[0], A.shape[1]
    B = np.asarray(B, dtype=float).reshape(N, n)
    d, fraction = split_delay(delay, Ts)
    steps = [float(Ts) - fraction] + ([fraction] if fraction > 0.0 else [])
    block = np.zeros((len(steps) * N, n + 1, n + 1))
    for i, t in enumerate(steps):
        block[i * N:(i + 1) * N, :n, :n] = A * t
        block[i * N:(i + 1) * N, :n, n] = B * t
    E = stacked_expm(block)
    late, Gamma0 = E[:N, :n, :n], E[:N, :n, n]          # e^{A (Ts - tau')}, Gamma0
    if fraction > 0.0:
        early, integral = E[N:, :n, :n], E[N:, :n, n]   # e^{A tau'}, int_0^{tau'} e^{A s} ds B
        Phi, Gamma1 = late @ early, (late @ integral[:, :, None])[:, :, 0]
    else:
        Phi, Gamma1 = late, np.zeros((N, n))
    if single:
        return Phi[0], Gamma0[0], Gamma1[0], d, fraction
    return Phi, Gamma0, Gamma1, d, fraction


def delayed_plant_matrices(Phi, Gamma0, Gamma1, C, d: int, fraction: float) -> tuple:
    """``(A, B, C)`` of the sampled plant with its input delay as one discrete system, for stacks of plants.

    States ``[x; w_1 .. w_m]`` with ``w_j[k] = u[k - j]`` (``w_1[k+1] = u[k]``,
    ``w_{j+1}[k+1] = w_j[k]``): ``m = d + 1`` shift states, ``d`` when ``tau' = 0``
    (:func:`zoh_with_input_delay`); ``x[k+1] = Phi x[k] + Gamma0 w_d[k] +
    Gamma1 w_{d+1}[k]`` (``w_0 = u[k]``: a direct input). Shapes ``(N, n + m, n +
    m)``, ``(N, n + m, 1)``, ``(N, p, n + m)`` from ``Phi (N, n, n)``, ``Gamma (N, n)``,
    ``C (N, p, n)``.
    """
    Phi, Gamma0, Gamma1, C = (np.asarray(M, dtype=float) for M in (Phi, Gamma0, Gamma1, C))
    N, n = Phi.shape[0], Phi.shape[1]
    taps = [(int(d), Gamma0)] + ([(int(d) + 1, Gamma1)] if fraction > 0.0 else [])
    m = taps[-1][0]
    A = np.zeros((N, n + m, n + m))
    B = np.zeros((N, n + m, 1))
    A[:, :n, :n] = Phi
    for lag, gamma in taps:
        if lag == 0:
            B[:, :n, 0] += gamma
        else:
            A[:, :n, n + lag - 1] += gamma
    if m:
        B[:, n, 0] = 1.0
        for j in range(1, m):
            A[:, n + j, n + j - 1] = 1.0
    Cd = np.zeros((N, C.shape[1], n + m))
    Cd[:, :, :n] = C
    return A, B, Cd


def sample_with_input_delay(sys, Ts: float, delay: float) -> control.StateSpace:
    """``sys`` (continuous, without feedthrough) with the input delay ``delay`` [s], sampled exactly by zero-order
    hold at ``Ts``: :func:`zoh_with_input_delay` as one discrete :class:`control.StateSpace` (states
    ``[x; w_1 .. w_m]``, :func:`delayed_plant_matrices`)."""
    if np.any(np.asarray(sys.D) != 0):
        raise InputError("plant", "D != 0", "the sampled loop needs a plant without feedthrough from u")
    A, B = np.asarray(sys.A, dtype=float), np.asarray(sys.B, dtype=float)[:, 0]
    scale = balancing_scales(A)   # exponentiated in balanced coordinates (as _balanced), returned in the system's own
    Phi, Gamma0, Gamma1, d, fraction = zoh_with_input_delay((A * scale[None, :] / scale[:, None])[None],
                                                            (B / scale)[None], Ts, delay)
    Phi = Phi * scale[None, :, None] / scale[None, None, :]
    Gamma0, Gamma1 = Gamma0 * scale[None], Gamma1 * scale[None]
    A, B, C = delayed_plant_matrices(Phi, Gamma0, Gamma1, np.asarray(sys.C)[None], d, fraction)
    return control.ss(A[0], B[0], C[0], np.zeros((C.shape[1], 1)), float(Ts))


#: Longest chain of shift states (transport and computation delay, in samples) whose closed loop is checked by its
#: eigenvalues; a longer one (a delay of many short periods) by the argument principle (:func:`unstable_pole_count`).
MAX_SHIFT_STATES = 64
#: Bisections in ``log(-log |z|)`` for the spectral radius of a stable loop with a longer delay (:meth:`SampledLoop.radius`).
LONG_DELAY_RADIUS_STEPS = 12


def _return_determinant(A0, GF0, GF1, D, z):
    """``h(z) = det(z I - A0 - (GF0 + GF1 / z) z^-D)`` per point ``(N,)`` and ``z`` ``(K,)``: ``(N, K)``."""
    eye = np.eye(A0.shape[1])
    shift = z ** (-float(D))
    M = (z[None, :, None, None] * eye - A0[:, None]
         - (GF0[:, None] + GF1[:, None] / z[None, :, None, None]) * shift[None, :, None, None])
    return np.linalg.det(M)


def unstable_pole_count(A0, G0, G1, F, D: int, radius: float = 1.0) -> np.ndarray:
    """Closed-loop poles on or outside the circle ``|z| = radius`` of loops with a long command delay, per point.

    The loop ``xi[k+1] = A0 xi[k] + G0 u[k-D] + G1 u[k-D-1]``, ``u[k] = F xi[k]``
    (``xi`` the plant's and the controller's states, ``n_s`` of them) has the
    characteristic polynomial ``p(z) = z^(D+1) h(z)`` of degree ``D + 1 + n_s``
    with ``h(z) = det(z I - A0 - (G0 + G1 / z) z^-D F)`` (the shift states
    eliminated). By the argument principle on ``|z| = radius``, ``p`` has
    ``D + 1 + wind(h)`` zeros inside, so ``n_s - wind(h)`` on or outside; ``wind``
    is twice the change of ``arg h`` over the upper half circle (``h`` is real at
    ``z = +-radius``), followed on a grid of ``4 (D + 2) + 256`` angles (the delay
    term turns by ``pi / 4`` between two) refined where ``arg h`` moves by more
    than ``pi / 4`` in a step, so that no turn is missed; a zero of ``h`` on the
    grid (a pole on the circle) counts as one outside. Its cost grows as ``D``,
    not as the ``(D + 1 + n_s)^3`` of the eigenvalues of the whole state space.

    Parameters
    ----------
    A0 : array_like
        ``(N, n_s, n_s)``.
    G0, G1, F : array_like
        ``(N, n_s)``: the command's columns at lags ``D`` and ``D + 1``, and its row.
    D : int
    radius : float

    Returns
    -------
    numpy.ndarray
        ``(N,)`` int.
    """
    A0, G0, G1, F = (np.asarray(M, dtype=float) for M in (A0, G0, G1, F))
    N, ns = A0.shape[0], A0.shape[1]
    GF0, GF1 = G0[:, :, None] * F[:, None, :], G1[:, :, None] * F[:, None, :]
    base = np.linspace(0.0, math.pi, 4 * (int(D) + 2) + 256)
    near = np.geomspace(1e-9, 1e-2, 64)
    theta = np.unique(np.concatenate([base, near, math.pi - near]))
    counts = np.zeros(N, dtype=int)
    chunk = max(1, int(4e6 // max(1, theta.size * ns * ns)))
    for start in range(0, N, chunk):
        sl = slice(start, start + chunk)
        t = theta
        h = _return_determinant(A0[sl], GF0[sl], GF1[sl], D, radius * np.exp(1j * t))
        for _ in range(40):
            with np.errstate(divide="ignore", invalid="ignore"):
                step = np.nan_to_num(np.angle(h[:, 1:] / h[:, :-1]))
            wide = np.nonzero(np.max(np.abs(step), axis=0) > math.pi / 4)[0]
            if wide.size == 0:
                break
            mid = 0.5 * (t[wide] + t[wide + 1])
            hm = _return_determinant(A0[sl], GF0[sl], GF1[sl], D, radius * np.exp(1j * mid))
            order = np.argsort(np.concatenate([t, mid]), kind="stable")
            t = np.concatenate([t, mid])[order]
            h = np.concatenate([h, hm], axis=1)[:, order]
        with np.errstate(divide="ignore", invalid="ignore"):
            turns = np.sum(np.nan_to_num(np.angle(h[:, 1:] / h[:, :-1])), axis=1) / math.pi   # wind(h) / (2 pi)
        on_circle = np.any(h == 0, axis=1)              # a pole on the circle itself: not inside
        counts[sl] = np.where(on_circle, np.maximum(ns - np.rint(turns).astype(int), 1), ns - np.rint(turns).astype(int))
    return counts


@functools.lru_cache(maxsize=1024)
def _sampled_plant(matrices: tuple, Ts: float, delay: float = 0.0) -> control.StateSpace:
    """The plant sampled by zero-order hold at ``Ts``, shared by every controller and method checked on it
    (with a transport delay ``delay`` [s]: :func:`sample_with_input_delay`)."""
    A, B, C, D = (np.frombuffer(data, dtype=float).reshape(shape) for data, shape in matrices)
    if delay > 0.0:
        return sample_with_input_delay(control.ss(A, B, C, D), Ts, delay)
    return control.sample_system(control.ss(A, B, C, D), Ts, method="zoh")


class SampledLoop:
    """The linear pieces of one sampled loop at an operating point, for any period.

    Parameters
    ----------
    plant : control.StateSpace
        Continuous plant linearised at the point: input ``u``, outputs ``x1, x2, x3``.
    controller, gains, model
        The registered controller, its :class:`~ehss_design.design.registry.ControllerGains`
        and the :class:`~ehss_design.design.registry.NominalModel` it knows.
    method : {"zoh", "tustin", "euler"}
    transport_delay : float
        Delay [s] of the command before the plant's input (``[valve] transport_delay``), discretised exactly
        with the plant (:func:`sample_with_input_delay`; ``plant`` is then the plant without the delay).
    """

    def __init__(self, plant, controller, gains, model, method: str = "zoh", transport_delay: float = 0.0):
        if np.any(np.asarray(plant.D) != 0):
            raise InputError("plant", "D != 0", "the sampled loop needs a plant without feedthrough from u")
        self.plant = _balanced(plant)
        self._plant_key = tuple((np.ascontiguousarray(m, dtype=float).tobytes(), np.shape(m))
                                for m in (self.plant.A, self.plant.B, self.plant.C, self.plant.D))
        self.controller = registry.get(controller)
        self.gains = gains
        self.model = registry.NominalModel(*model)
        self.method = method
        self.transport_delay = float(transport_delay)
        if not (math.isfinite(self.transport_delay) and self.transport_delay >= 0.0):
            raise InputError("transport_delay", transport_delay, "must be a finite delay >= 0 s")
        self._cache = {}

    def _long_delay(self, Ts):
        """The plant's ``(Phi, Gamma0, Gamma1, C, d, tau')`` at ``Ts`` when its delay needs more than
        :data:`MAX_SHIFT_STATES` shift states, else None (the loop is then checked on its whole state space)."""
        if self.transport_delay <= 0.0:
            return None
        d, fraction = split_delay(self.transport_delay, Ts)
        if d + (fraction > 0.0) <= MAX_SHIFT_STATES:
            return None
        key = ("long", float(Ts))
        if key not in self._cache:
            Phi, Gamma0, Gamma1, d, fraction = zoh_with_input_delay(np.asarray(self.plant.A), np.asarray(self.plant.B),
                                                                    Ts, self.transport_delay)
            self._cache[key] = (Phi, Gamma0, Gamma1, np.asarray(self.plant.C, dtype=float), d, fraction)
        return self._cache[key]

    def _long_loop(self, Ts, long):
        """``A0, G0, G1, F`` of :func:`unstable_pole_count` for the loop ``[x_plant; z]`` with the long delay."""
        Phi, Gamma0, Gamma1, C, d, fraction = long
        Ak, Bk, Ck, Dk = self.matrices_controller(Ts)
        n, nz = Phi.shape[0], Ak.shape[0]
        A0 = np.block([[Phi, np.zeros((n, nz))], [Bk @ C, Ak]])
        G0, G1 = np.concatenate([Gamma0, np.zeros(nz)]), np.concatenate([Gamma1, np.zeros(nz)])
        F = np.concatenate([(Dk @ C)[0], Ck[0]])
        return A0, G0, G1, F, d

    def matrices_controller(self, Ts):
        """``(Ak, Bk, Ck, Dk)``: the controller from ``y`` to ``u`` with its own ``u`` fed back (as :meth:`matrices`)."""
        dc = self.discrete_controller(Ts)
        Bdy, Bdu = dc.Bd[:, :3], dc.Bd[:, -1:]
        Cu, Duy = dc.C[:1], dc.D[:1, :3]
        return dc.Ad + Bdu @ Cu, Bdy + Bdu @ Duy, Cu, Duy

    def discrete_controller(self, Ts) -> discrete.DiscreteController:
        """:func:`ehss_design.design.discrete.discretize` of the controller at ``Ts`` (cached)."""
        return self._pieces(Ts)[1]

    def _pieces(self, Ts):
        Ts = float(Ts)
        if Ts not in self._cache:
            P = _sampled_plant(self._plant_key, Ts, self.transport_delay) if self._long_delay(Ts) is None else None
            dc = discrete.discretize_with_gains(self.controller, self.gains, self.model, Ts, self.method)
            if not dc.linear:
                raise InputError("controller", self.controller.name, "is not linear: no sampled-data check")
            self._cache[Ts] = (P, dc)
        return self._cache[Ts]

    def matrices(self, Ts):
        """``(Ap, Bp, Cp), (Ak, Bk, Ck, Dk)``: sampled plant, and the controller from ``y`` to ``u`` with its own ``u`` fed back."""
        P, dc = self._pieces(Ts)
        if P is None:        # a long delay: its whole state space, built on demand (the checks do not need it)
            P = _sampled_plant(self._plant_key, float(Ts), self.transport_delay)
        Ad, Bd, C, D = dc.Ad, dc.Bd, dc.C, dc.D
        Bdy, Bdu = Bd[:, :3], Bd[:, -1:]
        Cu, Duy = C[:1], D[:1, :3]
        Ak = Ad + Bdu @ Cu
        Bk = Bdy + Bdu @ Duy
        return (np.asarray(P.A), np.asarray(P.B), np.asarray(P.C)), (Ak, Bk, Cu, Duy)

    def closed(self, Ts) -> np.ndarray:
        """State matrix of the sampled closed loop ``[x_plant; z][k+1]``."""
        (Ap, Bp, Cp), (Ak, Bk, Ck, Dk) = self.matrices(Ts)
        top = np.hstack([Ap + Bp @ Dk @ Cp, Bp @ Ck])
        bottom = np.hstack([Bk @ Cp, Ak])
        return np.vstack([top, bottom])

    def loop(self, Ts) -> control.StateSpace:
        """``L_d = -K_d P_d`` broken at the plant input (``dt = Ts``)."""
        (Ap, Bp, Cp), (Ak, Bk, Ck, Dk) = self.matrices(Ts)
        n, m = Ap.shape[0], Ak.shape[0]
        A = np.block([[Ap, np.zeros((n, m))], [Bk @ Cp, Ak]])
        B = np.vstack([Bp, np.zeros((m, 1))])
        C = -np.hstack([Dk @ Cp, Ck])
        return control.ss(A, B, C, np.zeros((1, 1)), Ts)

    def radius(self, Ts) -> float:
        """Spectral radius of the sampled closed loop (< 1: stable).

        With a transport delay of more than :data:`MAX_SHIFT_STATES` samples the
        stability is decided by the argument principle (:func:`unstable_pole_count`):
        an unstable loop gives ``1 +`` its number of poles on or outside the unit
        circle, a stable one the smallest circle radius found with every pole
        inside (:data:`LONG_DELAY_RADIUS_STEPS` bisections in ``log(-log |z|)``: an
        upper bound on the spectral radius ``r``, within about 1 % of ``1 - r``).
        """
        long = self._long_delay(Ts)
        if long is None:
            return float(np.max(np.abs(np.linalg.eigvals(self.closed(Ts)))))
        key = ("radius", float(Ts))
        if key not in self._cache:
            A0, G0, G1, F, d = self._long_loop(Ts, long)
            count = int(unstable_pole_count(A0[None], G0[None], G1[None], F[None], d)[0])
            if count:
                value = 1.0 + count
            else:       # circles r = exp(-e^u), -ln r from 1e-15 to 30 / (d + 1) (z^-d stays below e^30)
                def inside(u):
                    return unstable_pole_count(A0[None], G0[None], G1[None], F[None], d, math.exp(-math.exp(u)))[0] == 0

                fine, coarse = math.log(1e-15), math.log(30.0 / (d + 1))
                if inside(coarse):
                    fine = coarse
                else:
                    for _ in range(LONG_DELAY_RADIUS_STEPS):
                        mid = 0.5 * (fine + coarse)
                        if inside(mid):
                            fine = mid
                        else:
                            coarse = mid
                value = math.exp(-math.exp(fine))
            self._cache[key] = value
        return self._cache[key]

    def phase_margin(self, Ts) -> float:
        """Phase margin [deg] of the sampled loop (nan when the sampled closed loop is unstable)."""
        if self.radius(Ts) >= 1.0:
            return math.nan
        long = self._long_delay(Ts)
        if long is None:
            return sampled_phase_margin(self.loop(Ts))
        Phi, Gamma0, Gamma1, C, d, fraction = long
        Ak, Bk, Ck, Dk = self.matrices_controller(Ts)
        n, nz, Ts = Phi.shape[0], Ak.shape[0], float(Ts)

        def L(w):     # -K(z) P(z), P(z) = z^-d C (z I - Phi)^-1 (Gamma0 + Gamma1 / z), on small matrices
            z = np.exp(1j * np.atleast_1d(w) * Ts)
            x = np.linalg.solve(z[:, None, None] * np.eye(n) - Phi[None],
                                (Gamma0[None] + Gamma1[None] / z[:, None])[:, :, None])[:, :, 0]
            y = (x @ C.T) * (z ** (-float(d)))[:, None]                                   # (K, 3)
            if nz:
                q = np.linalg.solve(z[:, None, None] * np.eye(nz) - Ak[None], (y @ Bk.T)[:, :, None])[:, :, 0]
                return -(q @ Ck[0] + y @ Dk[0])
            return -(y @ Dk[0])

        return sampled_phase_margin_of(L, Ts)


def sampled_loop(design, controller, op, method: str = "zoh") -> SampledLoop:
    """The :class:`SampledLoop` of ``controller`` of ``design`` at the operating point ``op``.

    The plant is linearised without the transport delay's Pade states; the
    delay ``[valve] transport_delay`` is discretised exactly with it
    (:func:`sample_with_input_delay`)."""
    c = registry.get(controller)
    delay = design.actuator.transport_delay
    names = dataclasses.replace(design.actuator, transport_delay=0.0).loop_state_names if delay else \
        design.actuator.loop_state_names
    xp = [op.states[f"plant_{name}"] for name in names]   # the sensors' states too
    psys = design_plant_system(design, transport_delay=False)
    ratio = 0.0 if design.actuator.is_paper else 1e-9   # an actuator's neutral pressure level (see closed_loop)
    lin = linearize_scaled(psys, xp, [op.control, op.load_force], min_frequency_ratio=ratio)
    outputs = list(psys.output_labels)
    rows = [outputs.index(n) for n in registry.MEASUREMENTS]
    plant = control.ss(lin.A, lin.B[:, :1], lin.C[rows], lin.D[rows][:, :1])
    if not design.actuator.is_paper:   # e.g. a two-chamber cylinder's pressure level, unreachable at rest
        plant = controllable_part(plant)
    return SampledLoop(plant, c, design.gains(c), design.nominal_model, method, transport_delay=delay)


@dataclasses.dataclass(frozen=True)
class SamplingCheck(Result):
    """Closed-loop stability and phase margin with the controller sampled at ``Ts`` by one method.

    Attributes
    ----------
    method : {"euler", "foh", "tustin", "zoh"}
    periods : numpy.ndarray
        ``Ts`` grid [s] (it stops a few points past the first instability).
    spectral_radius : numpy.ndarray
        Largest ``|z|`` of the sampled closed loop per ``Ts`` (< 1: stable).
    phase_margin_deg : numpy.ndarray
        Phase margin of the sampled loop per ``Ts`` (nan where unstable or past
        the first period below the required margin).
    max_stable_period_s : float
        Longest ``Ts`` such that the loop is stable at every grid period up to it (bisection-refined).
    min_phase_margin_deg : float
        The required phase margin [deg].
    max_period_for_phase_margin_s : float or None
        Longest ``Ts`` keeping PM >= ``min_phase_margin_deg`` (None when the
        continuous loop or the shortest period does not meet it).
    limited_by_grid : bool
        Stable up to the longest grid period: ``max_stable_period_s`` is a lower bound.
    """

    method: str
    periods: np.ndarray
    spectral_radius: np.ndarray
    phase_margin_deg: np.ndarray
    max_stable_period_s: float
    min_phase_margin_deg: float
    max_period_for_phase_margin_s: object
    limited_by_grid: bool

    def __post_init__(self):
        vector_fields(self, "periods", "spectral_radius", "phase_margin_deg")


def log_bisect(ok, lo, hi, rtol=BISECTION_RTOL) -> tuple:
    """``(lo, hi)`` within ``rtol`` of each other around the largest value with ``ok``, given ``ok(lo)`` and
    not ``ok(hi)`` (bisection in the logarithm: periods and time constants span decades)."""
    while hi / lo > 1 + rtol:
        mid = math.sqrt(lo * hi)
        if ok(mid):
            lo = mid
        else:
            hi = mid
    return lo, hi


@on_one_blas_thread
def sampling_check(sampled: SampledLoop, min_phase_margin_deg: float = 30.0, continuous_pm=None
                   ) -> SamplingCheck:
    """Stability and phase margin of the sampled loop over the ``Ts`` grid, refined by bisection.

    The grid is scanned from the shortest period up; the longest stable ``Ts`` is
    bisected between the last stable and the first unstable grid period (a
    stable window beyond a first instability is not reported). The scan stops
    three points past the first instability.
    """
    periods = np.logspace(math.log10(PERIOD_RANGE[0]), math.log10(PERIOD_RANGE[1]), PERIOD_POINTS)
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
        max_stable = log_bisect(lambda Ts: sampled.radius(Ts) < 1.0, periods[first_bad - 1], periods[first_bad])[0]
    if (continuous_pm is not None and not continuous_pm >= min_phase_margin_deg) or first_low == 0:
        max_pm = None
    elif first_low is None:
        max_pm = float(periods[-1])
    else:
        max_pm = log_bisect(meets, periods[first_low - 1], periods[first_low])[0]
    return SamplingCheck(
        method=sampled.method, periods=[float(p) for p in periods], spectral_radius=radius, phase_margin_deg=pms,
        max_stable_period_s=float(max_stable), min_phase_margin_deg=float(min_phase_margin_deg),
        max_period_for_phase_margin_s=max_pm, limited_by_grid=first_bad is None,
    )


# ----------------------------------------------------------------------------- over the operating envelope

#: Computation delay of the sampled controller by default [samples]: it reads ``y_k``, computes ``u_k``
#: and writes it when the computation ends, at the next sample (read-compute-write timing).
DEFAULT_DELAY = 1


class EnvelopeSampled:
    """The sampled loops of one controller at every point of an operating envelope, vectorised.

    At each point the plant linearised there (:class:`~ehss_design.analysis.envelope.EnvelopeLoops`)
    is sampled exactly for the held command (zero-order hold, the matrix
    exponential of ``[[A, B], [0, 0]] Ts`` in scaled states); the controller is
    the one discrete controller of :mod:`ehss_design.design.discrete` (its
    ``Ad, Bd`` by the same formulas). With a computation delay of ``d``
    samples the command computed from ``y_k`` reaches the valve at sample
    ``k + d``: ``d`` more states hold the commands on their way
    (``w_1[k+1] = u_k``, ``w_{i+1}[k+1] = w_i[k]``, the valve gets ``w_d``); the
    controller's state update keeps its own command ``u_k``, as the exported
    code does.

    With a valve transport delay ``tau_d`` (``[valve] transport_delay``) the plant
    is the envelope's linearisation without the delay's Pade states
    (:attr:`OperatingEnvelope.undelayed
    <ehss_design.analysis.envelope.OperatingEnvelope.undelayed>`), sampled
    exactly with the whole input delay ``d Ts + tau_d`` (:func:`zoh_with_input_delay`,
    :func:`delayed_plant_matrices`): the computation delay's ``d`` samples and the
    valve's delay in one chain of shift states. Without it the code is the
    one above, unchanged.
    """

    def __init__(self, loops, method: str = "zoh"):
        if method not in METHODS:
            raise InputError("method", method, f"must be one of {', '.join(METHODS)}")
        self.loops = loops
        self.method = method
        env = loops.envelope
        scale = np.asarray(env.state_scales, dtype=float)   # states in natural sizes: an accurate matrix exponential
        self._A = env.A * scale[None, None, :] / scale[None, :, None]
        self._B = env.B / scale[None, :]
        self._C = env.C * scale[None, None, :]
        self.transport_delay = float(getattr(env, "transport_delay", 0.0) or 0.0)
        if self.transport_delay > 0.0:   # the plant without the Pade states, in the envelope's scaled states
            self._A0, self._B0, self._C0 = (np.asarray(M, dtype=float) for M in env.undelayed)
        self._plant_cache = {}
        self._radii = {}

    def _plant(self, Ts, index):
        key = (float(Ts), None if index is None else tuple(index))
        if key not in self._plant_cache:
            idx = slice(None) if index is None else np.asarray(index)
            A, B = self._A[idx], self._B[idx]
            N, n = A.shape[0], A.shape[1]
            block = np.zeros((N, n + 1, n + 1))
            block[:, :n, :n] = A * Ts
            block[:, :n, n] = B * Ts
            phi = stacked_expm(block)
            if len(self._plant_cache) > 64:
                self._plant_cache.clear()
            self._plant_cache[key] = (phi[:, :n, :n], phi[:, :n, n:], self._C[idx])
        return self._plant_cache[key]

    def _delayed_plant(self, Ts, delay, index):
        """The sampled plant with the computation delay and the transport delay as one discrete system per point
        (:func:`delayed_plant_matrices`): ``(A (N, n + m, n + m), B (N, n + m, 1), C (N, 3, n + m))``."""
        key = ("delayed", float(Ts), None if index is None else tuple(index))
        if key not in self._plant_cache:
            idx = slice(None) if index is None else np.asarray(index)
            if len(self._plant_cache) > 64:
                self._plant_cache.clear()
            self._plant_cache[key] = zoh_with_input_delay(self._A0[idx], self._B0[idx], Ts, self.transport_delay)
        Phi, Gamma0, Gamma1, d, fraction = self._plant_cache[key]
        C = self._C0[slice(None) if index is None else np.asarray(index)]
        return delayed_plant_matrices(Phi, Gamma0, Gamma1, C, d + int(delay), fraction)

    def _controller(self, Ts):
        lin = self.loops.linear
        Ad, Bd, C, D, _ = discrete.stored_state_matrices(lin, float(Ts), self.method)
        ny = len(registry.MEASUREMENTS)
        Bdy, Bdu = Bd[:, :ny], Bd[:, -1:]
        Cu, Duy = C[:1], D[:1, :ny]
        return Ad + Bdu @ Cu, Bdy + Bdu @ Duy, Cu, Duy

    def closed(self, Ts, delay: int = 0, index=None) -> np.ndarray:
        """State matrices of the sampled closed loops per point, ``(N, n, n)``: ``[x_plant; z; w_1..w_d]``
        (with a transport delay ``[x_plant; w_1..w_m; z]``, the commands of the whole delay)."""
        if self.transport_delay > 0.0:
            Ap, Bp, Cp = self._delayed_plant(Ts, delay, index)
            delay = 0                                 # in the plant's shift states now
        else:
            Ap, Bp, Cp = self._plant(Ts, index)
        Ak, Bk, Ck, Dk = self._controller(Ts)
        N, nz = Ap.shape[0], Ak.shape[0]
        BkC, DkC = Bk[None] @ Cp, Dk[None] @ Cp
        Akb, Ckb = np.broadcast_to(Ak, (N, nz, nz)), np.broadcast_to(Ck, (N, 1, nz))
        if delay == 0:
            top = np.concatenate([Ap + Bp @ DkC, Bp @ Ckb], axis=2)
            return np.concatenate([top, np.concatenate([BkC, Akb], axis=2)], axis=1)
        npl = Ap.shape[1]
        n = npl + nz + delay
        M = np.zeros((N, n, n))
        M[:, :npl, :npl] = Ap
        M[:, :npl, n - 1:] = Bp                       # the valve gets the oldest command w_d
        M[:, npl:npl + nz, :npl] = BkC
        M[:, npl:npl + nz, npl:npl + nz] = Akb
        M[:, npl + nz:npl + nz + 1, :npl] = DkC       # w_1 <- u_k = Ck z_k + Dk y_k
        M[:, npl + nz:npl + nz + 1, npl:npl + nz] = Ckb
        for i in range(1, delay):
            M[:, npl + nz + i, npl + nz + i - 1] = 1.0
        return M

    def _long_radii(self, Ts, delay, index):
        """With more than :data:`MAX_SHIFT_STATES` shift states: ``1 +`` the number of unstable poles per point
        (:func:`unstable_pole_count`), 0 for a stable loop; None for a shorter chain."""
        d, fraction = split_delay(self.transport_delay, Ts)
        if d + int(delay) + (fraction > 0.0) <= MAX_SHIFT_STATES:
            return None
        key = ("delayed", float(Ts), None if index is None else tuple(index))
        if key not in self._plant_cache:
            self._delayed_plant(Ts, 0, index)
        Phi, Gamma0, Gamma1, d, fraction = self._plant_cache[key]
        C = self._C0[slice(None) if index is None else np.asarray(index)]
        Ak, Bk, Ck, Dk = self._controller(Ts)
        N, n, nz = Phi.shape[0], Phi.shape[1], Ak.shape[0]
        A0 = np.zeros((N, n + nz, n + nz))
        A0[:, :n, :n] = Phi
        A0[:, n:, :n] = Bk[None] @ C
        A0[:, n:, n:] = Ak
        zeros = np.zeros((N, nz))
        F = np.concatenate([(Dk[None] @ C)[:, 0, :], np.broadcast_to(Ck[0], (N, nz))], axis=1)
        counts = unstable_pole_count(A0, np.concatenate([Gamma0, zeros], axis=1),
                                     np.concatenate([Gamma1, zeros], axis=1), F, d + int(delay))
        return np.where(counts > 0, 1.0 + counts, 0.0)

    def radii(self, Ts, delay: int = 0, index=None) -> np.ndarray:
        """Spectral radius of the sampled closed loop per point (< 1: stable).

        With a transport delay whose chain of shift states (with the computation
        delay) is longer than :data:`MAX_SHIFT_STATES`: ``1 +`` the number of
        unstable poles (:func:`unstable_pole_count`), 0 for a stable loop.
        """
        key = (float(Ts), int(delay), None if index is None else tuple(np.asarray(index).tolist()))
        if key not in self._radii:
            if len(self._radii) > 256:
                self._radii.clear()
            long = self._long_radii(Ts, delay, index) if self.transport_delay > 0.0 else None
            self._radii[key] = long if long is not None else \
                np.abs(np.linalg.eigvals(self.closed(Ts, delay, index))).max(axis=1)
        return self._radii[key]


@dataclasses.dataclass(frozen=True)
class EnvelopeLimit(Result):
    """The largest stable sampling period over a set of operating points, and where it is decided.

    Attributes
    ----------
    method : str
    delay_samples : int
    max_stable_period_s : float
        Largest ``Ts`` at which the sampled loop is stable at every point (0: none).
    worst_point : dict
        The point whose loop turns unstable first (largest spectral radius just
        above the limit): its entry of :attr:`OperatingEnvelope.points
        <ehss_design.analysis.envelope.OperatingEnvelope.points>` with ``index``.
    limited_by_grid : bool
        Stable up to the longest period checked (``PERIOD_RANGE[1]``).
    points : int
        Operating points checked.
    """

    method: str
    delay_samples: int
    max_stable_period_s: float
    worst_point: dict
    limited_by_grid: bool
    points: int


def _scan_limit(radius, index, start=None):
    """Largest ``Ts`` with ``max radius < 1`` over ``index``: ``(Ts, first unstable Ts or None)``.

    Without ``start``: scanned on the period grid from the shortest up, then bisected. With
    ``start`` (an unstable period): stepped down by factors of 1.25 until stable, then bisected.
    """
    if start is None:
        periods = np.logspace(math.log10(PERIOD_RANGE[0]), math.log10(PERIOD_RANGE[1]), PERIOD_POINTS)
        lo = None
        for Ts in periods:
            if radius(Ts, index).max() >= 1.0:
                hi = float(Ts)
                break
            lo = float(Ts)
        else:
            return float(periods[-1]), None
        if lo is None:
            return 0.0, hi
    else:
        hi = float(start)
        lo = hi / 1.25
        while radius(lo, index).max() >= 1.0:
            hi, lo = lo, lo / 1.25
            if lo < PERIOD_RANGE[0]:
                return 0.0, hi
    return log_bisect(lambda Ts: radius(Ts, index).max() < 1.0, lo, hi)


def envelope_limit(sampled: EnvelopeSampled, delay: int = 0, index=None, start=None, candidates: int = 6
                   ) -> EnvelopeLimit:
    """:class:`EnvelopeLimit` of ``sampled`` over the points ``index`` (default: all), with ``delay`` samples.

    The bisection runs on the few points with the largest spectral radius at
    the first unstable period (``candidates``), and the result is then
    checked at every point; a point found unstable there joins the
    candidates and the bisection is repeated, so the limit holds at every point.
    """
    env = sampled.loops.envelope
    every = np.arange(len(env.points)) if index is None else np.asarray(index)

    def radius(Ts, idx):
        return sampled.radii(Ts, delay, idx)

    if start is None:
        lo, hi = _scan_limit(radius, every)
    else:
        hi = float(start)
        while radius(hi, every).max() < 1.0 and hi < PERIOD_RANGE[1]:
            hi *= 2.0
        hi = min(hi, PERIOD_RANGE[1])
        if radius(hi, every).max() < 1.0:
            lo, hi = hi, None
        else:
            r = radius(hi, every)
            chosen = every[np.argsort(r)[::-1][:candidates]]
            while True:
                lo, hi_c = _scan_limit(radius, chosen, start=hi)
                bad = every[radius(lo, every) >= 1.0] if lo > 0 else np.zeros(0, dtype=int)
                if bad.size == 0:
                    hi = hi_c
                    break
                chosen = np.union1d(chosen, bad)
    if hi is None:
        return EnvelopeLimit(method=sampled.method, delay_samples=int(delay), max_stable_period_s=float(lo),
                             worst_point={}, limited_by_grid=True, points=int(every.size))
    r = radius(hi, every)
    worst = env.point(every[int(np.argmax(r))])
    return EnvelopeLimit(method=sampled.method, delay_samples=int(delay), max_stable_period_s=float(lo),
                         worst_point=worst, limited_by_grid=False, points=int(every.size))


@dataclasses.dataclass(frozen=True)
class SampledEnvelope(Result):
    """Largest stable sampling periods of one controller: at rest, over the envelope, and with the computation delay.

    Attributes
    ----------
    controller : str
    delay_samples : int
        The design's computation delay ``[analysis] computation_delay`` [samples].
    scenario : str or None
        The scenario whose points (with the points at rest) make the envelope; None: every scenario.
    methods : dict
        Method -> ``{"at_rest", "envelope", "envelope_with_delay"}`` (largest
        stable periods [s]: at rest under ``[analysis] load`` with both valve
        directions and no delay; over the envelope without delay; over the
        envelope with the delay), ``"at_rest_with_delay"``, and
        ``"worst_point"`` (of the envelope with the delay) and
        ``"worst_point_without_delay"``.
    points : int
        Operating points of the envelope.
    """

    controller: str
    delay_samples: int
    scenario: object
    methods: dict
    points: int

    def limit(self, method: str = "zoh") -> float:
        """The period the design may use with ``method``: the envelope's, with the delay [s]."""
        return self.methods[method]["envelope_with_delay"]


def _computation_delay(design) -> int:
    return int(design.table("analysis").get("computation_delay", DEFAULT_DELAY))


@on_one_blas_thread
def analyze_sampled(design, controller, methods=None, scenario=None, delay=None, envelope=None) -> SampledEnvelope:
    """:class:`SampledEnvelope` of ``controller`` of ``design`` (see :class:`EnvelopeSampled`).

    Parameters
    ----------
    design : Design
    controller : str or Controller
        A controller whose equations are linear.
    methods : sequence of str, optional
        Discretisation methods (default all of :data:`METHODS`).
    scenario : str, optional
        Only this scenario's points (and those at rest).
    delay : int, optional
        Computation delay [samples] (default the design's ``[analysis] computation_delay``).
    envelope : OperatingEnvelope, optional
    """
    c = registry.get(controller)
    delay = _computation_delay(design) if delay is None else int(delay)
    methods = tuple(METHODS) if methods is None else tuple(methods)
    if envelope is None:
        try:
            return _analyze_sampled_cached(design, c, methods, scenario, delay)
        except TypeError:            # an unhashable user definition
            pass
    return _analyze_sampled(design, c, methods, scenario, delay, envelope)


@functools.lru_cache(maxsize=64)
def _analyze_sampled_cached(design, c, methods, scenario, delay):
    return _analyze_sampled(design, c, methods, scenario, delay, None)


def _analyze_sampled(design, c, methods, scenario, delay, envelope):
    from ehss_design.analysis.envelope import EnvelopeLoops, operating_envelope

    env = operating_envelope(design) if envelope is None else envelope
    if scenario is not None:
        names = {s.name for s in design.scenarios}
        if scenario not in names:
            raise InputError("--scenario", scenario, f"not a scenario of the design ({', '.join(sorted(names))})")
        index = np.array([i for i, p in enumerate(env.points) if p["kind"] == "rest" or p["scenario"] == scenario])
    else:
        index = None
    try:
        loops = EnvelopeLoops(design, c, env)
    except registry.NotLinear:
        raise InputError("controller", c.name, "is not linear: no sampled-data check") from None
    out = {}
    for method in methods:
        s = EnvelopeSampled(loops, method)
        rest = envelope_limit(s, 0, env.rest)
        rest_delay = envelope_limit(s, delay, env.rest) if delay else rest
        start = rest.max_stable_period_s * (1 + 2 * BISECTION_RTOL) if rest.max_stable_period_s > 0 else None
        whole = envelope_limit(s, 0, index, start=start)
        if delay:
            start_d = rest_delay.max_stable_period_s * (1 + 2 * BISECTION_RTOL) if rest_delay.max_stable_period_s else None
            delayed = envelope_limit(s, delay, index, start=start_d)
        else:
            delayed = whole
        out[method] = {"at_rest": rest.max_stable_period_s, "envelope": whole.max_stable_period_s,
                       "envelope_with_delay": delayed.max_stable_period_s,
                       "at_rest_with_delay": rest_delay.max_stable_period_s,
                       "worst_point": delayed.worst_point, "worst_point_without_delay": whole.worst_point}
    return SampledEnvelope(controller=c.name, delay_samples=delay, scenario=scenario, methods=out,
                           points=int(len(env.points) if index is None else len(index)))
