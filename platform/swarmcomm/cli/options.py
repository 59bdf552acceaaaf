"""Options shared by several commands, each defined once."""

import argparse
import dataclasses
import textwrap
import types
from collections.abc import Callable, Iterable, Iterator, Sequence
from pathlib import Path
from typing import get_type_hints

from swarmcomm.learn import BUDGETS, TrainConfig
from swarmcomm.learn.config import field_docs, swarm_sizes
from swarmcomm.learn.devices import PLACEMENT_FIELDS, check_device_name


class LazyChoices(Sequence[str]):
    """The names of a registry as an argument's ``choices``, read on first use.

    Reading a registry imports its modules and the installed plugins (for the tasks and
    protocols: the simulator, numba and scipy, about 2 s), so the parser defers it to the first
    check of a given value or the first help text that lists the names: ``platform --help``
    and the commands that take no such name never load them."""

    def __init__(self, names: Callable[[], Iterable[str]]):
        self._load = names
        self._names: list[str] | None = None

    def _loaded(self) -> list[str]:
        if self._names is None:
            self._names = list(self._load())
        return self._names

    def __getitem__(self, index: int) -> str:
        return self._loaded()[index]

    def __len__(self) -> int:
        return len(self._loaded())

    def __iter__(self) -> Iterator[str]:
        return iter(self._loaded())

    def __contains__(self, name: object) -> bool:
        return name in self._loaded()


class HelpFormatter(argparse.HelpFormatter):
    """argparse's help, with lines broken at spaces only: a name such as ``2dsp-nopath``
    stays whole where a help text lists it."""

    def _split_lines(self, text: str, width: int) -> list[str]:
        return textwrap.wrap(" ".join(text.split()), width, break_on_hyphens=False)


class Parser(argparse.ArgumentParser):
    """argparse's parser with `HelpFormatter`; the parsers of its sub-commands are of this
    class too (``add_subparsers`` makes them of its parser's class)."""

    def __init__(self, *args, **kwargs) -> None:
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)


def one_of(names: Sequence[str], metavar: str, help: str | None = None) -> dict:
    """``add_argument`` keywords for a value among ``names`` (a `LazyChoices`). Its help lists
    them when shown; the metavar cannot, as argparse formats it when the argument is added."""
    listed = "one of: %(choices)s"
    return {"choices": names, "metavar": metavar, "help": f"{help}; {listed}" if help else listed}


def task_names() -> list[str]:
    """The registered tasks (the installed plugins' among them), sorted."""
    from swarmcomm.tasks import available_tasks

    return sorted(available_tasks())


def protocol_names() -> list[str]:
    """The registered protocols, the built-in ones in the paper's order."""
    from swarmcomm.protocols import available_protocols

    return list(available_protocols())


def network_names() -> list[str]:
    """The registered networks (`swarmcomm.learn.models`), the built-in ones first."""
    from swarmcomm.learn.models import NETWORKS

    return list(NETWORKS)


def controller_names() -> list[str]:
    """``random`` and the registered scripted controllers (`SCRIPTED_CONTROLLERS`)."""
    from swarmcomm.learn.scripted import SCRIPTED_CONTROLLERS

    return ["random", *SCRIPTED_CONTROLLERS]


def positive_int(text: str) -> int:
    """An argument type: an integer >= 1."""
    return _int_at_least(text, 1)


def non_negative_int(text: str) -> int:
    """An argument type: an integer >= 0."""
    return _int_at_least(text, 0)


def _int_at_least(text: str, least: int) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid int value: {text!r}") from None
    if value < least:
        raise argparse.ArgumentTypeError(f"must be >= {least}, got {value}")
    return value


