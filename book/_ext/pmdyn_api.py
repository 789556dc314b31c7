"""Sphinx helpers of the book's API reference (book/api/).

* :func:`load_exports`: every name of a module's ``__all__`` is touched once before autodoc reads the module,
  so the names a package imports on first use (``pmdyn.simulate``, ``pmdyn.formulations.TaskSpace``, ...) are in
  its namespace and ``automodule`` with ``:members:`` documents all of ``__all__``.
* ``.. pmdyn-exports:: pmdyn``: a table of a package's ``__all__``, each name linked to where the layer that owns
  it documents it (the package ``pmdyn`` re-exports the names users reach first; they are documented once).
* ``.. pmdyn-mechanism-packages::``: every mechanism package found in ``pmdyn.mechanisms`` (a subpackage
  ``pmdyn.mechanisms.<name>``), documented with its members, so the reference lists a new mechanism by itself.
* :func:`resolve_alias`: a reference to an object by another of its names (its defining module, a re-exporting
  package, an inherited method) resolves to the place where that object is documented.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import re

from docutils import nodes
from docutils.statemachine import StringList
from sphinx.util.docutils import SphinxDirective
from sphinx.util.nodes import nested_parse_with_titles


def documented_modules() -> list[str]:
    """``pmdyn``, its modules and subpackages (one level down), and the mechanism packages."""
    top = importlib.import_module("pmdyn")
    found = ["pmdyn"] + [f"pmdyn.{info.name}" for info in pkgutil.iter_modules(top.__path__)
                         if not info.name.startswith("_")]
    return found + mechanism_packages()


def load_exports(app=None) -> None:
    """Every name of each module's ``__all__``, touched once (a name that does not exist fails the build)."""
    for name in documented_modules():
        module = importlib.import_module(name)
        for export in getattr(module, "__all__", ()):
            getattr(module, export)


def mechanism_packages() -> list[str]:
    """The mechanism packages, ``pmdyn.mechanisms.<name>``, in alphabetical order."""
    mechanisms = importlib.import_module("pmdyn.mechanisms")
    return sorted(f"pmdyn.mechanisms.{info.name}" for info in pkgutil.iter_modules(mechanisms.__path__)
                  if info.ispkg and not info.name.startswith("_"))


def _parse(directive, lines, source):
    container = nodes.section()
    nested_parse_with_titles(directive.state, StringList(lines, source=source), container)
    return container.children


class MechanismPackages(SphinxDirective):
    """One section per mechanism package: its docstring and the members of its ``__all__``."""

    def run(self):
        lines = []
        for name in mechanism_packages():
            lines += [name, "-" * len(name), "", f".. automodule:: {name}", "   :members:", "", ""]
        if not lines:
            lines = [".. note::", "", "   No mechanism package is installed in ``pmdyn.mechanisms``.", ""]
        return _parse(self, lines, "pmdyn-mechanism-packages")


def _summary(obj) -> str:
    """The first sentence of an object's docstring, its cross-references as literals (they are read in the
    context of the object's own class or module, not of the table)."""
    doc = inspect.getdoc(obj) if (inspect.isclass(obj) or callable(obj) or inspect.ismodule(obj)) else None
    first = (doc or "").strip().split("\n\n")[0].replace("\n", " ")
    first = re.split(r"(?<=[a-z)0-9]\.)\s+(?=[A-Z])", first, maxsplit=1)[0]     # its first sentence
    return _escape_bars(_ROLE.sub(lambda m: f"``{m.group(1).split('.')[-1]}``", first))


class Exports(SphinxDirective):
    """A table of the package's ``__all__``: the name, linked to its documentation, and the first sentence of it."""

    required_arguments = 1

    def run(self):
        package = importlib.import_module(self.arguments[0])
        rows = []
        for name in package.__all__:
            obj = getattr(package, name)
            if name.startswith("__"):
                rows.append((f"``{package.__name__}.{name}``", f"``{obj!r}``"))
                continue
            role = "py:class" if inspect.isclass(obj) else "py:func" if callable(obj) else "py:obj"
            rows.append((f":{role}:`{package.__name__}.{name}`", _summary(obj)))
        lines = [".. list-table::", "   :header-rows: 1", "   :widths: 30 70", "",
                 "   * - name", "     - what it is"]
        for ref, text in rows:
            lines += [f"   * - {ref}", f"     - {text}"]
        return _parse(self, lines + [""], "pmdyn-exports")


