"""The CLI reference page, generated from the argparse parsers so that it cannot drift.

Used two ways:

* as a mkdocs hook (``hooks: [docs/gen_cli.py]`` in ``mkdocs.yml``): the page
  ``reference/cli.md`` holds the marker ``<!-- cli-reference -->``, which is
  replaced at build time by the reference of every subcommand in
  ``team_runtime.apps.cli.SUBCOMMANDS``;
* as a script: ``python docs/gen_cli.py`` prints the same Markdown.

Every subcommand's parser is built exactly as ``team-runtime`` builds it
(``team_runtime.apps.cli.build_subparser``); nested parsers (``casebase
stats|show|...``) and the experiments (``experiment fig10|...``, built by
``team_runtime.apps.experiments.build_parser``) get their own sections.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

MARKER = "<!-- cli-reference -->"


def _ensure_importable() -> None:
    root = str(Path(__file__).resolve().parent.parent)
    if root not in sys.path:
        sys.path.insert(0, root)


def _cell(text: str) -> str:
    text = " ".join(str(text).split())
    return text.replace("|", "\\|").replace("<", "&lt;").replace(">", "&gt;")


def _option_rows(parser: argparse.ArgumentParser) -> list[tuple[str, str, str]]:
    rows = []
    for action in parser._actions:  # argparse keeps no public list of actions
        if isinstance(action, (argparse._HelpAction, argparse._SubParsersAction)):
            continue
        if action.option_strings:
            name = ", ".join(f"`{o}`" for o in action.option_strings)
            if action.nargs != 0:
                metavar = action.metavar or (action.dest.upper() if not action.choices else "{" + ",".join(map(str, action.choices)) + "}")
                if isinstance(metavar, tuple):
                    metavar = " ".join(metavar)
                name += f" `{metavar}`"
        else:
            name = f"`{action.metavar or action.dest}`"
        help_ = action.help or ""
        if "%(" in help_:
            try:
                help_ = help_ % {**vars(action), "prog": parser.prog}
            except (KeyError, TypeError, ValueError):
                pass
        if action.choices and not action.option_strings:
            help_ = f"{help_} (one of {', '.join(map(str, action.choices))})".strip()
        default = ""
        if action.option_strings and action.nargs != 0 and action.default not in (None, argparse.SUPPRESS):
            default = f"`{action.default}`"
        rows.append((name, _cell(help_), default))
    return rows


def _section(parser: argparse.ArgumentParser, level: int) -> list[str]:
    out = [f"{'#' * level} `{parser.prog}`", ""]
    if parser.description:
        out += [_cell(parser.description), ""]
    usage = parser.format_usage().strip()
    if usage.startswith("usage: "):
        usage = usage[len("usage: "):]
    out += ["```text", " ".join(usage.split()), "```", ""]
    rows = _option_rows(parser)
    if rows:
        out += ["| argument | meaning | default |", "|---|---|---|"]
        out += [f"| {n} | {h} | {d} |" for n, h, d in rows]
        out.append("")
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            helps = {a.dest: a.help for a in action._choices_actions}
            for name, child in action.choices.items():
                if not child.description and helps.get(name):
                    child.description = helps[name]
                out += _section(child, level + 1)
    return out


def render() -> str:
    """The Markdown of every subcommand, in the order of ``SUBCOMMANDS``."""
    _ensure_importable()
    from team_runtime.apps import cli

    out: list[str] = []
    for name, (_, help_) in cli.SUBCOMMANDS.items():
        parser, module = cli.build_subparser(name)
        out += _section(parser, 2)
        nested = getattr(module, "EXPERIMENTS", None)
        build = getattr(module, "build_parser", None)
        if nested and build:
            for child in nested:
                child_parser, _ = build(child)
                out += _section(child_parser, 3)
    return "\n".join(out).rstrip() + "\n"


def on_page_markdown(markdown: str, page, config, files) -> str:  # mkdocs hook
    if MARKER in markdown:
        return markdown.replace(MARKER, render())
    return markdown


if __name__ == "__main__":
    sys.stdout.write(render())
