"""Paper 1's experiments (fig10, fig11, growth) run with --quick: structure and sanity of their results.

Fixed values are not asserted (the quick runs are tiny); what is asserted
holds for any correct run: shares are shares, counts add up, a vote never
adds cases, fine discretization refines coarse, plots are written.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from team_runtime.apps import experiments

from conftest import ROOT
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def run(name: str, *argv: str) -> int:
    sub, module = experiments.build_parser(name)
    return module.main(sub.parse_args(list(argv)))


def png_ok(path: str | Path) -> bool:
    p = Path(path)
    return p.is_file() and p.stat().st_size > 1000 and p.read_bytes()[:8] == PNG_MAGIC


def share(v) -> bool:
    return v is not None and 0.0 <= v <= 1.0


@pytest.fixture(scope="module")
def fig10(tmp_path_factory):
    out = tmp_path_factory.mktemp("fig10")
    assert run("fig10", "--quick", "--seed", "3", "--out", str(out)) == 0
    return out, json.loads((out / "fig10.json").read_text())


def test_fig10_quick_result_is_complete_and_sane(fig10):
    out, r = fig10
    assert r["experiment"] == "fig10" and r["seed"] == 3 and r["quick"] is True
    tr = r["training"]
    assert tr["demonstrations"] == tr["starts"] * r["config"]["repeats"] > 0
    assert 0 < tr["cases_after_vote"] <= tr["cases_recorded"]
    for sit in ("trained", "untrained"):
        s = r["results"][sit]
        assert s["situations"] == r["config"]["test_situations"] >= 1
        assert s["runs"] == r["config"]["test_runs"] * s["situations"] == len(s["episodes"])
        assert all(share(v) for v in s["share_below_per_situation"]["0.01"])
        assert s["retrievals"] == sum(e["retrievals"] for e in s["episodes"]) > 0
        below = s["share_below"]
        assert set(below) == {"0.01", "0.03"} and all(share(v) for v in below.values())
        assert below["0.01"] <= below["0.03"]  # a share below a lower level cannot be larger
        assert 0 <= s["reached"] <= s["runs"]
        assert s["distance"]["min"] >= 0.0 and s["distance"]["max"] <= 1.0
        assert s["path_deviation_m"]["n"] == s["runs"] and s["path_deviation_m"]["min"] >= 0.0
        for e in s["episodes"]:
            assert e["time_s"] is None or 0.0 < e["time_s"] <= r["config"]["episode_s"] + 1e-9
    # the untrained start is really away from every trained one
    assert not set(map(str, r["results"]["untrained"]["starts"])) & set(map(str, r["results"]["trained"]["starts"]))
    assert r["paper"]["trained"]["0.01"] == pytest.approx(0.82)
    assert len(r["differences"]) >= 2
    assert all(png_ok(p) for p in r["plots"]) and len(r["plots"]) == 2
    assert (out / "casebase.sqlite").is_file()


def test_fig10_is_reproducible_from_its_seed(fig10, tmp_path):
    _, first = fig10
    assert run("fig10", "--quick", "--seed", "3", "--out", str(tmp_path)) == 0
    again = json.loads((tmp_path / "fig10.json").read_text())
    assert again["training"] == first["training"]
    assert again["results"]["trained"]["share_below"] == first["results"]["trained"]["share_below"]
    assert again["results"]["untrained"]["starts"] == first["results"]["untrained"]["starts"]


def test_fig11_quick_result_is_complete_and_sane(tmp_path):
    assert run("fig11", "--quick", "--seed", "5", "--out", str(tmp_path)) == 0
    r = json.loads((tmp_path / "fig11.json").read_text())
    n = r["config"]["eval_seeds"]
    limit = r["config"]["episode_s"]
    assert r["experiment"] == "fig11" and r["seed"] == 5
    assert len(r["evaluation"]["draws"]) == len(r["evaluation"]["noise_seeds"]) == n
    assert 0 <= r["evaluation"]["draws_with_rival_on_the_path"] <= n
    for phase in ("expert", "before", "after"):
        o = r["results"][phase]
        assert o["episodes"] == n == len(o["per_episode"])
        assert 0 <= o["reached"] <= n and 0 <= o["episodes_with_collision"] <= n
        assert all(isinstance(e["collisions"], int) and e["collisions"] >= 0 for e in o["per_episode"])
        assert o["collisions"]["mean"] == pytest.approx(sum(e["collisions"] for e in o["per_episode"]) / n)
        for e in o["per_episode"]:
            assert (e["time_s"] is None) == (not e["reached"])
            assert e["time_s"] is None or 0.0 < e["time_s"] <= limit + 1e-9
        cens = o["time_to_ball_censored_s"]
        assert cens["n"] == n and cens["max"] <= limit + 1e-9
    # the same draws before and after: a paired comparison
    before = [(e["scenario"], e["seed"]) for e in r["results"]["before"]["per_episode"]]
    assert before == [(e["scenario"], e["seed"]) for e in r["results"]["after"]["per_episode"]]
    lr = r["learning"]
    assert len(lr["episodes"]) == r["config"]["learn_episodes"]
    # credit assignment may forget retained cases again (a collision soon after retrieving them, or an
    # episode that never reached the ball); `retained` counts the own cases the casebase keeps at the end
    c = lr["candidates"]
    assert lr["cases_after"] == r["training"]["cases_before"] + c.get("retained", 0) - c.get("forgotten", 0)
    assert lr["retained"] == c.get("retained", 0) - c.get("forgotten", 0) >= 0
    assert sum(lr["forgotten_by"].values()) == c.get("forgotten", 0)
    et = lr["eta_terms"]
    assert et["frames"] > 0 and sum(b["frames"] for b in et["by_ball_area"]) == et["frames"]
    assert all(share(et[k]) for k in ("smoothness_mean", "safety_mean", "directness_mean", "eta_above_threshold_share"))
    assert all(png_ok(p) for p in r["plots"])
    assert r["results"]["paired_collision_change"]["mean"] == pytest.approx(
        r["results"]["after"]["collisions"]["mean"] - r["results"]["before"]["collisions"]["mean"])


def test_fig11_pools_paired_statistics_over_seeds(tmp_path):
    assert run("fig11", "--quick", "--seeds", "5,6", "--out", str(tmp_path)) == 0
    r = json.loads((tmp_path / "fig11_seeds.json").read_text())["results"]
    assert r["seeds"] == [5, 6] and (tmp_path / "seed_5" / "fig11.json").exists() and (tmp_path / "seed_6" / "fig11.png").exists()
    per = [json.loads((tmp_path / f"seed_{s}" / "fig11.json").read_text())["results"] for s in (5, 6)]
    c = r["collisions_per_episode"]
    assert c["pooled_before"] == sum(sum(e["collisions"] for e in x["before"]["per_episode"]) for x in per)
    assert c["paired_change"]["n"] == 2 and c["paired_change"]["ci95"] is not None
    assert r["reached"]["before"] == [x["before"]["reached"] for x in per]
    assert png_ok(str(tmp_path / "fig11_seeds.png"))
    # the issue's targets, judged again from the seeds' own results (thresholds: experiments.toml [fig11])
    t, runs = r["targets"], [json.loads((tmp_path / f"seed_{s}" / "fig11.json").read_text()) for s in (5, 6)]
    before = sum(sum(e["collisions"] for e in x["before"]["per_episode"]) for x in per)
    after = sum(sum(e["collisions"] for e in x["after"]["per_episode"]) for x in per)
    assert t["collisions_after_at_most_ratio_of_before"] == (before > 0 and after / before <= 0.6)
    assert t["reached_after_not_below_before_every_seed"] == all(x["after"]["reached"] >= x["before"]["reached"] for x in per)
    tb, ta = ([x[ph]["time_to_ball_censored_s"]["mean"] for x in per] for ph in ("before", "after"))
    d = sum(a - b for a, b in zip(ta, tb)) / len(ta)  # the paired mean change
    assert t["time_to_ball_not_longer"] == (d <= 0.0) or abs(d) < 1e-9  # (a tie may round either way)
    shares = [x["after"]["own_experience_retrieval_share"]["mean"] or 0.0 for x in per]
    assert t["own_cases_answering_per_seed"] == [u["learning"]["retained"] >= 2 and sh >= 0.10 for u, sh in zip(runs, shares)]
    assert t["all_met"] == all(t[k] for k in ("collisions_after_at_most_ratio_of_before", "reached_after_not_below_before_every_seed",
                                              "time_to_ball_not_longer", "own_cases_answering_every_seed"))


def test_growth_quick_result_is_complete_and_sane(tmp_path):
    assert run("growth", "--quick", "--seed", "2", "--out", str(tmp_path)) == 0
    r = json.loads((tmp_path / "growth.json").read_text())
    scenes = r["results"]["scenes"]
    assert [s["label"] for s in scenes] == ["ball + 1 rival", "ball + 2 rivals", "ball + 1 rival + 1 mate"]
    for s in scenes:
        assert s["raw_cases"] > 0 and s["held_out_queries"] > 0
        for preset in ("coarse", "fine"):
            c = s[preset]
            assert 0 < c["after_vote"] <= s["raw_cases"]  # the vote only merges
            assert c["after_vote"] + c["removed_by_vote"] == s["raw_cases"]
            g = c["growth"]
            assert [x for x, _ in g] == sorted(x for x, _ in g) and g[-1][0] == s["raw_cases"]
            assert all(b1 <= b2 for (_, b1), (_, b2) in zip(g, g[1:]))  # a casebase never shrinks while recording
            assert all(y <= x for x, y in g) and g[-1][1] == c["after_vote"]
            t = c["timing"]
            assert t["two_stage_us"] > 0 and t["one_stage_us"] > 0 and t["queries"] > 0
            assert share(t["two_stage_finds_global_nearest"])
        # fine halves every class width of coarse: more distinct inputs
        assert s["fine"]["after_vote"] >= s["coarse"]["after_vote"]
        # the Fig. 9 protocol: a fixed set of situations, each demonstrated `repeats` times
        cfg = r["config"]
        assert s["situations"] == len(s["starts"]) == cfg["situations"] and s["episodes"] == cfg["situations"] * cfg["repeats"]
        pl = s["coarse"]["plateau"]
        assert pl["final"] == s["coarse"]["after_vote"] and pl["added_in_tail"] == pl["final"] - pl["cases_at_start_of_tail"] >= 0
        assert pl["added_share"] == pytest.approx(pl["added_in_tail"] / pl["final"])
    tot = r["results"]["total"]
    assert tot["raw_cases"] == sum(s["raw_cases"] for s in scenes)
    assert max(s["coarse"]["after_vote"] for s in scenes) <= tot["coarse"]["after_vote"] <= sum(s["coarse"]["after_vote"] for s in scenes)
    assert r["paper_figures"]["paper_cases_coarse"] == [500, 1600, 3500]
    assert png_ok(r["plots"][0]) and Path(r["table"]).is_file()


def test_fig10_over_seeds_reports_each_seed_and_their_statistics(tmp_path):
    assert run("fig10", "--quick", "--seeds", "3,4", "--out", str(tmp_path)) == 0
    s = json.loads((tmp_path / "fig10_seeds.json").read_text())
    one = [json.loads((tmp_path / f"seed-{k}" / "fig10.json").read_text()) for k in (3, 4)]
    assert s["seeds"] == [3, 4] and [r["seed"] for r in one] == [3, 4]
    assert s["shares"]["trained < 0.01"] == [r["results"]["trained"]["share_below"]["0.01"] for r in one]
    st = s["stats"]["untrained < 0.03"]
    assert st["n"] == 2 and st["mean"] == pytest.approx(sum(s["shares"]["untrained < 0.03"]) / 2)
    assert st["ci95"][0] <= st["mean"] <= st["ci95"][1]
    assert s["reached"]["trained"]["reached"] == sum(r["results"]["trained"]["reached"] for r in one)
    d = s["paired_trained_minus_untrained"]
    want = [a - b for a, b in zip(s["shares"]["trained < 0.01"], s["shares"]["untrained < 0.01"])]
    assert d["mean"] == pytest.approx(sum(want) / 2)
    assert png_ok(s["plots"][0])


@pytest.mark.parametrize("bad", ["3", "3,3", "3,x", "-1,2"])
def test_bad_seed_lists_are_refused_with_a_message(bad, tmp_path, capsys):
    assert run("growth", "--quick", f"--seeds={bad}", "--out", str(tmp_path)) == 2
    assert "--seeds" in capsys.readouterr().out


@pytest.mark.parametrize("name", ["fig10", "fig11", "growth"])
def test_bad_seed_is_refused_with_a_message(name, tmp_path, capsys):
    assert run(name, "--quick", "--seed", "-1", "--out", str(tmp_path)) == 2
    assert "seed" in capsys.readouterr().out


def test_a_missing_config_file_is_named(tmp_path, capsys):
    assert run("fig10", "--quick", "--config", str(tmp_path / "nope.toml"), "--out", str(tmp_path)) == 2
    assert "nope.toml" in capsys.readouterr().out


def test_the_dispatcher_imports_no_experiment_and_experiments_do_not_import_torch():
    # 'team-runtime experiment --help' stays instant; torch is only for the NAO's neural path
    code = (
        "import sys\n"
        "import team_runtime.apps.experiments\n"
        "first = sorted(n for n in sys.modules if n.split('.')[0] in ('field_server', 'robot_agent', 'torch', 'matplotlib', 'zenoh'))\n"
        "import team_runtime.apps.experiments.fig10, team_runtime.apps.experiments.fig11, team_runtime.apps.experiments.growth\n"
        "heavy = sorted(n for n in sys.modules if n.split('.')[0] in ('torch', 'zenoh'))\n"
        "print(','.join(first)); print(','.join(heavy))\n"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert res.returncode == 0, res.stderr
    first, heavy = res.stdout.splitlines()
    assert first == "", f"the dispatcher imported: {first}"
    assert heavy == "", f"an experiment imported: {heavy}"


def test_dispatcher_lists_and_builds_these_experiments():
    for name in ("fig10", "fig11", "growth"):
        assert name in experiments.EXPERIMENTS
        sub, module = experiments.build_parser(name)
        ns = sub.parse_args(["--quick"])
        assert ns.quick and ns.out == f"results/{name}" and isinstance(ns.seed, int)
        assert callable(module.main)
    p = argparse.ArgumentParser()
    experiments.add_arguments(p)
    ns = p.parse_args(["fig10", "--quick"])
    assert ns.name == "fig10" and ns.rest == ["--quick"]


def test_blocking_corridor_separates_fig9_from_fig11_starts():
    from team_runtime.apps.experiments.common import Start, blocks_path

    me = ("blue", 1)
    base = {"scenario": "x", "seed": 0, "ball": (1.0, 0.0), "heads": {}}
    on_path = Start(poses={me: (-1.0, 0.0, 0.0), ("red", 1): (0.6, 0.1, math.pi)}, **base)
    beside = Start(poses={me: (-1.0, 0.0, 0.0), ("red", 1): (0.6, 0.6, math.pi)}, **base)
    beyond = Start(poses={me: (-1.0, 0.0, 0.0), ("red", 1): (1.5, 0.0, math.pi)}, **base)
    behind_me = Start(poses={me: (-1.0, 0.0, 0.0), ("red", 1): (-1.6, 0.0, 0.0)}, **base)
    assert blocks_path(on_path, me, 0.35)
    assert not blocks_path(beside, me, 0.35) and blocks_path(beside, me, 0.7)
    assert not blocks_path(beyond, me, 0.35) and not blocks_path(behind_me, me, 0.35)