def _import(path: str):
    """The object a dotted path names, or None. Each step is first an attribute of the previous one (a package's
    attribute before its submodule of the same name, as Python's own lookup of ``pmdyn.simulation.simulate`` finds
    the function), else the submodule; if that leads nowhere, the longest importable module and its attributes."""
    parts = path.split(".")
    found = _walk(parts)
    return found if found is not None else _walk_modules(parts)


def _walk(parts):
    try:
        obj = importlib.import_module(parts[0])
    except ImportError:
        return None
    for k, attr in enumerate(parts[1:], 2):
        if hasattr(obj, attr):
            obj = getattr(obj, attr)
        elif inspect.ismodule(obj):
            try:
                obj = importlib.import_module(".".join(parts[:k]))
            except ImportError:
                return None
        else:
            return None
    return obj


def _walk_modules(parts):
    for k in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:k]))
        except ImportError:
            continue
        for attr in parts[k:]:
            if not hasattr(obj, attr):
                return None
            obj = getattr(obj, attr)
        return obj
    return None


def _documented(app, env):
    """id(object) -> its documented full name, for every object the python domain holds (computed once)."""
    domain = env.get_domain("py")
    cache = getattr(app, "_pmdyn_documented", None)
    if cache is None or cache[0] != len(domain.objects):
        table = {}
        for fullname in sorted(domain.objects, key=lambda n: (n.count("."), n)):
            entry = domain.objects[fullname]
            if entry.aliased:
                continue
            obj = _import(fullname)
            if obj is not None and not isinstance(obj, (int, float, str, bool, tuple, type(None))):
                table.setdefault(id(obj), (fullname, obj))
        cache = (len(domain.objects), table)
        app._pmdyn_documented = cache
    return cache[1]


def _package_page(domain, path: str) -> str | None:
    """The nearest documented module at or above ``path`` (a dotted name)."""
    while path not in domain.modules:
        if "." not in path:
            return None
        path = path.rsplit(".", 1)[0]
    return path


_SOURCE = re.compile(r"docstring of ([\w.]+)")


def _scopes(node) -> list[str]:
    """Where a relative name in a docstring is looked up: the class and module the reference is written in, as the
    page documents them (``pmdyn.formulations.TaskSpace``) and where they are defined (``...extended.TaskSpace``),
    and the module that defines the documented object whose docstring holds it."""
    module, cls = node.get("py:module") or "", node.get("py:class") or ""
    scopes = [f"{module}.{cls}" if cls else None, module or None]
    owner = _import(f"{module}.{cls}") if module and cls else None
    source, parent = node.source, node.parent
    while not source and parent is not None:
        source, parent = parent.source, parent.parent
    match = _SOURCE.search(source or "")
    documented = _import(match.group(1)) if match else None
    for obj in (owner, documented):
        defined = getattr(obj, "__module__", None)
        if isinstance(defined, str):
            if inspect.isclass(obj):
                scopes.append(f"{defined}.{obj.__qualname__}")
            scopes.append(defined)
    return list(dict.fromkeys(filter(None, scopes)))


def _has_instance_attribute(cls, name: str) -> bool:
    """Whether instances of ``cls`` have ``name``: an annotated field, or ``self.<name> =`` in its source."""
    for klass in inspect.getmro(cls):
        if name in getattr(klass, "__annotations__", {}):
            return True
        try:
            source = inspect.getsource(klass)
        except (OSError, TypeError):
            continue
        if re.search(rf"\bself\.{re.escape(name)}\s*(:[^=]*)?=", source):
            return True
    return False


