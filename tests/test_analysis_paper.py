"""The closed-loop numbers at the paper's design, against the previous report (reports/paper/results.json
before the re-architecture) for CFO-BSMC, ESO-BSMC and PID, and as first computed for LADRC."""

import json

import pytest

from ehss_design.analysis import closed_loop
from ehss_design.design import Design

pytestmark = pytest.mark.slow

#: controller -> (dominant eigenvalue, GM, PM [deg], disk PM [deg], Ms, longest stable Ts zoh [s])
PREVIOUS = {
    "cfo": (-50.010160280551716, 0.07147423309615983, 76.78858759175358, 71.44208342983386, 1.0,
            3.390575640377731e-4),
    "eso": (-52.45060650969255, 1.2861129619939395, 21.825093082326532, 14.167500682854682, 4.518310949601473,
            7.507377963740642e-4),
    "pid": (-3.5883138249298017, 25.514254331087255, 81.2049589962092, 76.3728743420609, 1.0415499974422333,
            0.1306071031239167),
}


#: The previous numbers are of zoh, and LADRC's of its first (badly specified) design: third order at 450 and 45 rad/s.
EARLIER = Design.paper().with_values({"simulation.discretization": "zoh", "ladrc.observer_bandwidth": 450.0,
                                      "ladrc.bandwidth": 45.0, "ladrc.order": 3})


@pytest.fixture(scope="module")
def results():
    return closed_loop.analyze_all(EARLIER)


@pytest.mark.parametrize("controller", list(PREVIOUS))
def test_previous_numbers(results, controller):
    eig, gm, pm, dpm, ms, ts = PREVIOUS[controller]
    r = results[controller]
    m = r.margins
    assert r.stable and r.margins.nyquist_stable
    assert r.eigenvalues[-1].real == pytest.approx(eig, rel=1e-9)
    assert m.gain_margin == pytest.approx(gm, rel=1e-9)
    assert m.phase_margin_deg == pytest.approx(pm, rel=1e-9)
    # the disk margin is now refined around the grid minimum: the same or a little smaller
    assert dpm * (1 - 1e-4) <= m.disk_phase_margin_deg <= dpm * (1 + 1e-12)
    assert m.sensitivity_peak == pytest.approx(ms, rel=1e-9)
    assert r.max_sampling_period_s == pytest.approx(ts, rel=1e-9)


def test_ladrc_numbers_with_the_observer_below_the_resonance(results):
    r = results["ladrc"]
    m = r.margins
    assert r.stable and not r.designed_stable
    assert m.phase_margin_deg == pytest.approx(6.0994, abs=1e-3)
    assert m.gain_margin == pytest.approx(30.076, rel=1e-4)
    assert m.sensitivity_peak == pytest.approx(9.398, rel=1e-3)
    assert r.sampling["zoh"].max_stable_period_s == pytest.approx(9.0886e-4, rel=1e-3)


def test_every_result_is_json(results):
    for r in results.values():
        assert set(r.sampling) == {"euler", "foh", "tustin", "zoh"}
        json.dumps(r.to_dict(), allow_nan=False)
        json.dumps(r.to_dict(curves=True), allow_nan=False)
