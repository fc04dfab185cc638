"""Hostile but realistic input to every command: one line, the documented exit status, nothing half-written.

One test (or one parametrised family) per class of the hostile-input issue, then a
property-based test of the entry point over random argument lists and random
design files (text and bytes). Every case runs ``ehss_design.cli.main`` in this
process; the expected status is 2 for bad input and 1 for a failed verdict.
"""

import contextlib
import json
import os
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from ehss_design import cli

ROOT = Path(__file__).resolve().parents[1]
DOCUMENTED = {0, 1, 2, 130}

#: Every command that reads a design file, with arguments that keep it cheap.
DESIGN_COMMANDS = {
    "gains": ["gains"],
    "derive": ["derive"],
    "analyze observers": ["analyze", "observers", "--no-simulate", "--no-sweep"],
    "analyze closed-loop": ["analyze", "closed-loop", "--controller", "pid", "--sampling", "none"],
    "simulate": ["simulate", "--controller", "pid", "--duration", "0.01"],
    "sweep": ["sweep", "--controller", "pid", "--duration", "0.01", "--no-margins", "--quiet"],
    "report": ["report", "--quiet"],
    "export": ["export", "--controller", "pid"],
}

#: Commands that need an output (``-o``) to run at all.
NEEDS_OUTPUT = {"sweep", "export"}


def run(capsys, argv):
    """``(status, stdout, stderr)`` of the CLI; argparse's own exits count as their status."""
    try:
        status = cli.main([str(a) for a in argv])
    except SystemExit as exc:   # pragma: no cover - main returns; kept so a regression reads clearly
        status = exc.code if isinstance(exc.code, int) else 2
    out, err = capsys.readouterr()
    return status, out, err


def assert_one_line(status, out, err, expected=2, field=None):
    assert "Traceback" not in err and "Traceback" not in out, err[-2000:]
    assert status == expected, (status, err[-500:])
    lines = [line for line in err.strip().splitlines() if line.strip()]
    assert len(lines) == 1, err
    if field is not None:
        assert field in lines[0], lines[0]
    return lines[0]


def _args(tmp_path, name, design):
    argv = list(DESIGN_COMMANDS[name]) + ["--design", str(design)]
    if name in NEEDS_OUTPUT or name == "report":
        argv += ["-o", str(tmp_path / "out")]
    return argv


# ----------------------------------------------------------------------------- 1. extreme finite numbers

@pytest.mark.parametrize("argv, field", [
    (["gains", "--observer", "cfo", "--bandwidth", "1e300"], "--bandwidth"),
    (["gains", "--observer", "eso", "--bandwidth", "1e-300"], "--bandwidth"),
    (["gains", "--controller", "bsmc", "--bandwidth", "1e300"], "--bandwidth"),
    (["gains", "--controller", "pid", "--bandwidth", "1e-300"], "--bandwidth"),
    (["gains", "--controller", "ladrc", "--bandwidth", "40", "--observer-bandwidth", "1e300"], "bandwidth"),
    (["check", "--observer", "cfo", "--gains", "l1=1e300,l2=1,l3=1,filter_gain=1"], "l1"),
    (["check", "--observer", "eso", "--gains", "le1=1,le2=1e-300,le3=1,le4=1"], "le2"),
    (["analyze", "observers", "--bandwidth", "1e300"], "--bandwidth"),
    (["analyze", "observers", "--frequency", "1e300"], "--frequency"),
    (["analyze", "closed-loop", "--load", "1e300"], "load"),
    (["analyze", "closed-loop", "--bandwidth", "1e-300"], "--bandwidth"),
    (["simulate", "--duration", "1e300"], "duration"),
    (["simulate", "--step", "1e-300"], "step"),
    (["simulate", "--sample-period", "1e300"], "sample"),
    (["simulate", "--f-d", "1e300"], "f_d"),
    (["export", "--sample-period", "1e-300", "-o", "{tmp}/x"], "sample"),
    (["sweep", "--bandwidth", "1e300", "-o", "{tmp}/x"], "bandwidth"),
])
def test_extreme_numbers_are_refused_with_the_field(capsys, tmp_path, argv, field):
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    assert_one_line(*run(capsys, argv), field=field)
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("key, value", [("m", "1e300"), ("V_t", "1e-300"), ("beta_e", "1e308"), ("A", "1e-300"),
                                        ("P_s", "1e300"), ("k_t", "1e300"), ("stroke", "1e-300")])
