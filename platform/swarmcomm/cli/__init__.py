"""The ``platform`` command.

Each sub-command lives in a module of this package that registers its own arguments
(``register(sub, tasks, protocols)``) and the function that runs it; `COMMANDS` is the table of
those modules, so a new command is one new module and one line here. Options several commands
share are defined once, in `swarmcomm.cli.options`.
"""

import os
import sys

from swarmcomm.cli import archives, demo, reproduce, servers, sweeps, training, tune
from swarmcomm.cli.options import LazyChoices, Parser, protocol_names, task_names
from swarmcomm.plugins import PluginError
from swarmcomm.runs.stopping import SignalStop

# In the order `platform --help` lists them.
COMMANDS = (demo, sweeps, training, archives, tune, reproduce, servers)


def build_parser() -> Parser:
    """The parser of every command. The registered tasks and protocols (the installed plugins'
    among them) are choices, loaded when a value is checked or listed in a help text."""
    parser = Parser(prog="platform", description="The ``platform`` command.")
    tasks, protocols = LazyChoices(task_names), LazyChoices(protocol_names)
    sub = parser.add_subparsers(dest="command", required=True)
    for module in COMMANDS:
        module.register(sub, tasks, protocols)
    return parser


def check_tracking_uri(uri: str | None) -> None:
    """A server's or database's ``--tracking-uri`` must answer before the command starts: a
    wrong or unreachable one fails in one line that names it, instead of minutes of retries."""
    if uri and "://" in uri:
        from swarmcomm.runs.patience import check_reachable, is_remote

        if is_remote(uri):
            check_reachable(uri)


def main(argv: list[str] | None = None) -> int:
    """Run ``platform ARGV``: 0 on success, 1 when cells failed, 2 for a usage or input error
    (one line on stderr), a stopped command's own code (130 for Ctrl-C, 143 for SIGTERM), and
    141 when the reader of its output went away (``platform list | head``)."""
    try:
        args = build_parser().parse_args(argv)
        args.argv = list(sys.argv[1:] if argv is None else argv)  # to start the command again
    except PluginError as error:  # a broken plugin, met while checking a task or protocol
        print(f"platform: error: {error}", file=sys.stderr)
        return 2
    try:
        check_tracking_uri(getattr(args, "tracking_uri", None))
        return args.func(args)
    except (ValueError, PluginError) as error:
        print(f"platform {args.command}: error: {error}", file=sys.stderr)
        return 2
    except SignalStop as stop:
        print(f"platform {args.command}: {stop}; {stop.hint}", file=sys.stderr)
        return stop.exit_code
    except BrokenPipeError:  # `platform list | head`: the reader has gone, nothing is wrong
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no error at exit
        return 141  # 128 + SIGPIPE, as a shell reports a command its pipe ended
