"""``team-runtime experiment limp`` (paper 1's limping robot): the limp is real, the --quick result is complete and sane.

The targets (a) close to (c), (b) worse than (a) are for the full run and
not asserted here; what is asserted holds for any correct run.
"""

from __future__ import annotations

import json
import math

import pytest

from team_runtime.apps import experiments
from team_runtime.apps.experiments.common import load_config, mean_ci95, paired, t975
from team_runtime.apps.experiments.limp import LimpingSimulation, make_body, sign_test, straight_walk
from team_runtime.apps.outdir import MARKER

ME = ("blue", 1)
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def run(*argv: str) -> int:
    sub, module = experiments.build_parser("limp")
    return module.main(sub.parse_args(list(argv)))


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("limp")
    assert run("--quick", "--seed", "4", "--out", str(out)) == 0
    return out, json.loads((out / "limp.json").read_text())


def test_a_straight_command_curves_the_limping_robot_by_its_bias():
    bias_deg = float(load_config("limp")["bias_turn_deg_per_m"])
    limping = make_body("p1_ball_alone", ME, (0.0, math.radians(bias_deg)))
    sound = make_body("p1_ball_alone", ME, None)
    lw = straight_walk(limping, ME, 0.3, 6.0, noise_seed=3)
    sw = straight_walk(sound, ME, 0.3, 6.0, noise_seed=3)
    assert lw["walked_m"] > 1.5 and sw["walked_m"] > 1.5
    # the heading turns by the bias per metre walked (execution noise is a few per cent)
    assert lw["heading_change_deg"] == pytest.approx(bias_deg * lw["walked_m"], rel=0.15)
    assert abs(sw["heading_change_deg"]) < 5.0 and abs(sw["lateral_m"]) < 0.1
    assert lw["lateral_m"] > 0.4  # counter-clockwise bias: the walk curves to the left


def test_the_limp_survives_a_reset_to_a_scenario_with_another_roster():
    sim = LimpingSimulation(scenario="p1_ball_alone", seed=0, limp={ME: (0.1, 0.5)})
    for scenario in ("p1_ball_rival", "p1_ball_two_rivals", "p1_ball_alone"):
        sim.reset(scenario, seed=1)
        assert tuple(sim.robots.bias[sim.index[ME]]) == pytest.approx((0.1, 0.5))
        others = [i for rid, i in sim.index.items() if rid != ME]
        assert all(tuple(sim.robots.bias[i]) == (0.0, 0.0) for i in others)


def test_paired_interval_and_sign_test():
    assert t975(1) == pytest.approx(12.706) and t975(30) == pytest.approx(2.042)
    assert t975(31) < t975(30) and t975(1000) == pytest.approx(1.962, abs=1e-3)
    s = mean_ci95([1.0, 2.0, 3.0])
    assert s["mean"] == 2.0 and s["ci95"] == pytest.approx([2.0 - 4.303 / math.sqrt(3), 2.0 + 4.303 / math.sqrt(3)])
    assert mean_ci95([5.0])["ci95"] is None
    assert paired([1.0, 2.0, 4.0], [2.0, 2.0, 7.0])["mean"] == pytest.approx(4.0 / 3.0)
    with pytest.raises(ValueError, match="length"):
        paired([1.0], [1.0, 2.0])
    st = sign_test([0.1, 0.2, 0.0, -0.3, 0.4, 0.5, 0.6, 0.7], tie_s=0.01)
    assert (st["longer"], st["shorter"], st["ties"]) == (6, 1, 1)
    assert st["p_two_sided"] == pytest.approx(2 * (1 + 7) / 2**7)


def test_quick_result_is_complete_and_sane(quick):
    out, r = quick
    assert r["experiment"] == "limp" and r["seed"] == 4 and r["quick"] is True
    cfg = r["config"]
    n, limit = cfg["eval_draws"], cfg["episode_s"]
    # the probe shows the limp, and only on the limping body
    assert r["probe"]["limping"]["heading_change_deg"] == pytest.approx(
        cfg["bias_turn_deg_per_m"] * r["probe"]["limping"]["walked_m"], rel=0.15)
    assert abs(r["probe"]["sound"]["heading_change_deg"]) < 5.0
    # one training set, demonstrated on both bodies
    tl, ts = r["training"]["limping"], r["training"]["sound"]
    assert tl["starts"] == ts["starts"] and tl["demonstrations"] == ts["demonstrations"] == tl["starts"] * cfg["repeats"] > 0
    for t in (tl, ts):
        assert 0 < t["cases_after_vote"] <= t["cases_recorded"]
    assert len(r["evaluation"]["draws"]) == len(r["evaluation"]["noise_seeds"]) == n
    res = r["results"]
    draws = None
    for cond in ("expert", "a", "b", "c"):
        o = res[cond]
        assert o["episodes"] == n == len(o["per_episode"])
        assert o["reached_share"] == pytest.approx(o["reached"] / n)
        # every condition runs the same draws (a paired comparison)
        these = [(e["scenario"], e["seed"]) for e in o["per_episode"]]
        assert draws is None or these == draws
        draws = these
        for e in o["per_episode"]:
            assert (e["time_s"] is None) == (not e["reached"])
            assert e["time_s"] is None or 0.0 < e["time_s"] <= limit + 1e-9
            assert e["path_length_m"] >= 0.0
        cens = o["time_to_ball_censored_s"]
        assert cens["n"] == n and cens["max"] <= limit + 1e-9
        lo, hi = cens["ci95"]
        assert lo <= cens["mean"] <= hi
    for key, (first, second) in (("a_minus_c", ("c", "a")), ("b_minus_a", ("a", "b"))):
        p = res["paired"][key]
        t1 = [e["time_s"] if e["reached"] else limit for e in res[first]["per_episode"]]
        t2 = [e["time_s"] if e["reached"] else limit for e in res[second]["per_episode"]]
        assert p["time_censored_s"]["mean"] == pytest.approx(sum(b - a for a, b in zip(t1, t2)) / n)
        sg = p["time_sign_test"]
        assert sg["longer"] + sg["shorter"] + sg["ties"] == n and 0.0 < sg["p_two_sided"] <= 1.0
        assert -1.0 <= p["reached"]["mean"] <= 1.0
    assert set(r["targets"]) >= {"a_reached_share_within_of_c", "a_time_within_of_c", "b_measurably_worse_than_a"}
    assert r["paper"]["numbers"] == "none given" and len(r["differences"]) >= 4
    png = out / "limp.png"
    assert r["plots"] == [str(png)] and png.read_bytes()[:8] == PNG_MAGIC and png.stat().st_size > 1000
    assert all((out / "casebases" / f"{b}.sqlite").is_file() for b in ("limping", "sound"))
    assert (out / MARKER).read_text().splitlines()[0] == "experiment limp"


