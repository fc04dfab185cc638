"""Reference trajectories: S-curve optimality and bounds, derivative consistency, smoothness, serialisation."""

import json
import math

import numpy as np
import pytest
import sympy as sp
from hypothesis import HealthCheck, given, settings, strategies as st

from ehss_design.errors import InputError
from ehss_design.model import trajectories as tr
from ehss_design.model.trajectories import Trajectory, point_to_point, points, ramp, sequence, smooth_step

SETTINGS = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def log_uniform(lo, hi):
    return st.floats(math.log10(lo), math.log10(hi)).map(lambda e: 10.0**e)


positions = st.floats(-1.0, 1.0)
distances = st.one_of(log_uniform(1e-6, 2.0), log_uniform(1e-6, 2.0).map(lambda d: -d))
velocities = log_uniform(1e-3, 10.0)
accelerations = log_uniform(1e-2, 1e3)
jerks = log_uniform(1e-1, 1e5)


def expected_time(d, v, a, j):
    """Minimum rest-to-rest time [s] under |v|, |a|, |j| bounds, case by case (independent of the module)."""
    if v * j >= a * a and d >= v * (v / a + a / j):
        return d / v + v / a + a / j  # all seven phases
    if v * j < a * a and d >= 2.0 * v * math.sqrt(v / j):
        return d / v + 2.0 * math.sqrt(v / j)  # velocity reached, acceleration not
    if d >= 2.0 * a**3 / j**2:
        return a / j + math.sqrt((a / j) ** 2 + 4.0 * d / a)  # acceleration reached, no cruise
    return 4.0 * (d / (2.0 * j)) ** (1.0 / 3.0)  # jerk phases only


def left_limits(traj, k, orders=5):
    """Derivatives 0..orders-1 of polynomial k-1 at its right end (the left limit at breakpoint k), via numpy."""
    poly = np.polynomial.Polynomial(traj.coefficients[k - 1])
    length = traj.lengths[k - 1]
    return np.array([poly.deriv(r)(length) if r else poly(length) for r in range(orders)])


def right_values(traj, k, orders=5):
    poly = np.polynomial.Polynomial(traj.coefficients[k])
    return np.array([poly.deriv(r)(0.0) if r else poly(0.0) for r in range(orders)])


def assert_within(actual, desired, atol):
    actual, desired, atol = np.asarray(actual), np.asarray(desired), np.asarray(atol)
    assert np.all(np.abs(actual - desired) <= atol), (actual, desired, atol)


def gauss_integrals(traj, row, per_segment=6):
    """Grid (breakpoints included) and cumulative integral of ``row`` on it, 5-point Gauss-Legendre per cell."""
    bps = np.array(traj.breakpoints)
    span = max(traj.duration, 1e-3)
    cells = [np.linspace(bps[0] - 0.1 * span, bps[0], per_segment + 1)[:-1]]
    for b0, b1 in zip(bps[:-1], bps[1:]):
        cells.append(np.linspace(b0, b1, per_segment + 1)[:-1])
    cells.append(np.linspace(bps[-1], bps[-1] + 0.2 * span, per_segment + 1))
    grid = np.concatenate(cells)
    nodes, weights = np.polynomial.legendre.leggauss(5)
    lo, hi = grid[:-1], grid[1:]
    half = (hi - lo) / 2.0
    t = (lo + hi)[:, None] / 2.0 + half[:, None] * nodes[None, :]
    values = traj.evaluate(t.ravel())[row].reshape(t.shape)
    cell = half * (values @ weights)
    return grid, np.concatenate(([0.0], np.cumsum(cell)))


def move(start, distance, v, a, j, t0=0.0):
    return point_to_point(start, start + distance, max_velocity=v, max_acceleration=a, max_jerk=j, t0=t0)


