"""The HTML report in a real browser (headless Chromium).

Checks the committed example ``examples/paper-report/report.html`` and a freshly built
report: every figure decodes to a non-zero natural size, nothing is fetched
from the network (a Content-Security-Policy that allows only inline styles and
data URIs reports any attempt), the console has no errors, and a screenshot is
written and is not blank. Skips, saying why, only when no Chromium is installed
(``.ci/run`` installs Debian's ``chromium``).
"""

import json
import os
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.browser

ROOT = Path(__file__).resolve().parents[1]
PAPER_REPORT = ROOT / "examples" / "paper-report" / "report.html"

FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync"]

# Injected into a copy of the page: records errors and, once every image has decoded
# (or failed), writes the images' natural sizes into the DOM for --dump-dom to return.
PROBE = """
<meta http-equiv="Content-Security-Policy" content="default-src 'none'; img-src data:; style-src 'unsafe-inline'; script-src 'unsafe-inline'">
<script>
window.__errors = [];
window.addEventListener('error', function (e) { window.__errors.push('error: ' + (e.message || (e.target && e.target.outerHTML ? e.target.outerHTML.slice(0, 80) : 'resource'))); }, true);
window.addEventListener('securitypolicyviolation', function (e) { window.__errors.push('csp: ' + e.blockedURI + ' ' + e.violatedDirective); });
(function () { var original = console.error; console.error = function () { window.__errors.push('console: ' + Array.prototype.join.call(arguments, ' ')); original.apply(console, arguments); }; })();
window.addEventListener('load', function () {
  var images = Array.prototype.slice.call(document.images);
  Promise.all(images.map(function (img) { return img.decode().then(function () { return null; }, function (err) { return String(err); }); }))
    .then(function (decodeErrors) {
      var out = document.createElement('pre');
      out.id = 'ehss-probe';
      out.textContent = JSON.stringify({
        images: images.map(function (img, i) { return {alt: img.alt, width: img.naturalWidth, height: img.naturalHeight, decode_error: decodeErrors[i]}; }),
        errors: window.__errors,
        title: document.title,
        sections: document.querySelectorAll('section').length,
        maths: Array.prototype.slice.call(document.querySelectorAll('math')).map(function (m) { var r = m.getBoundingClientRect(); return [r.width, r.height]; }),
        math_display: Array.prototype.slice.call(document.querySelectorAll('math')).slice(0, 1).map(function (m) { return getComputedStyle(m).display; }),
        width: window.innerWidth,
        wrapped_numbers: Array.prototype.slice.call(document.querySelectorAll('td.num')).filter(function (td) { var r = document.createRange(); r.selectNodeContents(td); var lines = {}; Array.prototype.forEach.call(r.getClientRects(), function (b) { if (b.width > 0) { lines[Math.round(b.top)] = 1; } }); return Object.keys(lines).length > 1; }).map(function (td) { return td.textContent; }),
        numbers: document.querySelectorAll('td.num').length,
        tables: Array.prototype.slice.call(document.querySelectorAll('.table-wrap')).map(function (w) { var c = w.querySelector('.caption'); var t = w.querySelector('table'); return {caption: c ? c.textContent : '', overflow: t.scrollWidth > w.clientWidth + 1, header: Array.prototype.slice.call(t.querySelectorAll('th')).map(function (th) { return th.textContent; }), cells: Array.prototype.slice.call(t.querySelectorAll('tbody tr')).map(function (tr) { return Array.prototype.slice.call(tr.children).map(function (td) { return [td.textContent, td.className, getComputedStyle(td).fontWeight]; }); })}; })
      });
      document.body.appendChild(out);
    });
});
</script>
"""


def _chromium():
    for candidate in ("/usr/bin/chromium", shutil.which("chromium"), shutil.which("chromium-browser"),
                      shutil.which("google-chrome")):
        if candidate and os.access(candidate, os.X_OK):
            return candidate
    return None


@pytest.fixture(scope="module")
def chromium():
    path = _chromium()
    if path is None:
        pytest.skip("no Chromium found (/usr/bin/chromium); install it with "
                    "`apt-get install -y chromium` to run the browser check")
    return path


def _run(chromium, tmp_path, *args, timeout=90):
    profile = tmp_path / f"profile-{len(list(tmp_path.iterdir()))}"
    cmd = [chromium, *FLAGS, f"--user-data-dir={profile}", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)


def _probe(chromium, html_path: Path, tmp_path: Path) -> dict:
    html = html_path.read_text(encoding="utf-8")
    assert "<head>" in html
    probed = tmp_path / "probed.html"
    probed.write_text(html.replace("<head>", "<head>" + PROBE, 1), encoding="utf-8")
    proc = _run(chromium, tmp_path, "--virtual-time-budget=10000", "--window-size=1280,2400", "--dump-dom",
                probed.as_uri())
    match = re.search(r'<pre id="ehss-probe">(.*?)</pre>', proc.stdout, re.S)
    assert match, f"probe did not run; chromium stderr:\n{proc.stderr[-2000:]}"
    import html as html_mod

    return json.loads(html_mod.unescape(match.group(1)))


def _screenshot(chromium, html_path: Path, tmp_path: Path) -> np.ndarray:
    import matplotlib.image

    shot = tmp_path / "screenshot.png"
    proc = _run(chromium, tmp_path, f"--screenshot={shot}", "--window-size=1280,2400",
                "--hide-scrollbars", html_path.as_uri())
    assert shot.exists() and shot.stat().st_size > 0, proc.stderr[-2000:]
    return matplotlib.image.imread(shot)


