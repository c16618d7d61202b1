"""The CLI reference page is generated from the argparse parsers, so it cannot drift from them.

``docs/gen_cli.py`` is the mkdocs hook that writes the page at build time;
these tests check that what it writes covers every subcommand and every
option of the parsers that ``team-runtime`` itself builds, and that the site
is wired to use it.
"""

from __future__ import annotations

import argparse
import importlib.util

from conftest import ROOT

from team_runtime.apps import cli


def _gen():
    spec = importlib.util.spec_from_file_location("gen_cli", ROOT / "docs" / "gen_cli.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _options(parser: argparse.ArgumentParser) -> list[str]:
    out = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for child in action.choices.values():
                out += _options(child)
        elif not isinstance(action, argparse._HelpAction):
            out += action.option_strings
    return out


def test_every_subcommand_and_option_is_on_the_page():
    page = _gen().render()
    for name in cli.SUBCOMMANDS:
        assert f"## `team-runtime {name}`" in page, name
        parser, _ = cli.build_subparser(name)
        for option in _options(parser):
            assert f"`{option}`" in page, (name, option)


def test_experiments_have_their_own_sections():
    from team_runtime.apps import experiments

    page = _gen().render()
    for name in experiments.EXPERIMENTS:
        assert f"### `team-runtime experiment {name}`" in page, name
        parser, _ = experiments.build_parser(name)
        for option in _options(parser):
            assert f"`{option}`" in page, (name, option)


def test_the_site_builds_the_page_with_the_hook():
    gen = _gen()
    page = (ROOT / "docs" / "reference" / "cli.md").read_text(encoding="utf-8")
    assert gen.MARKER in page
    assert "docs/gen_cli.py" in (ROOT / "mkdocs.yml").read_text(encoding="utf-8")
    rendered = gen.on_page_markdown(page, None, None, None)
    assert gen.MARKER not in rendered and "## `team-runtime demo`" in rendered
