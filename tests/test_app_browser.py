"""The design page in a real headless Chromium (playwright driving Debian's ``/usr/bin/chromium``).

``ehss-design app`` is started on a free port of 127.0.0.1 in a fresh process;
the test waits for the page, moves the observer-bandwidth slider and checks
that the phase margin shown becomes the one ``ehss-design analyze closed-loop``
prints for the new bandwidth, saves the design file and loads it with
``Design.load``, and types a bad value: the command line's error line appears
beside the field and the views keep the last good design. The limits panel
shows the closed-form hydraulic natural frequency and the crossover
``analyze closed-loop`` gives, before and after the observer and the tracking
bandwidths move. On ``examples/servo_actuator.toml`` the ``[valve]`` fields
(dynamics, time constant) give the phase margin ``analyze closed-loop`` gives
for the same file; on a small press with a quick ``[tune]`` the tune button
runs ``ehss-design tune`` and the page shows the tuned design. The latencies (change
to the phase margin shown; change to every view updated) are printed and
written to the server's log; nothing is asserted on them (the drag itself takes
seconds on a loaded machine: the browser handles each mouse step). Set
``EHSS_APP_SCREENSHOT=FILE.png`` to keep a screenshot of the page (the README's).
Skips, saying why, only without Chromium or the ``playwright`` package.
"""

import contextlib
import json
import math
import os
import re
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ehss_design.design import Design

pytestmark = [pytest.mark.browser, pytest.mark.slow]

ROOT = Path(__file__).resolve().parents[1]
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync"]
#: Generous: the first views need the kernels loaded and, on a loaded 2-core machine, several seconds.
START_TIMEOUT_S = 240


def _chromium():
    for candidate in ("/usr/bin/chromium", shutil.which("chromium"), shutil.which("chromium-browser")):
        if candidate and os.access(candidate, os.X_OK):
            return candidate
    return None


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def _cli_json(*argv, cwd):
    done = subprocess.run([sys.executable, "-m", "ehss_design", *argv, "--json"], capture_output=True, text=True,
                          cwd=cwd, timeout=600, env=dict(os.environ, PYTHONPATH=str(ROOT)))
    return done, json.loads(done.stdout)


def _needs_the_browser():
    """The path of Chromium; skips without it, playwright or Bokeh."""
    chromium = _chromium()
    if chromium is None:
        pytest.skip("no Chromium found (/usr/bin/chromium); install it with `apt-get install -y chromium`")
    pytest.importorskip("playwright.sync_api", reason="the playwright package drives the browser (.[test])")
    pytest.importorskip("bokeh", reason="the page needs Bokeh (.[app])")
    return chromium


@contextlib.contextmanager
def _serving(folder, design):
    """``ehss-design app --design DESIGN --no-browser --port P`` in a fresh process, cwd ``folder``, until done."""
    port = _free_port()
    log = folder / "server.log"
    with open(log, "w") as out:
        server = subprocess.Popen([sys.executable, "-m", "ehss_design", "app", "--design", str(design), "--port",
                                   str(port), "--no-browser"], cwd=folder, stdout=out, stderr=subprocess.STDOUT,
                                  env=dict(os.environ, PYTHONPATH=str(ROOT)))
    try:
        deadline = time.monotonic() + START_TIMEOUT_S
        while "serving http" not in log.read_text():
            assert server.poll() is None, log.read_text()
            assert time.monotonic() < deadline, log.read_text()
            time.sleep(0.2)
        yield {"url": f"http://127.0.0.1:{port}/", "folder": folder, "design": design, "log": log}
    finally:
        server.terminate()
        try:
            server.wait(30)
        except subprocess.TimeoutExpired:
            server.kill()
    print(log.read_text())


@pytest.fixture(scope="module")
def browser():
    """One headless Chromium for the module's pages."""
    chromium = _needs_the_browser()
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        launched = p.chromium.launch(executable_path=chromium, args=FLAGS)
        try:
            yield launched
        finally:
            launched.close()


