"""The NAO adaptation experiment (paper 2 Table 2, Fig. 4a/4b) in its quick mode."""

import argparse
import json
import math

import pytest

from team_runtime.apps.experiments import nao_adaptation as experiment
from robot_agent.nao.controller import NaoController
from team_runtime.specs import load_pitch, load_robot

pytestmark = [pytest.mark.slow]


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("nao")
    lines: list[str] = []
    summary = experiment.run(7, out, quick=True, log=lines.append)
    return out, summary, "\n".join(lines)


def test_quick_run_writes_table_plot_and_memory(quick_run):
    out, summary, log = quick_run
    assert (out / "fig4_track.png").stat().st_size > 10_000
    data = json.loads((out / "result.json").read_text())
    assert data["seed"] == 7 and data["memory_cases"] == 100 and data["test_cases"] == 20
    for kind in ("raw", "ekf"):
        for mode in ("retrieval", "rules", "mlp"):
            for level in ("role", "skill", "behavior", "primitive"):
                row = data["table2"][kind][mode][level]
                assert 0 <= row["classified"] <= row["evaluated"]
                assert 0.0 <= row["accuracy"] <= 100.0
            assert data["table2"][kind][mode]["role"]["evaluated"] == 20
    # the adapters actually used per mode
    assert data["table2"]["ekf"]["mlp"]["behavior"]["adapters"] == ["mlp"]
    assert data["table2"]["ekf"]["rules"]["behavior"]["adapters"] == ["rules"]
    assert data["table2"]["ekf"]["retrieval"]["behavior"]["adapters"] == []
    # the paper's numbers beside ours, training progress shown
    assert "90.83%" in log and "92.50%" in log and "93.30%" in log and "100.00%" in log
    assert "training patterns right" in log and "RMSE" in log
    assert data["paper_table2"]["primitive"]["accuracy"] == 92.5
    # the EKF track beats the raw measurement (Fig. 4a/4b)
    assert data["track"]["rmse_ekf_m"] < data["track"]["rmse_raw_m"]
    assert data["oracle_playouts"] > 100
    # the paper's protocol beside the perception test: leave-one-out over the memory, the majority baseline,
    # and how often the MLP (trained on leave-one-out case pairs) decides differently from the rules
    loo = data["table2_leave_one_out"]
    assert loo["rules"]["role"]["evaluated"] == 100
    assert loo["rules"]["skill"]["evaluated"] == data["memory_labels"]["skill"]["goal_score"] + data["memory_labels"]["skill"].get("dribble", 0)
    assert data["table2"]["ekf"]["mlp"]["skill"]["adapters"] == ["mlp"]
    assert data["majority_baseline"]["skill"] == "goal_score"
    assert 0 <= data["mlp_vs_rules_ekf"]["any_level"] <= data["mlp_vs_rules_ekf"]["cases"] <= 20
    assert "leave-one-out" in log and "majority baseline" in log and "paired per case" in log
    assert (out / "table2.png").stat().st_size > 10_000
    # the labels are physics: both skills occur
    assert set(data["memory_labels"]["skill"]) <= {"goal_score", "dribble"}
    assert data["memory_labels"]["skill"].get("goal_score", 0) > 0


def test_the_memory_it_writes_drives_the_controller(quick_run):
    out, _, _ = quick_run
    ctl = NaoController(load_robot("nao"), load_pitch("spl"), "blue", 1, out / "nao_memory.json", 7)
    assert ctl.adaptation == "mlp" and len(ctl.adapter.memory) == 100


def test_summary_over_seeds(quick_run, tmp_path):
    """Two seeds' results give per-level means with 95 % intervals and paired MLP - rules differences."""
    out, _, _ = quick_run
    for seed, bump in ((7, 0.0), (8, 5.0)):
        data = json.loads((out / "result.json").read_text())
        data["seed"] = seed
        data["table2_leave_one_out"]["mlp"]["skill"]["accuracy"] += bump
        (tmp_path / f"seed-{seed}").mkdir()
        (tmp_path / f"seed-{seed}" / "result.json").write_text(json.dumps(data))
    lines: list[str] = []
    s = experiment.summarize(tmp_path, log=lines.append)
    assert s["seeds"] == [7, 8]
    d = s["levels"]["skill"]["loo"]["mlp_minus_rules"]
    base = json.loads((out / "result.json").read_text())["table2_leave_one_out"]
    want = base["mlp"]["skill"]["accuracy"] - base["rules"]["skill"]["accuracy"] + 2.5
    assert d["n"] == 2 and math.isclose(d["mean"], want) and d["ci95"][0] < d["mean"] < d["ci95"][1]
    assert (tmp_path / "summary.png").stat().st_size > 10_000 and (tmp_path / "summary.json").is_file()


def test_cli_entry_point(tmp_path):
    ap = argparse.ArgumentParser()
    experiment.add_arguments(ap)
    args = ap.parse_args(["--seed", "3", "--out", str(tmp_path), "--quick", "--memory-only"])
    assert experiment.main(args) == 0
    assert (tmp_path / "nao_memory.json").is_file()
    assert experiment.main(ap.parse_args(["--seed", "-1"])) == 2
    assert not math.isnan(experiment.PAPER_MEAN_ACCURACY)