def resolve_alias(app, env, node, contnode):
    """A pmdyn name that the python domain does not hold: the object it names, where that object is documented
    (under another of its names), else the page of the nearest documented package that holds it. A name that
    imports nothing (a typo) stays unresolved, and the strict build fails on it."""
    if node.get("refdomain") != "py":
        return None
    target = node["reftarget"].lstrip(".~")
    candidates = [f"{scope}.{target}" for scope in _scopes(node)] + [target]
    domain = env.get_domain("py")
    table = _documented(app, env)
    for path in filter(None, candidates):
        if not path.startswith("pmdyn"):
            continue
        obj = _import(path)
        if obj is None and node.get("reftype") == "attr" and "." in path:
            # an instance attribute (set in __init__, or a dataclass field without a default): its class says it
            owner, attr = path.rsplit(".", 1)
            obj = _import(owner)
            obj = obj if inspect.isclass(obj) and _has_instance_attribute(obj, attr) else None
        if obj is None:
            continue
        found = table.get(id(obj))
        if found is not None:
            name, role = found[0], "obj"
        else:
            name, role = _package_page(domain, path), "mod"
            if name is None:
                continue
        return domain.resolve_xref(env, node["refdoc"], app.builder, role, name, node, contnode)
    return None


_ABSOLUTE = re.compile(r"(?<![\w`|\\])\|([\w.]+)\|(?![\w`_])")
_ROLE = re.compile(r":[\w:]+:`~?(?:[^`<]*<)?([^`>]+)>?`")
_PROSE_KINDS = ("attribute", "data", "property")


_LITERAL = re.compile(r"(``.*?``|`[^`]*`)")


def _escape_bars(text: str) -> str:
    """``|c|`` outside literals and roles (an absolute value in prose) escaped, so rst reads no substitution."""
    parts = _LITERAL.split(text)
    return "".join(part if k % 2 else _ABSOLUTE.sub(r"\\|\1\\|", part) for k, part in enumerate(parts))


def escape_absolute_values(app, what, name, obj, options, lines):
    """``|c|`` in a docstring's prose is an absolute value, not an rst substitution."""
    lines[:] = [_escape_bars(line) for line in lines]


def keep_prose(app, what, name, obj, options, lines):
    """Before napoleon: keep a copy of an attribute's, a constant's or a property's docstring."""
    if what in _PROSE_KINDS:
        app.env.temp_data.setdefault("pmdyn_prose", {})[name] = list(lines)


def restore_prose(app, what, name, obj, options, lines):
    """After napoleon: the copy back. Napoleon reads the first line of such a docstring as "type: text", and the
    package's attribute docstrings are prose ("The CSV columns: t, ..."), whose words it would make a type."""
    kept = app.env.temp_data.get("pmdyn_prose", {}).pop(name, None)
    if what in _PROSE_KINDS and kept is not None:
        lines[:] = kept


_REPR = re.compile(r"<(?:function|built-in function) ([\w.]+)(?: at 0x[0-9a-f]+)?>|<[^<>]*>")


def readable_signature(app, what, name, obj, options, signature, return_annotation):
    """A default shown by its repr (``= <factory>`` of a dataclass field, ``= <function _no_limits>``) is no Python
    that the signature parser reads: the signature would be printed as plain text, its annotations unlinked. The
    function's name, or ``...``, stands for it instead."""
    if signature and "<" in signature:
        return _REPR.sub(lambda m: m.group(1) or "...", signature), return_annotation
    return None


def setup(app):
    app.connect("builder-inited", load_exports)
    app.connect("missing-reference", resolve_alias)
    app.connect("autodoc-process-signature", readable_signature)
    app.connect("autodoc-process-docstring", escape_absolute_values, priority=400)
    app.connect("autodoc-process-docstring", keep_prose, priority=400)       # napoleon runs at 500
    app.connect("autodoc-process-docstring", restore_prose, priority=600)
    app.add_directive("pmdyn-mechanism-packages", MechanismPackages)
    app.add_directive("pmdyn-exports", Exports)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
