"""Output files that are never lost: a path checked before the work, then an atomic write.

:func:`check_output` tells whether a file can be written at a path (its folder exists and is writable, it is
not a folder itself) *before* a long computation; :func:`write_atomic` writes into a temporary file in the same
folder and renames it over the target in one step, so a write that fails part way (disk full, file-size
limit, an interrupt) leaves the previous file as it was and no truncated one. Imports nothing above
:mod:`pmdyn.errors`.
"""

from __future__ import annotations

import csv
import json
import os
import sys
import tempfile
import time
from pathlib import Path

from .errors import InputError, ParameterError

__all__ = ["check_output", "write_atomic", "STDOUT", "write_table", "write_provenance", "provenance_path",
           "versions", "PROVENANCE_SUFFIX", "json_object"]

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


def write_atomic(path, write, newline=None, encoding=None) -> None:
    """Call ``write(fh)`` on a text file that replaces ``path`` only once it is complete.

    The temporary file lives in the same folder (so the rename is atomic) and gets the permissions a plain
    ``open(path, "w")`` would give (the existing file's, else 0666 less the umask). On any failure, including
    KeyboardInterrupt, the temporary file is removed and ``path`` is untouched. ``newline`` and ``encoding`` are
    those of ``open`` (``None``: the platform's)."""
    p = Path(path)
    folder = p.parent if str(p.parent) else Path(".")
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".part", dir=folder)
    try:
        with os.fdopen(fd, "w", newline=newline, encoding=encoding) as fh:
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


#: The provenance file of a table ``traj.csv`` is ``traj.csv.json``.
PROVENANCE_SUFFIX = ".json"


def write_table(fh, header, rows) -> None:
    """Write one plain CSV table: a header line of column names, then one line per row of numbers at repr
    precision (the shortest text that reads back as the same double). Nothing else: no comment or
    metadata line, so that ``pandas.read_csv(path)``, ``numpy.genfromtxt(path, delimiter=",", names=True)``
    and ``csv.DictReader`` read it with their default options; what describes the run goes to its provenance
    file (:func:`write_provenance`). The one writer of ``pmdyn simulate`` and ``pmdyn track``.

    Examples
    --------
    >>> import io
    >>> fh = io.StringIO()
    >>> write_table(fh, ["t", "x"], [[0.0, 0.1], [0.5, 1 / 3]])
    >>> fh.getvalue().splitlines()
    ['t,x', '0.0,0.1', '0.5,0.3333333333333333']
    """
    w = csv.writer(fh, lineterminator="\r\n")
    w.writerow(list(header))
    for row in rows:
        w.writerow([repr(float(v)) for v in row])


def provenance_path(path) -> Path:
    """Where the provenance of the table at ``path`` goes: beside it, ``<path>.json``."""
    return Path(f"{os.fspath(path)}{PROVENANCE_SUFFIX}")


def versions() -> dict:
    """The versions that produced a result: Python, pmdyn (its ``__version__``), numpy, scipy, sympy (None where
    not installed; read from their installed metadata, :func:`installed_version`)."""
    from . import __version__
    out = {"python": sys.version.split()[0], "pmdyn": __version__}       # (the running source's own)
    for name in ("numpy", "scipy", "sympy"):
        out[name] = installed_version(name)
    return out


_VERSIONS: dict = {}


def installed_version(name: str) -> str | None:
    """The version of the installed distribution ``name`` (None if it is not installed): the ``Version`` of the
    ``<name>-<version>.dist-info`` folder beside the package that ``import name`` finds, read without importing
    it or :mod:`importlib.metadata` (a tenth of a second in a short process); anything else (an egg, a zip, two
    such folders) is asked of :mod:`importlib.metadata`."""
    if name not in _VERSIONS:
        _VERSIONS[name] = _dist_info_version(name) or _metadata_version(name)
    return _VERSIONS[name]


def _dist_info_version(name):
    import importlib.util
    try:
        spec = importlib.util.find_spec(name)
    except (ImportError, ValueError):
        return None
    if spec is None or not spec.origin or not os.path.isfile(spec.origin):
        return None
    site = os.path.dirname(os.path.dirname(spec.origin)) if spec.submodule_search_locations else \
        os.path.dirname(spec.origin)
    prefix = name.lower().replace("-", "_") + "-"
    try:
        found = [d for d in os.listdir(site) if d.lower().startswith(prefix) and d.endswith(".dist-info")]
    except OSError:
        return None
    if len(found) != 1:
        return None
    try:
        with open(os.path.join(site, found[0], "METADATA"), encoding="utf-8") as fh:
            for line in fh:
                if line.startswith("Version:"):
                    return line.split(":", 1)[1].strip()
                if not line.strip():
                    break                 # the end of the headers
    except OSError:
        pass
    return None


def _metadata_version(name):
    from importlib import metadata
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return None


def write_provenance(path, record) -> Path:
    """Write ``record`` (a JSON-able dict: what describes a run) atomically to ``path``'s provenance file
    (:func:`provenance_path`, or ``path`` itself if it ends in ``.json``), with the versions and the time of
    writing added. Returns the path written."""
    target = Path(path) if os.fspath(path).endswith(PROVENANCE_SUFFIX) else provenance_path(path)
    doc = {"written": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), "versions": versions(), **record}
    text = json.dumps(_clean(doc), indent=1, default=_jsonable, allow_nan=False)
    write_atomic(target, lambda fh: fh.write(text + "\n"))
    return target


def _clean(value):
    """Non-finite floats as None (strict JSON has no NaN), containers recursively."""
    if isinstance(value, float):
        return value if value == value and abs(value) != float("inf") else None
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    tolist = getattr(value, "tolist", None)
    return _clean(tolist()) if tolist is not None else value


def _jsonable(value):
    tolist = getattr(value, "tolist", None)
    if tolist is not None:
        return tolist()
    if isinstance(value, (set, frozenset, tuple)):
        return list(value)
    return repr(value)


def json_object(text, what) -> dict:
    """The JSON object in ``text``; raises :class:`~pmdyn.errors.ParameterError` (``what is malformed: ...``,
    ``what must be an object, got list``) for malformed JSON or another JSON value."""
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ParameterError(f"{what} is malformed: {exc}") from None
    if not isinstance(doc, dict):
        raise ParameterError(f"{what} must be an object, got {type(doc).__name__}")
    return doc
