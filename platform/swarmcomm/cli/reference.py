"""The ``platform`` command's reference as Markdown, generated from the parser that runs it.

The documentation site's CLI page is this text (``docs/hooks.py`` writes it at build time), so
a flag added to a command's ``register`` is documented by that change alone: there is no
hand-kept copy to forget.
"""

import argparse

from swarmcomm.cli.options import HelpFormatter


def commands(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    """Each sub-command's name -> its parser, in the order ``platform --help`` lists them."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return {}


def command_help(parser: argparse.ArgumentParser) -> dict[str, str]:
    """Each sub-command's name -> its one-line help, as ``platform --help`` shows it."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return {choice.dest: choice.help or "" for choice in action._choices_actions}
    return {}


def _cell(text: str) -> str:
    """Text safe inside a Markdown table cell: one line, pipes escaped."""
    return " ".join(text.split()).replace("|", "\\|")


def _argument(action: argparse.Action, formatter: HelpFormatter) -> tuple[str, str, str]:
    """One argument's (name and value, default, meaning) as table cells."""
    if action.option_strings:
        name = ", ".join(f"`{option}`" for option in action.option_strings)
        if action.nargs != 0:
            name += f" `{formatter._format_args(action, action.dest.upper())}`"
    else:
        name = f"`{action.metavar or action.dest}`"
    meaning = formatter._expand_help(action) if action.help else ""
    listed = action.choices is None or all(str(choice) in meaning for choice in action.choices)
    if not listed:  # a help text that does not name the choices itself
        meaning += f" (one of: {', '.join(f'`{choice}`' for choice in action.choices)})"
    default = action.default
    unshown = default is None or default is argparse.SUPPRESS or default is False
    if unshown or not action.option_strings:
        shown = ""
    else:
        shown = f"`{' '.join(map(str, default)) if isinstance(default, list) else default}`"
    return name, shown, _cell(meaning)


def command_markdown(name: str, summary: str, parser: argparse.ArgumentParser) -> str:
    """One command's section: its summary, usage and a table of its arguments."""
    formatter = HelpFormatter(prog=parser.prog)
    lines = [f"## `platform {name}`", "", f"{summary[:1].upper()}{summary[1:]}.", ""]
    if parser.description and parser.description != summary:
        lines += [" ".join(parser.description.split()), ""]
    lines += ["```text", parser.format_usage().strip(), "```", ""]
    rows = [_argument(a, formatter) for a in parser._actions if a.help != argparse.SUPPRESS]
    rows = [row for row in rows if row[0] != "`-h`, `--help`"]
    if rows:
        lines += ["| argument | default | meaning |", "|---|---|---|"]
        lines += [f"| {argument} | {default} | {meaning} |" for argument, default, meaning in rows]
        lines.append("")
    return "\n".join(lines)


def markdown(parser: argparse.ArgumentParser | None = None) -> str:
    """Every command of ``platform`` (or of ``parser``), one section each, in the order of
    ``platform --help``."""
    if parser is None:
        from swarmcomm.cli import build_parser

        parser = build_parser()
    summaries = command_help(parser)
    sections = [
        command_markdown(name, summaries.get(name, ""), sub)
        for name, sub in commands(parser).items()
    ]
    return "\n".join(sections)
