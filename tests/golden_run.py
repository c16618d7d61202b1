"""A golden seeded lockstep run: field truth and every command, recorded exactly.

Optimizations of the agent's brain must not change what it does.  This
script drives :class:`field_server.sim.FieldSimulation` and
:class:`robot_agent.brain.AiboBrain` in process, one control tick at a time,
the way the agent processes do in lockstep (no Zenoh):

* every perception and every team-world message goes through the codec
  (encode, then decode), as it would on the bus;
* a mate's team-world message of tick k (published every
  :data:`robot_agent.process.TEAM_WORLD_EVERY` ticks, before the command) and
  a referee collision of tick k are handed to the brain just before its step
  on tick k + 1, in the order (tick, team, number) resp. the field's order;
* all six commands of a tick are applied together (``sim.step``).

Three parts, all from one seed:

``demonstration``
    the scripted expert demonstrates a few Fig. 9 starts (``demonstrate``
    mode, cases recorded at 4 Hz and majority-voted, §4.1) into a small
    seek-ball casebase;
``match``
    the 3 v 3 on the four-legged field from kick-off, already playing
    (``match_3v3_playing``): blue learns (``learn`` mode, each robot on its
    own copy of the casebase), red is the scripted expert;
``demo``
    a demo-like episode: one learner (``learn`` mode) on ``p1_ball_rival``.

Each tick stores the field truth and every command; floats are JSON
numbers written by ``repr``, which round-trips every double exactly, so the
comparison is bit-exact.  The brains' counters at the end are stored too.

Run ``python tests/golden_run.py --write`` from the checkout root to
regenerate ``tests/data/golden_run.json.gz`` after an *intended* behaviour
change (a separate commit saying why); without ``--write`` it compares and
prints the first difference.  ``tests/test_golden_run.py`` replays it.
"""

from __future__ import annotations

import argparse
import gzip
import json
import shutil
import sys
import tempfile
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:  # run as a script from anywhere: this checkout's packages first
    sys.path.insert(0, str(ROOT))

import msgspec  # noqa: E402
import numpy as np  # noqa: E402

GOLDEN = ROOT / "tests" / "data" / "golden_run.json.gz"
SEED = 20170213  #: the one seed of the whole run (paper 1's online date)
MATCH_TICKS = 300  #: 10 simulated seconds at 30 Hz
DEMO_TICKS = 300
TRAIN_SITUATIONS = [["p1_ball_alone", 1], ["p1_ball_rival", 2], ["p1_ball_two_rivals", 1]]
TRAIN_MAX_S = 8.0  #: each demonstration ends at the ball or after this many simulated seconds
REACH_M = 0.28  #: the learner has reached the ball within this distance, m (experiments.toml)
CORRIDOR_M = 0.35  #: a training start with a robot this close to the straight path is skipped (experiments.toml)
LEARNER = ("blue", 1)


def _b(obj: Any) -> Any:
    """A message as plain lists and numbers (messages are array-like Structs: their fields in order)."""
    return msgspec.to_builtins(obj)


def _truth(sim) -> dict[str, Any]:
    """The field truth as its message's field list (Truth is an array-like Struct: tick, sim_time, robots, ball, score, state)."""
    return _b(sim.truth())


def demonstrate(folder: Path, rng: np.random.Generator) -> tuple[Path, dict[str, Any]]:
    """The small seek-ball casebase, demonstrated by the scripted expert; the episodes' commands."""
    from team_runtime.apps.experiments.common import make_brain, make_sim, run_episode, training_starts
    from robot_agent.cbr import Casebase

    db = folder / "seed.sqlite"
    sim = make_sim("p1_ball_rival", 0)
    starts, _ = training_starts(sim, TRAIN_SITUATIONS, rng, LEARNER, CORRIDOR_M)
    brain = make_brain("demonstrate", db, LEARNER)
    episodes = []
    try:
        for st in starts:
            cmds: list[Any] = []
            ep = run_episode(sim, brain, st, int(rng.integers(0, 2**31 - 1)), learner=LEARNER, reach_m=REACH_M,
                             max_s=TRAIN_MAX_S, observer=lambda _b_, c: cmds.append(_b(c)))
            episodes.append({"start": st.to_dict(), "summary": ep.summary(), "path": ep.path, "commands": cmds})
        recorded = brain.recorded
    finally:
        brain.close()
    cb = Casebase.open(db, "seek_ball")
    try:
        after = len(cb)
    finally:
        cb.close()
    return db, {"episodes": episodes, "recorded": recorded, "after_vote": after}