def test_extreme_plant_parameters_in_a_design_file(capsys, tmp_path, key, value):
    design = tmp_path / "d.toml"
    design.write_text(f"[plant]\n{key} = {value}\n")
    for name in ("gains", "simulate", "analyze closed-loop", "report"):
        assert_one_line(*run(capsys, _args(tmp_path, name, design)), field=f"plant.{key}")
    assert not (tmp_path / "out").exists()


# ----------------------------------------------------------------------------- 2. files that are not UTF-8

@pytest.mark.parametrize("content", [b"\xff\xfe[\x00p\x00l\x00a\x00n\x00t\x00]\x00", b"\x89PNG\r\n\x1a\n\x00\x00\xff",
                                     "[design]\nname = 'caf\u00e9'\n".encode("latin-1")])
@pytest.mark.parametrize("name", sorted(DESIGN_COMMANDS))
def test_a_design_file_that_is_not_utf8(capsys, tmp_path, content, name):
    design = tmp_path / "d.toml"
    design.write_bytes(content)
    assert_one_line(*run(capsys, _args(tmp_path, name, design)), field="UTF-8")
    assert not (tmp_path / "out").exists()


# ----------------------------------------------------------------------------- 3. sizes that exhaust memory

@pytest.mark.parametrize("argv, field", [
    (["simulate", "--duration", "1e6"], "duration"),
    (["simulate", "--step", "1e-9"], "step"),
    (["simulate", "--output-period", "1e-9", "--step", "1e-9", "--duration", "1"], "step"),
    (["sweep", "--bandwidth", "100:1000:1000000", "-o", "{tmp}/x"], "bandwidth"),
    (["sweep", "--uncertainty", "m=uniform:10%", "--draws", "100000000", "-o", "{tmp}/x"], "draws"),
    (["analyze", "observers", "--sweep", "1:1e5:10000000"], "sweep"),
])
def test_sizes_are_checked_before_allocating(capsys, tmp_path, argv, field):
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    status, out, err = run(capsys, argv)
    assert_one_line(status, out, err, field=field)
    assert "limit" in err or "at most" in err or "<=" in err or "too" in err, err
    assert not (tmp_path / "x").exists()


# ----------------------------------------------------------------------------- 4. expressions of t

@pytest.mark.parametrize("expr", ["Heaviside(t - 1)", "Min(t, 1)", "Max(t, 0.1)", "sign(sin(t))", "Abs(t - 1)",
                                  "abs(t)"])
def test_non_smooth_references_are_refused_with_the_smooth_helpers(capsys, expr):
    status, out, err = run(capsys, ["simulate", "--x-d", expr, "--duration", "0.01"])
    assert_one_line(status, out, err, field="x_d")
    assert "four times" in err and "smooth_step" in err


@pytest.mark.parametrize("expr", ["9**9**9", "t**(10**10)", "1e400*t", "t.subs(t, 1)", "__import__('os')",
                                  "(lambda: 1)()", "sin(" * 200 + "t" + ")" * 200, "t" + "+t" * 3000])
def test_expressions_are_parsed_by_a_bounded_grammar(capsys, expr):
    status, out, err = run(capsys, ["simulate", "--f-d", expr, "--duration", "0.01"])
    assert_one_line(status, out, err, field="f_d")