# -- S-curve ---------------------------------------------------------------------------
@SETTINGS
@given(positions, distances, velocities, accelerations, jerks, st.floats(-10.0, 10.0))
def test_scurve_end_bounds_and_time_optimality(start, distance, v, a, j, t0):
    m = move(start, distance, v, a, j, t0)
    end = start + distance
    scale = max(abs(start), abs(end))
    # reaches the end exactly, at rest, and stays there
    assert abs(left_limits(m, len(m.breakpoints) - 1)[0] - end) <= 1e-12 * scale
    after = m.evaluate([m.t_end, m.t_end + 1.0, m.t_end + 1e3])
    assert np.all(after[0] == end) and np.all(after[1:] == 0.0)
    assert m.t_start == t0
    # bounds: analytic peaks and a dense grid
    slack = 1.0 + 1e-9
    peaks = m.limits()
    assert peaks.velocity <= v * slack and peaks.acceleration <= a * slack and peaks.jerk <= j * slack
    bps = np.array(m.breakpoints)
    grid = np.concatenate([np.linspace(b0, b1, 41) for b0, b1 in zip(bps[:-1], bps[1:])])
    values = m.evaluate(grid)
    assert np.max(np.abs(values[1])) <= v * slack
    assert np.max(np.abs(values[2])) <= a * slack
    assert np.max(np.abs(values[3])) <= j * slack
    assert np.all(values[4] == 0.0)
    # the grid's peak velocity matches limits() (limits() is not just an upper bound)
    assert np.max(np.abs(values[1])) == pytest.approx(peaks.velocity, rel=1e-9)
    # one bound active in every phase: |j| = j, or |a| = a (j = 0), or |v| = v (a = j = 0)
    mids = m.evaluate((bps[:-1] + bps[1:]) / 2.0)
    for _, vel, acc, jerk, _ in mids.T:
        if jerk != 0.0:
            assert abs(jerk) == pytest.approx(j, rel=1e-12)
        elif acc != 0.0:
            assert abs(acc) == pytest.approx(a, rel=1e-9)
        else:
            assert abs(vel) == pytest.approx(v, rel=1e-9)
    assert len(m.breakpoints) - 1 <= 7
    # total time: closed form per case, and never below single-bound lower bounds
    d = abs(end - start)  # the distance as rounded in floating point
    assert m.duration == pytest.approx(expected_time(d, v, a, j), rel=1e-9)
    assert m.duration >= max(d / v, 2.0 * math.sqrt(d / a), 4.0 * (d / (2.0 * j)) ** (1 / 3)) * (1 - 1e-12)


def test_symmetric_all_phases_total_time():
    m = point_to_point(0.0, 0.1, max_velocity=0.2, max_acceleration=1.0, max_jerk=20.0)
    assert m.duration == pytest.approx(0.1 / 0.2 + 0.2 / 1.0 + 1.0 / 20.0, rel=1e-14)
    assert len(m.breakpoints) == 8
    peaks = m.limits()
    assert (peaks.velocity, peaks.acceleration, peaks.jerk) == pytest.approx((0.2, 1.0, 20.0), rel=1e-14)


@pytest.mark.parametrize("distance, v, a, j, segments, active", [
    (0.1, 0.2, 1.0, 20.0, 7, "vaj"),     # cruise and constant acceleration
    (0.1, 0.02, 1.0, 20.0, 5, "vj"),     # v j < a^2: velocity reached, acceleration not
    (0.1, 10.0, 1.0, 20.0, 6, "aj"),     # no cruise, acceleration reached
    (1e-4, 10.0, 1.0, 20.0, 4, "j"),     # jerk phases only
])
def test_scurve_cases(distance, v, a, j, segments, active):
    m = point_to_point(0.0, -distance, max_velocity=v, max_acceleration=a, max_jerk=j)
    assert len(m.breakpoints) - 1 == segments
    peaks = m.limits()
    assert (abs(peaks.velocity - v) <= 1e-12 * v) == ("v" in active)
    assert (abs(peaks.acceleration - a) <= 1e-12 * a) == ("a" in active)
    assert peaks.jerk == pytest.approx(j, rel=1e-14)
    assert m.end_position == -distance
    assert m.evaluate([m.t_start + m.duration / 2])[1, 0] < 0.0  # moves downwards


@pytest.mark.parametrize("v, a, j", [(0.2, 1.0, 20.0), (0.02, 1.0, 20.0), (10.0, 1.0, 20.0)])
def test_scurve_time_continuous_across_case_boundaries(v, a, j):
    boundaries = [2.0 * a**3 / j**2, v * (v / a + a / j) if v * j >= a * a else 2.0 * v * math.sqrt(v / j)]
    for d in boundaries:
        below = move(0.0, d * (1 - 1e-9), v, a, j).duration
        above = move(0.0, d * (1 + 1e-9), v, a, j).duration
        assert abs(above - below) <= 1e-8 * above


