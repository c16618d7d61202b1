"""An Aibo agent (tracker) and the NAO rule path never import torch; agent-side code never imports field_server."""

import subprocess
import sys

AGENT_SIDE = [
    "robot_agent.tracking",
    "robot_agent.nao",
    "robot_agent.nao.config",
    "robot_agent.nao.features",
    "robot_agent.nao.memory",
    "robot_agent.nao.rules",
    "robot_agent.nao.hierarchy",
    "robot_agent.nao.truth",
    "robot_agent.nao.store",
    "robot_agent.nao.controller",
]


def _loaded_after(code: str) -> set[str]:
    out = subprocess.run(
        [sys.executable, "-c", code + "\nimport sys; print(' '.join(sorted(sys.modules)))"],
        capture_output=True, text=True, check=True,
    )
    return set(out.stdout.split())


def test_tracker_and_rule_path_do_not_import_torch():
    code = "\n".join(f"import {m}" for m in AGENT_SIDE)
    # exercise the rule path end to end, not just the imports
    code += """
from robot_agent.nao.config import load_nao_config
from robot_agent.nao.rules import load_rules, RuleAdapter
cfg = load_nao_config(); RuleAdapter(load_rules(cfg)).adapt('role', {'robot_zone': 'opp_half', 'ball_side': 'ahead'}, {'robot_zone': 'opp_half', 'ball_side': 'ahead'}, 'defender')
from team_runtime.specs import load_pitch, load_robot
from robot_agent.tracking import BallTracker
t = BallTracker.for_robot(load_robot('aibo-ers7'), ball_radius=0.04)
t.advance(0.03, observation=t.observation_from_point(1.0, 0.0))
from robot_agent.nao.controller import NaoController
NaoController(load_robot('nao'), load_pitch('spl'), 'blue', 1, None, 0, adaptation='rules')  # the shipped memory, rule path
"""
    mods = _loaded_after(code)
    assert "torch" not in mods
    assert not any(m == "field_server" or m.startswith("field_server.") for m in mods)
    assert "zenoh" not in mods


def test_neural_path_does_import_torch():
    # the check above can fail: the neural module really pulls torch in
    assert "torch" in _loaded_after("import robot_agent.nao.neural")
