"""Measurement noise through the observers: peak (H-infinity) and H2 gains to the disturbance estimate.

Sensor noise ``n_i`` on ``x_i`` reaches the estimate through ``Fhat/N_i``
(:func:`ehss_design.analysis.estimation.noise_tfs`). For white noise of
intensity ``S`` (``E[n(t) n(t+tau)] = S delta(tau)``) the RMS of the estimate is
``sqrt(S) ||Fhat/N||_2`` -- infinite when the sensor feeds the estimate
directly (the CFO) -- and, for the same noise through a first-order sensor
low-pass at ``sensor_bandwidth``, ``sqrt(S) ||Fhat/N * wc/(s + wc)||_2``.
"""

import dataclasses
import math

import control
import numpy as np
import scipy.optimize

from ehss_design.analysis import estimation
from ehss_design.analysis.transfer import (
    denominator,
    evaluate,
    feedthrough,
    make_tf,
    numerator,
    tf_dict,
)
from ehss_design.design.observers import check_bandwidth
from ehss_design.errors import InputError
from ehss_design.model.parameters import PlantParameters, parse_number
from ehss_design.results import Result, jsonable

__all__ = ["SENSOR_BANDWIDTH", "peak_gain", "h2_norm", "band_limited", "NoiseChannel", "noise_analysis"]

#: Default first-order sensor bandwidth for the band-limited RMS: 1 kHz [rad/s].
SENSOR_BANDWIDTH = 2 * math.pi * 1000.0


def peak_gain(tf, points: int = 4000):
    """H-infinity norm ``sup_w |G(jw)|`` of a stable SISO transfer function, and where.

    A dense logarithmic sweep over four decades either side of the poles and
    zeros, refined by bounded scalar maximisation around the best point;
    ``w = 0`` and ``w -> inf`` (the feedthrough) are included. python-control's
    ``norm(sys, "inf")`` needs slycot (not installed) or falls back to a
    Hamiltonian bisection that stops short of the supremum by up to ~2e-6
    relative here (``tests/test_tracking_noise.py`` compares the two).

    Returns
    -------
    gain : float
    frequency : float
        ``w`` [rad/s] of the peak; ``math.inf`` when the supremum is the
        high-frequency limit, 0 when it is the DC gain.
    """
    lo, hi = estimation.frequency_span(tf)
    w = np.geomspace(lo, hi, points)
    mag = np.abs(evaluate(tf, 1j * w))
    i = int(np.argmax(mag))
    dc = abs(evaluate(tf, 0.0)) if denominator(tf)[-1] != 0 else math.inf
    top = abs(feedthrough(tf))
    best_w, best = w[i], mag[i]
    if 0 < i < points - 1:
        res = scipy.optimize.minimize_scalar(lambda x: -abs(evaluate(tf, 1j * 10 ** x)),
                                             bounds=(math.log10(w[i - 1]), math.log10(w[i + 1])),
                                             method="bounded", options={"xatol": 1e-12})
        if -res.fun > best:
            best_w, best = 10 ** res.x, -res.fun
    if top >= best * (1 - 1e-12):
        return float(top), math.inf
    if dc >= best * (1 - 1e-12):
        return float(dc), 0.0
    return float(best), float(best_w)


def h2_norm(tf) -> float:
    """H2 norm ``sqrt(1/(2 pi) int |G(jw)|^2 dw)`` of a stable SISO transfer function: :func:`control.norm` ``(sys, 2)``.

    ``math.inf`` when ``G`` has a feedthrough (white noise passes unfiltered).
    ``control.norm`` is applied in scaled frequency ``s = w0 sigma`` (``w0`` the
    geometric mean of the pole magnitudes) and scaled gain, ``||G||_2 = g
    sqrt(w0) ||G_n||_2``: on the unscaled polynomials of a 5000 rad/s observer
    its Lyapunov solve loses ~1e-8 relative.
    """
    if feedthrough(tf) != 0.0:
        return math.inf
    num, den = numerator(tf), denominator(tf)
    n = len(den) - 1
    if not np.all(np.asarray(tf.poles()).real < 0):
        raise InputError("transfer function", tf_dict(tf), "is not asymptotically stable")
    w0 = abs(den[-1] / den[0]) ** (1.0 / n) if den[-1] != 0 else 1.0
    den_n = den * w0 ** np.arange(n, -1, -1)
    num_n = num * w0 ** np.arange(len(num) - 1, -1, -1)
    num_n, den_n = num_n / den_n[0], den_n / den_n[0]
    g = float(np.max(np.abs(num_n)))
    if g == 0:
        return 0.0
    scaled = control.tf(num_n / g, den_n)
    return float(g * math.sqrt(w0) * control.norm(scaled, 2, print_warning=False))


