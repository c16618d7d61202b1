"""Shared parts of paper 1's experiments: configuration, episodes, training, plots, output.

Every experiment drives :class:`field_server.sim.FieldSimulation` and the
agent's :class:`robot_agent.brain.AiboBrain` in process, one control tick
(camera frame, 30 Hz) at a time, exactly as the agent process would but
without Zenoh.  ``field_server`` and ``robot_agent`` are imported inside the
functions only (``team_runtime`` must not import them at module level).

Seeds: an experiment's ``--seed`` seeds one ``numpy.random.Generator``
(:func:`seed_stream`) from which every episode's simulation seed is drawn,
so a run is reproducible from that one number.
"""

from __future__ import annotations

import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np

from field_server.sim import FieldSimulation
from robot_agent.brain import AiboBrain
from robot_agent.cbr import Casebase
from team_runtime import config as _config
from team_runtime.specs import load_pitch, load_robot

from .schemas import ExperimentsFile

SCENARIO_DIR = Path(__file__).resolve().parent / "scenarios"
SEED_SPAN = 2**31 - 1  #: simulation seeds are drawn from [0, SEED_SPAN)


class ExperimentError(_config.ConfigError):
    """An experiment cannot run with these options (names what is wrong)."""


# ------------------------------------------------------------------ configuration


def load_config(section: str, path: str | Path | None = None) -> dict[str, Any]:
    """``[common]`` merged with ``[section]`` of ``experiments.toml`` (or ``path``)."""
    if path is None:
        data, source = _config.read_resource("team_runtime.apps.experiments", "experiments.toml", error=ExperimentError)
    else:
        data, source = _config.read(Path(path), error=ExperimentError)
    _config.check(data, ExperimentsFile, source, error=ExperimentError)
    if section not in data:
        raise ExperimentError(f"{source}: no [{section}] section")
    out = dict(data.get("common", {}))
    out.update(data[section])
    out["_source"] = source
    return out


def pick(cfg: dict[str, Any], key: str, quick: bool) -> Any:
    """``cfg["quick_<key>"]`` in quick mode when present, else ``cfg[key]``."""
    if quick and f"quick_{key}" in cfg:
        return cfg[f"quick_{key}"]
    if key not in cfg:
        raise ExperimentError(f"{cfg.get('_source', 'experiments.toml')}: missing key {key!r}")
    return cfg[key]


def scenario_path(name: str) -> str:
    """A scenario of ``team_runtime/apps/experiments/scenarios`` by name, else the name itself (a field_server scenario or a path)."""
    p = SCENARIO_DIR / f"{name}.toml"
    return str(p) if p.is_file() else name


def parse_rid(text: str) -> tuple[str, int]:
    team, _, num = text.partition("/")
    if team not in ("blue", "red") or not num.isdigit():
        raise ExperimentError(f"robot id {text!r} is not TEAM/N")
    return team, int(num)


def seed_stream(seed: int) -> np.random.Generator:
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ExperimentError(f"--seed must be a non-negative integer, got {seed!r}")
    return np.random.default_rng(seed)


def draw_seeds(rng: np.random.Generator, n: int) -> list[int]:
    return [int(s) for s in rng.integers(0, SEED_SPAN, size=n)]


def add_common_arguments(p, name: str, default_seed: int) -> None:
    p.add_argument("--seed", type=int, default=default_seed, help=f"seed of the whole run (default {default_seed})")
    p.add_argument("--out", default=f"results/{name}", help=f"results folder (default results/{name})")
    p.add_argument("--quick", action="store_true", help="a short run for the test suite (well under a minute)")
    p.add_argument("--config", default=None, help="experiment constants TOML (default: team_runtime/apps/experiments/experiments.toml)")


# ------------------------------------------------------------------ progress and output


class Progress:
    """Progress lines on stdout, each with the wall time since the start."""

    def __init__(self, name: str, stream: Any = None):
        self.name, self.stream = name, stream or sys.stdout
        self.t0 = time.monotonic()

    @property
    def elapsed(self) -> float:
        return time.monotonic() - self.t0

    def __call__(self, msg: str) -> None:
        print(f"[{self.name} {self.elapsed:6.1f} s] {msg}", file=self.stream, flush=True)


def write_json(path: Path, obj: Any) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(obj, indent=2, default=_json_default) + "\n")
    return path


