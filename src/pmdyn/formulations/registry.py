"""The mechanisms pmdyn knows, found from their packages: :class:`Specification`, :func:`register`,
:func:`specification`, :func:`models`.

A mechanism is a package that declares, in its ``__init__.py``, the models it provides::

    #: model name -> the module (relative to this package) whose ``SPEC`` is the model's Specification
    MODELS = {"3rpr": ".specification"}

(``"module:NAME"`` names another attribute than ``SPEC``). Declaring costs nothing: the module is imported,
and the model derived, only when the model is first used. Two places are searched for such packages:

* the subpackages of :mod:`pmdyn.mechanisms` (the shipped mechanisms, and any package placed on that
  package's path);
* the entry-point group ``pmdyn.mechanisms`` of installed distributions, for a mechanism in a package of its
  own: in its ``pyproject.toml``, ``[project.entry-points."pmdyn.mechanisms"] my-robot = "my_robot"``, the
  value naming a module that declares ``MODELS`` as above, or a :class:`Specification` object
  (``"my_robot.spec:SPEC"``).

:func:`register` adds a specification built at run time (a mechanism of one's own in a notebook). No generic
module names a mechanism: what the rest of pmdyn knows of one is its :class:`Specification`.

Examples
--------
>>> from pmdyn.formulations.registry import model_names, specification
>>> {"3rpr", "six-rss", "srspm"} <= set(model_names())
True
>>> specification("3rpr").task
('x', 'y', 'alpha')
"""

from __future__ import annotations

import importlib
import importlib.util
import json
import os
import pkgutil
import sys
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .. import validation as check
from ..errors import ParameterError

__all__ = ["Specification", "register", "unregister", "specification", "models", "model_names", "discover",
           "declaration", "default_model", "ENTRY_POINTS"]

#: the entry-point group of installed mechanism packages
ENTRY_POINTS = "pmdyn.mechanisms"
#: the package whose subpackages are the shipped mechanisms
PACKAGE = "pmdyn.mechanisms"


def _no_limits():
    return ()


def _no_limit_values(params):
    return np.zeros(0)


_DEFAULTS: dict = {}       # id(specification) -> (specification, its default parameter set)