def _check_page(chromium, html_path, tmp_path, min_figures, min_maths=5, min_sections=5):
    probe = _probe(chromium, html_path, tmp_path)
    assert probe["errors"] == []
    assert len(probe["images"]) == html_path.read_text(encoding="utf-8").count("<img ")
    assert len(probe["images"]) >= min_figures
    for image in probe["images"]:
        assert image["decode_error"] is None, image
        assert image["width"] > 0 and image["height"] > 0, image
    assert probe["sections"] >= min_sections
    # MathML is rendered natively: every math element has a size, and a fraction is taller than a line of text
    assert len(probe["maths"]) >= min_maths
    assert all(w > 0 and h > 0 for w, h in probe["maths"]), probe["maths"]
    if min_maths:
        assert max(h for _, h in probe["maths"]) > 1.5 * min(h for _, h in probe["maths"])
    pixels = _screenshot(chromium, html_path, tmp_path)
    grey = pixels[..., :3].mean(axis=2)
    # not blank: a real page has dark text on a light background
    assert grey.std() > 0.05
    assert (grey < 0.5).mean() > 0.005
    return probe


def test_committed_paper_report_in_chromium(chromium, tmp_path):
    if not PAPER_REPORT.exists():
        pytest.fail(f"{PAPER_REPORT} is missing; regenerate it with `ehss-design report`")
    probe = _check_page(chromium, PAPER_REPORT, tmp_path, min_figures=10)
    assert probe["title"].startswith("Design report: paper")
    _check_tables(probe)


def _table(probe, caption_start):
    found = [t for t in probe["tables"] if t["caption"].startswith(caption_start)]
    assert len(found) == 1, [t["caption"] for t in probe["tables"]]
    return found[0]


def _check_tables(probe):
    """At 1280 px: no number broken across lines; verdict colours follow the verdict; units typeset."""
    assert probe["width"] == 1280
    assert probe["numbers"] > 200 and probe["wrapped_numbers"] == [], probe["wrapped_numbers"][:10]
    margins = _table(probe, "Stability and margins")
    assert not margins["overflow"], "the margins table is wider than the page at 1280 px"
    # the error-tracking confirmation never calls an infinite expectation met by a finite simulated value
    tracking = _table(probe, "Time-domain confirmation")
    for row in tracking["cells"]:
        expected, simulated, agrees = row[-3][0], row[-2][0], row[-1][0]
        assert not (expected.startswith("inf") and simulated not in ("inf", "-") and agrees == "yes"), row
    # Physical validity: "no" (not saturated, within the stroke) is the good answer, so it is not red
    validity = _table(probe, "Physical validity of every run")
    answers = [cell for row in validity["cells"] for cell in row[-3:]]
    assert answers and {text for text, _, _ in answers} <= {"yes", "no"}
    for text, cls, _ in answers:
        assert cls == ("good" if text == "no" else "bad"), (text, cls)
    # a closed loop's "stable: yes" is good
    cells = [cell for t in probe["tables"] for row in t["cells"] for cell in row]
    assert all(cls != "bad" for text, cls, _ in cells if text == "yes" and cls), "a good yes coloured bad"
    headers = " ".join(h for t in probe["tables"] for h in t["header"])
    shown = " ".join(text for t in probe["tables"] for row in t["cells"] for text, _, _ in row) + " " + headers
    assert "^" not in shown and not re.search(r"\de[-+]\d", shown), re.findall(r"\S*(?:\^|\de[-+]\d)\S*", shown)[:10]
    assert "m/s³" in headers and "×10" in shown


def test_committed_paper_audit_in_chromium(chromium, tmp_path):
    from ehss_design.presentation.report.audit_report import AUDIT_STAGES

    probe = _check_page(chromium, PAPER_REPORT.with_name("audit.html"), tmp_path, min_figures=0, min_maths=0,
                        min_sections=len(AUDIT_STAGES))
    assert probe["title"].startswith("The paper audit")


def test_fresh_report_in_chromium(chromium, tmp_path, monkeypatch):
    from ehss_design.design import Design
    from ehss_design.presentation.report import builder, build_report
    from ehss_design.presentation.report.design_report import inputs_section, observers_section, plant_section

    monkeypatch.setattr(builder, "STAGES", [("inputs", "Inputs", inputs_section),
                                            ("plant", "Plant", plant_section),
                                            ("observers", "Observers", observers_section)])
    out = tmp_path / "report"
    build_report(Design.paper().with_values({"design.name": "fresh"}), out, quiet=True)
    _check_page(chromium, out / "report.html", tmp_path, min_figures=1)


def test_probe_detects_a_broken_figure_and_a_network_fetch(chromium, tmp_path):
    # the check itself must be able to fail: a corrupt data URI and an external image
    page = tmp_path / "bad.html"
    page.write_text("<!DOCTYPE html><html><head><title>x</title></head><body>"
                    "<section></section>" * 5 +
                    '<img src="data:image/png;base64,AAAA" alt="broken">'
                    '<img src="http://192.0.2.1/x.png" alt="remote"></body></html>')
    probe = _probe(chromium, page, tmp_path)
    sizes = {i["alt"]: (i["width"], i["height"]) for i in probe["images"]}
    assert sizes["broken"] == (0, 0)
    assert any(e.startswith("csp:") for e in probe["errors"])


def test_committed_report_prints_to_pdf(chromium, tmp_path):
    # the print stylesheet must give a multi-page PDF (A4, figures kept whole)
    pdf = tmp_path / "report.pdf"
    proc = _run(chromium, tmp_path, f"--print-to-pdf={pdf}", "--no-pdf-header-footer", PAPER_REPORT.as_uri())
    assert pdf.exists(), proc.stderr[-2000:]
    data = pdf.read_bytes()
    assert data.startswith(b"%PDF")
    pages = len(re.findall(rb"/Type\s*/Page[^s]", data))
    assert pages >= 5, pages
