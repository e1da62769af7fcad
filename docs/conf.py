"""Sphinx configuration for hedgedyn.

The build is nitpicky (every cross-reference must resolve; ``.ci/run`` builds with
``-n -W --keep-going``) and does not depend on the network:

- **Intersphinx** links into Python, NumPy, SciPy, Matplotlib, pandas, pyarrow, Dask and
  CasADi use inventories from a local folder (``$HEDGEDYN_INTERSPHINX_DIR``, by default
  ``docs/_build/intersphinx``). A missing one is fetched once (5 s timeout) unless
  ``HEDGEDYN_DOCS_OFFLINE=1``; an inventory that cannot be had is left out, with a note in
  the build log. References into a project without an inventory then render as code
  without a link -- never as an error, since they name real objects (see below).
- **References are resolved by object, not by spelling** (:func:`_resolve_by_object`): a
  name that Sphinx cannot find is imported (absolute, relative to the current module and
  class, or a builtin); if it is a hedgedyn object documented under another name (``hd.
  simulate`` for ``hedgedyn.simulation.simulate``, ``hedgedyn.fuzzy.system.Fis`` for
  ``hedgedyn.fuzzy.Fis``) the link goes there; if it is another project's object, to its
  intersphinx entry or, offline, plain code. A name that is no object, or a hedgedyn object
  documented nowhere, stays an error.
- **Each public object is documented once, at the path users import it from**
  (:func:`_skip_if_documented_elsewhere`): the face of ``import hedgedyn as hd``
  (``hedgedyn.HydraulicArm``, ``hedgedyn.simulate``, ...), then a sub-package's exports
  (``hedgedyn.fuzzy.Fis``), then the module's own names.
- numpydoc **type strings** ("ndarray, shape (N, n_joints)", ``{"top", "side"}``) are split
  into words by Sphinx; the words that name no object (shapes, dimension names, literals) are
  ignored by :data:`nitpick_ignore_regex`, and common numpydoc words are mapped to the
  objects they mean (:data:`_TYPE_WORDS`).
- **Math renders offline**: MathJax is bundled into the built pages (``sphinx-mathjax-offline``),
  not loaded from a CDN, so the derivations read the same without a network.
- **Type hints** are rendered by sphinx-autodoc-typehints, with NumPy's aliases kept short
  (``NDArray[float64]``, ``ArrayLike``: :func:`_typehint`).
"""

from __future__ import annotations

import builtins
import concurrent.futures as cf
import importlib
import inspect
import os
import sys
import types
import typing
import urllib.request
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from docutils import nodes

import hedgedyn

project = "hedgedyn"
author = "hedgedyn developers"
release = hedgedyn.__version__
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx.ext.intersphinx",
    "sphinx.ext.mathjax",
    # MathJax 3 shipped with the extension and copied into _static/mathjax: the pages render
    # their math without the network (no CDN); it sets mathjax_path
    "sphinx-mathjax-offline",
    "sphinx.ext.viewcode",
    "sphinx_autodoc_typehints",  # after napoleon: it reads the fields napoleon writes
    "sphinxarg.ext",
]

nitpicky = True
napoleon_google_docstring = False
napoleon_numpy_docstring = True
napoleon_use_rtype = False
autodoc_member_order = "bysource"
autodoc_default_options = {
    "members": True,
    "show-inheritance": True,
    "special-members": "__call__",  # schedules, trajectories and sensors are called
}
typehints_document_rtype = True
typehints_use_rtype = False
typehints_defaults = "comma"
always_use_bars_union = True

exclude_patterns = ["_build"]
# Curly quotes and ellipses, but no dashes: "--json" in prose and in the CLI reference (generated
# from the parser's help) must stay two hyphens, as typed at the prompt.
smartquotes_action = "qe"
html_theme = "furo"
html_title = f"hedgedyn {release}"