def _json_default(o: Any) -> Any:
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.floating,)):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serializable: {type(o).__name__}")


def table(rows: Sequence[Sequence[Any]], header: Sequence[str]) -> str:
    cells = [[str(h) for h in header]] + [[_cell(v) for v in r] for r in rows]
    w = [max(len(r[i]) for r in cells) for i in range(len(header))]
    lines = ["  ".join(c.ljust(w[i]) for i, c in enumerate(r)) for r in cells]
    lines.insert(1, "  ".join("-" * x for x in w))
    return "\n".join(lines)


def _cell(v: Any) -> str:
    if v is None:
        return "n/a"
    if isinstance(v, float):
        return f"{v:.3g}" if abs(v) < 1000 else f"{v:,.0f}"
    if isinstance(v, int) and not isinstance(v, bool):
        return f"{v:,}"
    return str(v)


def stats_of(values: Iterable[float]) -> dict[str, Any]:
    """Mean, standard deviation, median, min, max and count (None when empty)."""
    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], dtype=float)
    if not len(v):
        return {"n": 0, "mean": None, "std": None, "median": None, "min": None, "max": None}
    return {"n": int(len(v)), "mean": float(v.mean()), "std": float(v.std(ddof=1)) if len(v) > 1 else 0.0,
            "median": float(np.median(v)), "min": float(v.min()), "max": float(v.max())}


#: two-sided 95 % quantiles of Student's t for 1-30 degrees of freedom (standard tables)
_T975 = (12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160, 2.145, 2.131,
         2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042)


def t975(df: int) -> float:
    """The 97.5 % quantile of Student's t with ``df`` degrees of freedom (table to 30, Cornish-Fisher beyond)."""
    if df < 1:
        raise ValueError(f"degrees of freedom must be >= 1, got {df}")
    if df <= len(_T975):
        return _T975[df - 1]
    z = 1.959964
    return z + (z**3 + z) / (4 * df) + (5 * z**5 + 16 * z**3 + 3 * z) / (96 * df**2)


def mean_ci95(values: Iterable[float]) -> dict[str, Any]:
    """Mean with its two-sided 95 % t interval (``ci95`` is None below two values), plus :func:`stats_of`."""
    v = [float(x) for x in values if x is not None and math.isfinite(x)]
    out = stats_of(v)
    out["ci95"] = None
    if len(v) >= 2:
        half = t975(len(v) - 1) * out["std"] / math.sqrt(len(v))
        out["ci95"] = [out["mean"] - half, out["mean"] + half]
    return out


def paired(first: Sequence[float], second: Sequence[float]) -> dict[str, Any]:
    """Paired differences ``second - first`` (same draws, same noise seeds): :func:`mean_ci95` of them."""
    if len(first) != len(second):
        raise ValueError(f"paired samples differ in length: {len(first)} and {len(second)}")
    return mean_ci95(b - a for a, b in zip(first, second))


def ci_text(stats: dict[str, Any], scale: float = 1.0, fmt: str = "{:.0f}") -> str:
    """``mean [lo, hi]`` of a :func:`mean_ci95` result (times ``scale``); ``mean`` alone below two values."""
    if not stats.get("n"):
        return "n/a"
    m = fmt.format(stats["mean"] * scale)
    if stats.get("ci95") is None:
        return m
    lo, hi = (fmt.format(v * scale) for v in stats["ci95"])
    return f"{m} [{lo}, {hi}]"


def seed_runs(main, args, seeds: Sequence[int], result_name: str) -> list[dict[str, Any]] | int:
    """Run an experiment's ``main`` once per seed into ``<out>/seed-<s>/``; their JSON results, or the first failing exit code."""
    out = Path(args.out)
    runs = []
    for sd in seeds:
        one = type(args)(**{**vars(args), "seed": int(sd), "seeds": None, "out": str(out / f"seed-{sd}")})
        rc = main(one)
        if rc:
            return rc
        runs.append(json.loads((out / f"seed-{sd}" / result_name).read_text()))
    return runs


