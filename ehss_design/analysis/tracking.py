"""Error tracking of the CFO against the ESO: system type, steady-state errors, frequency response, noise.

The entry point of the observer-level analysis (issue 3). The pieces live in
focused modules and are re-exported here:

* :mod:`ehss_design.analysis.estimation`: the derived transfer functions
  (``E/F``, ``Fhat/F``, ``Fhat/N_i``) as :class:`control.TransferFunction`
  objects, the system type, static error constants, steady-state errors and
  the frequency response;
* :mod:`ehss_design.analysis.noise`: peak (H-infinity) and H2 noise gains;
* :mod:`ehss_design.analysis.time_domain`: the simulated confirmation.

:func:`analyze_observers` takes the observers' bandwidth and pattern, the plant
and the analysis frequency from a :class:`~ehss_design.design.Design` and
returns the numbers; comparing them with what the paper prints is the audit's
job (:mod:`ehss_design.studies`).
"""

import dataclasses
import math

import numpy as np
import sympy as sp

from ehss_design.analysis import estimation
from ehss_design.analysis.estimation import (
    ORDERS,
    R_1,
    R_2,
    SENSORS,
    FrequencyResponse,
    SymbolicTracking,
    derive_tracking,
    error_gain,
    error_poles,
    error_tf,
    estimate_tf,
    frequency_response,
    noise_tfs,
    phase_lag_deg,
    static_error_constants,
    steady_state_errors,
    system_type,
)
from ehss_design.analysis.noise import (
    SENSOR_BANDWIDTH,
    NoiseChannel,
    h2_norm,
    noise_analysis,
    peak_gain,
)
from ehss_design.analysis.time_domain import (
    CASES,
    DisturbanceProfile,
    TimeDomainCheck,
    lumped_profile,
    polynomial_profile,
    time_domain_checks,
)
from ehss_design.analysis.transfer import tf_dict
from ehss_design.design import observers
from ehss_design.design.observers import OBSERVERS, check_bandwidth, gain_values
from ehss_design.errors import InputError
from ehss_design.model.jerk_form import jerk_coefficients
from ehss_design.model.parameters import MAX_BANDWIDTH, MIN_BANDWIDTH, PlantParameters, check_range
from ehss_design.numerics import canonical_roots
from ehss_design.results import Result, attached, data_fields, jsonable, vector_fields
from ehss_design.threads import on_one_blas_thread

__all__ = [
    "ORDERS", "SENSORS", "R_1", "R_2", "SymbolicTracking", "derive_tracking", "error_tf", "estimate_tf",
    "MAX_SWEEP_BANDWIDTHS", "noise_tfs", "system_type", "static_error_constants", "steady_state_errors", "error_poles", "peak_gain",
    "h2_norm", "FrequencyResponse", "frequency_response", "error_gain", "phase_lag_deg", "NoiseChannel",
    "SENSOR_BANDWIDTH", "noise_analysis", "DisturbanceProfile", "polynomial_profile", "lumped_profile", "CASES",
    "TimeDomainCheck", "time_domain_checks", "ObserverTracking", "analyze_observer", "ObserverComparison",
    "analyze_observers", "BandwidthSweep", "bandwidth_dependence", "DEFAULT_SWEEP",
]

#: Default bandwidth grid of :func:`bandwidth_dependence` [rad/s].
DEFAULT_SWEEP = tuple(float(v) for v in np.geomspace(50.0, 5000.0, 25))
#: Most bandwidths of one :func:`bandwidth_dependence` (some 10 ms each: at most about half a minute).
MAX_SWEEP_BANDWIDTHS = 2000


def _settings(plant: PlantParameters, frequency: float, intensity, sensor_bandwidth: float, **extra) -> dict:
    return {**extra, "frequency": frequency, "sensor_bandwidth": sensor_bandwidth, "noise_intensity": intensity,
            "plant": plant.to_dict(), "R1_nominal": jerk_coefficients(plant).R1}


