"""Learning by demonstration (paper 1 §3.3, §4.2).

* :class:`Recorder` keeps (perception, command) pairs at 4 Hz of simulated time;
* :class:`ScriptedExpert` is the reproducible demonstrator: a potential-field
  ball seeker that reads only what its robot perceives;
* :class:`TeleopDemonstrator` with :class:`KeyReader` lets a person drive the
  robot from a terminal.

Both demonstrators answer ``step(perception) -> Command`` (the teleoperator
also takes the tracker's ball: ``"TrackedBall"`` in its ``REQUIRES``) and
expose ``behaviour`` (the active behaviour id for the TeamWorld message).
"""

from .expert import ExpertConfig, ScriptedExpert, load_expert_config
from .recorder import DemoSample, Recorder, load_recorder_rate
from .teleop import (
    HELP,
    KEYS,
    KeyReader,
    NotATerminalError,
    TeleopConfig,
    TeleopDemonstrator,
    TeleopState,
    apply_key,
    load_teleop_config,
    parse_keys,
    status_line,
)

__all__ = [
    "DemoSample",
    "Recorder",
    "load_recorder_rate",
    "ExpertConfig",
    "ScriptedExpert",
    "load_expert_config",
    "HELP",
    "KEYS",
    "KeyReader",
    "NotATerminalError",
    "TeleopConfig",
    "TeleopDemonstrator",
    "TeleopState",
    "apply_key",
    "load_teleop_config",
    "parse_keys",
    "status_line",
]
