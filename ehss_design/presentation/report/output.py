"""Publishing a report directory atomically and recoverably, and recognising an earlier report.

A report is built in a staging directory next to its target and moved into
place only when complete. The target may be missing, empty, or an earlier
report (it holds ``manifest.json`` written by this module, and nothing that the
manifest does not list); anything else is refused with an
:class:`~ehss_design.errors.InputError`, so a report never overwrites a
user's files.

Every directory this module creates beside a target (``.NAME.building-*`` for a
report being built, ``.NAME.old-*`` for the earlier report being replaced)
holds a :data:`STAGING_MARKER` file that names this generator, the role, the
absolute target and the run that owns it. Only such directories, for this
target, are ever touched again (a name alone proves nothing; no name is used as
a glob pattern). Publishing is

1. the staged report is marked ``ready`` (complete, manifest written);
2. an earlier report at the target is marked ``old`` (naming the ready one) and
   renamed aside;
3. the ready report is renamed to the target and its marker dropped;
4. the old report is removed, its marker last.

A run killed at any point leaves the previous report or the new one in place,
or (between 2 and 3) the two of them beside the target: :func:`recover`, which
every report runs first, completes such a publish (or restores the old report
when the new one is not there), and removes the directories of dead runs.
"""

import json
import os
import shutil
import socket
import tempfile
import time
import uuid
from pathlib import Path

from ehss_design.errors import InputError

__all__ = ["MANIFEST", "GENERATOR", "STAGING_MARKER", "check_target", "is_report_directory", "report_design",
           "write_manifest", "normalise_permissions", "publish_directory", "staging_directory",
           "remove_stale_staging", "recover", "release", "resolve_target"]

#: Name of the marker file of a report directory.
MANIFEST = "manifest.json"
#: Value of the manifest's ``generator`` key.
GENERATOR = "ehss-design report"
#: The marker of a directory this module created beside a target (building or old).
STAGING_MARKER = ".ehss-staging.json"
#: A staging directory whose owner cannot be checked (another host) is removed after this long [s].
FOREIGN_HOST_AGE_S = 24 * 3600

#: Tokens of the runs of this process that are building or publishing now.
_ACTIVE: set = set()


def _rename(source, destination) -> None:          # the file-system steps, one place (tests make them fail)
    os.rename(source, destination)


def _unlink(path) -> None:
    os.unlink(path)


def _rmdir(path) -> None:
    os.rmdir(path)


def _write_json(path: Path, data: dict) -> None:
    """Write ``data`` to ``path`` atomically (a temporary file renamed over it)."""
    tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
    _rename(tmp, path)


def _listing(directory: Path) -> set:
    """Relative paths (POSIX) of every file below ``directory``."""
    return {p.relative_to(directory).as_posix() for p in directory.rglob("*")
            if p.is_file() and not p.relative_to(directory).as_posix().startswith(STAGING_MARKER)}