def device_name(text: str) -> str:
    """An argument type: a device name (`swarmcomm.learn.devices`)."""
    try:
        check_device_name(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None
    return text


def agents_list(text: str) -> list[int]:
    """``"5,10,20"`` -> ``[5, 10, 20]``; swarm sizes must be >= 1."""
    try:
        agents = [int(a) for a in text.split(",") if a.strip()]
    except ValueError:
        raise ValueError(f"--agents must be comma-separated integers, got {text!r}") from None
    if not agents or min(agents) < 1:
        raise ValueError(f"--agents must list swarm sizes >= 1, got {text!r}")
    return agents


SQLITE_SUFFIXES = (".db", ".sqlite", ".sqlite3")


def tracking_uri(text: str) -> str:
    """``--tracking-uri`` as given, or a path to a sqlite file (``other/mlflow.db``, no scheme)
    as that store's ``sqlite:///`` URI, as the default store's path is. (A server's or
    database's URI is checked when the command starts: `swarmcomm.cli.main`.)"""
    if "://" in text or not text.lower().endswith(SQLITE_SUFFIXES):
        return text
    from swarmcomm.runs.tracking import sqlite_uri  # MLflow: loaded only when a path is given

    return sqlite_uri(Path(text))


def add_tracking_uri(parser: argparse.ArgumentParser, help: str | None = None) -> None:
    parser.add_argument(
        "--tracking-uri",
        type=tracking_uri,
        help=help or "MLflow tracking URI, or a sqlite file's path (default: results/mlflow.db)",
    )


def add_experiment(parser: argparse.ArgumentParser, default: str = "sweeps") -> None:
    parser.add_argument("--experiment", default=default, help="MLflow experiment name")


def add_budget(
    parser: argparse.ArgumentParser, default: str | None = None, help: str | None = None
) -> None:
    if help is None:
        help = "iterations and batch per run" + (
            " (default: the file's)" if default is None else ""
        )
    parser.add_argument("--budget", choices=list(BUDGETS), default=default, help=help)


def add_seeds(parser: argparse.ArgumentParser, default: int | None = None, help=None) -> None:
    parser.add_argument("--seeds", type=positive_int, default=default, help=help)


def add_store(parser: argparse.ArgumentParser, experiment: str = "sweeps") -> None:
    """``--tracking-uri`` and ``--experiment``: which record a command reads or writes."""
    add_tracking_uri(parser)
    add_experiment(parser, experiment)


def add_sweep_selection(parser: argparse.ArgumentParser) -> None:
    """``--seeds`` and ``--budget``: which recorded invocation of a sweep is meant."""
    add_seeds(parser, help="seeds per variant (default: the file's)")
    add_budget(parser)


def add_placement(parser: argparse.ArgumentParser, gpus_per_cell: bool = False) -> None:
    """``--device`` and ``--rollout-device`` (and, for sweeps, ``--gpus-per-cell``)."""
    docs = field_docs(TrainConfig)
    parser.add_argument("--device", type=device_name, help=docs["device"])
    parser.add_argument("--rollout-device", type=device_name, help=docs["rollout_device"])
    if gpus_per_cell:
        parser.add_argument(
            "--gpus-per-cell",
            type=float,
            default=0.0,
            help="with --backend ray: the share of a GPU each cell asks for, e.g. 0.25",
        )


def add_backend(parser: argparse.ArgumentParser) -> None:
    """Where a sweep's cells train: ``--workers``, ``--backend``, ``--ray-address``."""
    parser.add_argument("--workers", type=positive_int, help="parallel cells (default: cores)")
    parser.add_argument(
        "--backend",
        choices=["local", "ray"],
        default="local",
        help="local: worker processes on this machine; ray: tasks of a Ray cluster",
    )
    parser.add_argument("--ray-address", help="an existing Ray cluster (default: a local Ray)")
    parser.add_argument(
        "--retries", type=non_negative_int, default=2, help="reruns of a failed cell"
    )


def add_config_fields(
    parser: argparse.ArgumentParser, choices: dict[str, Sequence[str]], skip: tuple[str, ...] = ()
) -> None:
    """One flag per `TrainConfig` field (``n_envs`` -> ``--n-envs``), typed by the field and
    described by its documentation; none has a default, so an absent flag leaves the field to
    the budget or to TrainConfig. ``choices`` restricts named fields (task, protocol, critic)
    to the names its help lists."""
    group = parser.add_argument_group(
        "config", "TrainConfig fields (default: the budget's value, else the one shown)"
    )
    docs = field_docs(TrainConfig)
    hints = get_type_hints(TrainConfig)
    for field in dataclasses.fields(TrainConfig):
        if field.name in skip or field.name in PLACEMENT_FIELDS:
            continue
        flags = ("--" + field.name.replace("_", "-"), *FLAG_ALIASES.get(field.name, ()))
        help = f"{docs[field.name]} (default: {field.default})"
        kind = hints[field.name]
        if kind is bool:
            group.add_argument(*flags, action=argparse.BooleanOptionalAction, help=help)
        elif kind is dict:
            help = f"{docs[field.name]} (default: none)"
            group.add_argument(*flags, nargs="+", type=option_item, metavar="NAME=VALUE", help=help)
        elif field.name in choices:
            group.add_argument(*flags, **one_of(choices[field.name], field.name.upper(), help))
        else:
            group.add_argument(*flags, type=_flag_type(field.name, kind), help=help)


def config_overrides(args: argparse.Namespace) -> dict:
    """The `TrainConfig` fields given on the command line (see `add_config_fields`)."""
    names = [f.name for f in dataclasses.fields(TrainConfig)]
    given = {name: getattr(args, name) for name in names if getattr(args, name, None) is not None}
    if "network_options" in given:
        given["network_options"] = dict(given["network_options"])
    return given


def option_item(text: str) -> tuple[str, object]:
    """An argument type: ``NAME=VALUE``, the value read as in an experiment file (TOML: ``3``,
    ``0.5``, ``true``, ``"gelu"``; a bare word is a string)."""
    import tomllib

    name, equals, value = text.partition("=")
    if not equals or not name.strip():
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE, got {text!r}")
    try:
        parsed = tomllib.loads(f"value = {value}")["value"]
    except tomllib.TOMLDecodeError:
        parsed = value
    return name.strip(), parsed


def swarm_sizes_arg(text: str) -> int | tuple[int, ...]:
    """An argument type: ``--n-agents`` (`swarm_sizes`: ``10``, ``5,10,20,40`` or ``5-40``)."""
    try:
        return swarm_sizes(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


FLAG_ALIASES = {"n_agents": ("--agents",)}  # the name the evaluation's sizes go by too


def _flag_type(name: str, kind: type):
    if name == "n_agents":
        return swarm_sizes_arg
    if kind is int:
        return positive_int if name not in ("seed",) else non_negative_int
    if isinstance(kind, types.UnionType):
        raise TypeError(f"TrainConfig.{name}: a flag needs one type, got {kind}")
    return kind
