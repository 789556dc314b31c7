"""The JSON form of a mechanism's parameter class (a frozen dataclass of numbers, arrays and plain dicts).

:func:`to_json` writes every field, arrays as nested lists and floats at repr precision (the round trip is
exact), tagged with the class's ``format``; :func:`from_json` reads that text, or a file holding it, back and
refuses another format, unknown or missing fields. A mechanism package's parameter class calls them from its
``to_json`` and ``from_json`` (:class:`~pmdyn.formulations.registry.Specification` says what a parameter class
provides).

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

__all__ = ["to_json", "from_json", "JSONForm"]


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
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ParameterError(f"{what} is malformed: {exc}") from None
    if not isinstance(doc, dict):
        raise ParameterError(f"{what} must be an object, got {type(doc).__name__}")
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


class JSONForm:
    """The JSON form as methods of a parameter dataclass: ``to_json(path=None)`` and the class method
    ``from_json(source)`` by :func:`to_json` and :func:`from_json`. The class sets ``json_format`` (its tag) and
    may set ``json_units`` (a units table written with it), ``json_fields`` (the keys and their order; default
    the dataclass's fields) and ``json_what`` (its name in error messages)."""

    json_format = None
    json_units = None
    json_fields = None
    json_what = None

    def to_json(self, path=None):
        """The JSON text (``"format"``: the class's tag; floats at repr precision, so the round trip is exact);
        also written to ``path`` if given."""
        return to_json(self, self.json_format, self.json_units, path, fields=self.json_fields)

    @classmethod
    def from_json(cls, source):
        """Parameters written by :meth:`to_json`: JSON text (first non-blank character ``{``) or a file path.
        Raises :class:`~pmdyn.errors.ParameterError` for malformed JSON, another format, unknown or missing
        keys and invalid values."""
        return from_json(cls, source, cls.json_format, what=cls.json_what, fields=cls.json_fields)
