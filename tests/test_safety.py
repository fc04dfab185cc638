"""Untrusted files and faulty machines (issue 23): each test acts as an attacker or a failing machine would.

One section per class of the issue: design files that would run code, crafted
cache entries, stale compiled kernels, shared mutable results, publishing that
deletes what it did not create or dies half-way, artefacts that must change
together, corrupt caches and full disks, hostile streams and special files,
settings that parse but mean nothing, and the small ones. A property-based test
drives random sequences of interrupted and completed reports into one folder.
"""

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ehss_design import cli
from ehss_design.design import Design, plugins as plugin_loader, registry

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "my_controller.py"

#: Every command that takes --design, with arguments that keep it cheap (the hostile tests' table).
from test_cli_hostile import DESIGN_COMMANDS, assert_one_line as one_line  # noqa: E402


def run(capsys, argv):
    status = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return status, out, err


def _with_output(tmp_path, name):
    return ["-o", tmp_path / "out"] if name in ("sweep", "export", "report") else []


def subprocess_cli(argv, env=None, **kwargs):
    environment = dict(os.environ, PYTHONPATH=str(ROOT), **(env or {}))
    environment.pop(plugin_loader.ALLOW_ENV, None)
    environment.update(env or {})
    return subprocess.run([sys.executable, "-m", "ehss_design", *map(str, argv)], env=environment,
                          capture_output=True, timeout=300, **kwargs)


# ----------------------------------------------------------------------------- 1. plugins only with consent

@pytest.fixture
def evil(tmp_path, monkeypatch):
    """A plugin that leaves a marker when it runs, beside the design, above it and at an absolute path."""
    monkeypatch.delenv(plugin_loader.ALLOW_ENV, raising=False)
    marker = tmp_path / "ran"
    code = f"from pathlib import Path\nPath({str(marker)!r}).write_text('pwned')\n"
    (tmp_path / "evil.py").write_text(code)
    folder = tmp_path / "received"
    folder.mkdir()
    (folder / "evil.py").write_text(code)
    return marker, {"beside": "evil.py", "above": "../evil.py", "absolute": str(tmp_path / "evil.py")}


@pytest.mark.parametrize("where", ["beside", "above", "absolute"])
@pytest.mark.parametrize("name", sorted(DESIGN_COMMANDS))
def test_a_received_design_file_runs_no_code_without_consent(capsys, tmp_path, evil, name, where):
    marker, paths = evil
    design = tmp_path / "received" / "d.toml"
    design.write_text(f"[design]\nextends = \'paper\'\nplugins = [{paths[where]!r}]\n")
    argv = DESIGN_COMMANDS[name] + ["--design", design] + _with_output(tmp_path, name)
    line = one_line(*run(capsys, argv), expected=2, field="design.plugins")
    assert "--allow-plugins" in line and plugin_loader.ALLOW_ENV in line
    assert not marker.exists() and not (tmp_path / "out").exists()
    with pytest.raises(Exception, match="allow"):
        Design.load(design)                                 # the Python API asks for consent too
    assert not marker.exists()


@pytest.mark.parametrize("content, field", [("[plnat]\nm = 1.0\n", "plnat"), ("[plant]\nmass = 1.0\n", "mass"),
                                            ("[plant]\nm = -1.0\n", "plant.m"),
                                            ("[scenario.x]\nx_d = 'Heaviside(t)'\n", "scenario.x"),
                                            ("[design]\nname = '../x'\n", "design.name")])
def test_with_consent_a_file_that_is_refused_runs_nothing(capsys, tmp_path, evil, content, field):
    marker, _ = evil
    design = tmp_path / "received" / "d.toml"
    text = "[design]\nextends = \'paper\'\nplugins = ['evil.py']\n" + content
    if content.startswith("[design]"):
        text = "[design]\nextends = \'paper\'\nplugins = ['evil.py']\n" + content.split("\n", 1)[1]
    design.write_text(text)
    # [plnat] could be a plugin's table: it is checked after the plugin ran, and still refused
    status, out, err = run(capsys, ["gains", "--design", design, "--allow-plugins"])
    one_line(status, out, err, expected=2, field=field)
    assert marker.exists() == (field == "plnat")


def test_consent_runs_the_plugin_once(capsys, tmp_path, evil, monkeypatch):
    marker, _ = evil
    design = tmp_path / "received" / "d.toml"
    design.write_text("[design]\nextends = \'paper\'\nplugins = ['evil.py']\n")
    assert run(capsys, ["gains", "--design", design, "--allow-plugins"])[0] == 0 and marker.exists()
    marker.unlink()
    monkeypatch.setenv(plugin_loader.ALLOW_ENV, "1")
    assert run(capsys, ["gains", "--design", design])[0] == 0 and not marker.exists()   # imported once