# Shared MathJax macros (do-mpc style): used across the theory pages.
mathjax3_config = {
    "tex": {
        "macros": {
            "q": r"\theta",
            "qd": r"\dot{\theta}",
            "qdd": r"\ddot{\theta}",
            "R": r"\mathbb{R}",
            "T": r"\mathsf{T}",
            "diff": r"\mathrm{d}",
        }
    }
}

# numpydoc parameter types such as "ndarray, shape (N, n_joints)" are parsed by napoleon into
# cross-references; a bare word like "n_joints" then matches several attributes and Sphinx warns
# "more than one target found". Those ambiguous links are harmless: silence only that warning.
# "config.cache": the type-hint formatter below is a function, which Sphinx cannot pickle
# into its environment cache (it then re-reads every page when the configuration changes).
suppress_warnings = ["ref.python", "config.cache"]


# ---------------------------------------------------------------------------- intersphinx
_INVENTORIES: dict[str, str] = {
    "python": "https://docs.python.org/3",
    "numpy": "https://numpy.org/doc/stable",
    "scipy": "https://docs.scipy.org/doc/scipy",
    "matplotlib": "https://matplotlib.org/stable",
    "pandas": "https://pandas.pydata.org/docs",
    "pyarrow": "https://arrow.apache.org/docs",
    "distributed": "https://distributed.dask.org/en/stable",
    # CasADi's Python API pages; whether they publish an objects.inv could not be checked
    # from the build machines (no internet): if they do not, the entry is left out.
    "casadi": "https://web.casadi.org/python-api",
}
_INVENTORY_DIR = Path(
    os.environ.get("HEDGEDYN_INTERSPHINX_DIR")
    or Path(__file__).resolve().parent / "_build" / "intersphinx"
)
_OFFLINE = os.environ.get("HEDGEDYN_DOCS_OFFLINE", "") not in ("", "0")


def _fetch(name: str, url: str) -> Path | None:
    """The local inventory of ``name``, fetched once into :data:`_INVENTORY_DIR`."""
    local = _INVENTORY_DIR / f"{name}.inv"
    if local.is_file() and local.stat().st_size > 0:
        return local
    if _OFFLINE:
        return None
    try:
        with urllib.request.urlopen(f"{url}/objects.inv", timeout=5) as response:
            data = response.read()
        if not data.startswith(b"# Sphinx inventory version"):
            return None
        local.parent.mkdir(parents=True, exist_ok=True)
        tmp = local.with_suffix(".part")
        tmp.write_bytes(data)
        tmp.replace(local)
        return local
    except (OSError, ValueError):
        return None


def _intersphinx_mapping() -> dict[str, tuple[str, str]]:
    with cf.ThreadPoolExecutor(len(_INVENTORIES)) as pool:
        found = dict(
            zip(_INVENTORIES, pool.map(_fetch, _INVENTORIES, _INVENTORIES.values()), strict=True)
        )
    missing = sorted(name for name, path in found.items() if path is None)
    if missing:
        print(
            f"hedgedyn docs: no intersphinx inventory for {', '.join(missing)} (offline?); "
            "references into them render as code without links",
            file=sys.stderr,
        )
    return {name: (_INVENTORIES[name], str(path)) for name, path in found.items() if path}


intersphinx_mapping = _intersphinx_mapping()
intersphinx_timeout = 5

# ---------------------------------------------------------------------------- type strings
#: numpydoc words that mean an object (numpydoc's own vocabulary and this project's).
_TYPE_WORDS: dict[str, str] = {
    "ndarray": "numpy.ndarray",
    "array_like": "numpy.typing.ArrayLike",
    "array-like": "numpy.typing.ArrayLike",
    "callable": "collections.abc.Callable",
    "sequence": "collections.abc.Sequence",
    "sequences": "collections.abc.Sequence",
    "mapping": "collections.abc.Mapping",
    "iterable": "collections.abc.Iterable",
    "path": "os.PathLike",
    "path-like": "os.PathLike",
    "Number": "numbers.Number",
    "RandomState": "numpy.random.RandomState",
    "Figure": "matplotlib.figure.Figure",
    "DataFrame": "pandas.DataFrame",
}

