"""Output files that are never lost: a path checked before the work, then an atomic write.

:func:`check_output` tells whether a file can be written at a path (its folder exists and is writable, it is
not a folder itself) *before* a long computation; :func:`write_atomic` writes into a temporary file in the same
folder and renames it over the target in one step, so a write that fails part way (disk full, file-size
limit, an interrupt) leaves the previous file as it was and no truncated one. Imports nothing above
:mod:`pmdyn.errors`.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from .errors import InputError

__all__ = ["check_output", "write_atomic", "STDOUT"]

#: The path that means standard output.
STDOUT = "-"


def check_output(path, name="output") -> None:
    """Raise :class:`~pmdyn.errors.InputError` if a file cannot be written at ``path`` (``"-"``: stdout)."""
    if str(path) == STDOUT:
        return
    p = Path(path)
    if str(path) == "" or p.is_dir():
        raise InputError(f"{name} {str(path)!r} is a folder, not a file name", argument=name)
    folder = p.parent if str(p.parent) else Path(".")
    if not folder.is_dir():
        raise InputError(f"cannot write {name} {str(path)!r}: the folder {str(folder)!r} does not exist",
                         argument=name)
    if not os.access(folder, os.W_OK | os.X_OK):
        raise InputError(f"cannot write {name} {str(path)!r}: the folder {str(folder)!r} is not writable",
                         argument=name)
    if p.exists() and not os.access(p, os.W_OK):
        raise InputError(f"cannot write {name} {str(path)!r}: the file is not writable", argument=name)


def write_atomic(path, write, newline=None) -> None:
    """Call ``write(fh)`` on a text file that replaces ``path`` only once it is complete.

    The temporary file lives in the same folder (so the rename is atomic) and gets the permissions a plain
    ``open(path, "w")`` would give (the existing file's, else 0666 less the umask). On any failure, including
    KeyboardInterrupt, the temporary file is removed and ``path`` is untouched."""
    p = Path(path)
    folder = p.parent if str(p.parent) else Path(".")
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".part", dir=folder)
    try:
        with os.fdopen(fd, "w", newline=newline) as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        try:
            mode = os.stat(p).st_mode & 0o7777
        except FileNotFoundError:
            umask = os.umask(0)
            os.umask(umask)
            mode = 0o666 & ~umask
        os.chmod(tmp, mode)
        os.replace(tmp, p)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