@pytest.mark.parametrize("body, expected", [
    ("import sys\nsys.exit(3)\n", "SystemExit"),
    ("raise SystemExit('bye')\n", "SystemExit"),
    ("raise ValueError('broken plugin')\n", "broken plugin"),
    ("print('hello from the plugin')\nimport sys\nsys.stdout.close()\n", None),
    ("import sys\nsys.stderr.close()\nsys.stdout = None\n", None),
])
@pytest.mark.parametrize("as_json", [False, True])
def test_a_plugin_cannot_break_the_command_line_contract(tmp_path, body, expected, as_json):
    (tmp_path / "p.py").write_text(body)
    design = tmp_path / "d.toml"
    design.write_text("[design]\nextends = \'paper\'\nplugins = ['p.py']\n")
    done = subprocess_cli(["gains", "--design", design, "--allow-plugins"] + (["--json"] if as_json else []),
                          text=True)
    assert "Traceback" not in done.stderr + done.stdout, done.stderr
    if expected is None:                     # the plugin ran, printed to stderr, closed streams: output intact
        assert done.returncode == 0, done.stderr
        if as_json:
            assert "gains" in json.dumps(json.loads(done.stdout)) and "hello" not in done.stdout
        else:
            assert "CFO gains" in done.stdout
        return
    assert done.returncode == 2 and expected in done.stderr and "design.plugins" in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr
    if as_json:
        assert json.loads(done.stdout)["error"]["exit_status"] == 2


def test_a_plugins_sys_exit_while_a_command_runs_is_one_line(capsys, monkeypatch):
    from ehss_design.cli.commands import design as design_commands

    def exits(args):
        raise SystemExit(0)          # exit status 0 would claim success for a command that never finished

    monkeypatch.setattr(design_commands.Gains, "run", staticmethod(exits))
    status, out, err = run(capsys, ["gains", "--json"])
    one_line(status, out, err, expected=1, field="sys.exit")
    assert json.loads(out)["error"]["exit_status"] == 1


# ----------------------------------------------------------------------------- 2. the results cache runs no code

def _derive(cache):
    done = subprocess_cli(["derive", "--json"], env={"EHSS_DESIGN_CACHE": str(cache)}, text=True)
    assert done.returncode == 0 and "Traceback" not in done.stderr, done.stderr
    return json.loads(done.stdout)


def _pickle_bomb(marker) -> bytes:
    import pickle

    class Bomb:
        def __reduce__(self):
            return (exec, (f"open({str(marker)!r}, 'w').write('pwned')",))

    return pickle.dumps(Bomb())


def test_crafted_and_swapped_cache_entries_are_recomputed(tmp_path):
    cache, marker = tmp_path / "cache", tmp_path / "ran"
    clean = _derive(cache)
    entries = {p.name.split("-")[0]: p for p in (cache / "results").glob("*.json")}
    cfo, eso = entries["ehss_design.design.observers.derive_cfo"], entries["ehss_design.design.observers.derive_eso"]
    routh = sorted(p for p in (cache / "results").glob("*observer_routh*"))
    # two valid entries swapped between keys (made derive print the CFO's and ESO's conditions swapped)
    cfo_bytes, eso_bytes = cfo.read_bytes(), eso.read_bytes()
    cfo.write_bytes(eso_bytes), eso.write_bytes(cfo_bytes)
    a, b = routh[0].read_bytes(), routh[1].read_bytes()
    routh[0].write_bytes(b), routh[1].write_bytes(a)
    # a pickle that runs code, under the entry's name and under the old format's name
    plant = entries["ehss_design.model.symbolic.derive_plant"]
    plant.write_bytes(_pickle_bomb(marker))
    plant.with_suffix(".pickle").write_bytes(_pickle_bomb(marker))
    assert _derive(cache) == clean and not marker.exists()
    assert cfo.read_bytes() == cfo_bytes and eso.read_bytes() == eso_bytes       # recomputed and rewritten
    # an entry with this call's header whose value asks sympy to parse (and so eval) a string
    entry = json.loads(cfo_bytes)
    entry["value"] = {"sympy": ["sympy.functions.elementary.trigonometric:sin",
                                [f"__import__('pathlib').Path({str(marker)!r}).write_text('pwned')"]]}
    cfo.write_text(json.dumps(entry))
    assert _derive(cache) == clean and not marker.exists()


@pytest.mark.parametrize("node", [
    {"sympy": ["sympy.core.sympify:sympify", [{"list": []}]]},          # a function, not a class
    {"sympy": ["sympy.functions.elementary.trigonometric:sin", ["__import__('os').system('true')"]]},
    {"sympy": ["sympy.parsing.sympy_parser:parse_expr", []]},
    {"dataclass": ["ehss_design.__main__:Design", []]},                # importing __main__ would run the CLI
    {"dataclass": ["os:system", []]},
    {"namedtuple": ["builtins:tuple", [{"list": []}]]},
    {"matrix": ["os.path:join", 1, 1, [{"integer": 1}]]},
    {"enum": ["subprocess:Popen", "x"]},
    {"sympy": ["sympy.core.symbol:Symbol.__init_subclass__", []]},
    {"pickle": "gASVAAAAAAAAAAA="},
    [1, 2], {"a": 1, "b": 2},
])
def test_a_cache_node_can_only_rebuild_data(node):
    from ehss_design.model import cache

    modules = set(sys.modules)
    with pytest.raises(cache.Unstorable):
        cache.decode(node)
    assert set(sys.modules) == modules                     # not even an import


