"""The design page in a real headless Chromium (playwright driving Debian's ``/usr/bin/chromium``).

``ehss-design app`` is started on a free port of 127.0.0.1 in a fresh process;
the test waits for the page, moves the observer-bandwidth slider and checks
that the phase margin shown becomes the one ``ehss-design analyze closed-loop``
prints for the new bandwidth, saves the design file and loads it with
``Design.load``, and types a bad value: the command line's error line appears
beside the field and the views keep the last good design. The latencies (change
to the phase margin shown; change to every view updated) are printed and
written to the server's log; nothing is asserted on them. Set
``EHSS_APP_SCREENSHOT=FILE.png`` to keep a screenshot of the page (the README's).
Skips, saying why, only without Chromium or the ``playwright`` package.
"""

import json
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


@pytest.fixture(scope="module")
def app(tmp_path_factory):
    """``ehss-design app --design press.toml --no-browser --port P`` in a fresh process, cwd a temporary folder."""
    chromium = _chromium()
    if chromium is None:
        pytest.skip("no Chromium found (/usr/bin/chromium); install it with `apt-get install -y chromium`")
    pytest.importorskip("playwright.sync_api", reason="the playwright package drives the browser (.[test])")
    pytest.importorskip("bokeh", reason="the page needs Bokeh (.[app])")
    folder = tmp_path_factory.mktemp("app")
    design = folder / "press.toml"
    shutil.copy(ROOT / "examples" / "press.toml", design)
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
        yield {"url": f"http://127.0.0.1:{port}/", "folder": folder, "design": design, "log": log,
               "chromium": chromium}
    finally:
        server.terminate()
        try:
            server.wait(30)
        except subprocess.TimeoutExpired:
            server.kill()
    print(log.read_text())


@pytest.fixture(scope="module")
def page(app):
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=app["chromium"], args=FLAGS)
        try:
            tab = browser.new_page(viewport={"width": 1400, "height": 1150})
            errors = []
            tab.on("pageerror", lambda exc: errors.append(str(exc)))
            tab.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            tab.goto(app["url"])
            _wait_updated(tab)
            tab.errors = errors
            yield tab
        finally:
            browser.close()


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
    titles = page.evaluate("() => [...Bokeh.documents[0].all_models].filter(m => m.type === 'Title').map(m => m.text)")
    for view in ("Loop L(jw)", "Phase", "Nyquist", "Poles", "Step", "Scenario", "Command u"):
        assert any(t.startswith(view) for t in titles), (view, titles)
    assert not page.errors, page.errors


def test_moving_the_observer_bandwidth_slider_gives_the_command_lines_phase_margin(app, page, capsys):
    before = _phase_margin_text(page)
    field = page.locator(".ehss-observer-bandwidth input")
    old_bandwidth = float(field.input_value())
    handle = page.locator(".ehss-observer-bandwidth-slider .noUi-handle")
    box = handle.bounding_box()
    y = box["y"] + box["height"] / 2
    page.mouse.move(box["x"] + box["width"] / 2, y)
    page.mouse.down()
    start = time.perf_counter()
    page.mouse.move(box["x"] + box["width"] / 2 + 45, y, steps=4)
    page.mouse.up()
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
    every = time.perf_counter() - start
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
    with capsys.disabled():
        print(f"\napp latency (browser): observer bandwidth {old_bandwidth:g} -> {new_bandwidth:g} rad/s: phase "
              f"margin shown {1e3 * shown:.0f} ms after the slider moved, every view {1e3 * every:.0f} ms "
              f"(load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs)")
    screenshot = os.environ.get("EHSS_APP_SCREENSHOT")
    if screenshot:
        page.screenshot(path=screenshot, full_page=True)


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
    from ehss_design.presentation.app.page import TUNE_AVAILABLE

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
    assert (page.locator(".ehss-tune").count() == 1) == TUNE_AVAILABLE