def test_a_smooth_step_reference_runs(capsys):
    status, out, err = run(capsys, ["simulate", "--x-d", "0.005*smooth_step(t, 0, 0.5)", "--duration", "0.01",
                                    "--controller", "cfo", "--json"])
    assert status == 0 and json.loads(out)["controllers"]["cfo"]["status"] == "ok"


def test_a_non_smooth_scenario_table_stops_the_report_before_any_work(capsys, tmp_path):
    design = tmp_path / "d.toml"
    design.write_text("[design]\nextends = 'paper'\n[scenario.jump]\nx_d = 'Heaviside(t - 0.1)'\nf_d = '0'\n")
    assert_one_line(*run(capsys, _args(tmp_path, "report", design)), field="scenario.jump")
    assert not (tmp_path / "out").exists()


# ----------------------------------------------------------------------------- 5. output paths

@pytest.mark.parametrize("argv", [
    ["simulate", "--duration", "0.01", "--plot", "{file}"],
    ["simulate", "--duration", "0.01", "--plot", "{file}/below"],
    ["analyze", "observers", "--no-simulate", "--plot", "{file}"],
    ["analyze", "closed-loop", "--plot", "{file}/below"],
    ["sweep", "--duration", "0.01", "-o", "{file}"],
    ["sweep", "--duration", "0.01", "-o", "{tmp}/ok", "--plot", "{file}/below"],
    ["report", "-o", "{file}"],
    ["report", "-o", "{file}/below"],
    ["export", "-o", "{file}"],
    ["schema", "-o", "{file}/below"],
    ["report", "-o", ""],
])
def test_outputs_are_checked_before_any_work(capsys, tmp_path, monkeypatch, argv):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a directory")
    argv = [a.replace("{file}", str(blocker)).replace("{tmp}", str(tmp_path)) for a in argv]
    from ehss_design.simulation import engine

    def no_work(*args, **kwargs):   # nothing is simulated before the output is checked
        raise AssertionError("simulated before the output check")

    monkeypatch.setattr(engine, "run", no_work)
    assert_one_line(*run(capsys, argv))
    assert blocker.read_text() == "not a directory" and not (tmp_path / "ok").exists()


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only directories")
def test_an_unwritable_directory(capsys, tmp_path):   # pragma: no cover - CI runs as root
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o500)
    assert_one_line(*run(capsys, ["report", "-o", str(locked / "r")]), field="--output")


# ----------------------------------------------------------------------------- 6. one strict loader

@pytest.mark.parametrize("content, field", [("[plnat]\nm = 30.0\n", "plnat"), ("[plant]\nmass = 30.0\n", "mass"),
                                            ("[observer]\nbandwith = 450.0\n", "bandwith")])
@pytest.mark.parametrize("name", sorted(DESIGN_COMMANDS))
def test_every_command_rejects_unknown_tables_and_keys(capsys, tmp_path, name, content, field):
    design = tmp_path / "d.toml"
    design.write_text(content)
    assert_one_line(*run(capsys, _args(tmp_path, name, design)), field=field)
    assert not (tmp_path / "out").exists()


# ----------------------------------------------------------------------------- 7. someone else's report

def test_the_name_comes_from_the_file_and_another_designs_report_is_kept(capsys, tmp_path, monkeypatch):
    from ehss_design.presentation.report import builder
    from ehss_design.presentation.report.design_report import inputs_section

    monkeypatch.setattr(builder, "STAGES", [("inputs", "The design", inputs_section)])
    out = tmp_path / "reports"
    (tmp_path / "mine.toml").write_text("[plant]\nm = 40.0\n")
    (tmp_path / "yours.toml").write_text("[plant]\nm = 50.0\n")
    assert run(capsys, ["report", "--design", tmp_path / "mine.toml", "-o", out, "--quiet"])[0] == 0
    before = (out / "design.toml").read_bytes()
    assert_one_line(*run(capsys, ["report", "--design", tmp_path / "yours.toml", "-o", out, "--quiet"]),
                    field="--overwrite")
    assert (out / "design.toml").read_bytes() == before and b"mine" in before
    assert run(capsys, ["report", "--design", tmp_path / "yours.toml", "-o", out, "--quiet", "--overwrite"])[0] == 0
    assert b"yours" in (out / "design.toml").read_bytes()