@pytest.mark.parametrize("t0, v, a, j", [
    (0.0, 0.01, 0.01, 10.0**3.5),   # 3 us jerk phases around t = 100 s
    (9e5, 0.2, 1.0, 20.0),          # late start: breakpoints rounded to ~1e-10 s
    (-7e5, 0.2, 1.0, 1e6),
])
def test_scurve_bounds_hold_despite_rounded_breakpoints(t0, v, a, j):
    m = point_to_point(0.0, 1.0, max_velocity=v, max_acceleration=a, max_jerk=j, t0=t0)
    peaks = m.limits()
    assert peaks.velocity <= v * (1 + 1e-12) and peaks.acceleration <= a * (1 + 1e-12)
    assert peaks.jerk <= j * (1 + 1e-12)
    bps = np.array(m.breakpoints)
    ends = np.concatenate([bps, np.nextafter(bps, -np.inf), np.nextafter(bps, np.inf)])
    values = m.evaluate(ends)
    assert np.max(np.abs(values[1])) <= v * (1 + 1e-12) and np.max(np.abs(values[2])) <= a * (1 + 1e-12)
    assert m.evaluate([m.t_end])[0, 0] == 1.0
    # the nominal lengths sum to the closed-form time; breakpoints agree to their rounding
    assert sum(m.lengths) == pytest.approx(expected_time(1.0, v, a, j), rel=1e-12)
    np.testing.assert_allclose(np.diff(bps), m.lengths, rtol=0, atol=8 * np.spacing(max(abs(bps).max(), 1.0)))


def test_zero_distance_is_constant():
    m = point_to_point(0.03, 0.03, max_velocity=1.0, max_acceleration=1.0, max_jerk=1.0, t0=2.0)
    assert m.duration == 0.0 and m.breakpoints == (2.0,)
    values = m.evaluate([0.0, 2.0, 5.0])
    assert np.all(values[0] == 0.03) and np.all(values[1:] == 0.0)
    assert m.limits() == tr.Limits(0.0, 0.0, 0.0)


# -- derivative consistency and continuity ----------------------------------------------
def sample_trajectories():
    return [
        point_to_point(0.01, 0.11, max_velocity=0.2, max_acceleration=1.0, max_jerk=20.0, t0=0.3),
        point_to_point(0.0, -0.02, max_velocity=10.0, max_acceleration=1.0, max_jerk=20.0),
        smooth_step(0.05, duration=0.4, t0=0.1, start=-0.01),
        ramp(-0.03, blend=0.25, t0=0.2, start=0.004),
        points([0.0, 0.05, 0.02, 0.02, 0.06], max_velocity=0.1, max_acceleration=2.0, max_jerk=50.0,
               dwell=[0.1, 0.0, 0.2]),
        sequence(smooth_step(0.02, duration=0.3), ramp(0.01, blend=0.1, start=0.02), dwell=0.15),
    ]


@pytest.mark.parametrize("traj", sample_trajectories(), ids=lambda m: m.kind)
def test_rows_are_integrals_of_the_next(traj):
    # an S-curve's jerk jumps at breakpoints (its snap is impulsive): rows x, v, a only
    continuous_rows = 3 if max(len(c) for c in traj.coefficients) <= 4 else 4
    values_scale = np.max(np.abs(traj.evaluate(np.linspace(traj.t_start, traj.t_end, 201))), axis=1)
    for row in range(continuous_rows):
        grid, integral = gauss_integrals(traj, row + 1)
        values = traj.evaluate(grid)[row]
        scale = max(values_scale[row], values_scale[row + 1] * traj.duration, 1e-300)
        np.testing.assert_allclose(values - values[0], integral, rtol=0, atol=1e-10 * scale)


@pytest.mark.parametrize("traj", sample_trajectories(), ids=lambda m: m.kind)
def test_continuity_at_breakpoints(traj):
    smooth = max(len(c) for c in traj.coefficients) > 4
    orders = 5 if smooth else 3  # S-curve: x, v, a continuous
    scale = np.max(np.abs(traj.evaluate(np.linspace(traj.t_start, traj.t_end, 401))), axis=1)[:orders]
    # start: from rest
    start = right_values(traj, 0, orders)
    assert start[0] == traj.start_position and np.all(np.abs(start[1:]) <= 1e-12 * scale[1:])
    for k in range(1, len(traj.breakpoints)):
        left, right = left_limits(traj, k, orders), right_values(traj, k, orders)
        assert_within(left, right, 1e-10 * scale)
        # evaluate() is right-continuous: exactly the polynomial starting there
        at = traj.evaluate([traj.breakpoints[k]])[:orders, 0]
        np.testing.assert_array_equal(at, right)
        just_before = traj.evaluate([np.nextafter(traj.breakpoints[k], -np.inf)])[:orders, 0]
        assert_within(just_before, left, 1e-8 * scale)


