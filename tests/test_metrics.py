"""Metrics: eqs (46)-(48) against closed forms and identities; the comparison table from Table 2's numbers."""

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from hypothesis.extra.numpy import arrays

from ehss_design.errors import InputError
from ehss_design.simulation.metrics import (METRIC_KEYS, control_metrics, estimation_metrics, improvement,
                                            performance_table, tracking_metrics)

#: Table 2 (Case 2) as printed: eq (46) mae, eq (47) rmse_eq47, eq (48) itae_eq48.
TABLE2 = {"pid": {"mae": 5.44800e-3, "rmse_eq47": 2.53951e-3, "itae_eq48": 3.16250e1},
          "eso": {"mae": 1.39804e-3, "rmse_eq47": 1.06401e-3, "itae_eq48": 1.14442e1},
          "cfo": {"mae": 3.30503e-6, "rmse_eq47": 3.16826e-5, "itae_eq48": 6.0590e-3}}


def test_constant_error_closed_forms():
    ts, n, a = 1e-3, 1000, 2e-3
    t = np.arange(n + 1) * ts
    m = tracking_metrics(t, np.full(n + 1, a))
    assert m.mae == pytest.approx(a)
    assert m.rmse_eq47 == pytest.approx(0.0, abs=1e-18)   # eq (47) is a standard deviation
    assert m.rmse == pytest.approx(a)
    assert m.itae_eq48 == pytest.approx(a * ts * n * (n + 1) / 2)   # sum i Ts |e|
    assert m.itae == pytest.approx(a * (n * ts) ** 2 / 2)           # int t a dt, trapezoid exact
    assert m.samples == n and m.sample_period == pytest.approx(ts)


def test_sine_error_against_integrals():
    ts = 1e-4
    t = np.arange(100001) * ts
    e = 1e-3 * np.sin(2 * math.pi * t)
    m = tracking_metrics(t, e)
    assert m.mae == pytest.approx(1e-3 * 2 / math.pi, rel=1e-6)
    assert m.rmse == pytest.approx(1e-3 / math.sqrt(2), rel=1e-6)
    assert m.rmse_eq47 == pytest.approx(1e-3 * math.sqrt(0.5 - 4 / math.pi**2), rel=1e-5)
    # int_0^10 t |sin(2 pi t)| dt = (2/pi) * 10^2 / 2
    assert m.itae == pytest.approx(1e-3 * 100 / math.pi, rel=1e-6)
    assert m.itae_eq48 == pytest.approx(m.itae / ts, rel=1e-4)   # eq (48) scales with 1/Ts
    assert m.max_abs_error == pytest.approx(1e-3, rel=1e-8)


@settings(max_examples=50, deadline=None)
@given(arrays(np.float64, st.integers(2, 200), elements=st.floats(-1, 1)), st.floats(1e-5, 1.0))
def test_identities(e, ts):
    t = np.arange(e.size) * ts
    m = tracking_metrics(t, e)
    assert m.rmse_eq47 ** 2 == pytest.approx(m.rmse ** 2 - m.mae ** 2, abs=1e-12)
    assert m.rmse_eq47 <= m.rmse + 1e-12 and m.mae <= m.rmse + 1e-12 and m.rmse <= m.max_abs_error + 1e-12
    # trapezoid vs the printed sum: itae = Ts * itae_eq48 - Ts * t_N |e_N| / 2
    assert m.itae == pytest.approx(ts * m.itae_eq48 - ts * t[-1] * abs(e[-1]) / 2, rel=1e-12, abs=1e-12)


def test_estimation_and_control():
    t = np.linspace(0, 1, 11)
    est = estimation_metrics(t, np.full(11, 4.0), np.full(11, 1.0))
    assert est.rms_error == pytest.approx(3.0) and est.max_abs_error == pytest.approx(3.0)
    assert est.relative_rms_error == pytest.approx(0.75)
    u = np.where(np.arange(11) % 2 == 0, 1.0, -1.0)
    c = control_metrics(t, u)
    assert c.control_rms == pytest.approx(1.0) and c.control_peak == 1.0
    assert c.energy == pytest.approx(1.0) and c.total_variation == pytest.approx(20.0)


def test_bad_input():
    with pytest.raises(InputError):
        tracking_metrics([0, 1, 3], [0, 1, 2])
    with pytest.raises(InputError):
        tracking_metrics([0, 1], [0, np.nan])
    with pytest.raises(InputError):
        tracking_metrics([0, 1, 2], [0, 1])


def test_improvement():
    assert improvement(1.0, 4.0) == pytest.approx(75.0)
    assert math.isnan(improvement(1.0, 0.0))


class _M:
    def __init__(self, **kw):
        self.__dict__.update(kw)


def _from_printed(controller):
    p = TABLE2[controller]
    return _M(mae=p["mae"], rmse_eq47=p["rmse_eq47"], itae_eq48=p["itae_eq48"], rmse=p["rmse_eq47"],
              itae=1.0, max_abs_error=1.0)


def test_table_from_the_printed_table_reproduces_the_percentages():
    """The paper's Table 2 numbers give its own percentages (to the printed digits)."""
    table = performance_table({c: _from_printed(c) for c in ("pid", "eso", "cfo")}, "case2", reference="cfo")
    assert table.reference == "cfo" and table.controllers == ("pid", "eso", "cfo")
    assert table.improvements["mae"]["pid"] == pytest.approx(99.94, abs=0.01)
    assert table.improvements["mae"]["eso"] == pytest.approx(99.76, abs=0.01)
    assert table.improvements["rmse_eq47"]["pid"] == pytest.approx(98.75, abs=0.01)
    assert table.improvements["rmse_eq47"]["eso"] == pytest.approx(97.02, abs=0.01)
    assert set(table.rows["cfo"]) == set(METRIC_KEYS) and table.value("pid", "mae") == 5.448e-3
    assert table.to_dict()["improvements"]["mae"]["eso"] == table.improvements["mae"]["eso"]


def test_table_reference_and_bad_input():
    table = performance_table({c: _from_printed(c) for c in ("pid", "eso")}, "case1")
    assert table.reference == "pid" and set(table.improvements["mae"]) == {"eso"}   # default: the first
    assert performance_table({c: _from_printed(c) for c in ("eso", "cfo")}, "x").reference == "eso"
    other = performance_table({c: _from_printed(c) for c in ("pid", "eso", "cfo")}, "case2", reference="eso")
    assert other.improvements["mae"]["cfo"] == pytest.approx(improvement(1.39804e-3, 3.30503e-6))
    with pytest.raises(InputError):
        performance_table({}, "case2")
    with pytest.raises(InputError, match="reference"):
        performance_table({"cfo": _from_printed("cfo")}, "case2", reference="pid")
