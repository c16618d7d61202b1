"""The agent's parts declare what they require and provide; the brains list them in an order that holds."""

from __future__ import annotations

import pytest

import robot_agent.brain as brain_module
import robot_agent.nao_brain as nao_brain_module
from field_server.sim import FieldSimulation
from robot_agent.brain import AiboBrain
from robot_agent.demonstrate import ScriptedExpert, TeleopDemonstrator
from robot_agent.nao.controller import NaoController
from robot_agent.nao_brain import NaoBrain
from robot_agent.parts import PartsError, check_order, declaration
from robot_agent.world import World
from team_runtime.specs import load_pitch, load_robot

AIBO, FOUR = load_robot("aibo-ers7"), load_pitch("four-legged")
NAO, SPL = load_robot("nao"), load_pitch("spl")


def aibo(mode: str, **kw) -> AiboBrain:
    return AiboBrain(AIBO, FOUR, "blue", 1, mode=mode, **kw)


@pytest.mark.parametrize("mode", ["learn", "play", "demonstrate", "expert"])
def test_every_aibo_part_is_fed_by_the_perception_or_a_part_before_it(mode):
    brain = aibo(mode)
    try:
        parts = brain.parts()
        assert [type(p) for p in parts] == [c for _, c, modes in AiboBrain.PARTS if mode in modes for _ in
                                            (brain.learners if c.__name__ == "ExperienceLearner" else [0])]
        assert "Command" in check_order(parts)
    finally:
        brain.close()


def test_the_teleoperator_fits_where_the_scripted_expert_runs():
    brain = aibo("demonstrate", demonstrator=TeleopDemonstrator(AIBO, FOUR))
    try:
        assert "Command" in check_order(brain.parts())
        assert "TrackedBall" in TeleopDemonstrator.REQUIRES and "TrackedBall" not in ScriptedExpert.REQUIRES
    finally:
        brain.close()


def test_the_hierarchy_runs_its_modules_in_an_order_that_holds():
    brain = aibo("play")
    try:
        h = brain.hierarchy
        have = check_order(h.parts(), given=type(h).REQUIRES)
        assert {"ReactiveOutput", "HigherOutput"} <= have  # combine() turns them into the Decision
    finally:
        brain.close()


def test_the_nao_brain_runs_its_tracker_before_its_controller():
    brain = NaoBrain(NAO, SPL, "blue", 1, adaptation="rules")
    assert "Command" in check_order(brain.parts())
    assert NaoController.REQUIRES == ("Perception", "TrackedBall")


def test_a_part_that_needs_what_comes_later_is_refused_by_name():
    brain = aibo("play")
    try:
        world, tracker = brain.world, brain.tracker
        with pytest.raises(PartsError, match="World requires TrackedBall"):
            check_order([world, tracker])
        with pytest.raises(PartsError, match="must declare REQUIRES"):
            declaration(object())
    finally:
        brain.close()


def test_the_docstring_tables_are_the_declarations():
    assert AiboBrain.table() in brain_module.__doc__
    assert NaoBrain(NAO, SPL, "blue", 1, adaptation="rules").table() in nao_brain_module.__doc__


def test_parts_take_specs_not_names():
    with pytest.raises(TypeError, match="robot must be a RobotSpec"):
        World("blue", 1, "aibo-ers7")
    with pytest.raises(TypeError, match="pitch must be a PitchSpec"):
        ScriptedExpert(AIBO, "four-legged")
    with pytest.raises(TypeError, match="robot must be a RobotSpec"):
        NaoController("nao", SPL, "blue", 1)
    with pytest.raises(TypeError, match="pitch must be a PitchSpec"):
        FieldSimulation("spl", robots=[("blue", 1, NAO)])
    with pytest.raises(TypeError, match="must be a RobotSpec"):
        FieldSimulation(SPL, robots=[("blue", 1, "nao")])
