"""Publishing a report directory atomically, and recognising an earlier report.

A report is built in a temporary directory next to its target and moved into
place only when complete. The target may be missing, empty, or an earlier
report (it holds ``manifest.json`` written by this module, and nothing that the
manifest does not list); anything else is refused with an
:class:`~ehss_design.errors.InputError`, so a report never overwrites a
user's files.
"""

import json
import os
import shutil
import tempfile
from pathlib import Path

from ehss_design.errors import InputError

__all__ = ["MANIFEST", "GENERATOR", "check_target", "is_report_directory", "report_design", "write_manifest",
           "normalise_permissions", "publish_directory", "staging_directory", "remove_stale_staging"]

#: Name of the marker file of a report directory.
MANIFEST = "manifest.json"
#: Value of the manifest's ``generator`` key.
GENERATOR = "ehss-design report"


def _listing(directory: Path) -> set:
    """Relative paths (POSIX) of every file below ``directory``."""
    return {p.relative_to(directory).as_posix() for p in directory.rglob("*") if p.is_file()}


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
    if directory.exists() or directory.is_symlink():
        if not directory.is_dir():
            raise InputError("--output", str(directory), "exists and is not a directory")
        if any(directory.iterdir()):
            if not is_report_directory(directory):
                raise InputError("--output", str(directory),
                                 f"holds files that are not an earlier report (no valid {MANIFEST}); "
                                 "choose another directory")
            previous = report_design(directory)
            if design_name is not None and previous not in (None, design_name) and not overwrite:
                raise InputError("--output", str(directory),
                                 f"holds the report of design {previous!r}, not {design_name!r}; "
                                 "use --overwrite to replace it, or choose another directory")
    return directory


def remove_stale_staging(target) -> list:
    """Remove staging directories of ``target`` left by killed runs (``.NAME.building-*``, ``.NAME.old-*``).

    A staging directory is stale when its owning process (recorded in its
    ``.owner`` file) no longer runs, or when it records none and is older than
    an hour. Returns the removed paths.
    """
    import time

    target = Path(target).absolute()
    removed = []
    if not target.parent.exists():
        return removed
    for path in list(target.parent.glob(f".{target.name}.building-*")) + list(target.parent.glob(f".{target.name}.old-*")):
        owner = path / ".owner"
        stale = False
        try:
            pid = int(owner.read_text().strip())
            try:
                os.kill(pid, 0)
            except ProcessLookupError:
                stale = True
            except PermissionError:
                stale = False
        except (OSError, ValueError):
            try:
                stale = time.time() - path.stat().st_mtime > 3600
            except OSError:
                stale = False
        if stale:
            shutil.rmtree(path, ignore_errors=True)
            removed.append(path)
    return removed


def staging_directory(target) -> Path:
    """A new directory next to ``target`` (same file system, so renames are atomic), owned by this process."""
    target = Path(target).absolute()
    target.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{target.name}.building-", dir=target.parent))
    (staging / ".owner").write_text(str(os.getpid()))
    return staging


def write_manifest(directory, extra: dict | None = None) -> None:
    """Write ``manifest.json`` listing every file now in ``directory`` (sorted); drops the staging marker."""
    directory = Path(directory)
    owner = directory / ".owner"
    if owner.exists():
        owner.unlink()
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


def publish_directory(staging, target, design_name: str = None, *, overwrite: bool = False) -> Path:
    """Move the complete report in ``staging`` to ``target``, replacing an earlier report.

    The earlier report is first renamed aside, then the new one renamed into
    place, then the old one removed; if the second rename fails the old report
    is put back. ``target`` is re-checked first (it may have changed while the
    report was being built).
    """
    staging, target = Path(staging), Path(target).absolute()
    check_target(target, design_name, overwrite=overwrite)
    old = None
    if target.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{target.name}.old-", dir=target.parent))
        os.rmdir(old)
        os.rename(target, old)
    try:
        os.rename(staging, target)
    except BaseException:
        if old is not None:
            os.rename(old, target)
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
    return target
