"""``demonstrate.toml``: the one file of the demonstrators, read by :mod:`team_runtime.config`."""

from __future__ import annotations

from pathlib import Path

from team_runtime import config as _config

from ..schemas import DemonstrateFile
from ..vision import ConfigError

__all__ = ["load_demonstrate_file"]


def load_demonstrate_file(path: str | Path | None = None) -> DemonstrateFile:
    """The checked ``demonstrate.toml`` (the shipped one when ``path`` is None); raises :class:`robot_agent.vision.ConfigError`."""
    return _config.load_file(path, "robot_agent.demonstrate", "demonstrate.toml", DemonstrateFile, error=ConfigError)[0]
