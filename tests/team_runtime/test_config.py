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