@contextlib.contextmanager
def _open(browser, app):
    """A tab on the app's page, once its first views are all shown; ``tab.errors`` collects the page's errors."""
    tab = browser.new_page(viewport={"width": 1400, "height": 1150})
    errors = []
    tab.on("pageerror", lambda exc: errors.append(str(exc)))
    tab.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    tab.goto(app["url"])
    _wait_updated(tab)
    tab.errors = errors
    try:
        yield tab
    finally:
        tab.close()


@pytest.fixture(scope="module")
def app(tmp_path_factory):
    """The app of a copy of ``examples/press.toml``, cwd a temporary folder."""
    _needs_the_browser()
    folder = tmp_path_factory.mktemp("app")
    design = folder / "press.toml"
    shutil.copy(ROOT / "examples" / "press.toml", design)
    with _serving(folder, design) as served:
        yield served


@pytest.fixture(scope="module")
def page(app, browser):
    with _open(browser, app) as tab:
        yield tab


def _wait_updated(tab, timeout_s=120, change=None):
    """Until the status line says the latest change's stages (of ``change``, ``"key = value"``) are all shown."""
    tab.locator(".ehss-status b", has_text="updated").wait_for(timeout=timeout_s * 1000)
    deadline = time.monotonic() + timeout_s
    while change is not None and f"updated {change}:" not in _text(tab, "ehss-status"):
        assert time.monotonic() < deadline, _text(tab, "ehss-status")[-300:]
        tab.wait_for_timeout(50)


def _number(tab, key) -> float:
    return float(tab.locator(f"[data-key={key}]").get_attribute("data-value"))


def _text(tab, css_class) -> str:
    """The text of a Bokeh Div with ``css_class`` (its content is in the element's shadow root)."""
    return tab.locator(f".{css_class}").first.evaluate("e => (e.shadowRoot || e).textContent")


def _limit(tab, key) -> float:
    """A number of the limits panel (``data-limit`` of its cell)."""
    return float(tab.locator(f"[data-limit={key}]").get_attribute("data-value"))


def _phase_margin_text(tab) -> str:
    return tab.locator("[data-key=phase_margin_deg]").inner_text()


def test_the_page_shows_the_closed_loop_the_runs_and_the_requirements(app, page):
    design = Design.load(app["design"])
    done, cli = _cli_json("analyze", "closed-loop", "--design", str(app["design"]), "--controller", design.controller,
                          "--sampling", "none", cwd=app["folder"])
    assert done.returncode == 0, done.stderr
    assert _number(page, "phase_margin_deg") == cli["controllers"][design.controller]["margins"]["phase_margin_deg"]
    lights = page.locator(".ehss-requirement")
    assert lights.count() == 9
    assert "Requirements (9 of 9 met)" in _text(page, "ehss-requirements")
    assert f"served at {app['url']}" in _text(page, "ehss-header")
    # the limits beside the lights: omega_h = sqrt(4 beta_e (A^2 + C_t B) / (V_t m)) of the file's [plant]
    # (eqs 1-3, lumped), the loop's crossover as analyze closed-loop gives it, the force capacity P_s A
    plant = design.plant
    omega_h = math.sqrt(4 * plant.beta_e * (plant.A ** 2 + plant.C_t * plant.B) / (plant.V_t * plant.m))
    assert _limit(page, "natural_frequency_rad_s") == pytest.approx(omega_h, rel=1e-9)
    assert f"{omega_h:.4g} rad/s" in _text(page, "ehss-limits")
    assert _limit(page, "crossover_rad_s") == \
        cli["controllers"][design.controller]["margins"]["gain_crossover_frequency"]
    assert _limit(page, "force_capacity_N") == pytest.approx(plant.P_s * plant.A, rel=1e-12)
    assert "no warnings" in _text(page, "ehss-limits")
    # the largest stable sampling period over the envelope with the delay: analyze sampled's
    done, sampled = _cli_json("analyze", "sampled", "--design", str(app["design"]), "--controller", design.controller,
                              cwd=app["folder"])
    assert done.returncode == 0, done.stderr
    method = design.table("simulation")["discretization"]
    assert _limit(page, "envelope_with_delay_s") == sampled[method]["envelope_with_delay"]
    titles = page.evaluate("() => [...Bokeh.documents[0].all_models].filter(m => m.type === 'Title').map(m => m.text)")
    for view in ("Loop L(jw)", "Phase", "Nyquist", "Poles", "Step", "Scenario", "Command u"):
        assert any(t.startswith(view) for t in titles), (view, titles)
    assert not page.errors, page.errors


