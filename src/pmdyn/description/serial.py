"""The JSON form of a mechanism's parameter class (a frozen dataclass of numbers, arrays and plain dicts) that has a format of its own (the SRSPM's: a ``format``
tag, a ``units`` table, every field required; the other mechanisms' parameters are read and written field by
field by :mod:`pmdyn.simulation.parameters`).

:func:`to_json` writes every field, arrays as nested lists and floats at repr precision (the round trip is
exact), tagged with the class's ``format``; :func:`from_json` reads that text, or a file holding it, back and
refuses another format, unknown or missing fields. A parameter class calls them from its ``to_json`` and ``from_json``.

Examples
--------
>>> from dataclasses import dataclass
>>> @dataclass(frozen=True)
... class Pendulum:
...     length: float
...     mass: float = 1.0
>>> text = to_json(Pendulum(0.5), "example.pendulum/1", units={"length": "m", "mass": "kg"})
>>> from_json(Pendulum, text, "example.pendulum/1")
Pendulum(length=0.5, mass=1.0)
"""

from __future__ import annotations

import dataclasses
import json
import os

import numpy as np

from ..errors import ParameterError
from ..files import json_object

__all__ = ["to_json", "from_json"]


def _plain(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


def to_json(params, tag, units=None, path=None, fields=None) -> str:
    """The JSON text of a parameter set (``"format": tag``, a ``"units"`` table if given, then every field, or
    the ``fields`` named, in that order); also written (atomically) to ``path`` if given."""
    doc = {"format": tag}
    if units:
        doc["units"] = dict(units)
    for name in fields if fields is not None else [f.name for f in dataclasses.fields(params)]:
        doc[name] = _plain(getattr(params, name))
    try:
        text = json.dumps(doc, indent=1, allow_nan=False)
    except ValueError as exc:
        raise ParameterError(f"{type(params).__name__} has a value JSON cannot hold: {exc}") from None
    if path is not None:
        from ..files import write_atomic
        write_atomic(path, lambda fh: fh.write(text + "\n"))
    return text


def from_json(cls, source, tag, what=None, fields=None):
    """A ``cls`` read from JSON text (a string whose first non-blank character is ``{``) or a file path,
    written by :func:`to_json` with the same ``tag``. Raises :class:`~pmdyn.errors.ParameterError` for
    malformed JSON, another format, unknown or missing fields and invalid values (the file named; ``what``
    names the text in the messages, default ``"<class> JSON"``). ``fields``: the keys, all required; default
    the dataclass's fields, those without a default required."""
    if isinstance(source, str) and source.lstrip().startswith("{"):
        return _from_text(cls, source, tag, what, fields)
    try:
        with open(source, encoding="utf-8") as fh:
            text = fh.read()
    except UnicodeDecodeError as exc:
        raise ParameterError(f"{os.fspath(source)}: not a text (UTF-8) file: {exc}") from None
    try:
        return _from_text(cls, text, tag, what, fields)
    except ParameterError as exc:      # name the file: the messages say what is wrong in it
        raise ParameterError(f"{os.fspath(source)}: {exc}") from exc


def _from_text(cls, text, tag, what, names):
    what = what or f"{cls.__name__} JSON"
    doc = json_object(text, what)
    if doc.get("format") != tag:
        raise ParameterError(f"format must be {tag!r}, got {doc.get('format')!r}")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    if names is not None:
        fields = {n: None for n in names}
    unknown = sorted(set(doc) - set(fields) - {"format", "units"})
    if unknown:
        raise ParameterError(f"unknown key(s) in {what}: {unknown}")
    missing = [n for n, f in fields.items() if n not in doc and (f is None or (
        f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING))]
    if missing:
        raise ParameterError(f"missing key(s) in {what}: {missing}")
    try:
        return cls(**{n: doc[n] for n in fields if n in doc})
    except ParameterError:
        raise
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"invalid value in {what}: {exc}") from None