# ----------------------------------------------------------------------------- 8. the sweep journal
# (concurrent resumes, the lock and its stale takeover, and duplicate lines are tested in
#  tests/test_studies_lock.py and tests/test_studies_journal.py)

def test_resume_and_overwrite_together_are_refused(capsys, tmp_path):
    assert_one_line(*run(capsys, ["sweep", "-o", tmp_path / "s", "--resume", "--overwrite"]), field="--resume")


# ----------------------------------------------------------------------------- 9. --json on failure

@pytest.mark.parametrize("argv, status", [
    (["gains", "--bandwidth", "-5"], 2),
    (["simulate", "--duration", "abc"], 2),
    (["nonsense-command"], 2),
    (["check", "--observer", "cfo", "--gains", "l1=1,l2=1,l3=1,filter_gain=100"], 1),
])
def test_json_errors_are_json_on_stdout_too(capsys, argv, status):
    got, out, err = run(capsys, argv + ["--json"])
    assert got == status and "Traceback" not in err
    data = json.loads(out)
    if status == 2:
        assert set(data["error"]) >= {"message", "field", "value", "exit_status"}
        assert data["error"]["exit_status"] == 2 and err.strip()
    else:
        assert data["exit_status"] == 1


def test_an_interrupt_is_130_with_a_json_error(capsys, monkeypatch):
    from ehss_design.cli.commands import design as design_commands

    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(design_commands.Gains, "run", staticmethod(interrupted))
    status, out, err = run(capsys, ["gains", "--json"])
    assert status == 130 and json.loads(out)["error"]["exit_status"] == 130 and "interrupted" in err


# ----------------------------------------------------------------------------- 10. exit statuses

def test_failed_verdicts_exit_1(capsys, tmp_path):
    unstable = ["check", "--observer", "cfo", "--gains", "l1=1,l2=1,l3=1,filter_gain=100"]
    assert run(capsys, unstable)[0] == 1
    design = tmp_path / "bad.toml"
    design.write_text("[design]\nextends = 'paper'\n[pid]\nkp = 1e6\nki = 0.0\nkd = 0.0\n")     # a PID far too stiff for the actuator
    status, out, _ = run(capsys, ["analyze", "closed-loop", "--design", design, "--controller", "pid", "--sampling",
                                  "none", "--json"])
    assert status == 1 and json.loads(out)["exit_status"] == 1


def test_the_last_resort_handler_and_debug(capsys, monkeypatch):
    from ehss_design.cli.commands import design as design_commands

    def broken(args):
        raise RuntimeError("a bug")

    monkeypatch.setattr(design_commands.Gains, "run", staticmethod(broken))
    status, out, err = run(capsys, ["gains"])
    assert_one_line(status, out, err, expected=1, field="gains")
    assert "a bug" in err and "--debug" in err
    with pytest.raises(RuntimeError, match="a bug"):
        cli.main(["gains", "--debug"])


# ----------------------------------------------------------------------------- 11. physical validity

def test_a_load_beyond_the_force_capacity_is_refused_everywhere(capsys):
    # P_s A = 9047 N for the paper's plant: 1e5 N cannot be held at rest
    for argv in (["simulate", "--f-d", "1e5", "--duration", "0.01"], ["analyze", "closed-loop", "--load", "1e5"]):
        status, out, err = run(capsys, argv)
        assert_one_line(status, out, err)
        assert "capacity" in err or "P_s" in err, err