# What a numpydoc type string holds besides object names: dimensions and shapes ("shape",
# "N", "n_joints", "3n", "(4,)"), literal choices ('{"top", "side"}'), prose ("optional",
# "default 1e-3", "7x7 nested sequences"). Sphinx splits the string at commas, brackets and
# "or"/"of" and offers each piece as a class: pieces that are no identifier, bare lowercase
# words and single capitals (dimension names) are not references. Real names among them
# (str, int, callable, ...) are resolved first (_resolve_by_object), so only words that
# name nothing are ignored; a misspelt class or dotted path still fails the build.
nitpick_ignore_regex = [
    ("py:class", r"[a-z_][a-z0-9_]*"),
    ("py:class", r"[A-Z]"),
    ("py:class", r"[A-Z]_\w+"),  # a variable: "(X_val, y_val)"
    ("py:class", r".*[^\w.].*"),
    ("py:class", r"\d.*"),
    ("py:class", r"[^\x00-\x7f].*"),  # a symbol: "ΔKp" (the gain increments' tables)
]


# ---------------------------------------------------------------------------- type hints
_ARRAY_LIKE_ARGS = set(typing.get_args(npt.ArrayLike))


def _typehint(annotation: Any, config: Any = None) -> str | None:
    """Short forms of NumPy's aliases: ``NDArray[float64]`` for ``ndarray[tuple[Any, ...],
    dtype[float64]]`` and ``ArrayLike`` for its union of eight protocols."""
    from sphinx_autodoc_typehints import format_annotation

    if typing.get_origin(annotation) is np.ndarray:
        args = typing.get_args(annotation)
        scalar = typing.get_args(args[1]) if len(args) == 2 else ()
        if scalar and config is not None:
            inner = format_annotation(scalar[0], config)
            return f":py:data:`~numpy.typing.NDArray`\\ \\[{inner}]"
        return ":py:data:`~numpy.typing.NDArray`"
    if typing.get_origin(annotation) in (typing.Union, types.UnionType):
        args = set(typing.get_args(annotation))  # a union's members are hashable types
        if args >= _ARRAY_LIKE_ARGS:
            rest = [a for a in typing.get_args(annotation) if a not in _ARRAY_LIKE_ARGS]
            if config is None:
                return None
            return " | ".join(
                [":py:data:`~numpy.typing.ArrayLike`"]
                + [format_annotation(a, config) for a in rest]
            )
    return None


typehints_formatter = _typehint


# ---------------------------------------------------------------------------- by object
def _lookup(dotted: str) -> tuple[bool, Any]:
    """Import ``a.b.C.d``: the longest importable module prefix, then attributes (a static
    or class method as its function)."""
    parts = dotted.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except Exception:  # not a module (or one that fails to import): shorter prefix
            continue
        try:
            for attr in parts[i:]:
                # a module's attribute may be lazy (module __getattr__); a class's is read
                # without running descriptors
                obj = (
                    getattr(obj, attr)
                    if inspect.ismodule(obj)
                    else inspect.getattr_static(obj, attr)
                )
        except AttributeError:
            return False, None
        if isinstance(obj, (staticmethod, classmethod)):
            obj = obj.__func__
        return True, obj
    if len(parts) == 1 and hasattr(builtins, dotted):
        return True, getattr(builtins, dotted)
    return False, None