@dataclass(frozen=True, eq=False)
class Specification:
    """What the generic extended-space formulations need of one mechanism.

    Parameters
    ----------
    name : str
        The model's name (``pmdyn simulate --model NAME``), e.g. ``"srspm"``.
    title : str
        One line for listings, e.g. ``"semi-regular Stewart platform (6-UPS)"``.
    mechanism : callable
        ``mechanism(**options) -> Mechanism``: the extended description (all coordinates, the constraints,
        the inputs and the generalised forces they apply).
    task, actuated : tuple of str
        Names of the task coordinates (the independent coordinates of
        :class:`~pmdyn.formulations.extended.TaskSpace`) and of the actuated coordinates (those of
        :class:`~pmdyn.formulations.extended.ActuatorSpace`), as in the description.
    inverse_kinematics : callable
        ``inverse_kinematics() -> (values, guards)``: every coordinate that is not a task coordinate as a
        sympy expression in the task coordinates and the parameters, and a list of ``(leg, reason,
        expression)`` positive exactly where the map is valid.
    parameters : type
        The parameter class (``params`` arguments are checked against it). It must be hashable (a frozen
        dataclass is) and provide its default set as ``defaults`` (below) or a ``thesis()`` class method; a
        ``to_json()`` method and a ``from_json(text)`` class method give it a JSON form.
    parameter_values : callable
        ``parameter_values(params) -> {symbol name: value}`` for every parameter symbol of the description.
    limits, limit_values : callable
        The run-time limit symbols of the guards (``limits() -> tuple of Symbols``) and their values
        (``limit_values(params) -> array``); default none.
    configuration : callable, optional
        ``configuration(params, x) -> q``: a numeric closed-form IK of all coordinates (to word its errors
        in the mechanism's terms); default: the generated closed form of ``inverse_kinematics``.
    columns : tuple of str, optional
        Output column names of (task coordinates..., actuated coordinates...); default their names.
    inputs, input_unit : str
        What the inputs are called and their unit, e.g. ``"forces"``, ``"N"`` or ``"torques"``, ``"N m"``.
    defaults : callable, optional
        ``defaults() -> params``, the default parameter set; default ``parameters.thesis()``.
    formulations : dict
        Extra formulations by name (e.g. the SRSPM's classical ones); default the generic ``ecs-task`` and
        ``ecs-actuator`` (:data:`pmdyn.formulations.extended.FORMULATIONS`).
    home : sequence of float, optional
        A valid pose of the task coordinates, away from singularities (where scenes are drawn and the
        references of :func:`pmdyn.control.study.reference` are centred); default zeros.
    workspace : tuple, optional
        ``(centre, half-widths)`` of the task-coordinate box that those references fill; default derived from
        ``home`` and the reach of the inverse kinematics (:func:`pmdyn.control.workspace.workspace`).
    units : tuple of str, optional
        The unit of each task and actuated coordinate (``"m"``, ``"rad"``, ``"1"``); default derived from the
        description (:func:`pmdyn.control.workspace.units`).
    input_limit : float, optional
        The default symmetric limit of each input in a closed loop (``input_unit``), e.g. the thesis's leg-force
        limit for the SRSPM; default derived from the model (:func:`pmdyn.control.loop.default_force_limit`).
    inertial : callable, optional
        ``inertial(params, values) -> params``: a copy of ``params`` with the description's inertial parameters
        (masses, inertia entries, centre-of-mass offsets) set from ``values`` ({symbol name: value}; those not
        given are kept): the inverse of ``parameter_values`` on them, which writes an identified model back as a
        parameter set (:mod:`pmdyn.identification`); default none (such a model is not written).
    visuals : callable, optional
        ``visuals(params) -> ({body: [(geometry, transform in the body frame, colour, opacity), ...]},
        [fixed SceneObject, ...])``: what the bodies look like in :func:`pmdyn.viz.mechanism.mechanism_scene`
        (default: a sphere at every body's centre of mass).

    Task coordinates named ``x, y, z, c1, c2, c3`` are checked as a platform pose; any others by their names.
    To add a mechanism, build its ``Specification`` and :func:`register` it, or declare it in a package
    (this module's docstring): ``simulate(model=name)``, the ``pmdyn`` command,
    :class:`~pmdyn.control.tracking.ComputedTorque` and :func:`~pmdyn.viz.mechanism.mechanism_scene` then
    accept it.

    Examples
    --------
    >>> from pmdyn.formulations.registry import specification
    >>> spec = specification("3rpr")
    >>> spec.task_columns, spec.actuator_columns, spec.inputs
    (('x', 'y', 'alpha'), ('rho_1', 'rho_2', 'rho_3'), 'forces')
    """

    name: str
    title: str
    mechanism: Callable
    task: tuple
    actuated: tuple
    inverse_kinematics: Callable[[], tuple]
    parameters: type
    parameter_values: Callable[[object], dict]
    limits: Callable[[], tuple] = _no_limits
    limit_values: Callable[[object], np.ndarray] = _no_limit_values
    configuration: Callable | None = None
    columns: tuple | None = None
    inputs: str = "forces"
    input_unit: str = "N"
    defaults: Callable | None = None
    formulations: dict = field(default_factory=dict)
    home: tuple | None = None
    workspace: tuple | None = None
    units: tuple | None = None
    input_limit: float | None = None
    visuals: Callable | None = None
    inertial: Callable | None = None

    def __post_init__(self):
        object.__setattr__(self, "task", tuple(self.task))
        object.__setattr__(self, "actuated", tuple(self.actuated))
        if self.columns is not None and len(self.columns) != len(self.task) + len(self.actuated):
            raise ParameterError(f"model {self.name!r}: {len(self.columns)} column names for "
                                 f"{len(self.task)} task and {len(self.actuated)} actuated coordinates")
        if self.home is not None:
            home = tuple(float(v) for v in self.home)
            if len(home) != len(self.task):
                raise ParameterError(f"model {self.name!r}: a home pose of {len(home)} numbers for "
                                     f"{len(self.task)} task coordinates")
            object.__setattr__(self, "home", home)

    @property
    def task_columns(self):
        """Output names of the task coordinates."""
        return tuple(self.columns[:len(self.task)]) if self.columns else self.task

    @property
    def actuator_columns(self):
        """Output names of the actuated coordinates."""
        return tuple(self.columns[len(self.task):]) if self.columns else self.actuated

    def default_parameters(self):
        """The mechanism's default parameter set (``defaults()``, else ``parameters.thesis()``), built once per
        specification (the parameter sets are immutable)."""
        memo = _DEFAULTS.get(id(self))
        if memo is None or memo[0] is not self:
            memo = (self, self.defaults() if self.defaults is not None else self.parameters.thesis())
            _DEFAULTS[id(self)] = memo
        return memo[1]

    def check_parameters(self, params):
        """``params`` or the default set; raises :class:`~pmdyn.errors.ParameterError` for a wrong type."""
        if params is None:
            return self.default_parameters()
        if not isinstance(params, self.parameters):
            raise ParameterError(f"params must be {self.parameters.__name__} (the parameters of model {self.name!r}, "
                                 f"or None for its default), got {type(params).__name__}")
        return params

    def indices(self, mechanism):
        """(task indices, actuated indices) of the coordinates in ``mechanism`` (a description, or a generated
        model: its ``coordinate_names``)."""
        names = getattr(mechanism, "coordinate_names", None)
        if names is None:
            names = [c.name for c in mechanism.coordinates]
        missing = [c for c in self.task + self.actuated if c not in names]
        if missing:
            raise ParameterError(f"model {self.name!r}: no coordinate(s) {missing} in {mechanism.name!r}")
        return [names.index(c) for c in self.task], [names.index(c) for c in self.actuated]


