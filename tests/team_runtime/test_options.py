"""Shared command-line value types and the one-line error convention."""

from __future__ import annotations

import argparse
import subprocess
import sys

import pytest

from conftest import ROOT
from team_runtime.options import OneLineParser, non_negative_int, positive_float, positive_int, robot_number, team


@pytest.mark.parametrize("kind,text", [(positive_float, "-5"), (positive_float, "0"), (positive_float, "nan"),
                                       (positive_float, "inf"), (positive_int, "0"), (positive_int, "1.5"),
                                       (non_negative_int, "-1"), (robot_number, "12"), (team, "green")])
def test_bad_values_are_refused_naming_the_value(kind, text):
    with pytest.raises(argparse.ArgumentTypeError, match=text if text not in ("1.5",) else "integer"):
        kind(text)


def test_good_values_pass_through():
    assert positive_float("0.5") == 0.5 and positive_int("3") == 3 and non_negative_int("0") == 0
    assert robot_number("11") == 11 and team("red") == "red"


def test_parser_errors_are_one_line_with_exit_code_2(capsys):
    p = OneLineParser(prog="team-runtime x")
    p.add_argument("--n", type=positive_int)
    with pytest.raises(SystemExit) as e:
        p.parse_args(["--n", "-3"])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("team-runtime x: argument --n: must be >= 1, got -3")


def test_the_cli_prints_an_unknown_option_as_one_line():
    r = subprocess.run([sys.executable, "-m", "team_runtime.apps.cli", "casebase", "--no-such-option"], cwd=ROOT,
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr.count("\n") == 1 and r.stderr.startswith("team-runtime casebase: ")