@dataclasses.dataclass(frozen=True)
class ObserverTracking(Result):
    """Tracking and noise analysis of one observer for numeric gains.

    Attributes
    ----------
    observer : str
    gains : CFOGains or ESOGains
    error_tf, estimate_tf : control.TransferFunction
        ``E/F`` and ``Fhat/F`` (``{"num", "den"}`` in :meth:`to_dict`).
    error_tf_symbolic, estimate_tf_symbolic : str
        The same, symbolic in the gains (sympy's ``sstr``).
    system_type : int
        Zeros of ``E/F`` at ``s = 0`` (key ``"type"`` in :meth:`to_dict`).
    static_error_constants : numpy.ndarray
        ``K_0..K_4`` of the loop ``G = Fhat/E`` (``inf`` where unbounded).
    steady_state_error : numpy.ndarray
        For ``f_u = t^k/k!``, ``k = 0..4`` (``inf`` where unbounded) [m/s^3].
    steady_state_error_symbolic : tuple of str
    poles, zeros : numpy.ndarray
        Of ``E/F`` [rad/s].
    frequency : float
        [rad/s] of the next two figures.
    error_gain_at_frequency : float
        ``|E(jw)/F(jw)|``.
    phase_lag_deg_at_frequency : float
        ``-arg Fhat(jw)/F(jw)`` [deg].
    noise : dict
        Sensor -> :class:`NoiseChannel`.
    time_domain : tuple of TimeDomainCheck
        Empty when not simulated.
    response : FrequencyResponse
        Bode data (not in :meth:`to_dict`).
    """

    observer: str
    gains: object
    error_tf: object
    estimate_tf: object
    error_tf_symbolic: str
    estimate_tf_symbolic: str
    system_type: int
    static_error_constants: np.ndarray
    steady_state_error: np.ndarray
    steady_state_error_symbolic: tuple
    poles: np.ndarray
    zeros: np.ndarray
    frequency: float
    error_gain_at_frequency: float
    phase_lag_deg_at_frequency: float
    noise: dict
    time_domain: tuple
    response: FrequencyResponse = attached()

    def __post_init__(self):
        vector_fields(self, "static_error_constants", "steady_state_error")

    def to_dict(self) -> dict:
        """JSON-safe dictionary, the transfer functions as numerator and denominator coefficients."""
        out = {f.name: getattr(self, f.name) for f in data_fields(self)}
        out["type"] = out.pop("system_type")
        out["error_tf"], out["estimate_tf"] = tf_dict(self.error_tf), tf_dict(self.estimate_tf)
        out["noise"] = {k: {"peak_gain": c.peak_gain, "peak_frequency": c.peak_frequency,
                            "high_frequency_gain": c.high_frequency_gain, "h2": c.h2_norm,
                            "intensity": c.intensity, "rms": c.rms, "rms_band_limited": c.rms_band_limited,
                            "sensor_bandwidth": c.sensor_bandwidth, "tf": tf_dict(c.tf)}
                        for k, c in self.noise.items()}
        return jsonable(out)


def analyze_observer(gains, frequency: float = math.pi, plant: PlantParameters = PlantParameters(),
                     intensity=None, sensor_bandwidth: float = SENSOR_BANDWIDTH,
                     simulate: bool = True) -> ObserverTracking:
    """Everything of :class:`ObserverTracking` for one observer's numeric gains.

    Parameters
    ----------
    gains : CFOGains or ESOGains
    frequency : float
        [rad/s] for the error gain and phase lag (default pi, both cases' disturbance frequency).
    plant : PlantParameters
        Nominal plant (``R1`` for the ``x2`` noise path, ``F`` for the Case profiles).
    intensity : float or dict, optional
        White-noise intensity per sensor (see :func:`noise_analysis`).
    sensor_bandwidth : float
        [rad/s] for the band-limited RMS.
    simulate : bool
        Run the time-domain checks (:func:`time_domain_checks`).
    """
    observer = estimation.observer_of(gains)
    w = estimation.check_frequency(frequency)
    estimation.require_stable(gains)
    derived = derive_tracking(observer)
    err, est = error_tf(gains), estimate_tf(gains)
    return ObserverTracking(
        observer=observer, gains=gains, error_tf=err, estimate_tf=est,
        error_tf_symbolic=sp.sstr(derived.error), estimate_tf_symbolic=sp.sstr(derived.estimate),
        system_type=system_type(gains), static_error_constants=static_error_constants(gains),
        steady_state_error=steady_state_errors(gains),
        steady_state_error_symbolic=tuple(sp.sstr(e) for e in derived.steady_state_errors),
        poles=canonical_roots(err.poles()), zeros=canonical_roots(err.zeros()),
        frequency=w, error_gain_at_frequency=error_gain(err, w), phase_lag_deg_at_frequency=phase_lag_deg(est, w),
        noise=noise_analysis(gains, plant, intensity, sensor_bandwidth),
        time_domain=time_domain_checks(gains, plant=plant) if simulate else (),
        response=frequency_response(gains),
    )