_REGISTRY: dict = {}       # name -> Specification (loaded or registered)
_DECLARED: dict | None = None    # name -> (module, attribute) of the declared, not yet loaded, models
_DEFAULT_MODEL: dict = {}       # model name -> the package that declares it the default (DEFAULT_MODEL)


def _declarations(module, origin):
    """{name: (module path, attribute)} of a package's ``MODELS``."""
    found = {}
    for name, where in dict(getattr(module, "MODELS", {})).items():
        path, _, attr = str(where).partition(":")
        path = importlib.util.resolve_name(path, module.__name__) if path.startswith(".") else path
        found[name] = (path, attr or "SPEC", origin)
    default = getattr(module, "DEFAULT_MODEL", None)
    if default is not None:
        if default not in found:
            raise ParameterError(f"{origin} declares DEFAULT_MODEL = {default!r}, which is not one of its MODELS "
                                 f"({', '.join(found) or 'none'})")
        _DEFAULT_MODEL[default] = origin
    return found


def discover(refresh=False) -> dict:
    """The declared models: {name: (module, attribute, where it was declared)}, from the subpackages of
    :mod:`pmdyn.mechanisms` and the entry-point group ``pmdyn.mechanisms`` (searched once per process;
    ``refresh=True`` searches again, e.g. after installing a package)."""
    global _DECLARED
    if _DECLARED is not None and not refresh:
        return _DECLARED
    found = {}
    _DEFAULT_MODEL.clear()
    package = importlib.import_module(PACKAGE)
    for info in sorted(pkgutil.iter_modules(package.__path__, PACKAGE + "."), key=lambda i: i.name):
        if info.ispkg:
            found.update(_declarations(importlib.import_module(info.name), info.name))
    for ep in sorted(_entry_points(), key=lambda e: e.name):
        try:
            obj = ep.load()
        except Exception as exc:        # a broken third-party package must not hide the others
            raise ParameterError(f"the mechanism package of entry point {ep.name!r} ({ep.value}) does not "
                                 f"load: {exc}") from exc
        if isinstance(obj, Specification):
            _REGISTRY.setdefault(obj.name, obj)
        else:
            found.update(_declarations(obj, f"entry point {ep.name}"))
    _DECLARED = found
    return found


class _EntryPoint:
    """An entry point of the group read back from the cache: its name and value (``module:attribute``)."""

    def __init__(self, name, value):
        self.name, self.value = name, value

    def load(self):
        module, _, attrs = self.value.partition(":")
        obj = importlib.import_module(module.strip())
        for attr in filter(None, attrs.split("[")[0].strip().split(".")):
            obj = getattr(obj, attr)
        return obj


def _entry_points():
    """The entry points of the group ``pmdyn.mechanisms``. Reading every installed distribution's metadata
    (and importing :mod:`importlib.metadata`) takes a tenth of a second, so the group's entries (name, value)
    are kept in the cache directory under the state of the import path (the metadata folders of each of its
    folders, by name and modification time: installing, reinstalling or removing a distribution changes it),
    and read again when that changes."""
    state = []
    for folder in sys.path:
        try:
            with os.scandir(folder or ".") as found:
                infos = sorted((e.name, e.stat().st_mtime_ns) for e in found
                               if e.name.endswith((".dist-info", ".egg-info")))
        except OSError:
            infos = None
        state.append((folder, infos))
    path = None
    try:
        from ..codegen import cache, keys
        path = cache.cache_dir() / f"entry-points-{keys.fingerprint(ENTRY_POINTS, state)[:32]}.json"
        return [_EntryPoint(name, value) for name, value in json.loads(path.read_text())]
    except (OSError, ValueError, TypeError):
        pass
    from importlib.metadata import entry_points
    eps = list(entry_points(group=ENTRY_POINTS))
    if path is not None:
        try:
            from ..files import write_atomic
            write_atomic(path, lambda fh: json.dump([[ep.name, ep.value] for ep in eps], fh))
        except OSError:
            pass
    return eps


