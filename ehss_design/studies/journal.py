"""A sweep's directory on disk: the lock, the journal of finished runs, the tables, resuming.

Files
-----
``sweep.lock``
    Present while a sweep runs: the owning process (``pid``, ``host``,
    ``started``). See :class:`SweepLock`.
``sweep.toml``
    The spec as a design file (``SweepSpec.from_design(Design.load(...))`` rebuilds it).
``sweep.json``
    The spec's identity (what ``resume`` compares), settings and number of runs.
``points.json``
    Per controller and point: the grid, the gains and the per-point quantities.
``runs.jsonl``
    The journal: one JSON line per finished run, appended and flushed line by
    line as runs finish, so a killed process loses at most the line being
    written (a torn last line is ignored).
``runs.csv``
    The same rows as a table, sorted (rewritten when the sweep starts, stops or finishes).
``runs.parquet``
    The table with typed columns, when the sweep completes and pyarrow is importable.
``summary.json``
    The group statistics, when the sweep completes.

Every file but the journal is written whole and atomically
(:func:`ehss_design.model.schema.atomic_write_text`): a reader sees the old
version or the new one, never a part.
"""

import csv
import io
import json
import math
import os
import socket
import time
from pathlib import Path

from ehss_design.errors import InputError
from ehss_design.model.schema import atomic_write_bytes, atomic_write_text, check_output, write_toml
from ehss_design.results import from_json_document, json_text, jsonable
from ehss_design.studies.quantities import QUANTITIES, PointQuantities
from ehss_design.studies.summary import FLAGS, METRICS, SweepResult, summarize

__all__ = [
    "LOCK", "SPEC_TOML", "SETTINGS_JSON", "POINTS_JSON", "RUNS_JSONL", "RUNS_CSV", "RUNS_PARQUET", "SUMMARY_JSON",
    "FORMAT", "SweepLock", "check_output_directory", "Journal", "encode_row", "decode_row", "read_journal",
    "csv_columns", "csv_text", "write_parquet", "read_points", "write_points", "prepare_directory",
    "write_tables", "load_sweep",
]

LOCK = "sweep.lock"
SPEC_TOML = "sweep.toml"
SETTINGS_JSON = "sweep.json"
POINTS_JSON = "points.json"
RUNS_JSONL = "runs.jsonl"
RUNS_CSV = "runs.csv"
RUNS_PARQUET = "runs.parquet"
SUMMARY_JSON = "summary.json"
#: Version of the directory layout (in ``sweep.json``; a resume requires the same).
FORMAT = 1
_OWN_FILES = (SPEC_TOML, SETTINGS_JSON, POINTS_JSON, RUNS_JSONL, RUNS_CSV, RUNS_PARQUET, SUMMARY_JSON)
_NUMERIC = frozenset(METRICS + QUANTITIES + ("failure_time",))


# ----------------------------------------------------------------------------- the output directory

def check_output_directory(path) -> Path:
    """Refuse an output directory that cannot hold a sweep, before anything runs.

    Parameters
    ----------
    path : path-like

    Returns
    -------
    pathlib.Path
        The absolute path (it may not exist yet; the sweep creates it).

    Raises
    ------
    InputError
        When ``path`` is a file, lies below a file, or it (or, when it does not
        exist yet, its nearest existing parent) is not a writable directory
        (checked by creating and removing a temporary file there): the one
        check of :func:`ehss_design.model.schema.check_output`.
    """
    return check_output(path, "output directory", "directory")


# ----------------------------------------------------------------------------- the lock

def _process_start(pid: int):
    """Start time of process ``pid`` in clock ticks since boot (Linux ``/proc``), or None."""
    try:
        with open(f"/proc/{int(pid)}/stat", "rb") as fh:
            fields = fh.read().rsplit(b")", 1)[1].split()
        return None if fields[0] == b"Z" else int(fields[19])
    except (OSError, IndexError, ValueError):
        return None