def test_moving_the_observer_bandwidth_slider_gives_the_command_lines_phase_margin(app, page, capsys):
    before = _phase_margin_text(page)
    crossover_before = _limit(page, "crossover_rad_s")
    field = page.locator(".ehss-observer-bandwidth input")
    old_bandwidth = float(field.input_value())
    handle = page.locator(".ehss-observer-bandwidth-slider .noUi-handle")
    box = handle.bounding_box()
    y = box["y"] + box["height"] / 2
    page.mouse.move(box["x"] + box["width"] / 2, y)
    page.mouse.down()
    start = time.perf_counter()
    page.mouse.move(box["x"] + box["width"] / 2 + 15, y, steps=4)    # about 1.5 times the bandwidth
    page.mouse.up()
    released = time.perf_counter()
    new_bandwidth = None
    while time.perf_counter() - start < 120:
        text = page.locator(".ehss-observer-bandwidth input").input_value()
        if text and float(text) != old_bandwidth and _phase_margin_text(page) != before:
            new_bandwidth = float(text)
            break
        page.wait_for_timeout(10)
    shown = time.perf_counter() - start
    assert new_bandwidth is not None and new_bandwidth > old_bandwidth
    _wait_updated(page)
    every = time.perf_counter() - released
    while True:           # the drag may send several values: the one shown once the page stays updated
        new_bandwidth = float(page.locator(".ehss-observer-bandwidth input").input_value())
        page.wait_for_timeout(1000)
        _wait_updated(page)
        if float(page.locator(".ehss-observer-bandwidth input").input_value()) == new_bandwidth:
            break
    done, cli = _cli_json("analyze", "closed-loop", "--design", str(app["design"]), "--bandwidth", repr(new_bandwidth),
                          "--controller", "cfo", "--sampling", "none", cwd=app["folder"])
    assert done.returncode == 0, done.stderr
    expected = cli["controllers"]["cfo"]["margins"]["phase_margin_deg"]
    assert _number(page, "phase_margin_deg") == expected
    assert _phase_margin_text(page) == f"{expected:.4g} deg"
    # the limits panel's crossover follows: analyze closed-loop's for the new bandwidth, not the old one's
    assert _limit(page, "crossover_rad_s") == cli["controllers"]["cfo"]["margins"]["gain_crossover_frequency"]
    assert _limit(page, "crossover_rad_s") != crossover_before
    with capsys.disabled():
        print(f"\napp latency (browser): observer bandwidth {old_bandwidth:g} -> {new_bandwidth:g} rad/s: phase "
              f"margin changed {1e3 * shown:.0f} ms after the drag began (the drag took {1e3 * (released - start):.0f} "
              f"ms), every view updated {1e3 * max(every, 0.0):.0f} ms after the release "
              f"(load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs)")
    screenshot = os.environ.get("EHSS_APP_SCREENSHOT")
    if screenshot:                 # down to the requirements and the limits (the fields go on below)
        bottom = max(page.locator(f".{c}").bounding_box()["y"] + page.locator(f".{c}").bounding_box()["height"]
                     for c in ("ehss-requirements", "ehss-limits"))
        page.screenshot(path=screenshot, full_page=True, clip={"x": 0, "y": 0, "width": 1400, "height": bottom + 12})


def test_the_saved_design_file_loads_with_the_new_bandwidth(app, page):
    bandwidth = float(page.locator(".ehss-observer-bandwidth input").input_value())
    target = app["folder"] / "saved" / "explored.toml"
    target.parent.mkdir()
    field = page.locator(".ehss-save-path input")
    field.fill(str(target))
    field.press("Enter")
    page.locator(".ehss-save button").click()
    page.locator(".ehss-saved").wait_for(timeout=30000)
    saved = Design.load(target)
    expected = Design.load(app["design"]).with_values({"observer.bandwidth": bandwidth})
    assert saved.observer_bandwidth == bandwidth
    assert saved.to_dict() == expected.to_dict()


