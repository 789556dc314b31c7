"""The warm path: what loading a declared model's cached kernels needs, found without deriving anything.

Every kernel's cache key is made of its content (:mod:`pmdyn.codegen.keys`), so computing one means building
the description and the closed-form IK in sympy. A *manifest record* keeps, for one model and one *slot* (its
generated model, its compiled right-hand side, its output sampler, each with its options), what the full path
found: the kernels' on-disk keys and what loading them needs (names, sizes). A record is itself a cache entry
(written atomically, checked by its checksums), keyed by

* the source of everything the model is made of: every file of pmdyn (its generators, its description
  language, the mechanism packages) and every file of the folders and top-level packages of the modules that
  define the specification (a mechanism package outside pmdyn, or placed on pmdyn's path from elsewhere);
  the module-level constants and the identities of the functions and classes in the modules of the
  specification's callables (a constant or function replaced at run time is a change); the specification's
  data fields (names, columns, home pose, ...);
* the versions the kernels' keys contain: sympy's (read without importing it), Python's, the compiler's (its
  resolved path, size and modification time);
* the slot and its options.

Only a model exactly as its package declares it has records (:func:`~pmdyn.formulations.registry.declaration`):
a specification registered at run time (a copy with an edited IK under a new name, a replacement) has no
source file that describes it, and always takes the full path. An edit of any source misses every record: the
full path runs (its kernels, keyed by content, are regenerated only where their content changed) and writes
new records. A record whose kernels are gone from the cache is a miss too.

Examples
--------
>>> from pmdyn.formulations.registry import specification, register
>>> import dataclasses
>>> source_key(specification("3rpr")) is not None
True
>>> copy = register(dataclasses.replace(specification("3rpr"), name="3rpr-copy"))
>>> source_key(copy) is None                   # registered at run time: no manifest, the full path
True
"""

from __future__ import annotations

import functools
import importlib
import json
import os
import sys
import time
import types
from pathlib import Path

from ..codegen import cache, keys
from ..codegen.kernel import compiler
from .registry import declaration

__all__ = ["source_key", "lookup", "record"]

_SUFFIXES = (".py", ".c", ".h")
_CALLABLES = ("mechanism", "inverse_kinematics", "parameter_values", "limits", "limit_values", "configuration",
              "defaults")
_DATA = ("name", "title", "task", "actuated", "columns", "inputs", "input_unit", "home", "workspace", "units",
         "input_limit")
_SIMPLE = (int, float, str, bool, type(None))


@functools.lru_cache(maxsize=None)
def _tree(folder: str) -> str:
    """The fingerprint of every source file under a folder (by relative path and content; once per process).
    The files' digests are kept between processes by their status (:func:`_digests`)."""
    files = []
    stack = [folder]
    while stack:
        here = stack.pop()
        with os.scandir(here) as entries:
            for e in entries:
                if e.is_dir(follow_symlinks=False):
                    if e.name != "__pycache__":
                        stack.append(e.path)
                elif e.name.endswith(_SUFFIXES) and e.is_file():
                    files.append(e.path)
    files.sort(key=lambda p: Path(p).relative_to(folder).parts)       # (the order of Path.rglob's sorted paths)
    digests = _digests(folder, files)
    return keys.fingerprint([(str(Path(p).relative_to(folder)), digests[p]) for p in files])


#: a file's status changed this recently (s) is hashed again next time: an edit within the same clock tick as
#: the status recorded would otherwise keep its old digest
_SETTLED = 2.0


def _digests(folder: str, files) -> dict:
    """{path: sha256 of its content} of the files, each read only if its status (size, modification and
    change times in ns, inode, device) differs from the one recorded with its digest in the cache (like git's
    index: any write to a file changes its change time, which no program can set back); the record is rewritten
    atomically when anything was hashed."""
    record_path = cache.configured_dir() / "trees" / (keys.fingerprint("tree", folder)[:32] + ".json")
    try:
        with open(record_path, encoding="utf-8") as fh:
            known = json.load(fh)
        if not isinstance(known, dict):
            known = {}
    except (OSError, ValueError):
        known = {}
    out, fresh, changed = {}, {}, False
    now = time.time_ns()
    for path in files:
        st = os.stat(path)
        status = [st.st_size, st.st_mtime_ns, st.st_ctime_ns, st.st_ino, st.st_dev]
        old = known.get(path)
        if isinstance(old, list) and len(old) == 2 and old[0] == status and isinstance(old[1], str):
            out[path] = old[1]
        else:
            out[path] = keys._file_digest(path)
            changed = True
        if now - max(st.st_mtime_ns, st.st_ctime_ns) > _SETTLED * 1e9:
            fresh[path] = [status, out[path]]
        else:
            changed = True
    if changed or len(fresh) != len(known):
        try:
            record_path.parent.mkdir(parents=True, exist_ok=True)
            tmp = record_path.with_name(f".{record_path.name}.{os.getpid()}.tmp")
            with open(tmp, "w", encoding="utf-8") as fh:
                json.dump(fresh, fh)
            os.replace(tmp, record_path)
        except OSError:
            pass                      # a read-only cache: every file is read in every process
    return out