def test_non_finite_routh_rows_are_never_a_pass():
    from ehss_design.design import observers
    from ehss_design.errors import InputError

    with pytest.raises(InputError):
        observers.check_stability(observers.CFOGains(l1=float("inf"), l2=1.0, l3=1.0, filter_gain=1.0))
    with pytest.raises(InputError):
        observers.check_stability(observers.CFOGains(l1=float("nan"), l2=1.0, l3=1.0, filter_gain=1.0))


# ----------------------------------------------------------------------------- 12. small ones

def test_json_into_a_closed_pipe_is_quiet():
    code = ("import subprocess, sys; p = subprocess.Popen([sys.executable, '-m', 'ehss_design', 'schema', '--json'], "
            "stdout=subprocess.PIPE, stderr=subprocess.PIPE); p.stdout.read(10); p.stdout.close(); "
            "err = p.stderr.read().decode(); p.wait(); print(repr(err)); sys.exit(p.returncode)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                          env=dict(os.environ, PYTHONPATH=str(ROOT)))
    assert "Traceback" not in done.stdout and "BrokenPipe" not in done.stdout, done.stdout
    assert done.returncode in (0, 1, -signal.SIGPIPE, 128 + signal.SIGPIPE)


def test_toml_writer_refuses_nan_and_quotes_keys(tmp_path):
    import tomllib

    from ehss_design.errors import InputError
    from ehss_design.model.schema import write_toml

    write_toml(tmp_path / "a.toml", {"table": {"odd key": 1.0, "inf": float("inf")}})
    assert tomllib.loads((tmp_path / "a.toml").read_text()) == {"table": {"odd key": 1.0, "inf": float("inf")}}
    with pytest.raises((InputError, ValueError)):
        write_toml(tmp_path / "b.toml", {"table": {"x": float("nan")}})
    assert not (tmp_path / "b.toml").exists()


@pytest.mark.parametrize("argv, field", [
    (["sweep", "--bandwidth", "900,450,100", "-o", "{tmp}/s"], "bandwidth"),
    (["sweep", "--draws", "5", "-o", "{tmp}/s"], "draws"),
    (["analyze", "observers", "--sweep", "900,100"], "sweep"),
])
def test_quietly_accepted_before_now_refused(capsys, tmp_path, argv, field):
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    assert_one_line(*run(capsys, argv), field=field)


# ----------------------------------------------------------------------------- property-based

def _option_values():
    numbers = st.one_of(st.floats(allow_nan=True, allow_infinity=True).map(repr),
                        st.sampled_from(["1e308", "-1e308", "1e-320", "-0.0", "0", "nan", "inf", "-inf", "1e999",
                                         "0x10", "1_000", "", " ", "--", "450", "0.001"]))
    text = st.text(alphabet=st.characters(codec="utf-8", exclude_categories=("Cs",)), max_size=20)
    return st.one_of(numbers, text, st.sampled_from(["cfo", "eso", "pid", "ladrc", "all", "zoh", "x1=1e-3",
                                                     "m=uniform:20%", "100:1000:3", "sin(t)", "t**9**9"]))


_PARSER = cli.build_parser()


def _commands():
    """(words, options) of every command, read from the real parser."""
    import argparse

    out = []

    def walk(parser, words):
        subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
        if not subs:
            out.append((words, sorted({o for a in parser._actions for o in a.option_strings
                                       if o.startswith("--") and o not in ("--help", "--debug")})))
            return
        for name, sub in subs[0].choices.items():
            walk(sub, words + [name])

    walk(_PARSER, [])
    return out


#: Left out of the random search: they run for seconds to minutes by design (tested above with cases), or
#: serve until interrupted (``app``: its bad input is tested in tests/test_app.py).
SLOW_COMMANDS = {("report",), ("sweep",), ("bench",), ("app",)}
CHEAP = [c for c in _commands() if tuple(c[0]) not in SLOW_COMMANDS]


@st.composite
def argument_lists(draw):
    words, options = draw(st.sampled_from(CHEAP))
    argv = list(words)
    for option in draw(st.lists(st.sampled_from(options or ["--json"]), max_size=4)):
        argv.append(option)
        if draw(st.booleans()):
            argv.append(draw(_option_values()))
    if words[:1] == ["simulate"]:
        argv += ["--duration", "0.002"]           # keep a valid simulation short
    if words[:2] == ["analyze", "observers"]:
        argv += ["--no-simulate", "--no-sweep"]
    if words[:1] == ["export"]:
        argv += ["-o", "{tmp}/export"]
    return argv + (["--json"] if draw(st.booleans()) else [])


def _check(capsys, argv):
    # random arguments name random output paths (`-o inf`, `--plot 100:1000:3`): relative ones land
    # in a directory of their own, never in the repository
    with tempfile.TemporaryDirectory(prefix="ehss-hostile-") as directory, contextlib.chdir(directory):
        status, out, err = run(capsys, argv)
    assert status in DOCUMENTED, (argv, status, err[-400:])
    assert "Traceback" not in err and "Traceback" not in out, (argv, err[-2000:])
    if "--json" in argv:
        json.loads(out)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                 HealthCheck.too_slow])