def test_a_bad_value_shows_the_command_lines_error_and_keeps_the_views(app, page):
    shown = _number(page, "phase_margin_deg")
    bode = page.evaluate("""() => { const d = Bokeh.documents[0];
        for (const m of d.all_models) { if (m.type === 'ColumnDataSource' && m.data.db) return Array.from(m.data.db).slice(0, 50); } }""")
    field = page.locator(".ehss-observer-bandwidth input")
    field.fill("-5")
    field.press("Enter")
    error = page.locator(".ehss-observer-bandwidth-error .ehss-error")
    error.wait_for(timeout=30000)
    bad = app["folder"] / "bad.toml"
    bad.write_text(app["design"].read_text().replace("bandwidth = 300.0", "bandwidth = -5", 1))
    done = subprocess.run([sys.executable, "-m", "ehss_design", "analyze", "closed-loop", "--design", str(bad)],
                          capture_output=True, text=True, cwd=app["folder"], env=dict(os.environ, PYTHONPATH=str(ROOT)))
    assert done.returncode == 2
    cli_line = done.stderr.strip()
    reason = re.sub(r"^ehss-design: error: .*?observer\.bandwidth", "observer.bandwidth", cli_line)
    assert error.inner_text().endswith(reason), (error.inner_text(), cli_line)
    page.wait_for_timeout(1500)                   # nothing is recomputed: the views stay
    assert _number(page, "phase_margin_deg") == shown
    after = page.evaluate("""() => { const d = Bokeh.documents[0];
        for (const m of d.all_models) { if (m.type === 'ColumnDataSource' && m.data.db) return Array.from(m.data.db).slice(0, 50); } }""")
    assert after == bode
    assert not page.errors, page.errors


def test_a_setting_changes_the_loop_as_on_the_command_line(app, page):
    """The observer pole pattern (a selector): the phase margin is ``analyze closed-loop --pattern``'s."""
    bandwidth = Design.load(app["folder"] / "saved" / "explored.toml").observer_bandwidth   # the last good one
    page.locator(".ehss-observer-pattern select").select_option("equal")
    _wait_updated(page, change="observer.pattern = equal")
    done, cli = _cli_json("analyze", "closed-loop", "--design", str(app["design"]), "--bandwidth", repr(bandwidth),
                          "--pattern", "equal", "--controller", "cfo", "--sampling", "none", cwd=app["folder"])
    assert done.returncode == 0, done.stderr
    assert _number(page, "phase_margin_deg") == cli["controllers"]["cfo"]["margins"]["phase_margin_deg"]


def test_another_controller_brings_its_own_parameters_and_loop(app, page):
    """Choosing LADRC: its two bandwidths replace the BSMC sliders, and the phase margin is analyze closed-loop's."""
    from ehss_design.design import registry

    page.locator(".ehss-controller select").select_option(label=registry.get("ladrc").label)
    page.locator(".ehss-ladrc-observer-bandwidth-slider .noUi-handle").wait_for(timeout=30000)
    assert page.locator(".ehss-bsmc-bandwidth-slider").count() == 0
    _wait_updated(page, change="design.controller = ladrc")
    done, cli = _cli_json("analyze", "closed-loop", "--design", str(app["design"]), "--controller", "ladrc",
                          "--sampling", "none", cwd=app["folder"])
    assert done.returncode == 0, done.stderr
    assert _number(page, "phase_margin_deg") == cli["controllers"]["ladrc"]["margins"]["phase_margin_deg"]
    assert "LADRC" in _text(page, "ehss-header")


