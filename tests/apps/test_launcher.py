"""team-runtime launch: match files, processes started and stopped by pid, failures named."""

from __future__ import annotations

import subprocess
import sys

import pytest

from team_runtime.apps.launcher import MatchFileError, agent_command, field_command, load_match

from conftest import ROOT

pytestmark = [pytest.mark.multiprocess]


def write(tmp_path, text: str):
    p = tmp_path / "m.toml"
    p.write_text(text)
    return p


MATCH = """
[match]
field = "lt"
pitch = "four-legged"
scenario = "p1_ball_rival"
mode = "lockstep"
seed = 3
duration_s = {duration}

[[agent]]
team = "blue"
number = 1
mode = "{mode}"
casebase = "cb/blue.sqlite"

[[agent]]
team = "red"
number = 1
mode = "expert"
"""


def test_match_file_parsed_and_commands_built(tmp_path):
    spec = load_match(write(tmp_path, MATCH.format(duration=2, mode="learn")))
    assert [a.name for a in spec.agents] == ["agent blue/1", "agent red/1"]
    assert spec.agents[0].casebase == str((tmp_path / "cb" / "blue.sqlite").resolve())
    f = field_command(spec, 7001)
    assert f[f.index("--wait-agents") + 1] == "2" and f[f.index("--duration") + 1] == "2.0"
    a = agent_command(spec, spec.agents[0], 7001, 11)
    assert a[a.index("--casebase") + 1].endswith("blue.sqlite") and "--mode" in a


@pytest.mark.parametrize(
    "text,words",
    [
        ("[match]\nscenario='x'\n", "duration_s"),
        ("[match]\nscenario='x'\nduration_s=1\nmode='fast'\n", r"\[match\]\.mode = 'fast': must be one of 'lockstep', 'realtime'"),
        ("[match]\nscenario='x'\nduration_s=1\n[[agent]]\nteam='blue'\nnumber=1\nmode='dance'\n", r"\[agent #1\]\.mode = 'dance': must be one of"),
        ("[match]\nscenario='x'\nduration_s=1\n[[agent]]\nteam='blue'\nnumber=1\n[[agent]]\nteam='blue'\nnumber=1\n", r"\[agent #2\]: robot blue/1 appears twice"),
        ("not toml [", "not valid TOML"),
    ],
)
def test_bad_match_files_are_named(tmp_path, text, words):
    with pytest.raises(MatchFileError, match=words):
        load_match(write(tmp_path, text))


def test_launch_runs_a_match_to_its_end(tmp_path):
    m = write(tmp_path, MATCH.format(duration=3, mode="learn"))
    r = subprocess.run([sys.executable, "-m", "team_runtime.apps.cli", "launch", str(m), "--timeout", "120"], cwd=ROOT,
                       capture_output=True, text=True, timeout=180, stdin=subprocess.DEVNULL)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "started field server: pid" in r.stdout and "agent red/1: exit 0" in r.stdout
    assert (tmp_path / "cb" / "blue.sqlite").exists()  # the learner created its casebase


def test_launch_names_the_failed_process(tmp_path):
    m = write(tmp_path, MATCH.format(duration=30, mode="learn").replace('casebase = "cb/blue.sqlite"', 'casebase = "not-a-casebase.txt"'))
    (tmp_path / "not-a-casebase.txt").write_text("this is not SQLite")
    r = subprocess.run([sys.executable, "-m", "team_runtime.apps.cli", "launch", str(m), "--timeout", "120"], cwd=ROOT,
                       capture_output=True, text=True, timeout=180, stdin=subprocess.DEVNULL)
    assert r.returncode == 1
    assert "failed: agent blue/1" in r.stderr


def test_launch_prints_progress_and_writes_the_summary_with_the_table(tmp_path):
    import json

    m = write(tmp_path, MATCH.format(duration=6, mode="learn"))
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "team_runtime.apps.cli", "launch", str(m), "--timeout", "120", "--out", str(out)], cwd=ROOT,
                       capture_output=True, text=True, timeout=180, stdin=subprocess.DEVNULL)
    assert r.returncode == 0, r.stdout + r.stderr
    progress = [ln for ln in r.stdout.splitlines() if ln.strip().startswith("t ") and "blue" in ln]
    assert len(progress) >= 2, r.stdout  # at least t 0 and t 5
    summary = json.loads((out / "summary.json").read_text())
    assert summary["score"] is not None and summary["simulated_s"] > 5.0
    robots = {x["robot"]: x for x in summary["robots"]}
    assert set(robots) == {"blue/1", "red/1"}
    assert robots["blue/1"]["retrievals"] is not None and robots["blue/1"]["step_ms_p50"] > 0
    assert "result: blue" in r.stdout and "blue/1" in r.stdout and "retrievals" in r.stdout
    from team_runtime.apps.recording import Recording

    rec = Recording(out / "lt.mcap")  # recorded by default, a valid file
    assert "rc/lt/truth" in rec.keys and "rc/lt/robot/blue/1/cmd" in rec.keys
