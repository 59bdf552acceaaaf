"""Named registries, and what other packages add to them: entry points, and the modules an
experiment file names.

Tasks, protocols, scripted controllers and networks each live in a `Registry`: name -> item.
A package extends swarmcomm without editing it by declaring entry points in its ``pyproject.toml``::

    [project.entry-points."swarmcomm.tasks"]
    rendezvous = "my_swarm.rendezvous"            # a module that registers on import
    [project.entry-points."swarmcomm.protocols"]
    nearest = "my_swarm.nearest"
    [project.entry-points."swarmcomm.controllers"]
    circle = "my_swarm.circle:CircleController"   # or the object itself
    [project.entry-points."swarmcomm.networks"]
    window-mlp = "my_swarm.window_mlp"             # registers with `register_network`

An entry point names a module whose import registers (the `protocol`, `register_task` and
`register_network` decorators), or an object the registry turns into an item (a `Protocol`, a
task or a task class, a controller class, a `Network`). A registry loads its group's entry
points before its first lookup, so each process that builds an environment (sweep and Ray
workers, the dashboard, the CLI) sees the same items. The installed entry points are read once
per process: a package installed later is seen by processes started after it.
"""

import functools
import importlib
import inspect
import sys
from collections.abc import Callable, Iterator, Mapping
from importlib.metadata import EntryPoint, entry_points
from pathlib import Path
from typing import Generic, TypeVar

GROUPS = ("swarmcomm.tasks", "swarmcomm.protocols", "swarmcomm.controllers", "swarmcomm.networks")
T = TypeVar("T")


class PluginError(RuntimeError):
    """A plugin that cannot be loaded; the message names it and its source."""


class Registry(Mapping[str, T], Generic[T]):
    """Items of one kind by name, those of the entry-point group ``group`` included.

    ``coerce`` turns what an entry point names (other than a module) into an item, or returns
    None when it is not one. Looking an item up (``registry[name]``, `lookup`, iterating) loads
    the group first; `register` adds an item, once per name.
    """

    def __init__(self, kind: str, group: str, coerce: Callable[[object], T | None]) -> None:
        self.kind = kind  # "task", "protocol", ...: how messages name an item
        self.group = group
        self._coerce = coerce
        self._items: dict[str, T] = {}
        self._loaded: set[str] = set()  # entry point names loaded in this process

    def register(self, name: str, item: T) -> T:
        if name in self._items:
            raise ValueError(f"{self.kind} {name!r} is already registered")
        self._items[name] = item
        return item

    def unregister(self, name: str) -> T:
        return self._items.pop(name)

    def lookup(self, name: str) -> T:
        """The item ``name``, built-in or from an installed plugin (ValueError if unknown)."""
        self.load_plugins()
        if name not in self._items:
            raise ValueError(f"unknown {self.kind} {name!r}; allowed: {', '.join(self._items)}")
        return self._items[name]

    def __getitem__(self, name: str) -> T:
        self.load_plugins()
        return self._items[name]

    def __iter__(self) -> Iterator[str]:
        self.load_plugins()
        return iter(dict(self._items))

    def __len__(self) -> int:
        self.load_plugins()
        return len(self._items)

    def load_plugins(self) -> None:
        """Import the group's installed plugins once per process (idempotent, re-entrant)."""
        for point in _installed(self.group):
            if point.name in self._loaded:
                continue
            self._loaded.add(point.name)  # before loading: a plugin may look names up
            try:
                self._register_loaded(point, _load(self.group, point))
            except PluginError:
                self._loaded.discard(point.name)  # the next lookup says so again
                raise

    def _register_loaded(self, point: EntryPoint, loaded: object) -> None:
        if inspect.ismodule(loaded):
            return  # it registered itself on import
        item = self._coerce(loaded)
        if item is None:
            raise PluginError(
                f"plugin {point.name!r}: {point.value!r} is not a module or a {self.kind}"
            )
        name = getattr(item, "name", point.name)
        if name not in self._items:
            self.register(name, item)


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