def band_limited(tf, bandwidth: float) -> control.TransferFunction:
    """``G(s) * wc/(s + wc)``: sensor noise as white noise through a first-order low-pass at ``wc`` [rad/s]."""
    return make_tf(np.polymul(numerator(tf), [bandwidth]), np.polymul(denominator(tf), [1.0, bandwidth]),
                   normalise=False)


@dataclasses.dataclass(frozen=True)
class NoiseChannel(Result):
    """Measurement noise on one sensor and its effect on the disturbance estimate.

    Attributes
    ----------
    sensor : str
        ``"x1"``, ``"x2"`` or ``"x3"``.
    tf : control.TransferFunction
        ``Fhat(s)/N(s)`` (``{"num", "den"}`` in :meth:`to_dict`).
    peak_gain : float
        ``sup_w |Fhat/N (jw)|`` [(m/s^3) per sensor unit].
    peak_frequency : float
        Where it is reached [rad/s] (``inf``: the high-frequency limit).
    high_frequency_gain : float
        ``lim_{w->inf} |Fhat/N|``: nonzero when the sensor feeds the estimate directly.
    h2_norm : float
        ``||Fhat/N||_2``; ``inf`` with feedthrough.
    intensity : float
        White-noise intensity ``S``.
    rms : float
        ``sqrt(S) ||Fhat/N||_2``.
    sensor_bandwidth : float
        Cut-off [rad/s] of the first-order low-pass of the band-limited figure.
    rms_band_limited : float
        RMS of the estimate for the same noise low-pass filtered at ``sensor_bandwidth``.
    """

    sensor: str
    tf: control.TransferFunction
    peak_gain: float
    peak_frequency: float
    high_frequency_gain: float
    h2_norm: float
    intensity: float
    rms: float
    sensor_bandwidth: float
    rms_band_limited: float

    def to_dict(self) -> dict:
        """JSON-safe dictionary, the transfer function as numerator and denominator coefficients."""
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        out["tf"] = tf_dict(self.tf)
        return jsonable(out)


def _intensities(intensity, sensors) -> dict:
    if intensity is None:
        intensity = {}
    if isinstance(intensity, (int, float)) and not isinstance(intensity, bool):
        intensity = {k: intensity for k in sensors}
    if not isinstance(intensity, dict):
        raise InputError("intensity", intensity, "must be a number or a mapping sensor -> number")
    for key in intensity:
        if key not in estimation.SENSORS:
            raise InputError("intensity", key, f"unknown sensor (known: {', '.join(estimation.SENSORS)})")
    out = {}
    for k in sensors:
        v = parse_number(f"intensity {k}", intensity.get(k, 1.0))
        if not (math.isfinite(v) and v >= 0):
            raise InputError(f"intensity {k}", v, "must be finite and >= 0")
        out[k] = v
    return out


def noise_analysis(gains, plant: PlantParameters = PlantParameters(), intensity=None,
                   sensor_bandwidth: float = SENSOR_BANDWIDTH) -> dict:
    """Peak (H-infinity) and H2 gains from each sensor's noise to ``fhat_u``.

    Parameters
    ----------
    gains : CFOGains or ESOGains
    plant : PlantParameters
        Fixes the nominal ``R1`` of ``f_k = R1 x2``.
    intensity : float or dict, optional
        White-noise intensity per sensor (two-sided spectral density ``S``
        [unit^2/Hz]); default 1 for each, so the RMS figures are the H2 norms.
    sensor_bandwidth : float
        Cut-off [rad/s] of the first-order low-pass for ``rms_band_limited``.

    Returns
    -------
    dict
        Sensor name -> :class:`NoiseChannel`.
    """
    estimation.require_stable(gains)
    wc = check_bandwidth(sensor_bandwidth, "sensor_bandwidth")
    tfs = estimation.noise_tfs(gains, plant)
    dens = _intensities(intensity, list(tfs))
    out = {}
    for name, tf in tfs.items():
        peak, where = peak_gain(tf)
        norm = h2_norm(tf)
        root = math.sqrt(dens[name])
        out[name] = NoiseChannel(name, tf, peak, where, abs(feedthrough(tf)), norm, dens[name],
                                 root * norm if dens[name] > 0 else 0.0, wc,
                                 root * h2_norm(band_limited(tf, wc)))
    return out