def test_before_start_rests_at_start_position():
    for traj in sample_trajectories():
        values = traj.evaluate([traj.t_start - 10.0, np.nextafter(traj.t_start, -np.inf)])
        assert np.all(values[0] == traj.start_position) and np.all(values[1:] == 0.0)


# -- smooth step and ramp ----------------------------------------------------------------
@SETTINGS
@given(st.floats(-1.0, 1.0).filter(lambda x: abs(x) > 1e-9), log_uniform(1e-3, 1e3), st.floats(-5, 5),
       st.floats(-1.0, 1.0))
def test_smooth_step_ends_midpoint_and_peaks(amplitude, duration, t0, start):
    m = smooth_step(amplitude, duration=duration, t0=t0, start=start)
    scales = np.array([abs(amplitude) / duration**k for k in range(5)])
    # derivatives 1..4 vanish at both ends (right values exactly; left limit at the end to round-off)
    at_ends = m.evaluate([t0, t0 + duration])
    assert at_ends[0, 0] == start and at_ends[0, 1] == start + amplitude
    assert np.all(at_ends[1:] == 0.0)
    left = left_limits(m, 1)
    assert abs(left[0] - (start + amplitude)) <= 1e-12 * max(abs(start), abs(start + amplitude), scales[0]) * 10
    # round-off of the monomial form at u = 1: terms up to ~5e5 A/T^4 cancel
    assert np.all(np.abs(left[1:]) <= 1e-9 * scales[1:])
    # midpoint, up to the rounding of the time t0 + T/2 itself
    mid = t0 + duration / 2
    slack = 1e-12 * (abs(amplitude) + abs(start)) + tr.SMOOTH_STEP_PEAKS[0] * scales[1] * np.spacing(abs(mid))
    assert abs(m.evaluate([mid])[0, 0] - (start + amplitude / 2)) <= slack
    # peaks as documented multiples of A/T^k
    peaks = m.limits()
    assert (peaks.velocity, peaks.acceleration, peaks.jerk) == pytest.approx(
        tuple(np.array(tr.SMOOTH_STEP_PEAKS[:3]) * scales[1:4]), rel=1e-9)
    grid = np.linspace(t0, t0 + duration, 2001)
    snap = np.max(np.abs(m.evaluate(grid)[4]))
    assert snap <= tr.SMOOTH_STEP_PEAKS[3] * scales[4] * (1 + 1e-9)
    assert snap >= tr.SMOOTH_STEP_PEAKS[3] * scales[4] * (1 - 1e-4)


def test_smooth_step_matches_closed_form():
    A, T = 0.02, 0.5
    t = np.linspace(0.0, T, 101)
    u = t / T
    values = smooth_step(A, duration=T).evaluate(t)
    np.testing.assert_allclose(
        values[0], A * (126 * u**5 - 420 * u**6 + 540 * u**7 - 315 * u**8 + 70 * u**9), rtol=0, atol=1e-12 * A)
    np.testing.assert_allclose(values[1], A / T * 630 * u**4 * (1 - u) ** 4, rtol=0, atol=1e-12 * A / T)


@SETTINGS
@given(st.one_of(st.just(0.0), log_uniform(1e-6, 2.0), log_uniform(1e-6, 2.0).map(lambda x: -x)),
       log_uniform(1e-3, 1e2), st.floats(-5, 5), st.floats(-1.0, 1.0))
def test_ramp_slope_after_blend_is_exact(slope, blend, t0, start):
    m = ramp(slope, blend=blend, t0=t0, start=start)
    t = t0 + blend + np.array([0.0, 1e-3, 1.0, 1e3])
    values = m.evaluate(t)
    assert np.all(values[1] == slope) and np.all(values[2:] == 0.0)
    np.testing.assert_allclose(values[0], start + slope * (t - t0 - blend / 2), rtol=1e-12, atol=1e-12)
    assert m.limits().velocity == pytest.approx(abs(slope), rel=1e-9, abs=1e-300)
    assert m.limits().acceleration == pytest.approx(tr.SMOOTH_STEP_PEAKS[0] * abs(slope) / blend, rel=1e-9, abs=1e-300)
    # C^4 at the blend's end (and from rest at its start)
    left = left_limits(m, 1)
    scales = np.array([abs(slope) * blend / blend**k for k in range(5)])
    assert abs(left[0] - (start + slope * blend / 2)) <= 1e-12 * max(1.0, abs(start), abs(slope) * blend)
    assert abs(left[1] - slope) <= 1e-11 * abs(slope)
    assert np.all(np.abs(left[2:]) <= 1e-10 * scales[2:])
    assert np.all(m.evaluate([t0])[1:] == 0.0)


