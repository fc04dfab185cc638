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

__all__ = ["MANIFEST", "GENERATOR", "check_target", "is_report_directory", "write_manifest",
           "normalise_permissions", "publish_directory", "staging_directory"]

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


def check_target(directory) -> Path:
    """Validate a report's target directory before any work is done.

    Raises
    ------
    InputError
        When ``directory`` exists and is not a directory, or holds something
        other than an earlier report.
    """
    directory = Path(directory)
    if directory.exists() or directory.is_symlink():
        if not directory.is_dir():
            raise InputError("--output", str(directory), "exists and is not a directory")
        if any(directory.iterdir()) and not is_report_directory(directory):
            raise InputError("--output", str(directory),
                             f"holds files that are not an earlier report (no valid {MANIFEST}); "
                             "choose another directory")
    return directory


def staging_directory(target) -> Path:
    """A new empty directory next to ``target`` (same file system, so renames are atomic)."""
    target = Path(target).absolute()
    target.parent.mkdir(parents=True, exist_ok=True)
    return Path(tempfile.mkdtemp(prefix=f".{target.name}.building-", dir=target.parent))


def write_manifest(directory, extra: dict | None = None) -> None:
    """Write ``manifest.json`` listing every file now in ``directory`` (sorted)."""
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


def publish_directory(staging, target) -> Path:
    """Move the complete report in ``staging`` to ``target``, replacing an earlier report.

    The earlier report is first renamed aside, then the new one renamed into
    place, then the old one removed; if the second rename fails the old report
    is put back. ``target`` is re-checked first (it may have changed while the
    report was being built).
    """
    staging, target = Path(staging), Path(target).absolute()
    check_target(target)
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