def test_the_report_button_writes_the_report_of_the_shown_design(app, page):
    """``Write the report``: ``ehss-design report`` of the design the views show, into the directory field's folder."""
    target = app["folder"] / "report-from-page"
    field = page.locator(".ehss-report-path input")
    field.fill(str(target))
    field.press("Enter")
    page.locator(".ehss-report button").click()
    deadline = time.monotonic() + 600
    while "report (exit" not in _text(page, "ehss-message"):
        assert time.monotonic() < deadline, _text(page, "ehss-message")[-300:]
        page.wait_for_timeout(200)
    message = _text(page, "ehss-message")
    assert "report (exit 0)" in message or "report (exit 1)" in message, message[-300:]   # 1: a requirement missed
    assert (target / "report.html").is_file()
    shown = json.loads((target / "results.json").read_text())
    assert json.dumps(shown)                      # the report of the page's design, written by the command line
    assert page.locator(".ehss-tune").count() == 1


def _save_shown_design(page, target) -> Design:
    """Save the shown design with the page's button to ``target``; the loaded file."""
    field = page.locator(".ehss-save-path input")
    field.fill(str(target))
    field.press("Enter")
    page.locator(".ehss-save button").click()
    page.locator(".ehss-saved", has_text=target.name).wait_for(timeout=30000)
    return Design.load(target)


def test_the_limits_follow_the_tracking_bandwidth(app, page):
    """LADRC (the controller chosen above): a faster tracking bandwidth moves its crossover to analyze closed-loop's."""
    before = _limit(page, "crossover_rad_s")
    old = float(page.locator(".ehss-ladrc-bandwidth input").input_value())
    field = page.locator(".ehss-ladrc-bandwidth input")
    field.fill(f"{2 * old:g}")
    field.press("Enter")
    _wait_updated(page, change=f"ladrc.bandwidth = {2 * old:g}")
    saved = _save_shown_design(page, app["folder"] / "saved" / "faster-ladrc.toml")
    assert saved.table("ladrc")["bandwidth"] == 2 * old
    done, cli = _cli_json("analyze", "closed-loop", "--design", str(app["folder"] / "saved" / "faster-ladrc.toml"),
                          "--controller", "ladrc", "--sampling", "none", cwd=app["folder"])
    assert done.returncode == 0, done.stderr
    crossover = cli["controllers"]["ladrc"]["margins"]["gain_crossover_frequency"]
    assert _limit(page, "crossover_rad_s") == crossover and crossover != before
    assert _number(page, "phase_margin_deg") == cli["controllers"]["ladrc"]["margins"]["phase_margin_deg"]
    assert "LADRC" in _text(page, "ehss-limits")


# ----------------------------------------------------------------------------- a valve model's keys

@pytest.fixture(scope="module")
def servo(tmp_path_factory, browser):
    """The page of a copy of ``examples/servo_actuator.toml`` (a second-order servo valve, a two-chamber cylinder)."""
    folder = tmp_path_factory.mktemp("servo")
    design = folder / "servo_actuator.toml"
    shutil.copy(ROOT / "examples" / "servo_actuator.toml", design)
    with _serving(folder, design) as served, _open(browser, served) as tab:
        tab.app = served
        yield tab


def _cli_phase_margin(app, values: dict) -> dict:
    """``analyze closed-loop --json`` of the app's design file with ``values`` set, written to a file of its own."""
    design = Design.load(app["design"])
    target = app["folder"] / ("cli-" + "-".join(f"{k}-{v}" for k, v in values.items()) + ".toml")
    design.with_values(values).save(target)
    done, cli = _cli_json("analyze", "closed-loop", "--design", str(target), "--controller", design.controller,
                          "--sampling", "none", cwd=app["folder"])
    assert done.returncode == 0, done.stderr
    return cli["controllers"][design.controller]["margins"]


