"""Plugins: where the user clusters of a command, or of a batch's worker, come from.

A user cluster (:func:`clusterspace.clusters.user.define_cluster`) is found by name once it is registered
(:func:`~clusterspace.clusters.user.register_cluster`), and a registration lasts one process: the code that
registers it has to run in every process that uses it. It comes from

- a **plugin**: a Python module (an importable name, such as ``my_robots.clusters``) or file (a path that
  ends in ``.py``) that registers clusters when it is imported. A mission file lists them under
  ``plugins:`` (files relative to the mission file), a command takes them with ``--plugin``. :func:`load`
  imports each once per process; a file is imported on its own, as a module named after its path (its
  folder is not put on ``sys.path``: a plugin of several modules is a package, named as a module). A
  :class:`~clusterspace.missions.Mission` carries its plugins, files as absolute paths, and
  :meth:`~clusterspace.missions.Mission.definition` loads them before it looks the cluster up, so a worker
  process that receives the mission registers its clusters too;
- an **entry point** of an installed package in the group :data:`GROUP` (``clusterspace.clusters``): its
  name is the cluster's, and it points at a :class:`~clusterspace.clusters.ClusterDefinition` or at a
  function without arguments that returns one. :func:`clusterspace.cluster` loads and registers it the
  first time it is asked for that name and finds no built-in or registered cluster of that name.

Every failure is a :class:`~clusterspace.errors.PluginError` of one line: which plugin, and why.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.metadata
import importlib.util
import os
import re
import sys
import threading
import traceback
from collections.abc import Sequence
from pathlib import Path

from clusterspace.clusters.definition import ClusterDefinition
from clusterspace.errors import PluginError

__all__ = ["EXPECTED", "GROUP", "entry_point_names", "from_entry_point", "load", "load_all", "resolve"]

#: The entry-point group of installed packages' clusters.
GROUP = "clusterspace.clusters"
#: What a plugin is, as the messages say.
EXPECTED = "a Python file (*.py) or an importable module that registers clusters"

_MODULE_NAME = re.compile(r"[A-Za-z_]\w*(\.[A-Za-z_]\w*)*")
#: Held while a plugin or an entry point loads: the threads of a batch's worker ask for a mission's cluster
#: at once, and none may find a plugin half imported or register a cluster twice.
_LOADING = threading.RLock()


def _is_file(plugin: str) -> bool:
    return plugin.endswith(".py") or "/" in plugin or os.sep in plugin


def resolve(plugin: str, base: Path | None = None) -> str:
    """``plugin`` as a mission carries it: a file (a name that ends in ``.py`` or holds a path separator) as
    an absolute path, a relative one taken from ``base`` (default: the current folder); a module name as
    it is. :class:`PluginError` when the file does not exist or the text is neither."""
    if _is_file(plugin):
        path = (Path(base or ".") / Path(plugin).expanduser()).resolve()
        if not path.is_file():
            raise PluginError(f"expected {EXPECTED}, got {plugin!r} (no such file: {path})")
        return str(path)
    if not _MODULE_NAME.fullmatch(plugin):
        raise PluginError(f"expected {EXPECTED}, got {plugin!r} (neither a path to a .py file nor a module "
                          "name)")
    return plugin


def _failure(exc: BaseException, file: str | None) -> str:
    """How a plugin whose code raised ``exc`` failed: the line of ``file`` it raised from, the exception's
    type and the first line of its message."""
    lines = [frame.lineno for frame in traceback.extract_tb(exc.__traceback__) if frame.filename == file]
    detail = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
    return (f"failed{f' (line {lines[-1]})' if lines else ''}: {type(exc).__name__}"
            + (f": {detail}" if detail else ""))


def _import_file(plugin: str, path: Path) -> None:
    stem = re.sub(r"\W", "_", path.stem)
    name = f"clusterspace_plugin_{stem}_{hashlib.sha256(os.fsencode(path)).hexdigest()[:12]}"
    if name in sys.modules:
        return
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise PluginError(f"expected {EXPECTED}, got {plugin!r} (Python cannot import {path})")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except (Exception, SystemExit) as exc:
        del sys.modules[name]
        raise PluginError(f"{plugin!r} {_failure(exc, str(path))}") from None


def _import_module(plugin: str) -> None:
    if plugin in sys.modules:
        return
    try:
        spec = importlib.util.find_spec(plugin)
    except ModuleNotFoundError:   # a parent package is missing
        spec = None
    except Exception as exc:      # a parent package fails as it is imported
        raise PluginError(f"{plugin!r} {_failure(exc, None)}") from None
    if spec is None:
        raise PluginError(f"expected {EXPECTED}, got {plugin!r} (no module of that name)")
    try:
        importlib.import_module(plugin)
    except (Exception, SystemExit) as exc:
        sys.modules.pop(plugin, None)
        raise PluginError(f"{plugin!r} {_failure(exc, spec.origin)}") from None


def load(plugin: str, base: Path | None = None) -> str:
    """Import ``plugin`` (a module name or a ``.py`` file, relative to ``base``), once per process, and
    return it resolved (:func:`resolve`). :class:`PluginError` when it is not found or its code raises."""
    resolved = resolve(plugin, base)
    with _LOADING:
        if _is_file(resolved):
            _import_file(plugin, Path(resolved))
        else:
            _import_module(resolved)
    return resolved


def load_all(plugins: Sequence[str], base: Path | None = None) -> tuple[str, ...]:
    """:func:`load` each of ``plugins`` in order; their resolved forms. Errors name the index
    (``plugins[1]: ...``)."""
    resolved = []
    for i, plugin in enumerate(plugins):
        try:
            resolved.append(load(plugin, base))
        except PluginError as exc:
            raise PluginError(f"plugins[{i}]: {exc}") from None
    return tuple(resolved)


def _entry_points(name: str | None = None) -> list[importlib.metadata.EntryPoint]:
    found = importlib.metadata.entry_points(group=GROUP)
    return [ep for ep in found if name is None or ep.name == name]


def entry_point_names() -> tuple[str, ...]:
    """The cluster names that installed packages provide (nothing is imported)."""
    return tuple(sorted({ep.name for ep in _entry_points()}))


def from_entry_point(name: str) -> ClusterDefinition | None:
    """The cluster ``name`` of an installed package's entry point, loaded and registered; None when no
    package provides it. :class:`PluginError` when two do, or when it fails or gives no such cluster."""
    with _LOADING:
        return _from_entry_point(name)


def _from_entry_point(name: str) -> ClusterDefinition | None:
    from clusterspace.clusters.user import register_cluster, registered

    if name in registered():   # another thread loaded it meanwhile
        return registered()[name]
    found = _entry_points(name)
    if not found:
        return None

    def shown(ep: importlib.metadata.EntryPoint) -> str:
        dist = f" of {ep.dist.name} {ep.dist.version}" if ep.dist is not None else ""
        return f"the entry point {name} = {ep.value}{dist} ({GROUP})"

    if len({ep.value for ep in found}) > 1:
        raise PluginError(f"cluster {name!r}: more than one installed package provides it: "
                          + "; ".join(shown(ep) for ep in found))
    ep = found[0]
    try:
        value = ep.load()
        definition = value if isinstance(value, ClusterDefinition) or not callable(value) else value()
    except (Exception, SystemExit) as exc:
        file = getattr(sys.modules.get(ep.module), "__file__", None)
        raise PluginError(f"cluster {name!r} of {shown(ep)} {_failure(exc, file)}") from None
    if not isinstance(definition, ClusterDefinition) or definition.name != name:
        got = (f"the cluster {definition.name!r}" if isinstance(definition, ClusterDefinition)
               else type(definition).__name__)
        raise PluginError(f"cluster {name!r} of {shown(ep)}: expected a cluster definition named {name!r} "
                          f"or a function that returns one, got {got}")
    if name not in registered():
        register_cluster(definition)
    return registered()[name]