# -- evaluate vs scalar, sympy, serialisation --------------------------------------------
@SETTINGS
@given(st.sampled_from(range(len(sample_trajectories()))), st.lists(st.floats(-0.5, 5.0), min_size=1, max_size=20),
       st.data())
def test_evaluate_and_scalar_agree(which, times, data):
    traj = sample_trajectories()[which]
    times = times + list(data.draw(st.lists(st.sampled_from(traj.breakpoints), max_size=5)))
    vector = traj.evaluate(times)
    for col, t in enumerate(times):
        values = traj.scalar(t)
        assert len(values) == 5 and all(type(v) is float for v in values)
        np.testing.assert_allclose(values, vector[:, col], rtol=1e-14, atol=1e-300)


@pytest.mark.parametrize("traj", sample_trajectories(), ids=lambda m: m.kind)
def test_sympy_piecewise_matches(traj):
    t = sp.Symbol("t", real=True)
    expr = traj.sympy(t)
    assert isinstance(expr, sp.Piecewise)
    f = sp.lambdify(t, expr, modules="math")
    for time in [traj.t_start - 1.0, *traj.breakpoints, traj.t_start + 0.37 * traj.duration, traj.t_end + 2.0]:
        assert f(time) == pytest.approx(traj.scalar(time)[0], rel=1e-12, abs=1e-15)


@pytest.mark.parametrize("traj", sample_trajectories() + [Trajectory(
    "piecewise", {}, (0.0, 1.0), ((0.0, 0.0, 1.0), (1.0, 2.0)))], ids=lambda m: m.kind)
def test_to_dict_round_trip(traj):
    data = json.loads(json.dumps(traj.to_dict(), allow_nan=False))
    assert set(data) == {"kind", "parameters", "breakpoints", "coefficients", "lengths"}
    back = Trajectory.from_dict(data)
    assert back == traj
    assert hash(back) == hash(traj)
    np.testing.assert_array_equal(back.evaluate([0.05, 0.5, 2.0]), traj.evaluate([0.05, 0.5, 2.0]))


def test_from_dict_rejects_inconsistent_input():
    data = point_to_point(0.0, 0.1, max_velocity=0.2, max_acceleration=1.0, max_jerk=20.0).to_dict()
    with pytest.raises(InputError) as err:
        Trajectory.from_dict(dict(data, breakpoints=[0.0, 1.0]))
    assert err.value.field == "trajectory.breakpoints"
    with pytest.raises(InputError, match="unknown"):
        Trajectory.from_dict(dict(data, parameters=dict(data["parameters"], speed=1.0)))
    with pytest.raises(InputError, match="required"):
        Trajectory.from_dict({"kind": "smooth_step", "parameters": {"amplitude": 0.1}})
    with pytest.raises(InputError) as err:
        Trajectory.from_dict({"kind": "spline"})
    assert err.value.field == "trajectory.kind"
    with pytest.raises(InputError) as err:
        Trajectory.from_dict(dict(data, parameters=dict(data["parameters"], max_jerk=-1.0)))
    assert err.value.field == "max_jerk"


# -- chaining ------------------------------------------------------------------------------
def test_points_rests_at_every_stop_for_the_dwell():
    xs = [0.0, 0.05, -0.02, 0.03]
    dwell = [0.1, 0.25]
    p = points(xs, max_velocity=0.1, max_acceleration=2.0, max_jerk=50.0, dwell=dwell, t0=1.0)
    moves = [point_to_point(a, b, max_velocity=0.1, max_acceleration=2.0, max_jerk=50.0) for a, b in zip(xs, xs[1:])]
    assert p.duration == pytest.approx(sum(m.duration for m in moves) + sum(dwell), rel=1e-14)
    t = 1.0
    for i, m in enumerate(moves):
        t += m.duration
        if i < len(dwell):
            values = p.evaluate(np.linspace(t, t + dwell[i], 11)[:-1])
            np.testing.assert_allclose(values[0], xs[i + 1], rtol=0, atol=1e-15)
            assert np.all(values[1:] == 0.0)
            t += dwell[i]
    assert p.end_position == xs[-1]
    peaks = p.limits()
    assert peaks.velocity <= 0.1 * (1 + 1e-9) and peaks.acceleration <= 2.0 * (1 + 1e-9)


