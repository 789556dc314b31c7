"""On-disk cache of generated artifacts, keyed by a content hash.

An entry is a directory ``<cache>/<key>/``. It is built in a private temporary directory and renamed into
place in one step, so a reader never sees a half-written entry and a generation killed midway leaves only
a stale temporary directory (removed later). An exclusive ``flock`` per key makes concurrent processes
wait for each other instead of generating the same entry twice.

The cache heals itself (:func:`load`): every entry's ``meta.json`` records the sha256 of each of its files,
checked before anything is loaded (a flipped byte in a shared library would otherwise crash the
interpreter); an entry that is corrupt or cannot be loaded is removed and rebuilt once, with a one-line
notice. A cache directory that cannot be written falls back to a temporary one for the process, with a
notice naming ``PMDYN_CACHE_DIR``.
"""

from __future__ import annotations

import atexit
import errno
import fcntl
import hashlib
import json
import os
import pickle
import shutil
import tempfile
import time
import warnings
from contextlib import contextmanager
from pathlib import Path

from ..errors import CacheError, PmdynWarning

COMPLETE = "meta.json"   # written last inside the temporary directory: its presence marks a complete entry


_FALLBACK: dict[Path, Path] = {}   # configured cache dir -> this process's temporary stand-in
_SKIP: set[Path] = set()            # corrupt entries that could not be removed (read-only cache): never used
_UNWRITABLE = (errno.EACCES, errno.EPERM, errno.EROFS)


def notice(message):
    """A one-line notice of something pmdyn recovered from (a warning of category PmdynWarning)."""
    warnings.warn(message, PmdynWarning, stacklevel=3)


def configured_dir() -> Path:
    """``$PMDYN_CACHE_DIR``, else ``$XDG_CACHE_HOME/pmdyn``, else ``~/.cache/pmdyn``."""
    env = os.environ.get("PMDYN_CACHE_DIR")
    if env:
        return Path(env)
    return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "pmdyn"


def cache_dir() -> Path:
    """The directory new entries are written to: :func:`configured_dir`, or the temporary stand-in of this
    process if that one cannot be written (:func:`_fall_back`)."""
    base = configured_dir()
    if base in _FALLBACK:
        return _FALLBACK[base]
    try:
        base.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        return _fall_back(base, exc)
    return base


def _fall_back(base: Path, exc: OSError) -> Path:
    if base not in _FALLBACK:
        tmp = Path(tempfile.mkdtemp(prefix="pmdyn-cache-"))
        atexit.register(shutil.rmtree, tmp, ignore_errors=True)      # loaded libraries stay mapped
        _FALLBACK[base] = tmp
        notice(f"the kernel cache {base} cannot be written ({exc.strerror or exc}); using the temporary cache "
               f"{tmp} for this process (kernels are generated again next time): set PMDYN_CACHE_DIR to a "
               "writable directory to keep them")
    return _FALLBACK[base]


def _dirs():
    base = configured_dir()
    return [base] + ([_FALLBACK[base]] if base in _FALLBACK else [])


@contextmanager
def locked(key: str, folder: Path | None = None):
    """Hold the exclusive lock of one cache key (released automatically if the process dies)."""
    path = (cache_dir() if folder is None else folder) / f"{key}.lock"
    with open(path, "a+") as fh:
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh.fileno(), fcntl.LOCK_UN)


def lookup(key: str) -> Path | None:
    for folder in _dirs():
        entry = folder / key
        if entry not in _SKIP and (entry / COMPLETE).is_file():
            return entry
    return None


def store(key: str, build) -> Path:
    """Return the entry for ``key``, calling ``build(tmpdir)`` to create it if it is missing.

    ``build`` writes its files into ``tmpdir`` and returns the metadata dict, which is written last, with
    the sha256 of every file (``checksums``). If the cache directory cannot be written, the entry is built in
    this process's temporary cache instead (with a notice).
    """
    entry = lookup(key)
    if entry is not None:
        return entry
    folder = cache_dir()
    try:
        return _store_in(folder, key, build)
    except OSError as exc:
        if exc.errno not in _UNWRITABLE or folder != configured_dir():
            raise
        return _store_in(_fall_back(folder, exc), key, build)


def _store_in(folder: Path, key: str, build) -> Path:
    with locked(key, folder):
        entry = lookup(key)          # another process may have finished while we waited
        if entry is not None:
            return entry
        _remove_stale(key, folder=folder)
        tmp = Path(tempfile.mkdtemp(prefix=f"tmp-{key[:16]}-", dir=folder))
        try:
            meta = build(tmp)
            meta["checksums"] = checksums(tmp)
            with open(tmp / (COMPLETE + ".part"), "w") as fh:
                json.dump(meta, fh)
            os.replace(tmp / (COMPLETE + ".part"), tmp / COMPLETE)
            final = folder / key
            if final.exists():       # an incomplete or corrupt leftover under the final name
                shutil.rmtree(final)
            os.replace(tmp, final)
            _SKIP.discard(final)
            return final
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise


def _remove_stale(key: str, age=0.0, folder: Path | None = None):
    # temporary directories of this key left by a killed generation (we hold the key's lock, so none is live)
    for p in (cache_dir() if folder is None else folder).glob(f"tmp-{key[:16]}-*"):
        if time.time() - p.stat().st_mtime >= age:
            shutil.rmtree(p, ignore_errors=True)


def read_meta(entry: Path) -> dict:
    with open(entry / COMPLETE) as fh:
        meta = json.load(fh)
    if not isinstance(meta, dict):
        raise ValueError(f"{COMPLETE} holds a {type(meta).__name__}, not an object")
    return meta


def checksums(folder: Path) -> dict:
    """{file name: sha256} of the files of an entry (all but meta.json)."""
    out = {}
    for p in sorted(Path(folder).iterdir()):
        if p.is_file() and not p.name.startswith(COMPLETE):
            out[p.name] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


class Corrupt(ValueError):
    """An entry whose files do not match the checksums of its meta.json."""


def verify(entry: Path, meta: dict) -> None:
    """Raise :class:`Corrupt` unless every file of ``entry`` has the checksum recorded in ``meta``.

    An entry written before checksums existed gets them now (recorded on first use, where writable)."""
    recorded = meta.get("checksums")
    if recorded is None:
        meta["checksums"] = checksums(entry)
        try:
            part = entry / f"{COMPLETE}.{os.getpid()}.part"      # per process: concurrent upgrades do not mix
            part.write_text(json.dumps(meta))
            os.replace(part, entry / COMPLETE)
        except OSError:
            pass                      # a read-only cache: verified from the next writable use on
        return
    if not isinstance(recorded, dict):
        raise Corrupt("its checksums are not a table")
    for name, digest in recorded.items():
        p = entry / name
        if not p.is_file():
            raise Corrupt(f"{name} is missing")
        if hashlib.sha256(p.read_bytes()).hexdigest() != digest:
            raise Corrupt(f"{name} does not match its checksum")


def discard(key: str, entry: Path) -> None:
    """Remove a corrupt entry (or, if its cache is read-only, stop using it in this process)."""
    try:
        with locked(key, entry.parent):
            if entry.exists():
                trash = entry.parent / f"tmp-{key[:16]}-discarded-{os.getpid()}"
                os.replace(entry, trash)
                shutil.rmtree(trash, ignore_errors=True)
    except OSError:
        _SKIP.add(entry)


def load(key: str, build, loader, what: str):
    """``loader(entry, meta)`` of the entry for ``key`` (built by ``build`` if missing; see :func:`store`).

    The entry's checksums are verified before ``loader`` runs. A corrupt entry (bad checksums, unreadable
    meta.json) or one that ``loader`` cannot load is removed and rebuilt once, with a one-line notice;
    if the rebuilt one fails too, :class:`~pmdyn.errors.CacheError` says so."""
    for attempt in range(2):
        entry = store(key, build)
        try:
            meta = read_meta(entry)
            verify(entry, meta)
            return loader(entry, meta)
        except Exception as exc:      # noqa: BLE001 - whatever is wrong with the files, rebuild them once
            reason = f"{type(exc).__name__}: {exc}".replace("\n", " ")
            if len(reason) > 160:
                reason = reason[:157] + "..."
            if attempt:
                raise CacheError(f"{what}: the rebuilt cache entry {entry} cannot be loaded either ({reason})") from exc
            notice(f"{what}: the cache entry {entry} is corrupt or cannot be loaded ({reason}); rebuilding it")
            discard(key, entry)


def load_cached(key: str, loader):
    """``loader(entry, meta)`` of the complete, verified entry for ``key``, or None if there is none or it does
    not load (nothing is built: the caller takes its full path, which rebuilds what is missing)."""
    entry = lookup(key)
    if entry is None:
        return None
    try:
        meta = read_meta(entry)
        verify(entry, meta)
        return loader(entry, meta)
    except Exception:                 # noqa: BLE001 - the full path rebuilds (and reports) a broken entry
        return None


VALUE = "value.pickle"


def remember(key: str, compute, what: str):
    """The value of ``compute()`` -- a picklable object, e.g. a symbolic derivation -- kept in the cache entry
    ``key``: computed and stored if the entry is missing, else loaded from it (checksums verified, a corrupt
    entry rebuilt once, as for any entry). ``key`` must be computed from everything the value depends on
    (:mod:`pmdyn.codegen.keys`), as every other key is; the value computed here is returned as it is."""
    made = []

    def build(tmp: Path) -> dict:
        value = compute()
        (tmp / VALUE).write_bytes(pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL))
        made.append(value)
        return {"kind": "value", "what": what}

    def loader(entry: Path, meta: dict):
        if made:
            return made[-1]
        return pickle.loads((entry / VALUE).read_bytes())

    return load(key, build, loader, what)