def parse_seeds(text: str | None) -> list[int] | None:
    """``--seeds 10,1,2`` -> [10, 1, 2] (None when not given); a clear error for anything else."""
    if text is None:
        return None
    try:
        seeds = [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise ExperimentError(f"--seeds must be comma-separated non-negative integers, got {text!r}") from None
    if len(seeds) < 2 or any(x < 0 for x in seeds) or len(set(seeds)) != len(seeds):
        raise ExperimentError(f"--seeds needs at least two distinct non-negative seeds, got {text!r}")
    return seeds


# ------------------------------------------------------------------ simulation helpers


@dataclass(frozen=True)
class Start:
    """A start to replay exactly: ball, robot poses and head angles (truth at tick 0)."""

    scenario: str
    seed: int
    ball: tuple[float, float]
    poses: dict[tuple[str, int], tuple[float, float, float]]
    heads: dict[tuple[str, int], tuple[float, float]]

    def to_dict(self) -> dict[str, Any]:
        return {"scenario": self.scenario, "seed": self.seed, "ball": list(self.ball),
                "robots": {f"{t}/{n}": list(p) for (t, n), p in self.poses.items()}}


def draw_start(sim, scenario: str, seed: int) -> Start:
    """Reset ``sim`` to a draw of ``scenario`` with ``seed`` and capture it."""
    sim.reset(scenario, seed=seed)
    t = sim.truth()
    poses = {(r.team, r.number): (r.pose.x, r.pose.y, r.pose.theta) for r in t.robots}
    heads = {(r.team, r.number): (r.head_pan, r.head_nod) for r in t.robots}
    return Start(scenario, seed, (t.ball_x, t.ball_y), poses, heads)


def place_start(sim, start: Start, noise_seed: int) -> None:
    """Reset ``sim`` with ``noise_seed`` (walk, sensor and camera noise) and place ``start`` exactly."""
    sim.reset(start.scenario, seed=noise_seed)
    sim.place(ball=start.ball, robots=start.poses, heads=start.heads)
    sim.events()  # the reset's scenario event is not part of the episode


def blocks_path(start: Start, learner: tuple[str, int], corridor_m: float) -> bool:
    """Whether a robot stands on the learner's straight path to the ball (a Fig. 11 situation)."""
    x0, y0, _ = start.poses[learner]
    bx, by = start.ball
    ux, uy = bx - x0, by - y0
    L2 = ux * ux + uy * uy
    if L2 <= 0.0:
        return False
    for rid, (x, y, _) in start.poses.items():
        if rid == learner:
            continue
        px, py = x - x0, y - y0
        f = (px * ux + py * uy) / L2
        lateral = abs(px * uy - py * ux) / math.sqrt(L2)
        if 0.0 < f < 1.0 and lateral < corridor_m:
            return True
    return False


@dataclass
class Episode:
    """One episode of the learner: its true path, retrievals, collisions, outcome."""

    scenario: str
    seed: int
    mode: str
    reached: bool = False
    time_s: float | None = None
    collisions: int = 0
    path: list[tuple[float, float]] = field(default_factory=list)
    ball: tuple[float, float] = (0.0, 0.0)
    others: list[tuple[str, float, float]] = field(default_factory=list)
    distances: list[float] = field(default_factory=list)  #: seek-ball retrieval distance of each frame it was active
    case_ids: list[int] = field(default_factory=list)  #: the retrieved seek-ball case of those frames
    frames: int = 0
    search_frames: int = 0

    def summary(self) -> dict[str, Any]:
        return {"scenario": self.scenario, "seed": self.seed, "mode": self.mode, "reached": self.reached,
                "time_s": self.time_s, "collisions": self.collisions, "frames": self.frames,
                "retrievals": len(self.distances), "search_frames": self.search_frames}


def learner_distance(truth, learner: tuple[str, int]) -> tuple[float, tuple[float, float]]:
    r = next(x for x in truth.robots if (x.team, x.number) == learner)
    return math.hypot(r.pose.x - truth.ball_x, r.pose.y - truth.ball_y), (r.pose.x, r.pose.y)


def run_episode(sim, brain, start: Start, noise_seed: int, *, learner: tuple[str, int], reach_m: float,
                max_s: float, mode: str = "", observer=None) -> Episode:
    """Play one episode from ``start`` until the ball is reached or ``max_s`` simulated seconds.

    Collision events of the referee that name the learner are counted and
    passed to the brain (``brain.collided``), as the agent process does; at
    the end the brain's learners judge the episode (``brain.end_episode``).
    ``observer(brain, command)``, if given, is called after every brain step.
    """
    place_start(sim, start, noise_seed)
    brain.reset()
    name = f"{learner[0]}/{learner[1]}"
    t0 = sim.truth()
    ep = Episode(start.scenario, start.seed, mode or brain.mode, ball=start.ball,
                 others=[(r.team, r.pose.x, r.pose.y) for r in t0.robots if (r.team, r.number) != learner])
    d, xy = learner_distance(t0, learner)
    ep.path.append(xy)
    ticks = int(math.ceil(max_s * sim.frame_rate))
    for _ in range(ticks):
        p = sim.perceptions()[learner]
        cmd = brain.step(p, sim.state)
        if observer is not None:
            observer(brain, cmd)
        dec = getattr(brain, "last_decision", None)
        if brain.mode in ("learn", "play") and dec is not None and dec.lower:
            seek = dec.lower[0]
            if seek.active and seek.retrieval is not None:
                ep.distances.append(float(seek.retrieval.distance))
                ep.case_ids.append(int(seek.retrieval.case_id))
            if not seek.active:
                ep.search_frames += 1
        sim.step({learner: cmd})
        ep.frames += 1
        for e in sim.events():
            if e.kind == "collision" and name in e.detail.split():
                ep.collisions += 1
                brain.collided(e.sim_time)
        d, xy = learner_distance(sim.truth(), learner)
        ep.path.append(xy)
        if d <= reach_m:
            ep.reached, ep.time_s = True, sim.sim_time
            break
    if hasattr(brain, "end_episode"):  # a learner judges the episode now, not when the next one starts
        brain.end_episode()
    return ep


def lockstep(sim, brains: dict, ticks: int, *, on_tick=None) -> None:
    """Step ``sim`` and every brain ``ticks`` ticks in lockstep, as the agent processes do over the bus.

    ``brains`` maps robot ids of ``sim`` to brains (robots without one get no
    command).  As in :mod:`robot_agent.process`: each perception and each
    team-world message goes through the codec; a team-world message is
    published every ``TEAM_WORLD_EVERY`` ticks before the command, and a
    mate's message and a referee collision of tick k are handed to the brain
    just before its step on tick k + 1, in the order (tick, team, number)
    resp. the field's.  ``on_tick(sim, commands)`` is called before each
    ``sim.step``.
    """
    from robot_agent.process import TEAM_WORLD_EVERY
    from team_runtime import codec
    from team_runtime.messages import Perception, TeamWorld

    inbox: dict = {rid: [] for rid in brains}
    collisions: dict = {rid: [] for rid in brains}
    names = {rid: f"{rid[0]}/{rid[1]}" for rid in brains}
    for _ in range(ticks):
        perc = sim.perceptions()
        cmds = {}
        out = []
        for rid in sim.ids:
            brain = brains.get(rid)
            if brain is None:
                continue
            p = codec.decode(codec.encode(perc[rid]), Perception)
            for m in sorted(inbox[rid], key=lambda m: (m.tick, m.team, m.number)):
                brain.receive(m)
            inbox[rid].clear()
            for t in collisions[rid]:
                brain.collided(t)
            collisions[rid].clear()
            cmd = brain.step(p, sim.state)
            if p.tick % TEAM_WORLD_EVERY == 0:
                tw = brain.team_world(p.tick)
                if tw is not None:
                    out.append(codec.decode(codec.encode(tw), TeamWorld))
            cmds[rid] = cmd
        for tw in out:  # seen by the mates on the next tick
            for rid in brains:
                if rid[0] == tw.team and rid[1] != tw.number:
                    inbox[rid].append(tw)
        if on_tick is not None:
            on_tick(sim, cmds)
        sim.step(cmds)
        for e in sim.events():
            if e.kind == "collision":
                who = e.detail.split()
                for rid, name in names.items():
                    if name in who:
                        collisions[rid].append(e.sim_time)


def make_brain(mode: str, casebase: str | Path | None, learner: tuple[str, int] = ("blue", 1), *, adaptation: bool = True,
               demonstrator: Any = None):
    """The learner's Aibo brain; ``demonstrator``: who drives in demonstrate mode (default the scripted expert)."""
    return AiboBrain(load_robot("aibo-ers7"), load_pitch("four-legged"), learner[0], learner[1], mode=mode,
                     casebase=str(casebase) if casebase is not None else None, adaptation=adaptation, demonstrator=demonstrator)


def make_sim(scenario: str, seed: int):

    return FieldSimulation(scenario=scenario, seed=seed)


@dataclass
class Training:
    """What :func:`train_by_demonstration` did."""

    starts: list[Start]
    episodes: list[Episode]
    recorded: int
    after_vote: int
    skipped_blocking: int


def training_starts(sim, situations: Sequence[Sequence[Any]], rng: np.random.Generator, learner: tuple[str, int],
                    corridor_m: float) -> tuple[list[Start], int]:
    """Draw the Fig. 9 training starts: ``[[scenario, count], ...]``, never a robot on the straight path."""
    starts: list[Start] = []
    skipped = 0
    for entry in situations:
        scenario, count = str(entry[0]), int(entry[1])
        got = 0
        while got < count:
            st = draw_start(sim, scenario_path(scenario), draw_seeds(rng, 1)[0])
            if blocks_path(st, learner, corridor_m):
                skipped += 1
                continue
            starts.append(st)
            got += 1
    return starts, skipped


def train_by_demonstration(casebase: Path, sim, starts: Sequence[Start], repeats: int, rng: np.random.Generator, *,
                           learner: tuple[str, int], reach_m: float, max_s: float, progress: Progress,
                           demonstrator: Any = None) -> Training:
    """Demonstrate every start ``repeats`` times with the scripted expert (or ``demonstrator``) (§4.2), then vote (§4.1)."""
    brain = make_brain("demonstrate", casebase, learner, demonstrator=demonstrator)
    episodes: list[Episode] = []
    try:
        total = len(starts) * repeats
        k = 0
        for st in starts:
            for _ in range(repeats):
                ep = run_episode(sim, brain, st, draw_seeds(rng, 1)[0], learner=learner, reach_m=reach_m, max_s=max_s)
                episodes.append(ep)
                k += 1
                if k == total or k % max(1, total // 8) == 0:
                    progress(f"demonstration {k}/{total}: {brain.recorded} cases recorded at 4 Hz")
        recorded = brain.recorded
    finally:
        brain.close()  # majority vote into the casebase

    cb = Casebase.open(casebase, "seek_ball")
    try:
        after = len(cb)
    finally:
        cb.close()
    return Training(list(starts), episodes, recorded, after, 0)


# ------------------------------------------------------------------ plots


PITCH_HALF = (2.7, 2.0)  #: four-legged field half length and width, m (team_runtime/config/pitches/four-legged.toml)


def pitch_axes(ax, half: tuple[float, float] = PITCH_HALF) -> None:
    hx, hy = half
    ax.plot([-hx, hx, hx, -hx, -hx], [-hy, -hy, hy, hy, -hy], color="0.6", lw=1)
    ax.axvline(0.0, color="0.85", lw=0.8)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def draw_scene(ax, start: Start, learner: tuple[str, int]) -> None:
    ax.plot(*start.ball, "o", color="deeppink", ms=9, label="ball", zorder=5)
    for rid, (x, y, th) in start.poses.items():
        if rid == learner:
            ax.plot(x, y, "o", color="tab:blue", ms=6, label="start", zorder=5)
            continue
        rival = rid[0] != learner[0]
        ax.plot(x, y, "s", color="k" if rival else "tab:cyan", ms=11, label="rival" if rival else "mate", zorder=4)
        ax.arrow(x, y, 0.2 * math.cos(th), 0.2 * math.sin(th), color="0.3", width=0.005, head_width=0.05)


def zoom(ax, paths: Iterable[Sequence[tuple[float, float]]], start: Start, margin: float = 0.4) -> None:
    pts = [p for path in paths for p in path] + [start.ball] + [(x, y) for x, y, _ in start.poses.values()]
    xs, ys = [p[0] for p in pts], [p[1] for p in pts]
    ax.set_xlim(min(xs) - margin, max(xs) + margin)
    ax.set_ylim(min(ys) - margin, max(ys) + margin)


def legend_unique(ax, **kw) -> None:
    h, lab = ax.get_legend_handles_labels()
    uniq = dict(zip(lab, h))
    ax.legend(uniq.values(), uniq.keys(), **kw)


PLOT_DPI = 110  #: resolution of every PNG the experiments and the demo write


def pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig: Any, path: Path, rect: tuple[float, float, float, float] | None = None) -> Path:
    """Lay out, write as PNG and close a matplotlib figure; returns ``path``."""
    fig.tight_layout(**({"rect": rect} if rect else {}))
    fig.savefig(path, dpi=PLOT_DPI)
    pyplot().close(fig)
    return path