def match(folder: Path, db: Path, seed: int, ticks: int = MATCH_TICKS) -> dict[str, Any]:
    """The 3 v 3 in lockstep: blue learns on copies of ``db``, red is the scripted expert."""
    from field_server.sim import FieldSimulation
    from robot_agent.brain import AiboBrain
    from team_runtime.apps.experiments.common import lockstep, scenario_path
    from team_runtime.specs import load_pitch, load_robot

    sim = FieldSimulation(scenario=scenario_path("match_3v3_playing"), seed=seed)
    robot, pitch = load_robot("aibo-ers7"), load_pitch("four-legged")
    brains = {}
    for team, n in sim.ids:
        if team == "blue":
            cb = folder / f"blue{n}.sqlite"
            shutil.copy(db, cb)
            brains[(team, n)] = AiboBrain(robot, pitch, team, n, mode="learn", casebase=str(cb))
        else:
            brains[(team, n)] = AiboBrain(robot, pitch, team, n, mode="expert")
    sim.events()  # the reset's scenario event: the brains start fresh anyway
    frames = []

    def record(sim, cmds) -> None:
        frames.append({"truth": _truth(sim), "commands": [_b(cmds[rid]) for rid in sim.ids]})

    try:
        lockstep(sim, brains, ticks, on_tick=record)
        counts = {f"{t}/{n}": _counts(b) for (t, n), b in brains.items()}
    finally:
        for b in brains.values():
            b.close()
    return {"frames": frames, "brains": counts}


def _counts(brain) -> dict[str, Any]:
    s = brain.stats()
    return {k: s[k] for k in ("counts", "casebase_sizes", "retrievals", "retained_own_experience", "candidates") if k in s}


def demo(folder: Path, db: Path, seed: int, ticks: int = DEMO_TICKS) -> dict[str, Any]:
    """One learner on p1_ball_rival for ``ticks`` ticks (the others stand), as the demo's learning phase."""
    from team_runtime import codec
    from team_runtime.apps.experiments.common import draw_start, make_brain, make_sim, place_start, scenario_path
    from team_runtime.messages import Perception

    cb = folder / "demo.sqlite"
    shutil.copy(db, cb)
    sim = make_sim("p1_ball_rival", 0)
    start = draw_start(sim, scenario_path("p1_ball_rival"), seed)
    place_start(sim, start, seed + 1)
    brain = make_brain("learn", cb, LEARNER)
    frames = []
    try:
        brain.reset()
        name = f"{LEARNER[0]}/{LEARNER[1]}"
        for _ in range(ticks):
            p = codec.decode(codec.encode(sim.perceptions()[LEARNER]), Perception)
            cmd = brain.step(p, sim.state)
            frames.append({"truth": _truth(sim), "commands": [_b(cmd)]})
            sim.step({LEARNER: cmd})
            for e in sim.events():
                if e.kind == "collision" and name in e.detail.split():
                    brain.collided(e.sim_time)
        counts = _counts(brain)
    finally:
        brain.close()
    return {"start": start.to_dict(), "frames": frames, "brains": {name: counts}}


def run() -> dict[str, Any]:
    """The whole golden run (about 10 s)."""
    rng = np.random.default_rng(SEED)
    with tempfile.TemporaryDirectory(prefix="golden-") as tmp:
        folder = Path(tmp)
        db, demo_part = demonstrate(folder, rng)
        match_seed, demo_seed = (int(s) for s in rng.integers(0, 2**31 - 1, size=2))
        return {
            "seed": SEED,
            "demonstration": demo_part,
            "match": match(folder, db, match_seed),
            "demo": demo(folder, db, demo_seed),
        }


def canonical(obj: Any) -> Any:
    """``obj`` as JSON would give it back (tuples as lists, string keys)."""
    return json.loads(json.dumps(obj))


def load() -> dict[str, Any]:
    with gzip.open(GOLDEN, "rt") as f:
        return json.load(f)


def write(obj: dict[str, Any]) -> None:
    GOLDEN.parent.mkdir(parents=True, exist_ok=True)
    with gzip.GzipFile(GOLDEN, "wb", mtime=0) as f:
        f.write((json.dumps(obj, separators=(",", ":")) + "\n").encode())


def first_difference(a: Any, b: Any, path: str = "") -> str | None:
    """Where two JSON trees first differ (``path: golden != now``), None when equal."""
    if type(a) is not type(b):
        return f"{path or '/'}: {a!r:.200} != {b!r:.200}"
    if isinstance(a, dict):
        for k in sorted(set(a) | set(b)):
            if k not in a or k not in b:
                return f"{path}/{k}: {'missing' if k not in a else a[k]!r:.200} != {'missing' if k not in b else b[k]!r:.200}"
            d = first_difference(a[k], b[k], f"{path}/{k}")
            if d:
                return d
        return None
    if isinstance(a, list):
        for i, (x, y) in enumerate(zip(a, b)):
            d = first_difference(x, y, f"{path}/{i}")
            if d:
                return d
        if len(a) != len(b):
            return f"{path}: length {len(a)} != {len(b)}"
        return None
    return None if a == b else f"{path}: {a!r} != {b!r}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true", help=f"regenerate {GOLDEN.relative_to(ROOT)}")
    args = ap.parse_args(argv)
    now = canonical(run())
    if args.write:
        write(now)
        print(f"wrote {GOLDEN.relative_to(ROOT)} ({GOLDEN.stat().st_size} bytes)")
        return 0
    d = first_difference(load(), now)
    print("identical" if d is None else f"differs at {d}")
    return 0 if d is None else 1


if __name__ == "__main__":
    raise SystemExit(main())