def _candidates(node: nodes.Element) -> list[str]:
    target = node["reftarget"].lstrip("~.")
    target = _TYPE_WORDS.get(target, target)
    if target.startswith("hd."):
        target = "hedgedyn." + target[3:]
    module, cls = node.get("py:module"), node.get("py:class")
    out = [target]
    if module and cls:
        out.append(f"{module}.{cls}.{target}")
    # the module the documented object comes from: autodoc names it in the node's source
    # ("...:docstring of hedgedyn.fuzzy.system.Fis"), also when the object is documented at
    # a package (hedgedyn.fuzzy.Fis) whose namespace lacks the names its docstring uses
    source = node.source or (node.parent.source if node.parent is not None else None) or ""
    if "docstring of " in source:
        owner = source.rsplit("docstring of ", 1)[1].split(":")[0]
        found, obj = _lookup(owner)
        obj = getattr(obj, "fget", obj)  # a property: its getter knows its module
        if found:
            home = obj.__name__ if inspect.ismodule(obj) else getattr(obj, "__module__", None)
            if isinstance(home, str):
                if inspect.isclass(obj):
                    out.append(f"{home}.{obj.__qualname__}.{target}")
                qual = getattr(obj, "__qualname__", "")
                if "." in qual:  # a method: its class
                    out.append(f"{home}.{qual.rsplit('.', 1)[0]}.{target}")
                out.append(f"{home}.{target}")
    if module:
        out.append(f"{module}.{target}")
        # the parents of the current module (a sibling's name, "hedgedyn.x" from a submodule)
        parts = module.split(".")
        out += [".".join([*parts[:i], target]) for i in range(len(parts) - 1, 0, -1)]
    return list(dict.fromkeys(out))


def _key(obj: Any) -> Any:
    # properties, functions, classes, modules and containers are the same object wherever
    # they are re-exported; small ints and strings may coincide, so they are not matched
    if isinstance(obj, (int, float, str, bool, type(None))):
        return None
    return id(obj)


def _origin(obj: Any, name: str) -> str:
    """The module an object comes from (for a plain value: the module it was found in)."""
    if inspect.ismodule(obj):
        return obj.__name__
    for candidate in (obj, getattr(obj, "fget", None), getattr(obj, "__objclass__", None)):
        module = getattr(candidate, "__module__", None)
        if isinstance(module, str) and (inspect.isclass(candidate) or callable(candidate)):
            return module
    return name.rsplit(".", 1)[0]


_DOCUMENTED: dict[str, Any] = {"size": -1, "names": {}, "values": {}}


def _documented(env: Any) -> tuple[dict[Any, str], dict[str, list[tuple[str, Any]]]]:
    """Objects documented in this build: by identity -> documented name, and plain values
    (numbers, strings) by their last name component -> [(documented name, value)]."""
    objects = env.get_domain("py").objects
    if _DOCUMENTED["size"] != len(objects):
        names: dict[Any, str] = {}
        values: dict[str, list[tuple[str, Any]]] = {}
        for name, entry in objects.items():
            if entry.aliased or entry.objtype == "module" or not name.startswith("hedgedyn"):
                continue
            found, obj = _lookup(name)
            if not found:
                continue
            key = _key(obj)
            if key is not None:
                names.setdefault(key, name)
            else:
                values.setdefault(name.rsplit(".", 1)[-1], []).append((name, obj))
        _DOCUMENTED.update(size=len(objects), names=names, values=values)
    return _DOCUMENTED["names"], _DOCUMENTED["values"]


def _documented_name(env: Any, name: str, obj: Any) -> str | None:
    by_id, by_value = _documented(env)
    key = _key(obj)
    if key is not None:
        return by_id.get(key)
    # a number or string re-exported elsewhere: the same name with the same value
    last = name.rsplit(".", 1)[-1]
    same = [n for n, v in by_value.get(last, []) if type(v) is type(obj) and v == obj]
    return same[0] if len(same) == 1 else None