@dataclasses.dataclass(frozen=True)
class BandwidthSweep(Result):
    """Accuracy and noise figures of both observers against the bandwidth ``omega``.

    Attributes
    ----------
    bandwidth : numpy.ndarray
        ``omega`` [rad/s].
    pattern : str
    frequency : float
        [rad/s] of the error gain and phase lag.
    error_gain, phase_lag_deg : dict
        Observer -> array over ``bandwidth``.
    steady_state_error : dict
        Observer -> array ``(len(bandwidth), 5)`` for ``k = 0..4`` (``inf`` where unbounded).
    noise_peak_gain, noise_h2, noise_rms_band_limited : dict
        Observer -> sensor -> array over ``bandwidth``.
    settings : dict
    """

    bandwidth: np.ndarray
    pattern: str
    frequency: float
    error_gain: dict
    phase_lag_deg: dict
    steady_state_error: dict
    noise_peak_gain: dict
    noise_h2: dict
    noise_rms_band_limited: dict
    settings: dict


def _frequency(design, frequency):
    """The analysis frequency: the design's ``[analysis] frequency`` range (a frequency near 0 makes the
    CFO's error gain, of order (w/omega)^4, underflow to 0)."""
    return check_range("frequency", design.table("analysis")["frequency"] if frequency is None else frequency,
                       MIN_BANDWIDTH, MAX_BANDWIDTH, low_inclusive=True, unit="rad/s")


def bandwidth_dependence(design, bandwidths=None, frequency=None, *, intensity=None,
                         sensor_bandwidth: float = SENSOR_BANDWIDTH) -> BandwidthSweep:
    """Error gain, phase lag, steady-state errors and noise gains of both observers over ``omega``.

    Parameters
    ----------
    design : Design
        Its ``[observer] pattern``, plant and ``[analysis] frequency`` (the default of ``frequency``).
    bandwidths : array_like, optional
        Observer bandwidths [rad/s]; default :data:`DEFAULT_SWEEP` (25 log-spaced from 50 to 5000).
    frequency : float, optional
        [rad/s] of the error gain and phase lag.
    intensity, sensor_bandwidth
        As in :func:`analyze_observer`.
    """
    given = np.atleast_1d(np.asarray(DEFAULT_SWEEP if bandwidths is None else bandwidths, dtype=float))
    if given.size > MAX_SWEEP_BANDWIDTHS:
        raise InputError("bandwidths", f"{given.size} values", f"at most {MAX_SWEEP_BANDWIDTHS} bandwidths "
                         "(each costs two placements and two noise analyses, some 10 ms)")
    values = np.array([check_bandwidth(b) for b in given])
    if values.size == 0:
        raise InputError("bandwidths", bandwidths, "must not be empty")
    pattern, plant = design.pattern, design.plant
    w = _frequency(design, frequency)
    wc = check_bandwidth(sensor_bandwidth, "sensor_bandwidth")
    gain, lag, ess, peak, h2, band = {}, {}, {}, {}, {}, {}
    for observer in OBSERVERS:
        rows = []
        for omega in values:
            g = observers.design_gains(observer, omega, pattern)
            rows.append((error_gain(error_tf(g), w), phase_lag_deg(estimate_tf(g), w),
                         steady_state_errors(g), noise_analysis(g, plant, intensity, wc)))
        gain[observer] = np.array([r[0] for r in rows])
        lag[observer] = np.array([r[1] for r in rows])
        ess[observer] = np.array([r[2] for r in rows])
        sensors = list(rows[0][3])
        peak[observer] = {k: np.array([r[3][k].peak_gain for r in rows]) for k in sensors}
        h2[observer] = {k: np.array([r[3][k].h2_norm for r in rows]) for k in sensors}
        band[observer] = {k: np.array([r[3][k].rms_band_limited for r in rows]) for k in sensors}
    return BandwidthSweep(values, pattern, w, gain, lag, ess, peak, h2, band,
                          _settings(plant, w, intensity, wc, pattern=pattern))