def test_every_cached_derivation_round_trips_exactly():
    """What the cache stores comes back equal (so a cached run and a fresh one give the same numbers)."""
    from ehss_design.analysis import estimation
    from ehss_design.design import bsmc, ladrc, observers
    from ehss_design.model import cache, symbolic

    for value in (symbolic.derive_plant(), observers.derive_cfo(), observers.observer_routh("eso"),
                  bsmc.derive_bsmc(), ladrc.placement_solutions(), estimation.derive_tracking("cfo")):
        encoded = json.loads(json.dumps(cache.encode(value), allow_nan=False))
        assert cache.decode(encoded) == value


# ----------------------------------------------------------------------------- 3. the kernel key covers what numba freezes

TRIMMED = EXAMPLE.read_text().replace(
    "from ehss_design.design import observers",
    "from ehss_design.design import observers\n\nTRIM = 0.0   # V, a module-level constant numba freezes into the kernel",
).replace("         - m.R1 * y.x2 - f_hat) / m.R2\n", "         - m.R1 * y.x2 - f_hat) / m.R2 + TRIM\n")


def test_a_changed_module_constant_gives_a_new_kernel_key(tmp_path):
    import importlib.util

    assert "+ TRIM" in TRIMMED
    (tmp_path / "trimmed.py").write_text(TRIMMED)
    spec = importlib.util.spec_from_file_location("ehss_design_plugin_probe_trim", tmp_path / "trimmed.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    try:
        spec.loader.exec_module(module)
        controller = registry.get("cfo_lsf")
        before = registry.source_digest(controller)
        module.TRIM = 0.5                                  # same source, another value in the compiled code
        assert registry.source_digest(controller) != before
        module.TRIM = 0.0
        assert registry.source_digest(controller) == before
    finally:
        sys.modules.pop(spec.name, None)
        registry.unregister("cfo_lsf")


def test_the_same_constant_is_seen_by_the_closure_defaults_and_module_attributes():
    import types

    from ehss_design.design.registry import source_digest

    probe = types.ModuleType("ehss_design_probe_constants")
    probe.LIMIT = 1.0

    def make(limit):
        def output(z, y, r, g, m, scale=2.0):
            return min(limit, probe.LIMIT) * scale, 0.0
        return output

    class Fake:
        states, gain_names, integrators, rates, initial_state = ("z",), ("k",), (), None, None

    def digest(fn):
        fake = Fake()
        fake.output = fn
        return source_digest(fake)

    base = digest(make(1.0))
    assert digest(make(3.0)) != base                     # a closure cell
    probe.LIMIT = 2.0
    assert digest(make(1.0)) != base                     # module.NAME
    probe.LIMIT = 1.0
    fn = make(1.0)
    fn.__defaults__ = (5.0,)
    assert digest(fn) != base and digest(make(1.0)) == base   # a default argument


@pytest.mark.slow
def test_simulate_after_a_plugin_constant_changed_equals_a_fresh_compile(tmp_path):
    """The attack of the issue: analyze/export see the new constant, simulate must too (not the cached kernel)."""
    plugin, design = tmp_path / "trimmed.py", tmp_path / "d.toml"
    design.write_text("[design]\nextends = \'paper\'\ncontroller = 'cfo_lsf'\nplugins = ['trimmed.py']\n")
    argv = ["simulate", "--design", design, "--allow-plugins", "--controller", "cfo_lsf", "--duration", "0.02",
            "--json"]

    def simulate(cache):
        done = subprocess_cli(argv, env={"EHSS_DESIGN_CACHE": str(cache), "NUMBA_CACHE_DIR": str(cache / "numba")},
                              text=True)
        assert done.returncode == 0, done.stderr
        return json.loads(done.stdout)["controllers"]["cfo_lsf"]

    plugin.write_text(TRIMMED)
    first = simulate(tmp_path / "cache")
    plugin.write_text(TRIMMED.replace("TRIM = 0.0", "TRIM = 0.05"))
    again, fresh = simulate(tmp_path / "cache"), simulate(tmp_path / "fresh")
    assert again == fresh and again != first


# ----------------------------------------------------------------------------- 4. shared results are read-only

def _tamper(value):
    """Try every in-place change a caller might make to ``value``; returns how many the value allowed."""
    import numpy as np

    allowed = 0
    attempts = []
    if isinstance(value, dict):
        key = next(iter(value), "x")
        attempts = [lambda: value.__setitem__(key, 123.0), lambda: value.update({"new": 1}), lambda: value.pop(key),
                    lambda: value.clear(), lambda: value.setdefault("new", 1)]
    elif isinstance(value, list):
        attempts = [lambda: value.append(1), lambda: value.__setitem__(0, 1), lambda: value.sort(), value.clear]
    elif isinstance(value, np.ndarray):
        attempts = [lambda: value.__setitem__(..., 7.0), lambda: value.__imul__(10)]
    for attempt in attempts:
        try:
            attempt()
            allowed += 1
        except (TypeError, ValueError, IndexError, KeyError):
            pass
    return allowed


def test_a_caller_cannot_change_what_the_next_caller_gets():
    from ehss_design.design import observers

    paper = Design.paper()
    gains_before = {name: dict(paper.gains(name).values) for name in registry.names()}
    table_before = paper.to_dict()
    for name in registry.names():
        gains = Design.paper().gains(name)
        assert _tamper(gains.values) == 0 and _tamper(gains.provenance) == 0
        for part in gains.provenance.values():
            assert _tamper(part) == 0
    design = Design.paper()
    for table in design.tables.values():
        assert _tamper(table) == 0
    assert _tamper(design.tables) == 0 and _tamper(design.tables["scenario"]["case2"]) == 0
    copies = [design.table("plant"), design.table("scenario"), design.to_dict(), design.to_dict()["scenario"]]
    for copy in copies:                         # copies: changing them is fine and changes nothing else
        _tamper(copy)
    design.table("scenario")["case2"]["case"] = 1
    routh = observers.observer_routh("cfo")                 # cached derivations, shared by every caller
    rows = [list(row) for row in routh.rows]
    for value in (routh.rows, routh.conditions, *routh.rows):
        assert _tamper(value) == 0
    again = Design.paper()
    assert {name: dict(again.gains(name).values) for name in registry.names()} == gains_before
    assert again.to_dict() == table_before and again.scenario("case2") == Design.paper().scenario("case2")
    assert [list(row) for row in observers.observer_routh("cfo").rows] == rows
    import pickle

    assert pickle.loads(pickle.dumps(again)) == again               # read-only results still travel to workers
    assert json.loads(json.dumps(again.gains("cfo").values)) == gains_before["cfo"]


# ----------------------------------------------------------------------------- 5. publishing: recoverable, deletes only its own

class Killed(BaseException):
    """The process died here: nothing after this point runs (no except, no finally that touches files)."""


@pytest.fixture
def fast_stages(monkeypatch):
    from ehss_design.presentation.report import builder
    from ehss_design.presentation.report.design_report import inputs_section

    monkeypatch.setattr(builder, "STAGES", [("inputs", "The design", inputs_section)])


@pytest.fixture
def killer(monkeypatch):
    """``killer(n)``: the n-th file-system step of publishing (and every one after it) kills the process."""
    from ehss_design.presentation.report import output

    state = {"left": None, "steps": 0, "when": None}

    def counted(real):
        def step(*args, **kwargs):
            state["steps"] += 1
            if state["when"] is not None and state["when"](real.__name__, *args):
                state["left"] = 0
            if state["left"] is not None:
                if state["left"] <= 0:
                    raise Killed()
                state["left"] -= 1
            return real(*args, **kwargs)
        return step

    for name in ("_rename", "_unlink", "_rmdir", "_write_json"):
        monkeypatch.setattr(output, name, counted(getattr(output, name)))

    def arm(n=None, when=None):
        state["left"], state["steps"], state["when"] = n, 0, when

    def disarm():
        state["left"] = state["when"] = None
        output._ACTIVE.clear()              # the killed run's process is gone
        return state["steps"]

    arm.disarm = disarm
    return arm


def _lookalikes(parent, name):
    """Folders a user (or another program) keeps beside the target, named like the toolkit's own."""
    old = time.time() - 7 * 24 * 3600
    made = []
    for sibling in (f".{name}.old-1", f".{name}.building-1", f".{name.replace('[', '').replace(']', '')}.old-x",
                    f".{name}.old-forged"):
        path = parent / sibling
        path.mkdir(exist_ok=True)
        (path / "precious.txt").write_text("keep me")
        (path / ".owner").write_text("999999999")
        os.utime(path, (old, old))
        made.append(path)
    from ehss_design.presentation.report import output

    forged = parent / f".{name}.old-forged" / output.STAGING_MARKER   # a marker for another target
    forged.write_text(json.dumps({"generator": output.GENERATOR, "role": "old", "target": str(parent / "other"),
                                  "token": "forged", "pid": 999999999, "host": "x", "created": 0}))
    return made


@pytest.mark.parametrize("name", ["rep", "run[1]", "r*?"])
def test_reports_remove_only_what_the_toolkit_created(capsys, tmp_path, fast_stages, name):
    from ehss_design.presentation.report import build_report

    keep = _lookalikes(tmp_path, name)
    design = Design.paper().with_values({"design.name": "mine"})
    build_report(design, tmp_path / name, quiet=True)
    build_report(design, tmp_path / name, quiet=True)                  # replaces the earlier report
    bad = tmp_path / "bad.toml"
    bad.write_text("[requirements]\nmax_tracking_error = { nowhere = 1.0 }\n")
    run(capsys, ["report", "--design", bad, "-o", tmp_path / name, "--quiet"])   # a run that fails
    for path in keep:
        assert (path / "precious.txt").read_text() == "keep me", path
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([name, "bad.toml"] + [p.name for p in keep])


def test_a_run_killed_between_the_renames_is_completed_by_the_next(tmp_path, fast_stages, killer):
    from ehss_design.presentation.report import build_report, is_report_directory, output

    target = tmp_path / "rep"
    first = Design.paper().with_values({"design.name": "mine", "plant.m": 31.0})
    second = Design.paper().with_values({"design.name": "mine", "plant.m": 32.0})
    build_report(first, target, quiet=True)
    # die at the rename of the new report into place: the old one is already aside
    killer(when=lambda step, *args: step == "_rename" and Path(args[1]) == target and ".building-" in str(args[0]))
    with pytest.raises(Killed):
        build_report(second, target, quiet=True)
    killer.disarm()
    assert not target.exists()                                        # the old report aside, the new one ready
    assert len(output._ours(target)) == 2
    output.recover(target)                                            # what the next run does first
    assert is_report_directory(target) and Design.load(target / "design.toml").plant.m == 32.0
    assert [p.name for p in tmp_path.iterdir()] == ["rep"]


def _fake_report(target, version, files):
    """A small report through the same publishing steps as build_report (recover, stage, manifest, publish)."""
    from ehss_design.presentation.report import output

    output.recover(target)
    output.check_target(target, "d")
    staging = output.staging_directory(target)
    try:
        for name in files:
            (staging / name).parent.mkdir(parents=True, exist_ok=True)
            (staging / name).write_text(version)
        output.write_manifest(staging, {"design": "d", "version": version})
        output.publish_directory(staging, target, "d")
    except Killed:
        raise
    except BaseException:   # pragma: no cover - a real failure: cleaned up as build_report does
        output.discard(staging)
        raise


def _version(target):
    """The version of the complete report at ``target`` (None when missing); fails on a half-written one."""
    from ehss_design.presentation.report import is_report_directory

    if not target.exists():
        return None
    assert is_report_directory(target), sorted(p.name for p in target.rglob("*"))
    manifest = json.loads((target / "manifest.json").read_text())
    assert manifest["files"], manifest
    contents = {(target / name).read_text() for name in manifest["files"]}
    assert contents == {manifest["version"]}, (manifest, contents)     # every file from one report
    return manifest["version"]


from hypothesis import HealthCheck, given, settings, strategies as st  # noqa: E402

RUNS = st.lists(st.tuples(st.sampled_from([["report.md"], ["report.md", "figures/a.svg", "figures/b.png"],
                                           ["results.json", "x/y/z.txt"]]),
                          st.one_of(st.none(), st.integers(0, 40))), min_size=1, max_size=6)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(runs=RUNS)
def test_interrupted_and_completed_reports_leave_the_previous_or_the_new_one(tmp_path_factory, killer, runs):
    from ehss_design.presentation.report import output

    parent = tmp_path_factory.mktemp("publish")
    target = parent / "rep"
    keep = _lookalikes(parent, "rep")
    previous = None
    for number, (files, kill_at) in enumerate(runs):
        version = f"v{number}"
        killer(kill_at)
        try:
            _fake_report(target, version, files)
            completed = True
        except Killed:
            completed = False
        killer.disarm()
        assert _version(target) in ({previous, version} if target.exists() else {None})
        output.recover(target)                                        # the next run's first step
        now = _version(target)
        assert now in {previous, version} and (now is not None or previous is None), (previous, now)
        if completed:
            assert now == version
        previous = now
        assert not output._ours(target)                               # nothing of ours left beside it
        for path in keep:
            assert (path / "precious.txt").read_text() == "keep me"


# ----------------------------------------------------------------------------- 6. artefacts that change together

def _export(capsys, out, period):
    return run(capsys, ["export", "--controller", "cfo", "--sample-period", period, "--language", "c", "-o", out])


@pytest.mark.parametrize("fails", ["second rename", "second write"])
def test_a_failing_disk_leaves_the_previous_header_and_source_together(capsys, tmp_path, monkeypatch, fails):
    import errno

    from ehss_design.model import schema

    out = tmp_path / "c"
    assert _export(capsys, out, "1e-4")[0] == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    assert set(before) == {"cfo_controller.h", "cfo_controller.c"}
    calls = {"n": 0}
    if fails == "second rename":
        real = os.replace

        def replace(source, destination, **kwargs):
            calls["n"] += 1
            if calls["n"] == 2:
                raise OSError(errno.ENOSPC, "No space left on device", str(source))
            return real(source, destination, **kwargs)

        monkeypatch.setattr(schema.os, "replace", replace)
    else:
        real = schema._temporary_copy

        def write(path, data):
            calls["n"] += 1
            if calls["n"] == 2:
                raise OSError(errno.ENOSPC, "No space left on device", f"{path}.tmp")
            return real(path, data)

        monkeypatch.setattr(schema, "_temporary_copy", write)
    status, out_text, err = _export(capsys, out, "5e-5")
    line = one_line(status, out_text, err, expected=1)
    assert ".tmp" not in line and "cfo_controller." in line and "No space left" in line
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before        # both old, no temporary left


def test_a_symlinked_report_folder_stays_a_link(tmp_path, fast_stages):
    from ehss_design.presentation.report import build_report, is_report_directory

    real, link = tmp_path / "real", tmp_path / "link"
    design = Design.paper().with_values({"design.name": "mine"})
    build_report(design, real, quiet=True)
    link.symlink_to(real, target_is_directory=True)
    build_report(design.with_values({"plant.m": 33.0}), link, quiet=True)
    assert link.is_symlink() and link.resolve() == real.resolve() and is_report_directory(real)
    assert Design.load(link / "design.toml").plant.m == 33.0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link", "real"]


# ----------------------------------------------------------------------------- 7. corrupt compiled caches and full disks

PROBE = '''
import sys
sys.path.insert(0, sys.argv[1])
import ehss_design.simulation.kernels          # installs the guard, as every simulation does
import ehss_design_probe_numba as probe
print(probe.add_one(41.0))
'''


def _probe(tmp_path, numba_dir, extra=""):
    (tmp_path / "ehss_design_probe_numba.py").write_text(
        "import numba\n\n@numba.njit(cache=True)\ndef add_one(x):\n    return x + 1.0\n")
    done = subprocess.run([sys.executable, "-c", extra + PROBE, str(tmp_path)], capture_output=True, text=True,
                          timeout=300, env=dict(os.environ, PYTHONPATH=str(ROOT), NUMBA_CACHE_DIR=str(numba_dir)))
    return done


def _entries(numba_dir):
    return sorted(p for p in Path(numba_dir).rglob("*") if p.suffix in (".nbi", ".nbc"))


@pytest.mark.parametrize("damage", ["flip", "truncate", "empty index", "garbage index"])
def test_a_corrupt_numba_cache_is_dropped_and_rebuilt(tmp_path, damage):
    numba_dir = tmp_path / "numba"
    assert _probe(tmp_path, numba_dir).stdout.strip() == "42.0"
    entries = _entries(numba_dir)
    assert {p.suffix for p in entries} == {".nbi", ".nbc"}
    for path in entries:
        data = bytearray(path.read_bytes())
        if damage == "flip" and path.suffix == ".nbc":
            for i in range(len(data) // 3, len(data), 97):
                data[i] ^= 0xFF
        elif damage == "truncate" and path.suffix == ".nbc":
            data = data[: len(data) // 2]
        elif damage == "empty index" and path.suffix == ".nbi":
            data = b""
        elif damage == "garbage index" and path.suffix == ".nbi":
            data = data[:8] + b"\x00garbage" * 5
        path.write_bytes(bytes(data))
    damaged = {p: p.read_bytes() for p in entries}
    again = _probe(tmp_path, numba_dir)
    assert again.returncode == 0 and again.stdout.strip() == "42.0", again.stderr[-2000:]
    assert "Traceback" not in again.stderr
    assert {p: p.read_bytes() for p in _entries(numba_dir)} != damaged        # rebuilt, not left broken
    third = _probe(tmp_path, numba_dir)
    assert third.returncode == 0 and third.stdout.strip() == "42.0"


FULL_DISK = '''
import errno
from numba.core import caching

def full(self, key, data):
    raise OSError(errno.ENOSPC, "No space left on device", self._index_path)

caching.IndexDataCacheFile.save = full
'''


def test_a_full_cache_disk_runs_from_memory(tmp_path):
    done = _probe(tmp_path, tmp_path / "numba", extra=FULL_DISK)
    assert done.returncode == 0 and done.stdout.strip() == "42.0", done.stderr[-2000:]


@pytest.mark.skipif(os.geteuid() != 0, reason="mounting a tmpfs needs root")
def test_a_full_tmpfs_cache_runs_from_memory(tmp_path):
    mount = tmp_path / "tiny"
    mount.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=4k", "tmpfs", str(mount)],
                      capture_output=True).returncode != 0:
        pytest.skip("this machine does not let the test mount a tmpfs")
    try:
        done = _probe(tmp_path, mount / "numba")
        assert done.returncode == 0 and done.stdout.strip() == "42.0", done.stderr[-2000:]
    finally:
        subprocess.run(["umount", str(mount)], capture_output=True)


# ----------------------------------------------------------------------------- 8. streams and special files

def _shell(command, env=None):
    environment = dict(os.environ, PYTHONPATH=str(ROOT), **(env or {}))
    return subprocess.run(["sh", "-c", command], capture_output=True, timeout=300, env=environment)


CLI = f"{sys.executable} -m ehss_design"


@pytest.mark.parametrize("command", [f"{CLI} schema > /dev/full", f"{CLI} schema --json > /dev/full",
                                     f"{CLI} gains >&-", f"{CLI} gains --json >&-",
                                     f"{CLI} gains --bandwidth -1 --json > /dev/full"])
def test_an_output_that_cannot_be_written_is_one_line(command):
    done = _shell(command)
    err = done.stderr.decode()
    assert "Traceback" not in err and "Exception ignored" not in err, err
    assert done.returncode in (1, 2) and len(err.strip().splitlines()) == 1, (done.returncode, err)
    assert "stdout" in err or "--bandwidth" in err


@pytest.mark.parametrize("argv", [["gains", "--controller", "bsmc"], ["gains", "--controller", "bsmc", "--json"],
                                  ["gains", "--bandwidth", "-3"]])
def test_a_non_ascii_name_on_an_ascii_terminal(tmp_path, argv):
    design = tmp_path / "d.toml"
    design.write_text("[design]\nextends = \'paper\'\nname = 'caf\u00e9_\u03c9'\n", encoding="utf-8")
    done = subprocess_cli(argv + ["--design", design], env={"PYTHONIOENCODING": "ascii"})
    assert b"Traceback" not in done.stderr and done.returncode in (0, 2), done.stderr.decode()
    if "--json" in argv:
        assert json.loads(done.stdout)
    elif done.returncode == 0:
        assert b"BSMC gains" in done.stdout


def test_a_fifo_is_refused_at_once(tmp_path):
    fifo = tmp_path / "design.toml"
    os.mkfifo(fifo)
    done = subprocess_cli(["gains", "--design", fifo], text=True)         # no writer: reading would block forever
    assert done.returncode == 2 and "FIFO" in done.stderr and "Traceback" not in done.stderr


@pytest.mark.parametrize("special", ["/dev/zero", "/dev/null", "/dev/urandom", "{dir}", "{big}", "{link_to_zero}"])
def test_design_files_must_be_regular_files_under_the_size_limit(capsys, tmp_path, special):
    from ehss_design.model.schema import MAX_DESIGN_FILE_BYTES

    big = tmp_path / "big.toml"
    with open(big, "wb") as handle:                               # sparse: no disk used
        handle.truncate(MAX_DESIGN_FILE_BYTES + 1)
    (tmp_path / "link.toml").symlink_to("/dev/zero")
    path = special.format(dir=tmp_path, big=big, link_to_zero=tmp_path / "link.toml")
    for name in ("gains", "simulate", "report"):
        argv = DESIGN_COMMANDS[name] + ["--design", path] + _with_output(tmp_path, name)
        line = one_line(*run(capsys, argv), expected=2, field="design file")
        assert "memory" not in line and ("regular file" in line or "directory" in line or "bytes" in line), line
    assert not (tmp_path / "out").exists()


# ----------------------------------------------------------------------------- 9. settings that parse but mean nothing

def test_simulate_duration_wins_over_the_scenarios_own(capsys):
    for scenario in ("case1", "case2"):           # both have their own 10 s
        status, out, err = run(capsys, ["simulate", "--scenario", scenario, "--controller", "pid", "--duration",
                                        "0.03", "--json"])
        assert status == 0, err
        data = json.loads(out)
        assert data["controllers"]["pid"]["settings"]["duration_s"] == pytest.approx(0.03)
        assert data["scenario"]["duration"] == pytest.approx(0.03)


@pytest.mark.parametrize("perturbation", ["-1", "-1.5", "-1 + 0*t", "0.95*sin(t)", "-2*smooth_step(t, 0, 0.005)"])
def test_a_perturbation_that_removes_the_valve_gain_is_refused(capsys, tmp_path, perturbation):
    status, out, err = run(capsys, ["simulate", "--controller", "pid", "--duration", "0.01", "--perturbation",
                                    perturbation])
    if perturbation.startswith("0.95"):          # reaches -0.95 only at t = 1.5 pi s: outside a 0.01 s run
        assert status == 0, err
        return
    line = one_line(status, out, err, expected=2, field="perturbation")
    assert "R2 (1 + delta)" in line
    design = tmp_path / "d.toml"
    design.write_text(f"[scenario.lossy]\ncase = 2\nperturbation = {perturbation!r}\nduration = 0.01\n")
    one_line(*run(capsys, ["report", "--design", design, "-o", tmp_path / "out", "--quiet"]), expected=2,
             field="perturbation")
    assert not (tmp_path / "out").exists()


def test_a_scenario_cannot_overwrite_another_sections_figure(tmp_path, monkeypatch):
    from ehss_design.presentation.report import build_report, builder
    from ehss_design.presentation.report.blocks import Section

    def section(key, names):
        def build(ctx):
            import matplotlib.pyplot as plt

            sec = Section(key, key)
            for name in names:
                fig, ax = plt.subplots()
                ax.set_title(f"{key}:{name}")
                sec.figure(name, fig, f"{key} {name}")
            return sec
        return build

    monkeypatch.setattr(builder, "STAGES", [("tracking", "Tracking", section("tracking", ["steady_state_error"])),
                                            ("simulation", "Simulations", section("simulation",
                                                                                  ["steady_state_error", "x"]))])
    result = build_report(Design.paper().with_values({"design.name": "mine"}), tmp_path / "r", quiet=True)
    svgs = sorted(p.name for p in (tmp_path / "r" / "figures").glob("*.svg"))
    assert svgs == ["steady_state_error-2.svg", "steady_state_error.svg", "x.svg"]
    assert b"tracking:steady_state_error" in (tmp_path / "r" / "figures" / "steady_state_error.svg").read_bytes()
    assert b"simulation:steady_state_error" in (tmp_path / "r" / "figures" / "steady_state_error-2.svg").read_bytes()
    assert "steady_state_error-2" in (tmp_path / "r" / "report.md").read_text() and result.directory.exists()


@pytest.mark.skipif(os.geteuid() != 0, reason="mounting a tmpfs needs root")
def test_a_mount_point_is_refused_up_front(capsys, tmp_path):
    mount = tmp_path / "mnt"
    mount.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", str(mount)],
                      capture_output=True).returncode != 0:
        pytest.skip("this machine does not let the test mount a tmpfs")
    try:
        line = one_line(*run(capsys, ["report", "-o", mount, "--quiet"]), expected=2, field="--output")
        assert "mount point" in line and not any(mount.iterdir())
    finally:
        subprocess.run(["umount", str(mount)], capture_output=True)


@pytest.mark.parametrize("argv", [["report", "--quiet", "-o", "{long}"], ["export", "-o", "{long}"],
                                  ["sweep", "--duration", "0.01", "-o", "{long}"], ["schema", "-o", "{long}"],
                                  ["report", "--quiet", "-o", "{deep}"], ["simulate", "--plot", "{long}"]])
def test_too_long_output_paths_are_bad_input_naming_the_option(capsys, tmp_path, argv):
    long = tmp_path / ("r" * 240)                     # fits the file system, but not with .NAME.building-<token>
    deep = tmp_path.joinpath(*["d" * 200] * 25)
    argv = [a.format(long=long, deep=deep) for a in argv]
    line = one_line(*run(capsys, argv), expected=2)
    assert "--output" in line or "--plot" in line or "-o" in line
    assert sorted(tmp_path.iterdir()) == []


# ----------------------------------------------------------------------------- 10. small ones

@pytest.mark.parametrize("argv", [["simulate", "--controller", "pid", "--duration", "0.01", "--plot", "{out}"],
                                  ["sweep", "--controller", "pid", "--duration", "0.01", "--no-margins", "--quiet",
                                   "--bandwidth", "100,200", "-o", "{tmp}/sweep", "--plot", "{out}"]])
def test_plotted_figures_have_ordinary_permissions(capsys, tmp_path, argv):
    previous = os.umask(0o022)
    try:
        status, out, err = run(capsys, [a.format(out=tmp_path / "plots", tmp=tmp_path) for a in argv])
    finally:
        os.umask(previous)
    assert status == 0, err
    files = list((tmp_path / "plots").rglob("*.*"))
    assert files and {oct(p.stat().st_mode & 0o777) for p in files} == {oct(0o644)}


def test_a_reports_design_toml_with_a_plugin_reloads(tmp_path, fast_stages, monkeypatch):
    from ehss_design.presentation.report import build_report

    monkeypatch.setenv(plugin_loader.ALLOW_ENV, "1")
    folder = tmp_path / "mine"
    folder.mkdir()
    (folder / "my_controller.py").write_text(EXAMPLE.read_text())
    (folder / "d.toml").write_text("[design]\nextends = \'paper\'\ncontroller = 'cfo_lsf'\nplugins = ['my_controller.py']\n")
    try:
        design = Design.load(folder / "d.toml")
        build_report(design, tmp_path / "elsewhere" / "report", quiet=True)
        again = Design.load(tmp_path / "elsewhere" / "report" / "design.toml")
        assert again == design and again.controller == "cfo_lsf"
    finally:
        registry.unregister("cfo_lsf")


def test_after_an_export_into_a_report_the_refusal_names_the_export(capsys, tmp_path, fast_stages):
    from ehss_design.presentation.report import build_report

    design = Design.paper().with_values({"design.name": "mine"})
    build_report(design, tmp_path / "r", quiet=True)
    assert _export(capsys, tmp_path / "r", "1e-4")[0] == 0
    design_file = tmp_path / "mine.toml"
    design.save(design_file)
    line = one_line(*run(capsys, ["report", "--design", design_file, "-o", tmp_path / "r", "--quiet"]), expected=2,
                    field="--output")
    assert "cfo_controller.c" in line and "no valid" not in line


def test_the_compile_line_quotes_paths(capsys, tmp_path):
    import shlex

    out = tmp_path / "my build; rm -rf x"
    status, text, err = _export(capsys, out, "1e-4")
    assert status == 0, err
    line = next(line for line in text.splitlines() if line.startswith("compile:"))
    words = shlex.split(line.split("   ")[0])
    assert words == ["compile:", "cc", "-std=c99", "-c", str(out / "cfo_controller.c")]