def test_the_valve_model_is_set_on_the_page_as_in_the_design_file(servo):
    """[valve]: a first-order valve of 2 ms, then 5 ms: the phase margin and the valve bandwidth of the file's."""
    app = servo.app
    dynamics = servo.locator(".ehss-valve-dynamics select")
    assert dynamics.input_value() == "second_order"
    assert _limit(servo, "valve_bandwidth_rad_s") == pytest.approx(2 * math.pi * 200.0, rel=1e-12)
    second_order = _number(servo, "phase_margin_deg")
    assert second_order == _cli_phase_margin(app, {})["phase_margin_deg"]
    field = servo.locator(".ehss-valve-time-constant input")
    field.fill("0.002")
    field.press("Enter")
    _wait_updated(servo, change="valve.time_constant = 0.002")
    dynamics.select_option("first_order")
    _wait_updated(servo, change="valve.dynamics = first_order")
    first = _cli_phase_margin(app, {"valve.time_constant": 0.002, "valve.dynamics": "first_order"})
    assert _number(servo, "phase_margin_deg") == first["phase_margin_deg"] != second_order
    assert _limit(servo, "valve_bandwidth_rad_s") == pytest.approx(1 / 0.002, rel=1e-12)   # the lag's -3 dB
    field.fill("0.005")
    field.press("Enter")
    _wait_updated(servo, change="valve.time_constant = 0.005")
    slower = _cli_phase_margin(app, {"valve.time_constant": 0.005, "valve.dynamics": "first_order"})
    assert _number(servo, "phase_margin_deg") == slower["phase_margin_deg"] < first["phase_margin_deg"]
    assert _limit(servo, "valve_bandwidth_rad_s") == pytest.approx(1 / 0.005, rel=1e-12)
    assert not servo.errors, servo.errors


# ----------------------------------------------------------------------------- the tune button

#: The press with one requirement and a tune of one bandwidth over a narrow range (a few seconds).
QUICK_TUNE = """
[requirements]
phase_margin_deg = 45.0

[tune]
objective = "tracking_bandwidth"
parameters = ["bsmc.bandwidth"]
bounds = { "bsmc.bandwidth" = [20.0, 40.0] }
tolerance = 0.1
worst_case = false
monte_carlo_draws = 0
max_rounds = 1
"""


@pytest.fixture(scope="module")
def quick(tmp_path_factory, browser):
    folder = tmp_path_factory.mktemp("tune")
    press = (ROOT / "examples" / "press.toml").read_text()
    design = folder / "quick.toml"
    design.write_text(press.split("\n[requirements]")[0].replace('name = "press"', 'name = "quick"') + QUICK_TUNE)
    with _serving(folder, design) as served, _open(browser, served) as tab:
        tab.app = served
        yield tab


def test_the_tune_button_runs_tune_from_the_shown_design_and_shows_the_tuned_one(quick):
    """``Run tune``: ``ehss-design tune`` of the shown design writes NAME-tuned.toml; the page then shows it."""
    app = quick.app
    assert Design.load(app["design"]).table("bsmc")["bandwidth"] == 30.0
    # the current point: the observer bandwidth moved on the page (tune keeps it: its [tune] searches bsmc only)
    field = quick.locator(".ehss-observer-bandwidth input")
    field.fill("350")
    field.press("Enter")
    _wait_updated(quick, change="observer.bandwidth = 350")
    quick.locator(".ehss-tune button").click()
    deadline = time.monotonic() + 600
    while "tune (exit" not in _text(quick, "ehss-message"):
        assert time.monotonic() < deadline, _text(quick, "ehss-message")[-300:]
        quick.wait_for_timeout(200)
    message = _text(quick, "ehss-message")
    target = app["folder"] / "quick-tuned.toml"
    assert "tune (exit 0)" in message and str(target) in message, message[-400:]
    tuned = Design.load(target)
    bandwidth = tuned.table("bsmc")["bandwidth"]
    assert 20.0 <= bandwidth <= 40.0 and bandwidth != 30.0
    assert tuned.observer_bandwidth == 350.0 != Design.load(app["design"]).observer_bandwidth
    # the page shows the tuned design: its value in the field, then its loop (analyze closed-loop's of the file)
    field = quick.locator(".ehss-bsmc-bandwidth input")
    deadline = time.monotonic() + 60
    while field.input_value() != f"{bandwidth:.6g}":
        assert time.monotonic() < deadline, field.input_value()
        quick.wait_for_timeout(100)
    _wait_updated(quick)
    done, cli = _cli_json("analyze", "closed-loop", "--design", str(target), "--controller", "cfo", "--sampling",
                          "none", cwd=app["folder"])
    assert done.returncode == 0, done.stderr
    assert _number(quick, "phase_margin_deg") == cli["controllers"]["cfo"]["margins"]["phase_margin_deg"] >= 45.0
    assert not quick.errors, quick.errors