def _resolve_by_object(app: Any, env: Any, node: nodes.Element, contnode: nodes.Node) -> Any:
    """Resolve a Python reference Sphinx could not find by the object it names."""
    if node.get("refdomain") != "py":
        return None
    domain = env.get_domain("py")
    for name in _candidates(node):
        found, obj = _lookup(name)
        if not found:
            continue
        if inspect.ismodule(obj) and node.get("reftype") != "mod" and "." in name:
            # a function named like its module (hedgedyn.anfis.genfis): the package's name
            parent, last = name.rsplit(".", 1)
            found, attr = _lookup(parent)
            if found and not inspect.ismodule(getattr(attr, last, obj)):
                obj = getattr(attr, last)
        documented = _documented_name(env, name, obj)
        if documented is not None:
            return domain.resolve_xref(
                env, node["refdoc"], app.builder, "obj", documented, node, contnode
            )
        origin = _origin(obj, name)
        if origin.split(".")[0] == "hedgedyn":
            if any(part.startswith("_") for part in f"{origin}.{name}".split(".")):
                return contnode  # a private object (e.g. in a type hint): no page to link
            return None  # a hedgedyn object documented nowhere: a real broken link
        # another project's object: its intersphinx entry if an inventory has it, else code
        # without a link (it exists: the import just found it)
        if inspect.isclass(obj) or inspect.isroutine(obj):
            qualified = f"{obj.__module__}.{obj.__qualname__}".removeprefix("builtins.")
        else:
            qualified = name
        newnode = node.deepcopy()
        newnode["reftarget"], newnode["reftype"] = qualified, "obj"
        from sphinx.ext.intersphinx import missing_reference

        hit = missing_reference(app, env, newnode, contnode)
        return hit if hit is not None else contnode
    return None


# ---------------------------------------------------------------------------- one place each
_CURRENT_MODULE: list[str] = []
#: Names of the top-level face that stay documented in their own module: the error family
#: is read as a whole on the hedgedyn.errors page.
_FACE_EXCEPTIONS = ("hedgedyn.errors",)


def _note_module(app: Any, what: str, name: str, obj: Any, options: Any, lines: list) -> None:
    if what == "module":
        _CURRENT_MODULE[:] = [name]


def _home(module: str, name: str, obj: Any) -> str:
    """Where a class or function found in ``module`` is documented: the first of hedgedyn
    (the face), the sub-package of the module that defines it, that module itself, that lists
    it in ``__all__`` (and holds it: not a lazy attribute); else ``module``.

    Only classes and functions move: a constant's documentation (its ``#:`` comment) is
    found in the module that defines it, so constants stay where they are listed.
    """
    if not (inspect.isclass(obj) or inspect.isfunction(obj)):
        return module
    own = getattr(obj, "__module__", None) or module
    if own.split(".")[0] != "hedgedyn":
        return module
    parts = own.split(".")
    chain = ["hedgedyn", *([".".join(parts[:2])] if len(parts) > 2 else []), own]
    for candidate in chain:
        try:
            mod = importlib.import_module(candidate)
        except ImportError:
            continue
        names = getattr(mod, "__all__", ())
        for alias in dict.fromkeys((name, getattr(obj, "__name__", name))):
            if alias in names and vars(mod).get(alias) is obj:
                if candidate == "hedgedyn" and own in _FACE_EXCEPTIONS:
                    break
                if candidate.split(".")[-1].startswith("_"):
                    return module  # defined in a private module: where it is exported
                return candidate
    return module


def _skip_if_documented_elsewhere(
    app: Any, what: str, name: str, obj: Any, skip: bool, options: Any
) -> bool | None:
    if what == "class" and not skip:
        # members a library attaches to a subclass (scikit-learn's set_fit_request, ...):
        # documented by that library, in its words and with its links
        module = getattr(obj, "__module__", None)
        if callable(obj) and isinstance(module, str) and module.split(".")[0] != "hedgedyn":
            return True
        return None
    if what != "module" or skip or not _CURRENT_MODULE:
        return None
    module = _CURRENT_MODULE[0]
    return True if _home(module, name, obj) != module else None


def setup(app: Any) -> None:
    app.connect("autodoc-process-docstring", _note_module, priority=100)
    app.connect("autodoc-skip-member", _skip_if_documented_elsewhere)
    app.connect("missing-reference", _resolve_by_object, priority=900)