def _package_folder(module_name: str) -> str | None:
    """The folder of the top-level package of a module (or the module's own file for a lone module)."""
    top = sys.modules.get(module_name.partition(".")[0])
    path = getattr(top, "__file__", None)
    if path is None:
        return None
    return str(Path(path).parent) if Path(path).name == "__init__.py" else path


def _constant(value):
    if type(value) in _SIMPLE:
        return repr(value)
    if type(value) is tuple and all(type(v) in _SIMPLE for v in value):
        return repr(value)
    if isinstance(value, (types.FunctionType, type)):
        return f"{getattr(value, '__module__', '')}:{getattr(value, '__qualname__', '')}"
    return None


def _module_state(module) -> list:
    """The module-level constants and the identities of the functions and classes of a module, by name."""
    out = []
    for name, value in sorted(vars(module).items()):
        if name.startswith("__"):
            continue
        text = _constant(value)
        if text is not None:
            out.append((name, text))
    return out


def _defining_module(fn):
    """The module whose source defines ``fn`` completely -- a function (or a lambda) at module level, or a
    class method of a class at module level --, else None (a closure, a function made inside another, an object
    with state)."""
    if isinstance(fn, types.MethodType) and isinstance(fn.__self__, type):
        if "<locals>" in fn.__self__.__qualname__:
            return None
        fn = fn.__func__
    if not isinstance(fn, types.FunctionType) or fn.__closure__ or "<locals>" in fn.__qualname__:
        return None
    return fn.__module__


def source_key(spec) -> str | None:
    """The fingerprint of the sources a declared model is made of (see the module's docstring), or None for a
    model that is not exactly what its package declares (it takes the full path). The files are read once per
    process; the modules' constants are compared on every call."""
    found = declaration(spec)
    if found is None:
        return None
    modules = {found[0]}
    for attr in _CALLABLES:
        fn = getattr(spec, attr, None)
        if fn is None:
            continue
        module = _defining_module(fn)
        if module is None:
            return None               # a closure or a nested function: its source does not say what it is
        modules.add(module)
    here = os.path.realpath(Path(__file__).parent.parent)
    trees, states = {here}, []
    for name in sorted(modules):
        module = sys.modules.get(name) or importlib.import_module(name)
        if getattr(module, "__file__", None) is None:
            return None
        folder = _package_folder(name)
        if folder is None:
            return None
        trees.add(os.path.realpath(folder))
        trees.add(os.path.realpath(Path(module.__file__).parent))   # its own folder (placed on another's path)
        states.append((name, _module_state(module)))
    states = keys.fingerprint(states)
    memo = _SOURCE_KEYS.get(id(spec))
    if memo is not None and memo[0] is spec and memo[1] == states:
        return memo[2]
    if any(not os.path.exists(t) for t in trees):
        return None
    # a folder inside another is hashed with it
    trees = sorted(t for t in trees if not any(t != u and t.startswith(u + os.sep) for u in trees))
    data = [(attr, keys.text(_plain(getattr(spec, attr)))) for attr in _DATA]
    key = keys.fingerprint("manifest", [_tree(t) if os.path.isdir(t) else keys._file_digest(t) for t in trees],
                           states, data, keys.sympy_version(), sys.version, _compiler_identity(),
                           os.environ.get("PMDYN_BACKEND") or "auto")
    _SOURCE_KEYS[id(spec)] = (spec, states, key)
    return key


#: id(specification) -> (the specification, the fingerprint of its modules' constants, its source key)
_SOURCE_KEYS: dict = {}


def _compiler_identity() -> str:
    """The C compiler that the kernels' keys name (their toolchain, ``cc --version``), identified here by its
    resolved path, size and modification time (no process started): a new compiler misses every record, and the
    full path asks the compiler itself."""
    cc = compiler()
    if cc is None:
        return "python"
    real = os.path.realpath(cc)
    try:
        st = os.stat(real)
    except OSError:
        return f"{cc} (unreadable)"
    return f"{cc} -> {real} {st.st_size} {st.st_mtime_ns}"


def _plain(value):
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    return value


def _key(spec, slot):
    source = source_key(spec)
    return None if source is None else keys.fingerprint("manifest-record", source, list(slot))


def lookup(spec, slot) -> dict | None:
    """The record of ``slot`` (a list of strings and numbers) for a declared model, or None (a miss)."""
    key = _key(spec, slot)
    if key is None:
        return None
    return cache.load_cached(key, lambda entry, meta: meta.get("record"))


def record(spec, slot, value: dict) -> None:
    """Write the record of ``slot`` (JSON values) for a declared model, atomically; nothing for another model."""
    key = _key(spec, slot)
    if key is None:
        return
    try:
        cache.store(key, lambda tmp: {"kind": "manifest", "model": spec.name, "slot": list(slot), "record": value})
    except OSError:                   # a read-only cache: the next run takes the full path again
        pass

