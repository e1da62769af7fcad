"""The one output helper: every file hedgedyn writes goes through :func:`atomic_write`.

- **Atomic**: the content is written to a temporary file beside the target and renamed over
  it, so a reader (or an interrupted run) never sees half a file.
- **Permissions from the umask**, as any other program's files (``mkstemp`` would create them
  0600, unreadable for a colleague sharing the results folder).
- **The user's path in every error**, never the temporary file's name.
- **No folder made by mistake**: as with the standard tools (``cp``, ``tar -f``), a file whose
  folder does not exist is an error naming that folder; an output *folder* (a report's, a
  figures' folder) may be created by :func:`make_output_dir`, but only that one folder, never
  its missing parents, so a mistyped path does not silently become a tree of folders.
- :func:`check_output_path` and :func:`check_output_dir` validate a path *before* a long
  computation starts.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

from hedgedyn.errors import InputError

__all__ = [
    "atomic_write",
    "cache_dir",
    "check_output_dir",
    "check_output_path",
    "fit_lines",
    "json_text",
    "make_output_dir",
    "strict_json",
    "write_json",
    "write_text",
]


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def cache_dir(kind: str) -> Path | None:
    """A per-user cache folder ``$XDG_CACHE_HOME/hedgedyn/<kind>`` (default ``~/.cache``),
    created if needed; ``$HEDGEDYN_CACHE_DIR/<kind>`` if that is set; None if it cannot be
    written (callers then compute without caching). ``HEDGEDYN_NO_CACHE=1`` disables it."""
    if os.environ.get("HEDGEDYN_NO_CACHE", "") not in ("", "0"):
        return None
    root = os.environ.get("HEDGEDYN_CACHE_DIR")
    if root:
        path = Path(root) / kind
    else:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        path = Path(base) / "hedgedyn" / kind
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None
    return path if os.access(path, os.W_OK) else None


def _nearest_existing(path: Path) -> Path:
    probe = path
    while not probe.exists() and probe.parent != probe:
        probe = probe.parent
    return probe


def _probe_writable(folder: Path, target: Path, what: str) -> None:
    """Create and remove a file in ``folder``: the only test that holds for every file system
    (``os.access`` says yes to root on ``/proc`` or a read-only mount)."""
    try:
        fd, name = tempfile.mkstemp(dir=folder, prefix=".hedgedyn-probe.", suffix=".tmp")
    except OSError as exc:
        raise InputError(
            f"{what} {str(target)!r}: cannot write in {str(folder)!r} ({exc.strerror or exc})"
        ) from None
    os.close(fd)
    os.unlink(name)


def _folder_of(target: Path) -> Path:
    return target.parent if str(target.parent) else Path(".")


def check_output_path(path: str | os.PathLike[str], *, what: str = "output file") -> Path:
    """Check that the file ``path`` can be written (before any simulation runs); return it.

    ``path`` must not be a directory; its folder must exist and be writable. Nothing is
    created.

    Raises
    ------
    hedgedyn.errors.InputError
        Naming the user's path and the reason (for a missing folder, the folder).
    """
    if str(path) == "":
        raise InputError(f"{what} path is empty")
    target = Path(path)
    if target.is_dir():
        raise InputError(f"{what} {str(target)!r} is a directory; expected a file name")
    folder = _folder_of(target)
    if not folder.exists():
        probe = _nearest_existing(folder)
        if probe.exists() and not probe.is_dir():
            raise InputError(f"{what} {str(target)!r}: {str(probe)!r} is not a directory")
        raise InputError(
            f"{what} {str(target)!r}: the folder {str(folder)!r} does not exist (create it first)"
        )
    if not folder.is_dir():
        raise InputError(f"{what} {str(target)!r}: {str(folder)!r} is not a directory")
    _probe_writable(folder, target, what)
    if target.exists() and not os.access(target, os.W_OK):
        raise InputError(f"{what} {str(target)!r} exists and is not writable")
    return target


def check_output_dir(path: str | os.PathLike[str], *, what: str = "output folder") -> Path:
    """Check that files can be written into the folder ``path`` (before any simulation runs).

    ``path`` must be a writable folder, or not exist in a writable folder that does (only the
    last folder is created, by :func:`make_output_dir`). Nothing is created.

    Raises
    ------
    hedgedyn.errors.InputError
        Naming the user's path and the reason (for a missing parent, the parent).
    """
    if str(path) == "":
        raise InputError(f"{what} path is empty")
    target = Path(path)
    if target.exists():
        if not target.is_dir():
            raise InputError(f"{what} {str(target)!r} is not a directory")
        _probe_writable(target, target, what)
        return target
    parent = _folder_of(target)
    if not parent.exists():
        probe = _nearest_existing(parent)
        if probe.exists() and not probe.is_dir():
            raise InputError(f"{what} {str(target)!r}: {str(probe)!r} is not a directory")
        raise InputError(
            f"{what} {str(target)!r}: its parent folder {str(parent)!r} does not exist (only "
            "the last folder of the path is created)"
        )
    if not parent.is_dir():
        raise InputError(f"{what} {str(target)!r}: {str(parent)!r} is not a directory")
    _probe_writable(parent, target, what)
    return target


def make_output_dir(path: str | os.PathLike[str], *, what: str = "output folder") -> Path:
    """The folder ``path``, created if it does not exist, but not its missing parents.

    Raises
    ------
    hedgedyn.errors.InputError
        As :func:`check_output_dir`, or if the folder cannot be created.
    """
    target = check_output_dir(path, what=what)
    try:
        target.mkdir(exist_ok=True)
    except OSError as exc:
        raise InputError(f"{what} {str(target)!r}: {exc.strerror or exc}") from None
    return target


#: Longest line of a report printed to a terminal.
REPORT_WIDTH: int = 100


def fit_lines(lines: list[str], width: int = REPORT_WIDTH) -> list[str]:
    """``lines`` for a terminal: each longer than ``width`` wrapped at spaces, its
    continuation indented four columns under its start (tables are laid out to fit)."""
    import textwrap

    out: list[str] = []
    for line in lines:
        if len(line) <= width:
            out.append(line)
            continue
        indent = " " * (len(line) - len(line.lstrip()) + 4)
        out += textwrap.wrap(line, width, subsequent_indent=indent, break_on_hyphens=False)
    return out


def atomic_write(path: str | os.PathLike[str], write: Callable[[Path], Any]) -> Path:
    """Call ``write(tmp)`` on a temporary file beside ``path``, then rename it over ``path``.

    The folder must exist (no folder is created: a mistyped path is an error naming the
    missing folder); the file gets the permissions ``0666 & ~umask``.

    Raises
    ------
    hedgedyn.errors.InputError
        If the file cannot be written (the message names ``path``, not the temporary file),
        or its folder does not exist (the message names the folder).
    """
    target = Path(path)
    folder = _folder_of(target)
    if not folder.is_dir():
        reason = "is not a directory" if folder.exists() else "does not exist"
        raise InputError(f"cannot write {str(target)!r}: the folder {str(folder)!r} {reason}")
    try:
        fd, tmp_name = tempfile.mkstemp(
            dir=target.parent, prefix=f".{target.name}.", suffix=".tmp"
        )
        os.close(fd)
    except OSError as exc:
        raise InputError(f"cannot write {str(target)!r}: {exc.strerror or exc}") from None
    tmp = Path(tmp_name)
    try:
        write(tmp)
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, target)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise InputError(f"cannot write {str(target)!r}: {exc.strerror or exc}") from None
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return target


def write_text(path: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    return atomic_write(path, lambda tmp: tmp.write_text(text, encoding="utf-8"))


def strict_json(value: Any) -> Any:
    """``value`` with every non-finite float replaced by None (strict JSON has no NaN)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: strict_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [strict_json(v) for v in value]
    return value


def json_text(data: Any, *, indent: int = 2) -> str:
    """Strict JSON text of ``data`` (non-finite numbers as ``null``), sorted keys, newline."""
    return json.dumps(strict_json(data), indent=indent, sort_keys=True, allow_nan=False) + "\n"


def write_json(path: str | os.PathLike[str], data: Any, *, indent: int = 2) -> Path:
    """Write ``data`` as strict JSON to ``path`` atomically."""
    return write_text(path, json_text(data, indent=indent))