def register(spec: Specification, replace=False):
    """Add a mechanism's specification to the registry (:func:`models`); returns it.

    Examples
    --------
    >>> from pmdyn.formulations.registry import register, specification
    >>> register(specification("srspm")) is specification("srspm")
    True
    """
    if not isinstance(spec, Specification):
        raise ParameterError(f"register needs a Specification, got {type(spec).__name__}")
    known = _REGISTRY.get(spec.name)
    if known is not None and known is not spec and not replace:
        raise ParameterError(f"a model named {spec.name!r} is registered already (replace=True overrides it)")
    _REGISTRY[spec.name] = spec
    return spec


def unregister(name):
    """Remove a registered model (one :func:`register` added; a declared one is found again on next use)."""
    _REGISTRY.pop(name, None)


def _load(name):
    path, attr, origin = discover()[name]
    spec = getattr(importlib.import_module(path), attr)
    if not isinstance(spec, Specification) or spec.name != name:
        raise ParameterError(f"{path}:{attr} (declared by {origin} as model {name!r}) is not the "
                             f"Specification of a model named {name!r}")
    _REGISTRY.setdefault(name, spec)
    return _REGISTRY[name]


def declaration(spec: Specification):
    """(module, attribute, where declared) of a model that is exactly what its package declares (the object the
    declaring module holds, not a registered copy or replacement), else None: whose source its package's
    files are (:mod:`pmdyn.formulations.manifest`)."""
    found = discover().get(spec.name)
    if found is None:
        return None
    path, attr, _ = found
    module = sys.modules.get(path)
    if module is None or getattr(module, attr, None) is not spec or _REGISTRY.get(spec.name) is not spec:
        return None
    return found


def default_model() -> str:
    """The model used where none is named (``simulate``, the ``pmdyn`` command): the one a mechanism package
    declares with ``DEFAULT_MODEL = "name"`` (the thesis's SRSPM), or the only model there is.

    Examples
    --------
    >>> from pmdyn.formulations.registry import default_model
    >>> default_model()
    'srspm'
    """
    discover()
    if len(_DEFAULT_MODEL) == 1:
        return next(iter(_DEFAULT_MODEL))
    names = model_names()
    if not _DEFAULT_MODEL and len(names) == 1:
        return names[0]
    said = (f"{len(_DEFAULT_MODEL)} packages declare one ({', '.join(f'{m!r} by {o}' for m, o in _DEFAULT_MODEL.items())})"
            if _DEFAULT_MODEL else "no package declares one (DEFAULT_MODEL)")
    raise ParameterError(f"no default model: {said}; name the model, one of {', '.join(names)}")


def model_names() -> list:
    """The names of every model, declared or registered, without loading any (sorted)."""
    return sorted(set(discover()) | set(_REGISTRY))


def specification(model) -> Specification:
    """The :class:`Specification` of a model name (see :func:`models`), or ``model`` itself if it is one;
    None: the :func:`default_model`.

    Examples
    --------
    >>> from pmdyn.formulations.registry import specification
    >>> specification("srspm").actuated
    ('l_1', 'l_2', 'l_3', 'l_4', 'l_5', 'l_6')
    """
    if isinstance(model, Specification):
        return model
    if model is None:
        model = default_model()
    if model in _REGISTRY:
        return _REGISTRY[model]
    if isinstance(model, str) and model in discover():
        return _load(model)
    check.choice(model, "model", model_names())
    raise AssertionError("unreachable")  # pragma: no cover - check.choice raises


def models() -> dict:
    """Every model: {name: :class:`Specification`} (the declared ones loaded on first call).

    Examples
    --------
    >>> from pmdyn.formulations.registry import models
    >>> models()["srspm"].title
    'semi-regular Stewart platform manipulator (6-UPS)'
    """
    for name in discover():
        specification(name)
    return dict(sorted(_REGISTRY.items()))