@given(argv=argument_lists())
def test_random_argument_lists(capsys, tmp_path, argv):
    # function-scoped fixtures are fine here: each example runs in a fresh working directory (_check)
    _check(capsys, [a.replace("{tmp}", str(tmp_path)) for a in argv])


TOML_VALUES = st.recursive(
    st.one_of(st.floats(allow_nan=False), st.integers(-10**20, 10**20), st.booleans(), st.text(max_size=12)),
    lambda inner: st.one_of(st.lists(inner, max_size=3), st.dictionaries(st.text(max_size=8), inner, max_size=3)),
    max_leaves=8)
TABLES = ["design", "plant", "observer", "bsmc", "pid", "ladrc", "simulation", "analysis", "requirements",
          "sweep", "uncertainty", "export", "scenario", "scenario.x", "plnat"]
KEYS = ["name", "controller", "m", "A", "V_t", "P_s", "stroke", "bandwidth", "pattern", "kp", "ki", "k1", "c2",
        "duration", "step", "u_max", "load", "x_d", "f_d", "trajectory", "draws", "seed", "sample_period", "bogus"]


@st.composite
def design_documents(draw):
    import tomli_w

    doc = {}
    for table in draw(st.lists(st.sampled_from(TABLES), max_size=3, unique=True)):
        entries = {key: draw(TOML_VALUES) for key in draw(st.lists(st.sampled_from(KEYS), max_size=3, unique=True))}
        head, _, tail = table.partition(".")
        if tail:
            doc.setdefault(head, {})[tail] = entries
        else:
            doc[head] = entries
    return tomli_w.dumps(doc).encode("utf-8")


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                 HealthCheck.too_slow])
@given(content=st.one_of(design_documents(), st.binary(max_size=200)),
       command=st.sampled_from(["gains", "derive", "analyze closed-loop", "simulate", "export"]),
       as_json=st.booleans())
def test_random_design_files(capsys, tmp_path, content, command, as_json):
    design = tmp_path / "random.toml"
    design.write_bytes(content)
    argv = _args(tmp_path, command, design) + (["--json"] if as_json else [])
    _check(capsys, argv)


@pytest.mark.slow
@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                  HealthCheck.too_slow])
@given(argv=argument_lists())
def test_random_argument_lists_long(capsys, tmp_path, argv):
    _check(capsys, [a.replace("{tmp}", str(tmp_path)) for a in argv])


@pytest.mark.slow
@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                  HealthCheck.too_slow])
@given(content=st.one_of(design_documents(), st.binary(max_size=400)),
       command=st.sampled_from(sorted(DESIGN_COMMANDS)), as_json=st.booleans())
def test_random_design_files_long(capsys, tmp_path, content, command, as_json):
    design = tmp_path / "random.toml"
    design.write_bytes(content)
    _check(capsys, _args(tmp_path, command, design) + (["--json"] if as_json else []))
