"""One parameter loader for every option that takes parameters (``pmdyn simulate --params``, ``pmdyn track
--params`` and ``--plant-params``, :func:`pmdyn.control.loop.perturb` documents).

A parameter source is JSON text (a string whose first non-blank character is ``{``) or the path of a file
holding it. Two kinds of document are read:

* a whole parameter set, as ``pmdyn params --model NAME`` writes it (:func:`to_json`): read by the parameter
  class's own ``from_json`` where it has one (the SRSPM's, with its ``format`` tag and ``units`` table), else
  field by field into the model's parameter dataclass (``format`` and ``units`` are descriptive and skipped);
* a deviation from a base set (``--plant-params`` only): the keywords of :func:`pmdyn.control.loop.perturb`
  (``platform_mass_scale``, ``payload`` in kg, ``reading``) and any parameter field.

Examples
--------
>>> from pmdyn.formulations.extended import specification
>>> spec = specification("3rpr")
>>> p = load(spec, to_json(spec, spec.default_parameters()))
>>> float(p.platform_mass) == float(spec.default_parameters().platform_mass)
True
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os

import numpy as np

from ..errors import ParameterError
from ..files import json_object

__all__ = ["read_document", "load", "load_plant", "to_json", "fingerprint", "DESCRIPTIVE"]

#: keys of a parameter document that describe it and carry no value
DESCRIPTIVE = ("format", "units")


def read_document(source, name="params") -> dict:
    """The JSON object of ``source`` (JSON text or a file path); raises :class:`~pmdyn.errors.ParameterError`
    naming ``name`` (and the file) for a missing file, malformed JSON or a value that is not an object."""
    if isinstance(source, dict):
        return dict(source)
    text, where = source, ""
    if not (isinstance(source, str) and source.lstrip().startswith("{")):
        where = f" ({os.fspath(source)})"
        try:
            with open(source, encoding="utf-8") as fh:
                text = fh.read()
        except (OSError, UnicodeDecodeError) as exc:
            raise ParameterError(f"{name}: cannot read {os.fspath(source)!r}: {exc}") from None
    return json_object(text, f"{name}{where}: the JSON")


def _fields(cls):
    return [f.name for f in dataclasses.fields(cls)] if dataclasses.is_dataclass(cls) else []


def _whole(spec, doc) -> bool:
    """Whether ``doc`` is a whole parameter set of ``spec`` (tagged, or holding every required field)."""
    if "format" in doc:
        return True
    required = [f.name for f in dataclasses.fields(spec.parameters)
                if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING] \
        if dataclasses.is_dataclass(spec.parameters) else []
    return bool(required) and all(k in doc for k in required)


def load(spec, source, name="--params"):
    """A whole parameter set of model ``spec`` from ``source`` (as :func:`to_json` writes it)."""
    cls = spec.parameters
    if hasattr(cls, "from_json"):
        text = source if not isinstance(source, dict) else json.dumps(source)
        try:
            return cls.from_json(text)
        except ParameterError as exc:
            raise ParameterError(f"{name}: {exc}") from None
    doc = read_document(source, name)
    tag = f"pmdyn.{spec.name}-parameters/1"
    if "format" in doc and doc["format"] != tag:
        raise ParameterError(f"{name}: format must be {tag!r} (the parameters of model {spec.name!r}), got "
                             f"{doc['format']!r}")
    return _build(spec, spec.default_parameters(), {k: v for k, v in doc.items() if k not in DESCRIPTIVE}, name)


def _build(spec, base, values, name):
    known = _fields(spec.parameters)
    unknown = sorted(set(values) - set(known))
    if unknown:
        raise ParameterError(f"{name}: unknown field(s) {unknown} of {spec.parameters.__name__} (model "
                             f"{spec.name!r}); fields are {known}")
    try:
        return dataclasses.replace(base, **values) if values else base
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"{name}: {exc}") from None


def load_plant(spec, source, base, name="--plant-params"):
    """The plant's parameters from ``source``: a whole set (what ``pmdyn params`` writes) or a deviation from
    ``base`` (the keywords of :func:`pmdyn.control.loop.perturb`)."""
    doc = read_document(source, name)
    if _whole(spec, doc):
        return load(spec, doc, name)
    from ..control.loop import perturb
    try:
        return perturb(base, **doc)
    except (TypeError, ParameterError) as exc:
        raise ParameterError(f"{name}: {exc}") from None


def _plain(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, tuple):
        return list(value)
    return value


def to_json(spec, params) -> str:
    """The JSON form of ``params`` that :func:`load` reads back: the class's own ``to_json`` where it has one,
    else every dataclass field, tagged ``"format": "pmdyn.<model>-parameters/1"``."""
    if hasattr(params, "to_json"):
        return params.to_json()
    doc = {"format": f"pmdyn.{spec.name}-parameters/1"}     # what load() checks
    doc.update({n: _plain(getattr(params, n)) for n in _fields(type(params))})
    return json.dumps(doc, indent=1, allow_nan=False)


def fingerprint(spec, params) -> str:
    """sha256 (hex, 16 digits) of the JSON form of ``params``: which parameter set a run used."""
    try:
        text = to_json(spec, params)
    except (TypeError, ValueError):
        text = repr(params)
    return hashlib.sha256(text.encode()).hexdigest()[:16]
