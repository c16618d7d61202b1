"""The golden seeded lockstep run (tests/golden_run.py) replays bit-exactly.

Every command of the demonstration, the 3 v 3 (blue learning, red the
scripted expert, team-world messages delivered at tick k -> k + 1) and the
demo-like learning episode, and the field truth of every tick, must equal the
recorded ones: optimizations of the brain must not change behaviour.  An
intended behaviour change regenerates the file (``python tests/golden_run.py
--write``) in its own commit.
"""

from __future__ import annotations

import golden_run


def test_golden_run_replays_identically():
    golden = golden_run.load()
    now = golden_run.canonical(golden_run.run())
    diff = golden_run.first_difference(golden, now)
    assert diff is None, f"the golden run changed at {diff} (intended? regenerate: python tests/golden_run.py --write)"


def test_golden_run_covers_the_brain():
    """The recording exercises what it guards: retrievals (every learner retrieves; only modules with their objects in
    view do, so the team averages at least one a tick), learning, the expert, kicks, mates' messages."""
    g = golden_run.load()
    assert len(g["match"]["frames"]) == golden_run.MATCH_TICKS and len(g["demo"]["frames"]) == golden_run.DEMO_TICKS
    assert all(len(f["commands"]) == 6 for f in g["match"]["frames"])
    blue = [b for k, b in g["match"]["brains"].items() if k.startswith("blue")]
    assert all(b["retrievals"] > 0 and b["counts"]["mate_messages"] > 0 for b in blue)
    assert sum(b["retrievals"] for b in blue) >= golden_run.MATCH_TICKS
    assert sum(sum(b["candidates"].values()) for b in blue) > 0
    assert any(k.startswith("kicks.") for b in blue for k in b["counts"])
    assert g["demonstration"]["recorded"] > g["demonstration"]["after_vote"] > 0
    assert g["demo"]["brains"]["blue/1"]["retrievals"] >= golden_run.DEMO_TICKS


def test_first_difference_names_the_place():
    assert golden_run.first_difference({"a": [1.0, 2.0]}, {"a": [1.0, 2.0000000000000004]}) == "/a/1: 2.0 != 2.0000000000000004"
    assert golden_run.first_difference([1, 2], [1, 2]) is None