def is_report_directory(directory) -> bool:
    """True when ``directory`` holds an earlier report and nothing else.

    That is, ``manifest.json`` exists, names this generator, and lists every
    file in the directory (so no foreign file would be lost on replacement).
    """
    directory = Path(directory)
    try:
        manifest = json.loads((directory / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    if not isinstance(manifest, dict) or manifest.get("generator") != GENERATOR:
        return False
    listed = set(manifest.get("files", [])) | {MANIFEST}
    return _listing(directory) <= listed


def _foreign_files(directory: Path):
    """The files of ``directory`` its report's manifest does not list (None when it holds no valid manifest)."""
    try:
        manifest = json.loads((directory / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(manifest, dict) or manifest.get("generator") != GENERATOR:
        return None
    return sorted(_listing(directory) - set(manifest.get("files", [])) - {MANIFEST})


def report_design(directory) -> str:
    """The design name an earlier report in ``directory`` was written for (None if none is recorded)."""
    try:
        manifest = json.loads((Path(directory) / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return manifest.get("design") if isinstance(manifest, dict) else None


def check_target(directory, design_name: str = None, *, overwrite: bool = False) -> Path:
    """Validate a report's target directory before any work is done.

    It may be missing, empty, or an earlier report of the same design. An
    earlier report of another design is replaced only with ``overwrite``.

    Raises
    ------
    InputError
        When ``directory`` is a file, lies below a file, cannot be written,
        holds something other than an earlier report, or holds another
        design's report (without ``overwrite``).
    """
    from ehss_design.model.schema import check_output

    directory = check_output(directory, "--output")
    if os.path.ismount(resolve_target(directory)):
        raise InputError("--output", str(directory), "is a mount point: a report replaces its folder by renaming, "
                                                     "which a mount point does not allow; choose a folder inside it")
    if directory.exists() or directory.is_symlink():
        if not directory.is_dir():
            raise InputError("--output", str(directory), "exists and is not a directory")
        if any(directory.iterdir()):
            if not is_report_directory(directory):
                foreign = _foreign_files(directory)
                if foreign is None:
                    raise InputError("--output", str(directory),
                                     f"holds files that are not an earlier report (no valid {MANIFEST}); "
                                     "choose another directory")
                shown = ", ".join(foreign[:3]) + (f" and {len(foreign) - 3} more" if len(foreign) > 3 else "")
                raise InputError("--output", str(directory),
                                 f"holds an earlier report and files it did not write ({shown}; an export's?), "
                                 "which replacing the report would delete: move them, or choose another directory")
            previous = report_design(directory)
            if design_name is not None and previous not in (None, design_name) and not overwrite:
                raise InputError("--output", str(directory),
                                 f"holds the report of design {previous!r}, not {design_name!r}; "
                                 "use --overwrite to replace it, or choose another directory")
    return directory


def resolve_target(target) -> Path:
    """The absolute target; a symbolic link to a directory is followed (the report goes where it points, the link stays)."""
    target = Path(target).expanduser().absolute()
    if target.is_symlink():
        resolved = target.resolve()
        if resolved.is_dir() or not resolved.exists():
            return resolved
    return target


def _marker(directory: Path, target: Path, named: bool = True):
    """The staging marker of ``directory`` when this module wrote it for ``target``, else None.

    ``named``: the directory's name must end with the marker's token (every directory beside the target).
    """
    try:
        if directory.is_symlink() or not directory.is_dir():
            return None
        with open(directory / STAGING_MARKER, encoding="utf-8") as handle:
            marker = json.loads(handle.read(65536))
    except (OSError, ValueError):
        return None
    if (not isinstance(marker, dict) or marker.get("generator") != GENERATOR
            or marker.get("target") != str(target)
            or (named and not str(directory.name).endswith(f"-{marker.get('token')}"))):
        return None
    return marker


def _owner() -> dict:
    return {"pid": os.getpid(), "host": socket.gethostname(), "created": time.time()}


def _owner_alive(marker: dict) -> bool:
    """Whether the run that wrote ``marker`` may still be working (then its directory is left alone)."""
    if marker.get("host") != socket.gethostname():
        return time.time() - float(marker.get("created") or 0) < FOREIGN_HOST_AGE_S
    pid = marker.get("pid")
    if pid == os.getpid():
        return marker.get("token") in _ACTIVE
    try:
        os.kill(int(pid), 0)
    except ProcessLookupError:
        return False
    except (PermissionError, TypeError, ValueError, OverflowError):
        return not isinstance(pid, int)
    return True


def _ours(target: Path) -> list:
    """``(directory, marker)`` of every directory beside ``target`` this module created for it (by its marker)."""
    prefix = f".{target.name}."
    found = []
    try:
        entries = list(os.scandir(target.parent))
    except OSError:
        return found
    for entry in entries:
        if entry.name.startswith(prefix):            # a plain prefix test: no pattern in the name is interpreted
            marker = _marker(Path(entry.path), target)
            if marker is not None:
                found.append((Path(entry.path), marker))
    return found


def _remove_ours(directory: Path) -> None:
    """Remove a directory this module created, its marker last (so a killed removal is finished next time)."""
    for root, dirs, files in os.walk(directory, topdown=False):
        for name in files:
            if not (Path(root) == directory and name == STAGING_MARKER):
                _unlink(os.path.join(root, name))
        for name in dirs:
            path = os.path.join(root, name)
            if os.path.islink(path):
                _unlink(path)
            else:
                _rmdir(path)
    _unlink(directory / STAGING_MARKER)
    _rmdir(directory)


def recover(target) -> list:
    """Finish what killed runs left beside ``target``; returns the directories removed or moved.

    An interrupted publish (the old report aside, ``target`` missing) is
    completed with the new report when it is ready, or undone otherwise; the
    staging and old directories of runs that no longer run are removed, and a
    marker left inside a published report is dropped. Directories of running
    builds, and anything without this module's marker for ``target``, are left
    alone.
    """
    target = resolve_target(target)
    changed = []
    if not target.parent.is_dir():
        return changed
    inside = _marker(target, target, named=False)
    if inside is not None and not _owner_alive(inside):   # killed before dropping the marker of a step
        _unlink(target / STAGING_MARKER)
    ours = [(path, marker) for path, marker in _ours(target) if not _owner_alive(marker)]
    ready = {path.name: path for path, marker in ours if marker.get("role") == "ready"}
    for path, marker in ours:
        if marker.get("role") != "old" or target.exists() or target.is_symlink():
            continue
        replacement = ready.pop(marker.get("replacement"), None)
        if replacement is not None:                       # killed between the renames: complete the publish
            _rename(replacement, target)
            _unlink(target / STAGING_MARKER)
            changed.append(replacement)
        else:                                             # the new report is gone: put the old one back
            _rename(path, target)
            _unlink(target / STAGING_MARKER)
            changed.append(path)
    for path, marker in ours:
        if path.exists() and (marker.get("role") != "ready" or path.name in ready):
            _remove_ours(path)
            changed.append(path)
    return changed


def remove_stale_staging(target) -> list:
    """The directories of killed runs beside ``target`` removed or moved back (:func:`recover`)."""
    return recover(target)


def staging_directory(target) -> Path:
    """A new directory next to ``target`` (same file system, so renames are atomic), marked as this run's."""
    target = resolve_target(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    token = uuid.uuid4().hex[:16]
    staging = target.parent / f".{target.name}.building-{token}"
    staging.mkdir(mode=0o700)
    _ACTIVE.add(token)
    _write_json(staging / STAGING_MARKER, {"generator": GENERATOR, "role": "building", "target": str(target),
                                           "token": token, **_owner()})
    return staging


def release(staging) -> None:
    """The run of ``staging`` is over (published, or failed and cleaned up): :func:`recover` may take what is left."""
    _ACTIVE.discard(str(Path(staging).name).rsplit("-", 1)[-1])


def write_manifest(directory, extra: dict | None = None) -> None:
    """Write ``manifest.json`` listing every file now in ``directory`` (sorted), the staging marker left out."""
    directory = Path(directory)
    files = sorted(_listing(directory) - {MANIFEST})
    manifest = {"generator": GENERATOR, **(extra or {}), "files": files}
    (directory / MANIFEST).write_text(json.dumps(manifest, indent=2) + "\n", encoding="utf-8")


def normalise_permissions(directory) -> None:
    """Give the staged report ordinary permissions (``mkdtemp``/``mkstemp`` make them private)."""
    umask = os.umask(0)
    os.umask(umask)
    directory = Path(directory)
    for path in [directory, *directory.rglob("*")]:
        os.chmod(path, (0o777 if path.is_dir() else 0o666) & ~umask)


def discard(staging) -> None:
    """Remove a staging directory of this run (a failed build), if it is still there and still marked."""
    staging = Path(staging)
    try:
        marker = json.loads((staging / STAGING_MARKER).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        marker = None
    if isinstance(marker, dict) and marker.get("generator") == GENERATOR and staging.name.endswith(
            str(marker.get("token"))):
        _remove_ours(staging)
    release(staging)


def publish_directory(staging, target, design_name: str = None, *, overwrite: bool = False) -> Path:
    """Move the complete report in ``staging`` to ``target``, replacing an earlier report (steps 1-4 above).

    ``target`` is re-checked first (it may have changed while the report was
    being built). If the second rename fails, the old report is put back; if the
    process is killed, the next :func:`recover` completes or undoes the publish.
    """
    staging, target = Path(staging), resolve_target(target)
    check_target(target, design_name, overwrite=overwrite)
    marker_path = staging / STAGING_MARKER
    marker = json.loads(marker_path.read_text(encoding="utf-8"))
    token = marker["token"]
    _write_json(marker_path, {**marker, "role": "ready"})
    old = None
    if target.exists():
        old = target.parent / f".{target.name}.old-{token}"
        _write_json(target / STAGING_MARKER, {**marker, "role": "old", "replacement": staging.name})
        try:
            _rename(target, old)
        except BaseException:
            _unlink(target / STAGING_MARKER)
            raise
    try:
        _rename(staging, target)
    except BaseException:
        if old is not None:
            _rename(old, target)
            _unlink(target / STAGING_MARKER)
        raise
    _unlink(target / STAGING_MARKER)
    if old is not None:
        try:
            _remove_ours(old)
        except OSError:                   # left for the next run's recover(): it is marked and its owner done
            pass
    release(staging)
    return target
