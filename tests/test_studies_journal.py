"""The journal of finished runs: duplicates, torn lines, truncation at any byte (issue 12: b, f)."""

import json
import shutil
import tempfile
from pathlib import Path

import pytest
from hypothesis import given, settings, strategies as st

from ehss_design.design import Design
from ehss_design.studies import journal, sweep as sw

CALLS = []


def evaluate(tasks, spec):
    CALLS.extend(t.key for t in tasks)
    return [{"mae": 1e-4 * (1 + t.draw) / (t.grid["observer.bandwidth"] or 50.0), "control_peak": 1.0 + t.point,
             "valid": t.plant["m"] < 31.0} for t in tasks]


def make_spec(**kw):
    base = dict(controllers=["cfo", "pid"], bandwidth=[300.0, 600.0], uncertainty={"m": "uniform:10%"}, seed=3,
                draws=5, chunk_size=3, margins=False)
    base.update(kw)
    return sw.SweepSpec.from_design(Design.paper(), **base)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    directory = tmp_path_factory.mktemp("journal") / "full"
    result = sw.run_sweep(make_spec(), directory, evaluate=evaluate, quiet=True)
    assert result.complete and result.total == (2 + 1) * 5
    return directory, result


def test_duplicate_journal_lines_count_once(reference, tmp_path):
    source, full = reference
    directory = tmp_path / "s"
    shutil.copytree(source, directory)
    lines = (directory / "runs.jsonl").read_text().splitlines(keepends=True)
    # every line twice, the first ones three times, and a changed copy of line 0 after it (the first is kept)
    changed = json.loads(lines[0])
    changed["mae"] = 123.0
    text = "".join(lines) + "".join(lines) + "".join(lines[:4]) + json.dumps(changed) + "\n"
    (directory / "runs.jsonl").write_text(text)
    loaded = sw.load_sweep(directory)
    assert loaded.complete and len(loaded.rows) == loaded.total == full.total and loaded.rows == full.rows
    CALLS.clear()
    resumed = sw.run_sweep(make_spec(), directory, evaluate=evaluate, quiet=True, resume=True)
    assert CALLS == [] and resumed.complete and len(resumed.rows) == full.total and resumed.rows == full.rows
    assert (directory / "runs.jsonl").read_text().count("\n") == full.total     # rewritten clean
    assert sw.load_sweep(directory).rows == full.rows


def test_rows_of_another_spec_or_foreign_lines_are_ignored_on_resume(reference, tmp_path):
    source, full = reference
    directory = tmp_path / "s"
    shutil.copytree(source, directory)
    lines = (directory / "runs.jsonl").read_text().splitlines(keepends=True)
    foreign = json.loads(lines[0])
    foreign.update(key="cfo:9:9", index=9999)
    (directory / "runs.jsonl").write_text("".join(lines[:5]) + "not json\n[1, 2]\n\xff\n" + json.dumps(foreign)
                                          + "\n" + '{"index": 3}\n')
    CALLS.clear()
    resumed = sw.run_sweep(make_spec(), directory, evaluate=evaluate, quiet=True, resume=True)
    assert resumed.rows == full.rows and len(CALLS) == full.total - 5


def test_journal_appends_are_flushed_line_by_line(tmp_path):
    path = tmp_path / "runs.jsonl"
    rows = [{"index": i, "key": f"c:0:{i}", "mae": 0.5 * i} for i in range(3)]
    with journal.Journal(path, rows[:1]) as log:
        assert path.read_text() == journal.encode_row(rows[0])

        class Watch(list):
            def __iter__(self):
                for line in list.__iter__(self):
                    yield line
                    seen.append(path.read_text())   # what a reader (or a SIGKILL) would find after each line

        seen = []
        log.append(Watch(journal.encode_row(r) for r in rows[1:]))
    assert seen == ["".join(journal.encode_row(r) for r in rows[:2]),
                    "".join(journal.encode_row(r) for r in rows[:3])]
    assert journal.read_journal(path) == rows


@settings(max_examples=40, deadline=None)
@given(cut=st.floats(0.0, 1.0), duplicated=st.lists(st.integers(0, 10 ** 6), max_size=6),
       chunk=st.integers(1, 7))
def test_resume_after_truncating_the_journal_at_any_byte_ends_with_the_specs_runs(reference, cut, duplicated,
                                                                                  chunk):
    source, full = reference
    with tempfile.TemporaryDirectory() as tmp:
        directory = Path(tmp) / "s"
        shutil.copytree(source, directory)
        for name in ("summary.json", "runs.csv"):
            (directory / name).unlink()
        data = (directory / "runs.jsonl").read_bytes()
        lines = data.splitlines(keepends=True)
        extra = b"".join(lines[i % len(lines)] for i in duplicated)
        offset = int(round(cut * len(data + extra)))
        (directory / "runs.jsonl").write_bytes((extra + data)[:offset])
        kept = sw.load_sweep(directory)
        assert len(kept.rows) <= full.total
        assert all(row == full.rows[row["index"]] for row in kept.rows)
        CALLS.clear()
        resumed = sw.run_sweep(make_spec(chunk_size=chunk), directory, evaluate=evaluate, quiet=True, resume=True)
        assert resumed.complete and resumed.total == full.total and len(resumed.rows) == full.total
        assert resumed.rows == full.rows
        assert sorted(CALLS) == sorted({r["key"] for r in full.rows} - {r["key"] for r in kept.rows})
        assert (directory / "runs.csv").read_bytes() == (source / "runs.csv").read_bytes()
        assert json.loads((directory / "summary.json").read_text())["summary"] == \
            json.loads((source / "summary.json").read_text())["summary"]