def test_the_limping_robot_steers_against_its_limp(quick):
    # the commanded turn per metre is lower (clockwise) on the limping body than on the sound one, same draws
    _, r = quick
    res = r["results"]
    assert res["a"]["commanded_turn_deg_per_m"]["mean"] < res["c"]["commanded_turn_deg_per_m"]["mean"]
    assert res["expert"]["commanded_turn_deg_per_m"]["mean"] < res["c"]["commanded_turn_deg_per_m"]["mean"]


def test_a_foreign_output_folder_is_refused(tmp_path, capsys):
    (tmp_path / "thesis.tex").write_text("mine")
    assert run("--quick", "--out", str(tmp_path)) == 2
    assert "was not made by" in capsys.readouterr().out
    assert [p.name for p in tmp_path.iterdir()] == ["thesis.tex"]


def test_bad_options_are_refused(tmp_path, capsys):
    assert run("--quick", "--seed", "-1", "--out", str(tmp_path / "x")) == 2
    assert "seed" in capsys.readouterr().out
    assert run("--quick", "--eval-draws", "1", "--out", str(tmp_path / "y")) == 2
    assert "--eval-draws" in capsys.readouterr().out and not (tmp_path / "y").exists()


def test_over_seeds_pools_every_draw_paired(tmp_path):
    """--seeds: one run per seed, and the pooled paired statistics are those of all the seeds' draws together."""
    out = tmp_path / "seeds"
    assert run("--quick", "--seeds", "4,5", "--out", str(out)) == 0
    s = json.loads((out / "limp_seeds.json").read_text())
    runs = [json.loads((out / f"seed-{sd}" / "limp.json").read_text()) for sd in (4, 5)]
    assert s["seeds"] == [4, 5] and [r["seed"] for r in runs] == [4, 5]
    pooled = s["pooled"]
    n = sum(r["config"]["eval_draws"] for r in runs)
    for cond in ("a", "b", "c"):
        assert pooled[cond]["episodes"] == n
        assert pooled[cond]["reached"] == sum(r["results"][cond]["reached"] for r in runs)
    for key, (first, second) in (("a_minus_c", ("c", "a")), ("b_minus_a", ("a", "b"))):
        diffs = []
        for r in runs:
            limit = r["config"]["episode_s"]
            t = {c: [e["time_s"] if e["reached"] else limit for e in r["results"][c]["per_episode"]] for c in (first, second)}
            diffs += [b - a for a, b in zip(t[first], t[second])]
        p = pooled["paired"][key]
        assert p["time_censored_s"]["n"] == n and p["time_censored_s"]["mean"] == pytest.approx(sum(diffs) / n)
        sg = p["time_sign_test"]
        for field in ("longer", "shorter", "ties"):  # the pooled sign test counts every seed's draws
            assert sg[field] == sum(r["results"]["paired"][key]["time_sign_test"][field] for r in runs)
        means = [r["results"]["paired"][key]["time_censored_s"]["mean"] for r in runs]
        assert s["over_seed_means"][key]["mean"] == pytest.approx(sum(means) / 2)
    assert set(s["targets"]) >= {"a_reached_share_within_of_c", "a_time_within_of_c", "b_measurably_worse_than_a"}
    png = out / "limp_seeds.png"
    assert s["plots"] == [str(png)] and png.read_bytes()[:8] == PNG_MAGIC
    assert (out / MARKER).read_text().splitlines()[0] == "experiment limp"


def test_bad_seed_lists_are_refused(tmp_path, capsys):
    for bad in ("4", "4,4", "4,x"):
        assert run("--quick", "--seeds", bad, "--out", str(tmp_path / "z")) == 2
        assert "--seeds" in capsys.readouterr().out
    assert not (tmp_path / "z").exists()
