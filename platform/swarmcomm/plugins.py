"""Tasks and protocols from other packages: entry points, and modules an experiment file names.

A package extends swarmcomm without editing it by declaring entry points in its
``pyproject.toml``::

    [project.entry-points."swarmcomm.tasks"]
    rendezvous = "my_swarm.rendezvous"            # a module that registers on import
    [project.entry-points."swarmcomm.protocols"]
    nearest = "my_swarm.nearest"

An entry point names a module whose import registers (the `protocol` and `register_task`
decorators), or an object: a `Protocol`, a task, or a task class (instantiated). `load_plugins` runs
before every registry lookup, so each process that builds an environment (sweep and Ray workers,
the dashboard, the CLI) sees the same tasks and protocols. The installed entry points are read
once per process: a package installed later is seen by processes started after it.
"""

import functools
import importlib
import inspect
import sys
from importlib.metadata import EntryPoint, entry_points
from pathlib import Path

GROUPS = ("swarmcomm.tasks", "swarmcomm.protocols")
_loaded: set[tuple[str, str]] = set()  # (group, entry point name) loaded in this process


class PluginError(RuntimeError):
    """A plugin that cannot be loaded; the message names it and its source."""


def load_plugins() -> None:
    """Import every installed plugin once per process (idempotent, re-entrant)."""
    for group in GROUPS:
        for point in _installed(group):
            if (group, point.name) in _loaded:
                continue
            _loaded.add((group, point.name))  # before loading: a plugin may look names up
            try:
                _register(group, point, _load(group, point))
            except PluginError:
                _loaded.discard((group, point.name))  # the next lookup says so again
                raise


@functools.cache
def _installed(group: str) -> tuple[EntryPoint, ...]:
    """The group's installed entry points. Reading them scans every installed distribution
    (about 8 ms each time in an environment with MLflow, Ray and Streamlit), and every
    configuration looks tasks and protocols up: so once per process."""
    return tuple(entry_points(group=group))


def _load(group: str, point: EntryPoint) -> object:
    try:
        return point.load()
    except Exception as error:
        raise PluginError(
            f"plugin {point.name!r} ({group} = {point.value!r}) failed to load: "
            f"{type(error).__name__}: {error}"
        ) from error


def _register(group: str, point: EntryPoint, loaded: object) -> None:
    """Register an object an entry point names (a module registered itself on import)."""
    if inspect.ismodule(loaded):
        return
    if group == "swarmcomm.protocols":
        from swarmcomm.protocols.registry import PROTOCOLS, Protocol, register_protocol

        if not isinstance(loaded, Protocol):
            raise PluginError(f"plugin {point.name!r}: {point.value!r} is not a module or Protocol")
        if loaded.name not in PROTOCOLS:
            register_protocol(loaded)
        return
    from swarmcomm.tasks.registry import TASKS, register_task

    task = loaded() if inspect.isclass(loaded) else loaded
    if not hasattr(task, "reward") or not hasattr(task, "name"):
        raise PluginError(f"plugin {point.name!r}: {point.value!r} is not a module or a task")
    if task.name not in TASKS:
        register_task(task)


def import_modules(modules: tuple[str, ...], search_path: tuple[str, ...] = ()) -> None:
    """Import ``modules`` (an experiment file's ``imports``), looking in ``search_path`` first.

    Raises:
        PluginError: a module that cannot be imported, with the reason.
    """
    for folder in reversed(search_path):
        folder = str(Path(folder).resolve())
        if folder not in sys.path:
            sys.path.insert(0, folder)
    for name in modules:
        try:
            importlib.import_module(name)
        except Exception as error:
            raise PluginError(
                f"module {name!r} failed to import: {type(error).__name__}: {error}"
            ) from error