@dataclasses.dataclass(frozen=True)
class ObserverComparison(Result):
    """The CFO against the ESO at one bandwidth and pattern: the numbers of the whole analysis.

    Attributes
    ----------
    settings : dict
        Bandwidth, pattern, frequency, plant, noise settings.
    cfo, eso : ObserverTracking
    doubling : dict
        Observer -> ``{"error_gain_ratio", "noise_peak_ratio", "from_bandwidth",
        "to_bandwidth"}``: the error gain at the frequency and the peak
        ``x1``-noise gain with the bandwidth doubled, relative to those before
        (Remark 1): from the bandwidth to twice it, or, when twice it is beyond
        :data:`~ehss_design.model.parameters.MAX_BANDWIDTH`, from half of it to it.
    peak_gain_ratio : dict
        Sensor -> ESO peak noise gain / CFO peak noise gain (sensors both use).
    largest_gain_ratio : float
        Largest ESO gain / largest CFO gain (``max(le_i) / max(l1, l2, l3, lambda)``).
    sweep : BandwidthSweep or None
        Bandwidth dependence, when computed.
    """

    settings: dict
    cfo: ObserverTracking
    eso: ObserverTracking
    doubling: dict
    peak_gain_ratio: dict
    largest_gain_ratio: float
    sweep: object = None

    def to_dict(self) -> dict:
        """JSON-safe dictionary of both observers' analyses and their comparison."""
        out = {"settings": self.settings, "cfo": self.cfo.to_dict(), "eso": self.eso.to_dict(),
               "doubling": self.doubling, "peak_gain_ratio": self.peak_gain_ratio,
               "largest_gain_ratio": self.largest_gain_ratio}
        if self.sweep is not None:
            out["sweep"] = self.sweep.to_dict()
        return jsonable(out)


@on_one_blas_thread
def analyze_observers(design, frequency=None, sweep=None, *, intensity=None,
                      sensor_bandwidth: float = SENSOR_BANDWIDTH, simulate: bool = True) -> ObserverComparison:
    """The CFO against the ESO, both placed on the design's ``[observer]`` pattern and bandwidth.

    Parameters
    ----------
    design : Design
        Observer bandwidth and pattern, plant, ``[analysis] frequency`` and ``bandwidth_sweep``.
    frequency : float, optional
        [rad/s] for the error gain and phase lag (default ``[analysis] frequency``, pi).
    sweep : bool or array_like, optional
        Bandwidths for :func:`bandwidth_dependence` (``True``: :data:`DEFAULT_SWEEP`;
        ``False``: none; default ``[analysis] bandwidth_sweep``).
    intensity : float or dict, optional
        White-noise intensity per sensor (default 1).
    sensor_bandwidth : float
        [rad/s] for the band-limited noise RMS.
    simulate : bool
        Run the time-domain confirmations.

    Returns
    -------
    ObserverComparison

    Examples
    --------
    >>> from ehss_design.design import Design
    >>> result = analyze_observers(Design.paper(), sweep=False, simulate=False)
    >>> result.cfo.system_type, result.eso.system_type
    (4, 1)
    """
    omega = check_bandwidth(design.observer_bandwidth)
    pattern, plant = design.pattern, design.plant
    w = _frequency(design, frequency)
    wc = check_bandwidth(sensor_bandwidth, "sensor_bandwidth")
    results = {o: analyze_observer(observers.design_observer_gains(design, o)[0], w, plant, intensity, wc, simulate)
               for o in OBSERVERS}
    doubling = {}
    for o in OBSERVERS:
        if 2 * omega <= MAX_BANDWIDTH:       # omega -> 2 omega; at the top of the range omega / 2 -> omega
            low, high = omega, 2 * omega
            g_high = observers.design_gains(o, high, pattern)
            gain_low, peak_low = results[o].error_gain_at_frequency, results[o].noise["x1"].peak_gain
            gain_high = error_gain(error_tf(g_high), w)
            peak_high = noise_analysis(g_high, plant, intensity, wc)["x1"].peak_gain
        else:
            low, high = omega / 2, omega
            g_low = observers.design_gains(o, low, pattern)
            gain_low = error_gain(error_tf(g_low), w)
            peak_low = noise_analysis(g_low, plant, intensity, wc)["x1"].peak_gain
            gain_high, peak_high = results[o].error_gain_at_frequency, results[o].noise["x1"].peak_gain
        doubling[o] = {"error_gain_ratio": gain_high / gain_low, "noise_peak_ratio": peak_high / peak_low,
                       "from_bandwidth": low, "to_bandwidth": high}
    cfo, eso = results["cfo"], results["eso"]
    ratios = {k: eso.noise[k].peak_gain / cfo.noise[k].peak_gain for k in eso.noise if k in cfo.noise}
    largest = max(gain_values(eso.gains).values()) / max(gain_values(cfo.gains).values())
    if sweep is None:
        sweep = bool(design.table("analysis")["bandwidth_sweep"])
    swept = None
    if sweep is not None and sweep is not False:
        swept = bandwidth_dependence(design, None if sweep is True else sweep, w, intensity=intensity,
                                     sensor_bandwidth=wc)
    settings = _settings(plant, w, intensity, wc, bandwidth=omega, pattern=pattern, simulate=simulate,
                         design=design.name)
    return ObserverComparison(settings, cfo, eso, doubling, ratios, float(largest), swept)
