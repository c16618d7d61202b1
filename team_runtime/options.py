"""Command-line value types shared by every command: a bad value is refused by argparse with one line.

Each type raises ``argparse.ArgumentTypeError`` naming the value and the
range, so ``team-runtime <cmd> --duration -5`` ends with
``team-runtime <cmd>: argument --duration: must be > 0, got -5`` on stderr and
exit code 2 (see :mod:`team_runtime.apps.cli`), before any process starts.
"""

from __future__ import annotations

import argparse
import math
from typing import Callable

from .messages import MAX_ROBOT_NUMBER

TEAMS = ("blue", "red")  #: the two team names of every match (keys, colours, kick-off sides)


def _number(kind: Callable[[str], float], text: str) -> float:
    try:
        value = kind(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a{'n integer' if kind is int else ' number'}: {text!r}") from None
    if isinstance(value, float) and not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text}")
    return value


def positive_float(text: str) -> float:
    """A finite number > 0 (durations, speeds, time-outs)."""
    value = _number(float, text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text}")
    return value


def positive_int(text: str) -> int:
    """An integer >= 1 (counts of ticks, episodes, messages)."""
    value = int(_number(int, text))
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {text}")
    return value


def non_negative_int(text: str) -> int:
    """An integer >= 0 (limits where 0 means all, seeds)."""
    value = int(_number(int, text))
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text}")
    return value


def robot_number(text: str) -> int:
    """A shirt number 1..MAX_ROBOT_NUMBER."""
    value = int(_number(int, text))
    if not 1 <= value <= MAX_ROBOT_NUMBER:
        raise argparse.ArgumentTypeError(f"must be 1..{MAX_ROBOT_NUMBER}, got {text}")
    return value


def team(text: str) -> str:
    """``blue`` or ``red``."""
    if text not in TEAMS:
        raise argparse.ArgumentTypeError(f"must be one of {', '.join(TEAMS)}, got {text!r}")
    return text


class UsageError(ValueError):
    """A bad option, file or config found by a command itself: one line on stderr, exit code 2."""


class OneLineParser(argparse.ArgumentParser):
    """An argument parser whose errors are one line, ``<prog>: <what is wrong>``, on stderr, exit code 2."""

    def error(self, message: str):  # type: ignore[override]
        self.exit(2, f"{self.prog}: {message} (see '{self.prog} --help')\n")


def non_negative_float(text: str) -> float:
    """A finite number >= 0 (time-outs where 0 means none, rates where 0 means off)."""
    value = _number(float, text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text}")
    return value


def port_number(text: str) -> int:
    """A TCP port 0..65535 (0: pick a free one, where the command allows it)."""
    value = int(_number(int, text))
    if not 0 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"must be a TCP port 0..65535, got {text}")
    return value