def _alive(pid: int, start=None) -> bool:
    """Whether process ``pid`` of this host runs (and, when ``start`` is known, is the same process)."""
    if not isinstance(pid, int) or isinstance(pid, bool) or pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    except OSError:
        return False
    if os.path.exists(f"/proc/{pid}"):
        now = _process_start(pid)
        if now is None:           # a zombie or gone
            return False
        if start is not None and now != start:
            return False          # the pid was reused by another process
    return True


class SweepLock:
    """Exclusive use of a sweep directory by one process, while the sweep runs.

    The lock is ``DIRECTORY/sweep.lock``, naming the owner as JSON (``pid``,
    ``host``, ``started`` ISO time, ``started_unix``, ``process_start``, ``token``),
    written atomically. It is held while that file names a process that runs on
    this host, or a process of another host (which cannot be checked), or while
    another process holds the ``flock`` this class takes on the directory (so
    two processes racing for one directory cannot both win). A file naming a
    process of this host that is no longer running (or a reused pid) is stale
    and taken over.

    Use as a context manager: it is released on exit, on an error and on
    KeyboardInterrupt (removing the file); a killed process leaves a stale file
    that the next sweep takes over.

    Raises
    ------
    InputError
        From :meth:`acquire`, when another sweep holds the directory.
    """

    def __init__(self, directory):
        self.directory = Path(directory)
        self.path = self.directory / LOCK
        self.owner = None
        self._fd = None

    # -- owner records --------------------------------------------------------------

    def _record(self) -> dict:
        now = time.time()
        return {"pid": os.getpid(), "host": socket.gethostname(),
                "started": time.strftime("%Y-%m-%dT%H:%M:%S%z", time.localtime(now)), "started_unix": now,
                "process_start": _process_start(os.getpid()), "token": os.urandom(8).hex()}

    def read(self):
        """The owner record in the lock file, ``{}`` when unreadable, None when there is no file."""
        try:
            data = json.loads(self.path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            return None
        except (OSError, ValueError):
            return {}
        return data if isinstance(data, dict) else {}

    def _held_by_other(self, owner, flocked: bool) -> bool:
        if owner is None:
            return False
        if not owner:                                   # unreadable: another process is writing it
            return not flocked
        if owner.get("host") != socket.gethostname():
            return True
        pid = owner.get("pid")
        if pid == os.getpid():
            # with the flock ours, no other sweep of this process holds the directory
            return not flocked and owner.get("token") != (self.owner or {}).get("token")
        return _alive(pid, owner.get("process_start"))

    def _refuse(self, owner):
        owner = owner or {}
        who = (f"process {owner.get('pid', '?')} on {owner.get('host', '?')}, started {owner.get('started', '?')}"
               if owner else "another process")
        raise InputError("output directory", str(self.directory),
                         f"is in use by another sweep ({who}); wait for it to finish or choose another "
                         f"directory (remove {self.path} if that process no longer runs)")

    # -- acquire / release ----------------------------------------------------------

    def _flock(self):
        """Take the directory's flock: True when taken, False when another process holds it, None if unsupported."""
        try:
            import fcntl
        except ImportError:       # pragma: no cover - not POSIX
            return None
        try:
            fd = os.open(self.directory, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
        except OSError:
            return None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            return False
        except OSError:           # e.g. a file system without flock
            os.close(fd)
            return None
        if os.fstat(fd).st_ino != os.stat(self.directory).st_ino:   # the directory was replaced meanwhile
            os.close(fd)
            return False
        self._fd = fd
        return True

    def acquire(self) -> "SweepLock":
        """Create the directory if needed and take the lock (see the class docstring)."""
        self.directory.mkdir(parents=True, exist_ok=True)
        flocked = self._flock()
        try:
            if flocked is False:
                owner = self.read()
                for _ in range(20):        # the holder writes its record just after taking the flock
                    if owner:
                        break
                    time.sleep(0.01)
                    owner = self.read()
                self._refuse(owner)
            owner = self.read()
            if self._held_by_other(owner, bool(flocked)):
                self._refuse(owner)
            record = self._record()
            atomic_write_text(self.path, json.dumps(record, indent=1) + "\n")
            if not flocked and (self.read() or {}).get("token") != record["token"]:
                self._refuse(self.read())  # lost a race with another taker (no flock on this file system)
            self.owner = record
            return self
        except BaseException:
            self._unlock()
            raise

    def _unlock(self):
        if self._fd is not None:
            try:
                os.close(self._fd)    # closing the descriptor releases the flock
            finally:
                self._fd = None

    def release(self) -> None:
        """Remove the lock file (when it is still ours) and release the flock; idempotent."""
        try:
            if self.owner is not None and (self.read() or {}).get("token") == self.owner["token"]:
                try:
                    self.path.unlink()
                except FileNotFoundError:
                    pass
        finally:
            self.owner = None
            self._unlock()

    def __enter__(self):
        return self.acquire()

    def __exit__(self, *exc):
        self.release()
        return False


# ----------------------------------------------------------------------------- rows

def encode_row(row: dict) -> str:
    """One journal line (JSON, non-finite floats as ``"inf"``/``"-inf"``, ending in a newline)."""
    return json.dumps(jsonable(row), allow_nan=False, separators=(",", ":")) + "\n"


def _float_back(value):
    if isinstance(value, str) and value in ("inf", "-inf", "nan"):
        return float(value)
    return value


def decode_row(line: str):
    """The row of a journal line, or None for a torn or foreign line."""
    try:
        row = json.loads(line)
    except ValueError:
        return None
    if not isinstance(row, dict) or not isinstance(row.get("key"), str) or not isinstance(row.get("index"), int):
        return None
    for key in _NUMERIC & row.keys():
        row[key] = _float_back(row[key])
    for nested in ("grid", "plant"):
        if isinstance(row.get(nested), dict):
            row[nested] = {k: _float_back(v) for k, v in row[nested].items()}
    return row


def read_journal(path, keys: dict = None) -> list:
    """The rows of a ``runs.jsonl``, sorted by index, one per run key (the first kept).

    Parameters
    ----------
    path : path-like
    keys : dict, optional
        ``{run key: index}`` of the spec: rows of other keys are dropped and
        ``index`` is taken from the spec.

    Unreadable lines (a torn last line, foreign text) are skipped.
    """
    path = Path(path)
    rows, seen = [], set()
    try:
        fh = path.open("rb")
    except FileNotFoundError:
        return rows
    with fh:
        for raw in fh:
            try:
                line = raw.decode("utf-8")
            except UnicodeDecodeError:
                continue
            row = decode_row(line)
            if row is None or row["key"] in seen:
                continue
            if keys is not None:
                if row["key"] not in keys:
                    continue
                row["index"] = keys[row["key"]]
            seen.add(row["key"])
            rows.append(row)
    rows.sort(key=lambda r: r["index"])
    return rows


class Journal:
    """The append-only record of finished runs (``runs.jsonl``).

    Opening rewrites the file atomically from ``rows`` (dropping torn and
    duplicate lines of an earlier, interrupted process); :meth:`append` then
    writes one line per run, flushing each line to the operating system, and
    ``fsync`` s after every batch.
    """

    def __init__(self, path, rows=()):
        self.path = Path(path)
        atomic_write_text(self.path, "".join(encode_row(r) for r in rows))
        self._fh = self.path.open("a", encoding="utf-8", newline="\n")

    def append(self, lines) -> None:
        """Append encoded rows (:func:`encode_row`), each flushed as it is written."""
        for line in lines:
            self._fh.write(line)
            self._fh.flush()
        os.fsync(self._fh.fileno())

    def close(self) -> None:
        """Close the journal file (idempotent)."""
        if not self._fh.closed:
            self._fh.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


# ----------------------------------------------------------------------------- tables

def csv_columns(spec) -> list:
    """The columns of ``runs.csv`` for ``spec``."""
    return (["index", "key", "controller", "point", "draw"] + [a.key for a in spec.axes]
            + [f"plant.{p}" for p in spec.uncertain] + ["status", "valid"] + list(METRICS) + list(FLAGS)
            + ["failure_time", "invalid_parameter", "error_type", "error_message"] + list(QUANTITIES)
            + ["point_errors"])


def _flat(row: dict) -> dict:
    flat = dict(row)
    flat.update(row.get("grid", {}))
    flat.update({f"plant.{k}": v for k, v in row.get("plant", {}).items()})
    return flat


def _cell(value) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else str(value)
    if isinstance(value, (list, tuple)):
        return ";".join(map(str, value))
    return str(value)


def csv_text(rows, columns) -> str:
    """The rows as CSV text (empty cells for absent values; floats exact)."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
        flat = _flat(row)
        writer.writerow([_cell(flat.get(c)) for c in columns])
    return buf.getvalue()


def write_parquet(path, rows, columns) -> bool:
    """Write the table as Parquet (typed columns, atomically) when pyarrow is importable; whether it was."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return False
    flats = [_flat(r) for r in rows]
    data = {}
    for c in columns:
        values = [f.get(c) for f in flats]
        if c in ("index", "point", "draw"):
            data[c] = pa.array(values, type=pa.int64())
        elif c in ("key", "controller", "status", "invalid_parameter", "error_type", "error_message"):
            data[c] = pa.array(values, type=pa.string())
        elif c == "point_errors":
            data[c] = pa.array([None if v is None else ";".join(v) for v in values], type=pa.string())
        elif c in ("valid", "linear_stable") or c in FLAGS:
            data[c] = pa.array(values, type=pa.bool_())
        else:
            data[c] = pa.array([None if v is None else float(v) for v in values], type=pa.float64())
    sink = pa.BufferOutputStream()
    pq.write_table(pa.table(data), sink)
    atomic_write_bytes(path, sink.getvalue().to_pybytes())
    return True


def write_tables(directory, spec, rows) -> dict:
    """``runs.csv`` (always) and ``runs.parquet`` (with pyarrow) from ``rows``; ``{kind: path}`` written."""
    directory = Path(directory)
    columns = csv_columns(spec)
    atomic_write_text(directory / RUNS_CSV, csv_text(rows, columns))
    files = {"runs_csv": str(directory / RUNS_CSV)}
    if write_parquet(directory / RUNS_PARQUET, rows, columns):
        files["runs_parquet"] = str(directory / RUNS_PARQUET)
    return files


# ----------------------------------------------------------------------------- points

def read_points(path) -> dict:
    """``{point key: PointQuantities}`` stored in ``points.json`` (empty when absent or unreadable)."""
    try:
        data = from_json_document(json.loads(Path(path).read_text(encoding="utf-8")))
    except (OSError, ValueError):
        return {}
    if not isinstance(data, dict):
        return {}
    out = {}
    for key, entry in data.items():
        if isinstance(entry, dict) and isinstance(entry.get("quantities"), dict):
            quantities = PointQuantities.from_dict(entry["quantities"])
            values = {k: _float_back(v) for k, v in quantities.values.items()}
            out[key] = PointQuantities(values, quantities.errors, quantities.unavailable)
    return out


def write_points(path, spec, quantities: dict) -> None:
    """Write ``points.json``: every point's grid, gains and (when computed) quantities."""
    data = {}
    for point in spec.points():
        entry = point.to_dict()
        if point.key in quantities:
            entry["quantities"] = quantities[point.key].to_dict()
        data[point.key] = entry
    atomic_write_text(path, json_text(jsonable(data), indent=1) + "\n")


# ----------------------------------------------------------------------------- starting and resuming

def _differences(a, b, prefix="") -> list:
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for key in sorted(set(a) | set(b), key=str):
            out += _differences(a.get(key), b.get(key), f"{prefix}.{key}" if prefix else str(key))
        return out
    return [] if a == b else [prefix or "(all)"]


def _read_settings(directory: Path, field: str) -> dict:
    path = directory / SETTINGS_JSON
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(field, str(directory), f"holds no sweep (no {SETTINGS_JSON})") from None
    except (OSError, ValueError) as exc:
        raise InputError(field, str(path), f"cannot be read ({exc})") from None
    if not isinstance(data, dict) or "identity" not in data:
        raise InputError(field, str(path), "is not a sweep's settings file")
    return data


def prepare_directory(directory, spec, *, resume: bool, overwrite: bool, settings: dict) -> tuple:
    """Check or initialise a (locked) sweep directory.

    Returns
    -------
    (rows, quantities)
        The runs finished earlier (de-duplicated, of this spec) and the stored
        per-point quantities; both empty for a new sweep.

    Raises
    ------
    InputError
        ``resume`` and ``overwrite`` together; resuming a directory without a
        sweep or with a different one (naming what differs); starting in a
        directory that holds another sweep (without ``overwrite``) or files
        that are not a sweep.
    """
    directory = Path(directory)
    if resume and overwrite:
        raise InputError("resume", True, "cannot be combined with overwrite (resume continues the sweep in "
                                         "the directory, overwrite discards it)")
    identity = jsonable(spec.identity())
    if resume:
        earlier = _read_settings(directory, "resume")
        if earlier.get("format") != FORMAT or earlier.get("identity") != identity:
            diff = _differences(earlier.get("identity"), identity) if earlier.get("format") == FORMAT else ["format"]
            shown = ", ".join(diff[:6]) + (", ..." if len(diff) > 6 else "")
            raise InputError("resume", str(directory), f"holds a different sweep (differs in: {shown})")
        keys = {t.key: t.index for t in spec.tasks()}
        return read_journal(directory / RUNS_JSONL, keys), read_points(directory / POINTS_JSON)
    entries = [p for p in directory.iterdir() if p.name != LOCK] if directory.exists() else []
    if entries:
        if not (directory / SETTINGS_JSON).exists():
            raise InputError("output directory", str(directory),
                             "holds files that are not a sweep; choose another directory")
        if not overwrite:
            raise InputError("output directory", str(directory), "holds a sweep already; resume or overwrite it")
        for name in _OWN_FILES:
            try:
                (directory / name).unlink()
            except FileNotFoundError:
                pass
    directory.mkdir(parents=True, exist_ok=True)
    write_toml(directory / SPEC_TOML, spec.to_design_dict())
    atomic_write_text(directory / SETTINGS_JSON, json.dumps(
        {"format": FORMAT, "identity": identity, "settings": jsonable(settings), "total": spec.total},
        indent=1, allow_nan=False) + "\n")
    return [], {}


def load_sweep(directory) -> SweepResult:
    """Read a sweep directory (finished or not) back as a :class:`SweepResult`.

    Needs no registered controller: the rows, settings and number of runs come
    from the files. Duplicate journal lines count once; a torn last line is ignored.

    Raises
    ------
    InputError
        When ``directory`` holds no sweep.
    """
    directory = Path(directory)
    meta = _read_settings(directory, "sweep directory")
    total = int(meta.get("total", 0))
    rows = [r for r in read_journal(directory / RUNS_JSONL) if 0 <= r["index"] < total]
    files = {kind: str(directory / name) for kind, name in (
        ("spec", SPEC_TOML), ("settings", SETTINGS_JSON), ("points", POINTS_JSON), ("runs_jsonl", RUNS_JSONL),
        ("runs_csv", RUNS_CSV), ("runs_parquet", RUNS_PARQUET), ("summary", SUMMARY_JSON))
        if (directory / name).exists()}
    return SweepResult(meta.get("settings", {}), rows, summarize(rows), len(rows) == total, total,
                       str(directory), files)
