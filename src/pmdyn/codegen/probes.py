"""What a program says about itself (``cc --version``, ``gsl-config --libs``), asked once and kept in the cache.

Starting a compiler or a configuration script costs milliseconds per process, and every process needs the
answers (they are part of cache keys and of the driver's link line). :func:`answer` runs the command once and
keeps its standard output in ``<cache>/probes/``, keyed by what the answer depends on:

* the command line, and the program's resolved path (symbolic links followed), size, modification time and
  inode: a new compiler or a reinstalled GSL is a new program, asked again;
* the environment variables that change the answer (the locale, which translates a compiler's messages);
* the Python version (the text decoding of the answer).

Only successful answers (exit status 0) are kept; a failure is asked again next time. A cache that cannot be
written just means the program is asked in every process.

>>> import sys
>>> answer([sys.executable, "-c", "print('hi')"]) == answer([sys.executable, "-c", "print('hi')"]) == "hi\\n"
True
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys

from . import cache

__all__ = ["answer", "LOCALE"]

#: the environment variables that choose the language of a program's messages
LOCALE = ("LC_ALL", "LC_MESSAGES", "LANG", "LANGUAGE")

_MEMO: dict = {}          # key -> answer, in this process


def _identity(program: str) -> list:
    real = os.path.realpath(program)
    st = os.stat(real)                     # a missing program raises OSError, as running it would
    return [real, st.st_size, st.st_mtime_ns, st.st_ino]


def answer(argv, env=LOCALE, timeout=60) -> str:
    """The standard output of ``argv`` (its first item a path), from the cache when the same program was asked
    the same question under the same ``env`` variables; raises ``OSError`` or ``subprocess.CalledProcessError``
    as ``subprocess.run(..., check=True)`` does (a failure is not kept)."""
    argv = [os.fspath(a) for a in argv]
    what = ["probe", argv, _identity(argv[0]), [[name, os.environ.get(name)] for name in env], sys.version]
    key = hashlib.sha256(json.dumps(what).encode()).hexdigest()
    if key in _MEMO:
        return _MEMO[key]
    path = cache.configured_dir() / "probes" / f"{key}.json"
    try:
        with open(path, encoding="utf-8") as fh:
            stored = json.load(fh)
        if stored.get("what") == what and isinstance(stored.get("stdout"), str):
            _MEMO[key] = stored["stdout"]
            return stored["stdout"]
    except (OSError, ValueError):
        pass                               # not asked yet, or unreadable: ask
    res = subprocess.run(argv, capture_output=True, text=True, check=True, timeout=timeout)
    _MEMO[key] = res.stdout
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        with open(tmp, "w", encoding="utf-8") as fh:
            json.dump(dict(what=what, stdout=res.stdout), fh)
        os.replace(tmp, path)              # atomic: a reader sees the whole answer or none
    except OSError:
        pass
    return res.stdout