def test_sequence_requires_matching_positions_and_rest():
    a = smooth_step(0.02, duration=0.3)
    with pytest.raises(InputError) as err:
        sequence(a, smooth_step(0.01, duration=0.3))
    assert err.value.field == "moves[1]"
    with pytest.raises(InputError, match="ramp"):
        sequence(ramp(0.01, blend=0.1), a)
    with pytest.raises(InputError) as err:
        sequence(a, smooth_step(0.01, duration=0.3, start=0.02), dwell=[0.1, 0.2])
    assert err.value.field == "dwell"
    with pytest.raises(InputError):
        sequence()


# -- validation ------------------------------------------------------------------------------
P2P = dict(start=0.0, end=0.1, max_velocity=0.2, max_acceleration=1.0, max_jerk=20.0)


@pytest.mark.parametrize("builder, kwargs, field", [
    (point_to_point, dict(P2P, max_velocity=0.0), "max_velocity"),
    (point_to_point, dict(P2P, max_acceleration=-1.0), "max_acceleration"),
    (point_to_point, dict(P2P, max_jerk=math.inf), "max_jerk"),
    (point_to_point, dict(P2P, max_jerk=1e13), "max_jerk"),
    (point_to_point, dict(P2P, end=math.nan), "end"),
    (point_to_point, dict(P2P, start=1e3 + 1), "start"),
    (point_to_point, dict(P2P, start=True), "start"),
    (point_to_point, dict(P2P, end="0.1"), "end"),
    (point_to_point, dict(P2P, t0=2e6), "t0"),
    (point_to_point, dict(P2P, end=900.0, max_velocity=1e-4), "point_to_point.duration"),
    (smooth_step, dict(amplitude=1e3 * 1.01, duration=1.0), "amplitude"),
    (smooth_step, dict(amplitude=0.1, duration=0.0), "duration"),
    (smooth_step, dict(amplitude=0.1, duration=1e-9), "duration"),
    (smooth_step, dict(amplitude=0.1, duration=2e6), "duration"),
    (smooth_step, dict(amplitude=0.1, duration=1.0, start=math.inf), "start"),
    (ramp, dict(slope=math.nan, blend=1.0), "slope"),
    (ramp, dict(slope=0.1, blend=-1.0), "blend"),
    (points, dict(positions=[0.1], max_velocity=1.0, max_acceleration=1.0, max_jerk=1.0), "positions"),
    (points, dict(positions=[0.0, math.nan], max_velocity=1.0, max_acceleration=1.0, max_jerk=1.0), "positions[1]"),
    (points, dict(positions=[0.0, 0.1, 0.2], max_velocity=1.0, max_acceleration=1.0, max_jerk=1.0, dwell=-1.0),
     "dwell"),
    (points, dict(positions=[0.0, 0.1, 0.2], max_velocity=1.0, max_acceleration=1.0, max_jerk=1.0,
                  dwell=[1.0, 2.0]), "dwell"),
])
def test_bad_arguments_raise_input_error(builder, kwargs, field):
    with pytest.raises(InputError) as err:
        builder(**kwargs)
    assert err.value.field == field
    assert "\n" not in err.value.reason and err.value.reason


def test_bad_times_and_polynomials_raise_input_error():
    m = smooth_step(0.1, duration=1.0)
    for bad in ([0.0, math.nan], [[0.0, 1.0]], ["a"]):
        with pytest.raises(InputError) as err:
            m.evaluate(bad)
        assert err.value.field == "times"
    with pytest.raises(InputError):
        m.scalar(math.inf)
    for bps, coefs in [((1.0, 0.0), ((0.0,), (1.0,))), ((0.0,), ((0.0,), (1.0,))), ((0.0,), ((math.nan,),)),
                       ((0.0, 2e6), ((0.0,), (1.0,)))]:
        with pytest.raises(InputError):
            Trajectory("piecewise", (), bps, coefs)
    with pytest.raises(InputError) as err:
        Trajectory("piecewise", (), (0.0, 1.0), ((0.0, 1.0), (1.0,)), lengths=(1.5,))
    assert err.value.field == "trajectory.lengths[0]"

