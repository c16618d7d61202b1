"""team_runtime.config: one typed reader for every TOML file, one-line errors naming file and key."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import msgspec
import pytest

from team_runtime.config import ConfigError, Positive, Schema, load, load_resource

from conftest import ROOT


class Physics(Schema):
    substeps: int
    step_hz: Positive = 100.0


class Kick(Schema):
    angle_deg: Annotated[float, msgspec.Meta(ge=-180.0, le=180.0)]
    speed_m_s: Positive


class Model(Schema):
    kicks: dict[str, Kick]
    kick_duration_s: float = 0.5

    def __post_init__(self) -> None:
        if "straight" not in self.kicks:
            raise ValueError("a model needs a straight kick")


class Agent(Schema):
    team: str
    number: int


class FileSchema(Schema):
    physics: Physics
    model: dict[str, Model] = {}
    agent: list[Agent] = []


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "field.toml"
    p.write_text(text)
    return p


def _error(tmp_path: Path, text: str) -> str:
    with pytest.raises(ConfigError) as exc:
        load(_write(tmp_path, text), FileSchema)
    msg = str(exc.value)
    assert "\n" not in msg and msg.startswith(str(tmp_path / "field.toml") + ": ")
    return msg.removeprefix(str(tmp_path / "field.toml") + ": ")


def test_a_good_file_loads_into_typed_structs(tmp_path):
    cfg = load(_write(tmp_path, '[physics]\nsubsteps = 2\n[model.nao.kicks]\nstraight = { angle_deg = 0, speed_m_s = 2 }\n'), FileSchema)
    assert cfg.physics == Physics(substeps=2, step_hz=100.0)
    assert cfg.model["nao"].kicks["straight"].speed_m_s == 2.0 and isinstance(cfg.model["nao"].kicks["straight"].speed_m_s, float)


def test_unknown_key_names_file_key_and_closest_known_key(tmp_path):
    assert _error(tmp_path, "[physics]\nsubstep = 2\n") == "unknown key [physics].substep (did you mean 'substeps'?)"
    assert _error(tmp_path, "[physic]\nsubsteps = 2\n") == "unknown key physic (did you mean 'physics'?)"
    # nothing close: the known keys are listed instead
    assert _error(tmp_path, "[physics]\nsubsteps = 2\nzzz = 1\n") == "unknown key [physics].zzz (known: substeps, step_hz)"


def test_nested_tables_and_arrays_of_tables_name_the_full_path(tmp_path):
    text = '[physics]\nsubsteps = 2\n[model."aibo ers7".kicks]\nstraight = { angle_deg = 0, speed_m_s = 2, spin = 1 }\n'
    assert _error(tmp_path, text) == "unknown key [model.\"aibo ers7\".kicks.straight].spin (known: angle_deg, speed_m_s)"
    text = '[physics]\nsubsteps = 2\n[model.nao.kicks]\nstraight = { angle_deg = 200, speed_m_s = 2 }\n'
    assert _error(tmp_path, text) == "[model.nao.kicks.straight].angle_deg = 200: must be float <= 180.0"
    text = "[physics]\nsubsteps = 2\n[[agent]]\nteam = 'blue'\nnumber = 1\n[[agent]]\nteam = 'red'\nnumbr = 1\n"
    assert _error(tmp_path, text) == "unknown key [agent #2].numbr (did you mean 'number'?)"
    text = '[physics]\nsubsteps = 2\n[model.nao.kicks]\nleft = { angle_deg = 30, speed_m_s = 2 }\n'
    assert _error(tmp_path, text) == "[model.nao]: a model needs a straight kick"


def test_wrong_type_names_key_value_and_expected_type(tmp_path):
    assert _error(tmp_path, "[physics]\nsubsteps = 'two'\n") == "[physics].substeps = 'two': must be int, got str"
    assert _error(tmp_path, "physics = 3\n") == "[physics] must be a table, got 3"
    assert _error(tmp_path, "[physics]\nsubsteps = true\n") == "[physics].substeps = True: must be int, got bool"


def test_out_of_range_and_missing_keys(tmp_path):
    assert _error(tmp_path, "[physics]\nsubsteps = 2\nstep_hz = -5\n") == "[physics].step_hz = -5: must be float > 0.0"
    assert _error(tmp_path, "[physics]\nstep_hz = 5\n") == "missing key [physics].substeps"
    assert _error(tmp_path, "[model]\n") == "missing table [physics]"
    assert _error(tmp_path, "[physics]\nsubsteps = 2\nstep_hz = nan\n") == "[physics].step_hz = nan: must be float > 0.0"
    text = "[physics]\nsubsteps = 2\n[model.nao]\nkick_duration_s = inf\n[model.nao.kicks]\nstraight = { angle_deg = 0, speed_m_s = 2 }\n"
    assert _error(tmp_path, text) == "[model.nao].kick_duration_s = inf: must be finite"


def test_missing_file_and_broken_toml(tmp_path):
    with pytest.raises(ConfigError, match=r"^.*nothing\.toml: file does not exist$"):
        load(tmp_path / "nothing.toml", FileSchema)
    assert _error(tmp_path, "[physics\nsubsteps = 2\n").startswith("not valid TOML: ")


def test_a_package_error_class_is_raised_when_asked():
    class MyError(ConfigError):
        pass

    with pytest.raises(MyError, match=r"^team_runtime/config/robots/nao\.toml: unknown key name"):
        load_resource("team_runtime", "config/robots/nao.toml", Physics, error=MyError)


def test_the_loaders_reject_unknown_keys_with_a_suggestion(tmp_path):
    from field_server.config import ConfigError as FieldConfigError
    from field_server.config import load_config
    from team_runtime.apps.launcher import MatchFileError, load_match
    from team_runtime.specs import SpecError, load_robot

    bad = tmp_path / "f.toml"
    bad.write_text("[physics]\nsubstep = 3\n")
    with pytest.raises(FieldConfigError, match=r"f\.toml: unknown key \[physics\]\.substep \(did you mean 'substeps'\?\)$"):
        load_config(bad)
    text = (ROOT / "team_runtime/config/robots/nao.toml").read_text().replace("forward_max_m_s", "forward_max")
    bad.write_text(text)
    with pytest.raises(SpecError, match=r"unknown key \[walk\]\.forward_max \(did you mean 'forward_max_m_s'\?\)"):
        load_robot(bad)
    bad.write_text("[match]\nscenario = 'x'\nduration_s = 1.0\nwait_timout = 3\n")
    with pytest.raises(MatchFileError, match=r"unknown key \[match\]\.wait_timout \(did you mean 'wait_timeout'\?\)"):
        load_match(bad)


def _schema_for(rel: str):
    """The schema of every shipped TOML file, by where it lives."""
    from field_server.config import FieldFile
    from field_server.scenario import ScenarioFile
    from robot_agent.cbr.config import BehavioursFile, CbrFile, DiscretizationFile
    from robot_agent.nao.config import NaoFile
    from robot_agent.nao.rules import RulesFile
    from robot_agent.schemas import AgentFile, DemonstrateFile, HierarchyFile, VisionFile, WorldFile
    from robot_agent.tracking.config import TrackerFile
    from team_runtime.apps.experiments.schemas import ExperimentsFile, NaoAdaptationFile
    from team_runtime.apps.launcher import MatchFile
    from team_runtime.specs import PitchFile, RobotFile

    exact = {
        "field_server/field.toml": FieldFile,
        "robot_agent/agent.toml": AgentFile,
        "robot_agent/cbr/config/cbr.toml": CbrFile,
        "robot_agent/cbr/config/behaviours.toml": BehavioursFile,
        "robot_agent/cbr/config/discretization.toml": DiscretizationFile,
        "robot_agent/config/hierarchy.toml": HierarchyFile,
        "robot_agent/demonstrate/demonstrate.toml": DemonstrateFile,
        "robot_agent/nao/nao.toml": NaoFile,
        "robot_agent/nao/rules.toml": RulesFile,
        "robot_agent/tracking/tracker.toml": TrackerFile,
        "robot_agent/vision.toml": VisionFile,
        "robot_agent/world.toml": WorldFile,
        "team_runtime/apps/experiments/experiments.toml": ExperimentsFile,
        "team_runtime/apps/experiments/nao_adaptation.toml": NaoAdaptationFile,
    }
    if rel in exact:
        return exact[rel]
    folders = {
        "team_runtime/config/robots": RobotFile,
        "team_runtime/config/pitches": PitchFile,
        "field_server/scenarios": ScenarioFile,
        "team_runtime/apps/experiments/scenarios": ScenarioFile,
        "team_runtime/apps/matches/scenarios": ScenarioFile,
        "team_runtime/apps/matches": MatchFile,
    }
    return folders.get(str(Path(rel).parent))


SHIPPED = sorted(str(p.relative_to(ROOT)) for pkg in ("team_runtime", "field_server", "robot_agent") for p in (ROOT / pkg).rglob("*.toml"))


def test_every_shipped_toml_is_found():
    assert len(SHIPPED) >= 30 and "field_server/field.toml" in SHIPPED


@pytest.mark.parametrize("rel", SHIPPED)
def test_every_shipped_toml_loads_through_its_schema(rel):
    schema = _schema_for(rel)
    assert schema is not None, f"{rel} has no schema"
    load(ROOT / rel, schema, name=rel)


# ------------------------------------------------------------------ ranges in the schemas
# One case per config family: a shipped file with one value out of range (or two keys
# that contradict each other) fails in its package loader with the schema's message,
# naming the file and the key path, raised as the package's own error class.


def _loaders():
    from field_server.config import load_config as load_field
    from field_server.scenario import load_scenario
    from robot_agent.cbr.config import load_config as load_cbr
    from robot_agent.cbr.discretize import Discretizer
    from robot_agent.cbr.layout import load_behaviours
    from robot_agent.demonstrate.expert import load_expert_config
    from robot_agent.demonstrate.teleop import load_teleop_config
    from robot_agent.hierarchy import load_hierarchy_config
    from robot_agent.nao.config import load_nao_config
    from robot_agent.nao.rules import load_rules
    from robot_agent.process import load_agent_config
    from robot_agent.tracking.config import load_tracker_config
    from robot_agent.vision import load_vision_config
    from robot_agent.world import load_world_config
    from team_runtime.apps.experiments.common import load_config as load_experiment
    from team_runtime.apps.launcher import load_match
    from team_runtime.specs import load_pitch, load_robot

    return {
        "robot": (load_robot, "SpecError"),
        "pitch": (load_pitch, "SpecError"),
        "field": (load_field, "ConfigError"),
        "scenario": (load_scenario, "ScenarioError"),
        "cbr": (load_cbr, "ConfigError"),
        "discretization": (lambda p: Discretizer.preset("coarse", p), "ConfigError"),
        "behaviours": (load_behaviours, "ConfigError"),
        "tracker": (load_tracker_config, "TrackerConfigError"),
        "nao": (load_nao_config, "NaoConfigError"),
        "rules": (lambda p: load_rules(load_nao_config(), p), "NaoConfigError"),
        "vision": (load_vision_config, "ConfigError"),
        "world": (load_world_config, "ConfigError"),
        "expert": (load_expert_config, "ConfigError"),
        "teleop": (load_teleop_config, "ConfigError"),
        "hierarchy": (load_hierarchy_config, "HierarchyConfigError"),
        "agent": (load_agent_config, "ConfigError"),
        "match": (load_match, "MatchFileError"),
        "experiments": (lambda p: load_experiment("fig10", p), "ExperimentError"),
    }


RANGE_CASES = [
    ("robot", "team_runtime/config/robots/nao.toml", "forward_max_m_s = 0.25", "forward_max_m_s = -0.25",
     "[walk].forward_max_m_s = -0.25: must be float > 0.0"),
    ("pitch", "team_runtime/config/pitches/spl.toml", "length_m = 9.0", "length_m = 0.0",
     "length_m = 0.0: must be float > 0.0"),
    ("field", "field_server/field.toml", "bias_strafe_frac = 0.0", "bias_strafe_frac = 1.5",
     "[execution].bias_strafe_frac = 1.5: must be float <= 1.0"),
    ("field", "field_server/field.toml", "x_frac = [-0.92,", "x_frac = [0.92,",
     "[referee.formation].x_frac[0] = 0.92: must be float <= 0.0"),
    ("scenario", "field_server/scenarios/p1_ball_alone.toml", "x = [-2.3, 0.5]", "x = [0.5, -2.3]",
     "[robots #1]: x: range [0.5, -2.3] must be finite with lo <= hi"),
    ("cbr", "robot_agent/cbr/config/cbr.toml", "distance_full = 0.06", "distance_full = 0.005",
     "[adapt]: distance_full must be > distance_exact"),
    ("cbr", "robot_agent/cbr/config/cbr.toml", "target_reached_m = 0.36", "target_reached_m = -0.36",
     "[retain].target_reached_m = -0.36: must be float > 0.0"),
    ("discretization", "robot_agent/cbr/config/discretization.toml", "clipped = [0.5]", "clipped = [0.5, 0.25]",
     "[coarse]: clipped edges must be strictly increasing"),
    ("behaviours", "robot_agent/cbr/config/behaviours.toml", "area_max = { ball = 0.25,", "area_max = { ball = 1.5,",
     "[seek_ball.area_max].ball = 1.5: must be float <= 1.0"),
    ("tracker", "robot_agent/tracking/tracker.toml", "accel_sigma_m_s2 = 0.5", "accel_sigma_m_s2 = 0.0",
     "[process].accel_sigma_m_s2 = 0.0: must be float > 0.0"),
    ("nao", "robot_agent/nao/nao.toml", "momentum = 0.7", "momentum = 1.0",
     "[mlp].momentum = 1.0: must be float < 1.0"),
    ("rules", "robot_agent/nao/rules.toml", 'id = "role-2"', 'id = "role-1"',
     "[role #2].id = 'role-1': duplicate rule id"),
    ("vision", "robot_agent/vision.toml", "robot_range_min_m = 0.1", "robot_range_min_m = 9.0",
     "[camera_model]: robot_range_min_m must be below robot_range_max_m"),
    ("world", "robot_agent/world.toml", "misses_to_drop = 5", "misses_to_drop = 0",
     "[robots].misses_to_drop = 0: must be int >= 1"),
    ("expert", "robot_agent/demonstrate/demonstrate.toml", "reach_bearing_deg = 30.0", "reach_bearing_deg = 200.0",
     "[expert].reach_bearing_deg = 200.0: must be float <= 180.0"),
    ("teleop", "robot_agent/demonstrate/demonstrate.toml", "forward_step_fraction = 0.25", "forward_step_fraction = 0.0",
     "[teleop].forward_step_fraction = 0.0: must be float >= 0.001"),
    ("hierarchy", "robot_agent/config/hierarchy.toml", 'lower = ["seek_ball"', 'lower = ["kick"',
     "[module #4].lower: module 'play' lists unknown lower module 'kick'"),
    ("agent", "robot_agent/agent.toml", "latency_window = 32", "latency_window = 0",
     "[telemetry].latency_window = 0: must be int >= 1"),
    ("match", "team_runtime/apps/matches/aibo_3v3.toml", "port = 0 ", "port = 70000 ",
     "[match].port = 70000: must be int <= 65535"),
    ("experiments", "team_runtime/apps/experiments/experiments.toml", "repeats = 2", "repeats = 0",
     "[fig10].repeats = 0: must be int >= 1"),
]


@pytest.mark.parametrize("family,rel,old,new,message", RANGE_CASES, ids=[f"{c[0]}-{i}" for i, c in enumerate(RANGE_CASES)])
def test_range_errors_come_from_the_schema_with_the_key_path(tmp_path, family, rel, old, new, message):
    loader, error = _loaders()[family]
    text = (ROOT / rel).read_text()
    assert old in text, f"{rel} no longer holds {old!r}"
    p = tmp_path / Path(rel).name
    p.write_text(text.replace(old, new, 1))
    with pytest.raises(ConfigError) as exc:
        loader(p)
    assert type(exc.value).__name__ == error
    assert str(exc.value) == f"{p}: {message}"


def test_every_config_family_has_a_range_case():
    assert {c[0] for c in RANGE_CASES} == set(_loaders())


def test_build_fills_a_dataclass_by_the_unit_naming_rule():
    import dataclasses
    import math

    from team_runtime.config import build

    class Table(Schema):
        reach_m: float
        idle_nod_deg: float
        sweep_speed_deg_s: float
        bias_turn_deg_per_m: float
        nod_levels_deg: list[float]
        initial_s: float
        gain: float

    @dataclasses.dataclass(frozen=True)
    class Built:
        reach: float  #: m
        idle_nod: float  #: rad
        sweep_speed: float  #: rad/s
        bias_turn_per_m: float  #: rad/m
        nod_levels: tuple[float, ...]  #: rad
        initial_s: float  #: the exact name wins over the name without its unit
        gain: float
        source: str

    t = Table(0.26, 10.0, 120.0, 5.0, [10.0, 40.0], 3.0, 0.5)
    b = build(Built, t, source="x.toml", gain=1.0)
    assert b == Built(0.26, math.radians(10.0), math.radians(120.0), math.radians(5.0),
                      (math.radians(10.0), math.radians(40.0)), 3.0, 1.0, "x.toml")
