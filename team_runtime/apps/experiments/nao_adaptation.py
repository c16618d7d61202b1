"""The NAO adaptation experiment (paper 2 §4, Table 2; Fig. 4a/4b): ``team-runtime experiment nao-adaptation``.

What it does (``--seed N``, everything drawn from one ``numpy`` Generator):

1. draws Goal-Score / Dribble situations of an attacker NAO before the red
   goalie on the SPL field (``experiment.toml`` [situations]); 820 go into
   the case memory, 80 are tested (paper 2 §4's split);
2. labels them: role and behaviour by the team's conventions on the *true*
   situation (:mod:`.truth`), skill and primitive by the honest physics
   oracle (:mod:`.oracle`: every primitive played out in the field server);
   the memory stores true situations with these labels (a teacher in the
   simulator);
3. plays every test situation in the field server's physics for a short
   observation window (the robot walks in, the ball rolls to rest, the head
   tracks it) and builds its case features from the *perception* twice:
   with the raw single-frame ball measurement and with the EKF;
4. trains the MLPs (Table 1's topology) on leave-one-out case pairs of the
   memory labelled by the oracle (``nao.toml [mlp] train_on``; or on the
   mapped rules, §3.3), showing progress;
5. adapts every test case top-down three ways (retrieval without adaptation,
   rules, MLP) for both measurements and prints Table 2 per level with the
   paper's numbers beside ours; then Table 2 under the paper's protocol
   (leave-one-out over the memory) beside the test, the majority baseline,
   how often the MLP differs from the rules and paired per-case differences
   (``table2.png``); ``--seeds`` / ``--summary-only`` add statistics over
   seeds (``summary.json``, ``summary.png``);
6. writes ``result.json``, the case memory with its weights
   (``nao_memory.json`` + ``*.mlp.json``, loadable by the controller) and
   ``fig4_track.png`` (EKF track against the true ball along x and y, Fig. 4a/4b)
   to ``--out`` (default ``results/nao-adaptation``).

Run: ``python -m team_runtime.apps.experiments.nao_adaptation --seed 1`` (``--quick`` for a
small smoke run).  This module drives :mod:`field_server` and is the only
place (with :mod:`.oracle`) where ``robot_agent`` touches it.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from field_server.sim import FieldSimulation
from robot_agent.nao.config import LEVELS, NaoConfig, load_nao_config
from robot_agent.nao.features import Geometry, Situation
from robot_agent.nao.hierarchy import HierarchicalAdapter
from robot_agent.nao.memory import HierarchicalCaseMemory, NaoCase, count_solutions
from robot_agent.nao.perception import (
    GoalieAverager, GoalieSensing, goalie_position, heading_from_goal, unseen_goalie_spot,
)
from robot_agent.nao.rules import load_rules
from robot_agent.nao.store import save_memory
from robot_agent.nao.truth import true_behavior, true_role
from robot_agent.tracking import BallTracker, load_tracker_config, to_field
from team_runtime.geometry import HEAD_MIN_RANGE, head_angles, to_robot, wrap_angle
from team_runtime.geometry import to_field as point_to_field
from team_runtime.messages import Command, Pose2D
from team_runtime.specs import BodySpec, load_pitch, load_robot

from .nao_oracle import (
    ATTACKER,
    GOALIE,
    OracleLabel,
    PhysicsOracle,
    load_experiment_config,
)

#: paper 2 Table 2: (test cases classified, adaptation rules & NNs, accuracy %)
PAPER_TABLE2 = {
    "role": (820, "4 rules", 100.0),
    "skill": (812, "12 rules", 93.3),
    "behavior": (809, "NN trained on 20 rules", 90.83),
    "primitive": (810, "NN trained on 34 rules", 92.5),
}
PAPER_MEAN_ACCURACY = 92.3  #: abstract: "average 92.3% by integrating the ball tracking module with Kalman filter"
MODES = ("retrieval", "rules", "mlp")
KINDS = ("raw", "ekf")
BALL_DECEL = 0.35  #: m/s^2, B-Human ballSpecification.cfg (docs/design.md "Robot and field numbers"), as the field server


# ---------------------------------------------------------------- situations
@dataclass(frozen=True)
class Plan:
    """A situation to build: the true final poses, and how the robot and ball get there."""

    situation: Situation
    walk_in: float  #: m the robot walks forward to its final pose during the observation
    ball_velocity: tuple[float, float]  #: m/s the ball rolls in with


def draw_plan(rng: np.random.Generator, p: dict, geo: Geometry) -> Plan:
    """One situation from ``experiment.toml`` [situations] (attacker, or a few defenders / goalies).

    Redrawn until the attacker, the goalie and the ball do not overlap.
    """
    while True:
        plan = _draw_plan(rng, p, geo)
        s = plan.situation
        if (
            math.hypot(s.robot_x - s.goalie_x, s.robot_y - s.goalie_y) >= p["min_robot_separation_m"]
            and math.hypot(s.ball_x - s.goalie_x, s.ball_y - s.goalie_y) >= p["min_ball_goalie_m"]
            and abs(s.robot_x) < geo.half_length
        ):
            return plan


def _draw_plan(rng: np.random.Generator, p: dict, geo: Geometry) -> Plan:
    u = rng.random()
    gx, gy = rng.uniform(*p["goalie_x"]), rng.uniform(*p["goalie_y"])
    hs = p["non_attacker_heading_sigma"]
    if u < p["p_goalie"]:  # a robot in its own goal area
        lo, hi = p["goalie_robot_from_line_m"]
        rx, ry = rng.uniform(-geo.half_length + lo, -geo.half_length + hi), rng.uniform(*p["goalie_robot_y"])
        bx, by = rng.uniform(*p["non_attacker_ball_x"]), rng.uniform(*p["ball_y"])
        th = math.atan2(by - ry, bx - rx) + rng.normal(0, hs)
        return Plan(Situation(rx, ry, wrap_angle(th), gx, gy, bx, by), 0.0, (0.0, 0.0))
    if u < p["p_goalie"] + p["p_defender"]:  # own half, ball behind
        rx, ry = rng.uniform(*p["defender_x"]), rng.uniform(*p["ball_y"])
        bx, by = rx - rng.uniform(*p["defender_ball_behind_m"]), ry + rng.uniform(-1.0, 1.0)
        th = math.atan2(by - ry, bx - rx) + rng.normal(0, hs)
        return Plan(Situation(rx, ry, wrap_angle(th), gx, gy, bx, by), rng.uniform(*p["walk_in_near_m"]), (0.0, 0.0))
    if rng.random() < p["p_goal_mouth"]:  # close before the goal, the goalie near the shot line
        bx, by = rng.uniform(*p["mouth_ball_x"]), rng.uniform(*p["mouth_ball_y"])
        on_line = geo.goal_y + (by - geo.goal_y) * (geo.goal_x - gx) / (geo.goal_x - bx)
        gy = on_line + rng.uniform(-1.0, 1.0) * p["mouth_goalie_off_line_m"]
    else:
        bx, by = rng.uniform(*p["ball_x"]), rng.uniform(*p["ball_y"])
    to_goal = math.atan2(geo.goal_y - by, geo.goal_x - bx)
    v = rng.random()
    rolling = False
    if v < p["p_kick_pose"]:  # behind the ball on the goal line
        a = to_goal + rng.normal(0, math.radians(p["line_sigma_deg"]))
        d = rng.uniform(*p["at_ball_distance"])
        th = a + rng.normal(0, math.radians(p["heading_sigma_deg"]))
        walk = rng.uniform(*p["walk_in_at_ball_m"])
    elif v < p["p_kick_pose"] + p["p_at_ball"]:  # at the ball, anywhere around it
        a = rng.uniform(-math.pi, math.pi)
        d = rng.uniform(*p["at_ball_distance"])
        th = a + rng.normal(0, p["at_ball_heading_sigma"])
        walk = rng.uniform(*p["walk_in_at_ball_m"])
    else:  # farther away, the ball within reach of the head
        a = rng.uniform(-math.pi, math.pi)
        d = rng.uniform(*p["near_distance"])
        th = a + rng.uniform(-1, 1) * math.radians(p["near_bearing_deg"])
        walk = rng.uniform(*p["walk_in_near_m"])
        rolling = True
    rx, ry = bx - d * math.cos(a), by - d * math.sin(a)
    speed = rng.uniform(*p["ball_speed_m_s"]) if rolling else 0.0
    phi = rng.uniform(-math.pi, math.pi)
    return Plan(Situation(rx, ry, wrap_angle(th), gx, gy, bx, by), walk, (speed * math.cos(phi), speed * math.sin(phi)))


def label_case(s: Situation, oracle: PhysicsOracle, cfg: NaoConfig, geo: Geometry) -> tuple[NaoCase, OracleLabel | None]:
    """Role and behaviour by convention; skill and primitive by the physics oracle (attackers only)."""
    role = true_role(s, cfg, geo)
    if role != "attacker":
        return NaoCase(s, role, None, None, None), None
    lab = oracle.label((s.ball_x, s.ball_y), (s.goalie_x, s.goalie_y))
    return NaoCase(s, role, lab.skill, true_behavior(s, cfg, geo), lab.primitive), lab


# ---------------------------------------------------------------- observation
@dataclass
class Observed:
    """A test situation after its observation window."""

    truth: Situation
    measured: dict[str, Situation | None]  #: "raw" / "ekf" -> features from the perception (None: no ball)
    label: OracleLabel | None
    case: NaoCase  #: the true labels
    ball_error: dict[str, float]  #: m, measured minus true ball position


def head_towards(robot, ball_radius: float, camera_forward: float, x: float, y: float) -> tuple[float, float]:
    """Head angles that put a robot-frame ground point (a ball) at the image centre, clamped to the joints."""
    h = robot.head
    pan, nod = head_angles(x, y, ball_radius, robot.camera, camera_forward, min_range=HEAD_MIN_RANGE)
    return min(max(pan, h.pan_min), h.pan_max), min(max(nod, h.nod_min), h.nod_max)


class Observer:
    """Plays a plan in the field server's physics and builds the case features from the perception."""

    def __init__(self, seed: int, params: dict, cfg: NaoConfig):

        self.p = params
        self.cfg = cfg
        self.robot = load_robot(cfg.robot)
        self.sim = FieldSimulation(load_pitch(cfg.pitch), robots=[(*ATTACKER, self.robot), (*GOALIE, self.robot)], seed=seed)
        self.pitch = self.sim.pitch
        self.tracker_cfg = load_tracker_config()
        self.fwd = self.robot.camera.forward
        self.goal_x = self.pitch.half_length
        self.sensing = GoalieSensing.from_config(cfg, self.robot.camera)
        self.goalie_sightings: list[int] = []  #: frames with a goalie sighting, per observed situation
        self.heading_fixes: list[int] = []  #: frames whose goal percept corrected the heading, per situation
        g = self.pitch.goals
        self.goal_body = BodySpec(g.depth, g.width + 2.0 * g.post_radius, g.height, 0.0)  #: the goal box the camera sees

    def head_towards(self, x: float, y: float) -> tuple[float, float]:
        return head_towards(self.robot, self.pitch.ball_radius, self.fwd, x, y)

    def head_at(self, x: float, y: float, z: float) -> tuple[float, float]:
        """Head angles that put robot-frame point ``(x, y, z)`` at the image centre, clamped to the joints."""
        h = self.robot.head
        pan, nod = head_angles(x, y, z, self.robot.camera, self.fwd, min_range=HEAD_MIN_RANGE)
        return min(max(pan, h.pan_min), h.pan_max), min(max(nod, h.nod_min), h.nod_max)

    def sweep(self, t: float) -> tuple[float, float]:
        """Search-ball head motion (paper 2 §3.1: search until found), see ``experiment.toml`` [observation]."""
        h, p = self.robot.head, self.p
        period = float(p["search_period_s"])
        pan = float(p["search_pan_frac"]) * h.pan_max * math.sin(2.0 * math.pi * t / period)
        near = int(t / period) % 2 == 0
        return pan, (h.nod_max if near else math.radians(float(p["search_far_nod_deg"])))

    def observe(self, plan: Plan, cfg: NaoConfig, geo: Geometry, oracle: PhysicsOracle) -> Observed:
        sim, s = self.sim, plan.situation
        sim.reset()
        vx, vy = plan.ball_velocity
        speed = math.hypot(vx, vy)
        roll = speed * speed / (2.0 * BALL_DECEL)
        b0 = (s.ball_x - roll * vx / speed, s.ball_y - roll * vy / speed) if speed > 0 else (s.ball_x, s.ball_y)
        r0 = (s.robot_x - plan.walk_in * math.cos(s.robot_theta), s.robot_y - plan.walk_in * math.sin(s.robot_theta))
        sim.place(
            ball=(*b0, vx, vy),
            robots={ATTACKER: (*r0, s.robot_theta), GOALIE: (s.goalie_x, s.goalie_y, math.pi)},
            heads={ATTACKER: self.sweep(0.0)},
        )
        ticks = int(round(float(self.p["duration_s"]) * sim.frame_rate))
        walk_ticks = max(1, ticks - int(round(float(self.p["stand_s"]) * sim.frame_rate)))
        fwd_speed = min(self.robot.walk.forward_max, plan.walk_in / (walk_ticks / sim.frame_rate) * 1.25)
        tracker = BallTracker(self.robot.camera, ball_radius=self.pitch.ball_radius, camera_forward=self.fwd)
        raw_field: tuple[float, float] | None = None
        goalie = GoalieAverager()  # every sighting, by inverse variance; the goalie stands still
        headings: list[float] = []  # the heading from each goal sighting, less the odometry's turn so far
        odom_turn = 0.0
        g_off = float(self.p["goalie_default_offset_m"])
        g0, g1 = float(self.p["glance_start_s"]), float(self.p["glance_start_s"]) + float(self.p["glance_s"])
        for k in range(ticks):
            per = sim.perceptions()[ATTACKER]
            est = tracker.step(per)
            pose = per.pose
            goalie.move(per.odom_dx, per.odom_dy, per.odom_dtheta)
            ob = tracker.last_observation  # the raw single-frame measurement (same percept selection)
            if ob is not None:
                raw_field = point_to_field(pose, ob.x, ob.y)
            g = goalie_position(
                per, pose, self.robot.camera, camera_forward=self.fwd, body=self.robot.body, sensing=self.sensing,
                goal_x=self.goal_x, goalie_offset=g_off, max_lateral=self.pitch.half_width,
            )
            if g is not None:
                goalie.add(g)
            odom_turn += per.odom_dtheta
            th = heading_from_goal(
                per, pose, self.robot.camera, camera_forward=self.fwd, goal=self.goal_body,
                goal_centre_x=self.goal_x + self.pitch.goals.depth / 2.0, goalie=g, goalie_body=self.robot.body,
                max_correction=math.radians(float(self.p["max_heading_correction_deg"])),
                one_side_cut=bool(self.p["goal_heading_one_side_cut"]),
            )
            if th is not None:  # the heading the goal says, carried to the decision by the odometry
                headings.append(wrap_angle(th - odom_turn - pose.theta) + pose.theta)
            t = k / sim.frame_rate
            if est is not None and not est.lost and g0 <= t < g1:
                # the goal glance: the head centres the goalie's body (its estimate so far, else its usual spot)
                gx, gy = goalie.estimate(pose) or (self.goal_x - g_off, 0.0)
                pan, nod = self.head_at(*to_robot(pose, gx, gy), self.robot.body.height / 2.0)
            elif est is not None and not est.lost:
                pan, nod = self.head_towards(est.x, est.y)
            else:
                pan, nod = self.sweep(t)
            fwd = fwd_speed if k < walk_ticks else 0.0
            sim.step({ATTACKER: Command(sim.tick, ATTACKER[0], ATTACKER[1], fwd, 0.0, 0.0, pan, nod)})
        # the decision is taken on the last perception; the truth is the state it describes
        per = sim.perceptions()[ATTACKER]
        est = tracker.step(per)
        goalie.move(per.odom_dx, per.odom_dy, per.odom_dtheta)
        odom_turn += per.odom_dtheta
        truth = sim.truth()
        rt = {(r.team, r.number): r.pose for r in truth.robots}
        t_sit = Situation(
            rt[ATTACKER].x, rt[ATTACKER].y, rt[ATTACKER].theta, rt[GOALIE].x, rt[GOALIE].y, truth.ball_x, truth.ball_y
        )
        pose = per.pose
        if headings and self.p["goal_heading"]:
            h0 = headings[0]
            th = wrap_angle(h0 + float(np.mean([wrap_angle(h - h0) for h in headings])) + odom_turn)
            pose = Pose2D(pose.x, pose.y, th)
        self.heading_fixes.append(len(headings))
        seen = goalie.estimate(pose)
        self.goalie_sightings.append(goalie.count)
        measured: dict[str, Situation | None] = {}
        errors: dict[str, float] = {}
        for kind, ball in (
            ("raw", raw_field),
            ("ekf", None if est is None or est.lost else (lambda b: (b.x, b.y))(to_field(est, pose))),
        ):
            if ball is None:
                measured[kind] = None
                errors[kind] = math.nan
            else:
                gx, gy = seen or unseen_goalie_spot(ball, self.goal_x, g_off, float(self.p["unseen_goalie_lateral_m"]))
                measured[kind] = Situation(pose.x, pose.y, pose.theta, gx, gy, ball[0], ball[1])
                errors[kind] = math.hypot(ball[0] - truth.ball_x, ball[1] - truth.ball_y)
        # diagnostics (not the robot's view): the EKF situation with the true goalie, and the truth itself
        ekf = measured["ekf"]
        measured["ekf_true_goalie"] = None if ekf is None else dataclasses.replace(
            ekf, goalie_x=t_sit.goalie_x, goalie_y=t_sit.goalie_y)
        measured["truth"] = t_sit
        if ekf is not None:
            errors["goalie"] = math.hypot(ekf.goalie_x - t_sit.goalie_x, ekf.goalie_y - t_sit.goalie_y)
        case, lab = label_case(t_sit, oracle, cfg, geo)
        return Observed(t_sit, measured, lab, case, errors)


# ---------------------------------------------------------------- evaluation
def evaluate(
    adapter: HierarchicalAdapter, observed: list[Observed], kind: str, mode: str
) -> dict[str, dict[str, Any]]:
    """Table 2 numbers of one (measurement, adaptation) combination, per level."""
    stats = {lv: {"evaluated": 0, "classified": 0, "correct": 0, "adapters": set(), "hits": []} for lv in LEVELS}
    for ob in observed:
        s = ob.measured[kind]
        d = adapter.decide(s, mode) if s is not None else None
        truth = {lv: ob.case.solution(lv) for lv in LEVELS}
        for lv in LEVELS:
            if truth[lv] is None:
                continue  # the level does not apply to this situation (a defender's skill)
            st = stats[lv]
            st["evaluated"] += 1
            if d is None:
                st["hits"].append(0)
                continue  # no ball estimate: the robot searches, nothing is classified
            ld = d.level(lv)
            if ld.applied and ld.classified:
                st["classified"] += 1
            if ld.adapter != "none":
                st["adapters"].add(ld.adapter)
            if lv == "primitive":
                ok = ob.label is not None and ld.solution is not None and ob.label.correct(ld.solution)
            else:
                ok = ld.solution == truth[lv]
            st["correct"] += int(ok)
            st["hits"].append(int(ok))
    for st in stats.values():
        st["accuracy"] = 100.0 * st["correct"] / st["evaluated"] if st["evaluated"] else math.nan
        st["adapters"] = sorted(st["adapters"])
    return stats


def adapter_text(level: str, mode: str, cfg: NaoConfig, rules) -> str:
    n = len(rules[level])
    if mode == "retrieval":
        return "none (retrieval)"
    if mode == "mlp" and cfg.level(level).adapter == "mlp":
        return f"NN trained on {n} rules" if cfg.mlp.train_on == "rules" else "NN on LOO case pairs"
    return f"{n} rules"


def format_table(results: dict, cfg: NaoConfig, rules, seed: int) -> str:
    lines = []
    for kind in KINDS:
        for mode in MODES:
            st = results[kind][mode]
            lines.append(f"\nTable 2 ({'raw ball measurement' if kind == 'raw' else 'EKF ball tracking'}, "
                         f"adaptation: {mode}; seed {seed})")
            lines.append(f"{'LEVEL':<17}{'evaluated':>10}{'classified':>11}  {'adaptation rules & NNs':<26}"
                         f"{'accuracy':>9}   paper: classified / rules & NNs / accuracy")
            for lv in LEVELS:
                s = st[lv]
                pc, pr, pa = PAPER_TABLE2[lv]
                lines.append(
                    f"{'Robot_' + lv.capitalize():<17}{s['evaluated']:>10}{s['classified']:>11}  "
                    f"{adapter_text(lv, mode, cfg, rules):<26}{s['accuracy']:>8.2f}%   {pc} / {pr} / {pa:.2f}%"
                )
            mean = float(np.nanmean([st[lv]["accuracy"] for lv in LEVELS]))
            lines.append(f"{'mean':<17}{'':>10}{'':>11}  {'':<26}{mean:>8.2f}%   paper (abstract, with EKF): {PAPER_MEAN_ACCURACY}%")
    return "\n".join(lines)


def leave_one_out(adapter: HierarchicalAdapter, labels: list[OracleLabel | None], mode: str) -> dict[str, dict[str, Any]]:
    """Table 2 under the paper's protocol: every stored case decided with itself left out (§4).

    The case's own labels are the truth; a primitive is correct when it succeeds in the
    oracle's play-out under the true skill (as on the test situations).  ``correct_cases``
    lists per level which cases were right (for paired statistics).
    """
    memory = adapter.memory
    stats = {lv: {"evaluated": 0, "classified": 0, "correct": 0, "hits": []} for lv in LEVELS}
    for i, c in enumerate(memory.cases):
        d = adapter.decide(c.situation, mode, exclude=i)
        for lv in LEVELS:
            t = c.solution(lv)
            if t is None:
                continue
            st = stats[lv]
            st["evaluated"] += 1
            ld = d.level(lv)
            st["classified"] += int(ld.applied and ld.classified)
            if lv == "primitive":
                lab = labels[i]
                ok = lab is not None and ld.solution is not None and lab.correct(ld.solution)
            else:
                ok = ld.solution == t
            st["correct"] += int(ok)
            st["hits"].append(int(ok))
    for st in stats.values():
        st["accuracy"] = 100.0 * st["correct"] / st["evaluated"] if st["evaluated"] else math.nan
    return stats


def mlp_vs_rules(adapter: HierarchicalAdapter, observed: list[Observed], kind: str) -> dict[str, Any]:
    """How often the MLP adaptation decides differently from the rules on the test situations, per level."""
    out: dict[str, Any] = {"cases": 0, "any_level": 0, "levels": {lv: 0 for lv in LEVELS}, "paired": {}}
    for ob in observed:
        s = ob.measured[kind]
        if s is None:
            continue
        a, b = adapter.decide(s, "rules"), adapter.decide(s, "mlp")
        out["cases"] += 1
        diff = [lv for lv in LEVELS if a.solution(lv) != b.solution(lv)]
        out["any_level"] += int(bool(diff))
        for lv in diff:
            out["levels"][lv] += 1
    out["share_any_level"] = out["any_level"] / out["cases"] if out["cases"] else math.nan
    return out


def majority_baseline(observed: list[Observed], memory: HierarchicalCaseMemory) -> dict[str, Any]:
    """Accuracy of always answering the memory's most frequent skill (the test's and the memory's shares)."""
    counts = count_solutions(memory.cases, "skill")
    skill = max(counts, key=counts.get)
    test = [o.case.skill for o in observed if o.case.skill is not None]
    return {
        "skill": skill,
        "test_accuracy": 100.0 * sum(t == skill for t in test) / len(test) if test else math.nan,
        "memory_accuracy": 100.0 * counts[skill] / sum(counts.values()),
    }


def format_loo(loo: dict, results: dict, majority: dict, differ: dict, seed: int) -> str:
    """Leave-one-out over the memory beside the perception test and the majority baseline."""
    from .common import paired

    lines = [f"\nTable 2, the paper's protocol (leave-one-out over the {loo['rules']['role']['evaluated']}-case memory"
             f" for role, attacker cases below) beside the perception test (EKF); seed {seed}"]
    lines.append(f"{'LEVEL':<17}{'LOO retr.':>10}{'LOO rules':>10}{'LOO MLP':>9}{'test rules':>11}{'test MLP':>9}"
                 f"{'paper':>8}")
    for lv in LEVELS:
        lines.append(
            f"{'Robot_' + lv.capitalize():<17}{loo['retrieval'][lv]['accuracy']:>9.1f}%{loo['rules'][lv]['accuracy']:>9.1f}%"
            f"{loo['mlp'][lv]['accuracy']:>8.1f}%{results['ekf']['rules'][lv]['accuracy']:>10.1f}%"
            f"{results['ekf']['mlp'][lv]['accuracy']:>8.1f}%{PAPER_TABLE2[lv][2]:>7.1f}%"
        )
    lines.append(f"majority baseline (always {majority['skill']!r}): test {majority['test_accuracy']:.1f}%, "
                 f"memory {majority['memory_accuracy']:.1f}%")
    lines.append(f"MLP differs from the rules on {differ['any_level']}/{differ['cases']} test cases "
                 f"({100 * differ['share_any_level']:.1f}%): {differ['levels']}")
    for lv in ("skill", "behavior", "primitive"):
        for name, a, b in (("memory (LOO)", loo["rules"][lv]["hits"], loo["mlp"][lv]["hits"]),
                           ("test (EKF)", results["ekf"]["rules"][lv]["hits"], results["ekf"]["mlp"][lv]["hits"])):
            d = paired(a, b)
            lo, hi = d["ci95"] or (math.nan, math.nan)
            lines.append(f"  {lv:<9} MLP - rules, {name:<12} paired per case: {100 * d['mean']:+5.1f} points "
                         f"(95% {100 * lo:+.1f} .. {100 * hi:+.1f}, n {d['n']})")
    return "\n".join(lines)


def plot_table2(loo: dict, results: dict, majority: dict, path: Path, seed: int) -> None:
    """Table 2 per level: the paper, our leave-one-out over the memory, our perception test (EKF)."""
    from .common import pyplot, save_figure

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(9, 4.5))
    bars = [
        ("paper 2 Table 2", [PAPER_TABLE2[lv][2] for lv in LEVELS], "0.3"),
        ("ours, LOO memory, rules", [loo["rules"][lv]["accuracy"] for lv in LEVELS], "tab:blue"),
        ("ours, LOO memory, MLP", [loo["mlp"][lv]["accuracy"] for lv in LEVELS], "tab:cyan"),
        ("ours, perception test (EKF), rules", [results["ekf"]["rules"][lv]["accuracy"] for lv in LEVELS], "tab:orange"),
        ("ours, perception test (EKF), MLP", [results["ekf"]["mlp"][lv]["accuracy"] for lv in LEVELS], "tab:red"),
    ]
    w = 0.16
    for k, (name, vals, col) in enumerate(bars):
        xs = [i + (k - 2) * w for i in range(len(LEVELS))]
        ax.bar(xs, vals, w, label=name, color=col)
    ax.hlines(majority["test_accuracy"], 1 - 2.5 * w, 1 + 2.5 * w, colors="k", linestyles="--",
              label=f"majority baseline, test ({majority['skill']})")
    ax.set_xticks(range(len(LEVELS)), [f"Robot_{lv.capitalize()}" for lv in LEVELS])
    ax.set_ylim(0, 105)
    ax.set_ylabel("accuracy (%)")
    ax.set_title(f"NAO Table 2, seed {seed}: paper vs ours (LOO over the memory; 80 observed test situations)")
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize=7, loc="lower left")
    save_figure(fig, path)


# ---------------------------------------------------------------- Fig. 4a/4b
def track_run(seed: int, params: dict, cfg: NaoConfig) -> dict[str, Any]:
    """A rolling ball seen by a walking, turning NAO: true, raw and EKF ball along x and y (Fig. 4a/4b)."""

    robot = load_robot(cfg.robot)
    sim = FieldSimulation(load_pitch(cfg.pitch), robots=[(*ATTACKER, robot)], seed=seed)
    pitch = sim.pitch
    tcfg = load_tracker_config()
    fwd = robot.camera.forward
    x0, y0, th0 = params["robot_start"]
    sim.place(ball=(*params["ball_start"], *params["ball_velocity"]), robots={ATTACKER: (x0, y0, math.radians(th0))})
    tracker = BallTracker(robot.camera, ball_radius=pitch.ball_radius, camera_forward=fwd)
    rows = []
    ticks = int(round(float(params["duration_s"]) * sim.frame_rate))
    bx0, by0 = params["ball_start"]
    # the run starts with the head on the ball
    pan, nod = head_towards(robot, pitch.ball_radius, fwd, *to_robot(Pose2D(x0, y0, math.radians(th0)), bx0, by0))
    for k in range(ticks):
        per = sim.perceptions()[ATTACKER]
        truth = sim.truth()
        est = tracker.step(per)
        # in the robot frame, as paper 2 §3.1 filters it ("relative to the robot's torso")
        tp = next(r.pose for r in truth.robots if (r.team, r.number) == ATTACKER)
        ob = tracker.last_observation
        rows.append((truth.sim_time, *to_robot(tp, truth.ball_x, truth.ball_y),
                     ob.x if ob else math.nan, ob.y if ob else math.nan,
                     est.x if est else math.nan, est.y if est else math.nan))
        if est is not None and not est.lost:
            pan, nod = head_towards(robot, pitch.ball_radius, fwd, est.x, est.y)
        cmd = Command(sim.tick, ATTACKER[0], ATTACKER[1], params["robot_forward_m_s"], 0.0,
                      math.radians(params["robot_turn_deg_s"]), pan, nod)
        sim.step({ATTACKER: cmd})
    a = np.array(rows)
    settle = 10
    err_raw = np.hypot(a[settle:, 3] - a[settle:, 1], a[settle:, 4] - a[settle:, 2])
    err_ekf = np.hypot(a[settle:, 5] - a[settle:, 1], a[settle:, 6] - a[settle:, 2])
    return {
        "t": a[:, 0].tolist(), "true_x": a[:, 1].tolist(), "true_y": a[:, 2].tolist(),
        "raw_x": a[:, 3].tolist(), "raw_y": a[:, 4].tolist(), "ekf_x": a[:, 5].tolist(), "ekf_y": a[:, 6].tolist(),
        "rmse_raw_m": float(np.sqrt(np.nanmean(err_raw**2))), "rmse_ekf_m": float(np.sqrt(np.nanmean(err_ekf**2))),
        "frames_with_ball": int(np.sum(~np.isnan(a[:, 3]))), "frames": len(rows),
    }


def plot_track(track: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True)
    for ax, axis, name in ((axes[0], "x", "Fig. 4a - ball localization along x"), (axes[1], "y", "Fig. 4b - ball localization along y")):
        ax.plot(track["t"], track[f"true_{axis}"], "k-", lw=2, label="true ball")
        ax.plot(track["t"], track[f"raw_{axis}"], ".", color="tab:orange", ms=4, label="raw measurement")
        ax.plot(track["t"], track[f"ekf_{axis}"], "-", color="tab:blue", lw=1.5, label="EKF estimate")
        ax.set_ylabel(f"{axis} (m, robot frame)")
        ax.set_title(name)
        ax.grid(alpha=0.3)
    axes[1].set_xlabel("time (s)")
    axes[0].legend(loc="best", fontsize=8)
    fig.suptitle(f"NAO ball tracking: RMSE raw {track['rmse_raw_m']:.3f} m, EKF {track['rmse_ekf_m']:.3f} m")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# ---------------------------------------------------------------- the run
def build_memory(
    seed: int,
    n: int,
    cfg: NaoConfig | None = None,
    *,
    progress: Callable[[int, int], None] | None = None,
    rng: np.random.Generator | None = None,
    oracle: PhysicsOracle | None = None,
    labels: list | None = None,
) -> HierarchicalCaseMemory:
    """``n`` labelled cases (true situations, convention and oracle labels) for a case memory.

    ``labels``: a list that receives each case's :class:`OracleLabel` (None for non-attackers).
    """
    cfg = cfg or load_nao_config()
    geo = geometry(cfg)
    rng = rng if rng is not None else np.random.default_rng(seed)
    oracle = oracle or PhysicsOracle(pitch=cfg.pitch, robot=cfg.robot, seed=seed)
    p = load_experiment_config()["situations"]
    cases = []
    for i in range(n):
        case, lab = label_case(draw_plan(rng, p, geo).situation, oracle, cfg, geo)
        cases.append(case)
        if labels is not None:
            labels.append(lab)
        if progress is not None:
            progress(i + 1, n)
    return HierarchicalCaseMemory(cases, cfg)


def build_memory_file(
    path: Path, seed: int, *, quick: bool = False, log: Callable[[str], None] = print
) -> list[Path]:
    """Offline: build the case memory (as the experiment does) and train its MLPs; save for the controller."""
    cfg = load_nao_config()
    rules = load_rules(cfg)
    ex = load_experiment_config()
    n = ex["split"]["quick_memory" if quick else "memory"]
    rng = np.random.default_rng(seed)
    streams = rng.spawn(4)
    log(f"building a NAO case memory of {n} cases (seed {seed})")
    step = max(1, n // 10)
    memory = build_memory(
        seed, n, cfg, rng=streams[0],
        progress=lambda i, k: log(f"  {i}/{k} cases labelled") if i % step == 0 or i == k else None,
    )
    from robot_agent.nao.neural import train_adapters

    spec = cfg.mlp if not quick else dataclasses.replace(cfg.mlp, max_epochs=ex["split"]["quick_max_epochs"], restarts=1)
    mlps = train_adapters(
        cfg, rules, streams[2], spec=spec, memory=memory, geometry=geometry(cfg), progress_every=50,
        progress=lambda lv, r, e, rmse, acc: log(f"  {lv} restart {r} epoch {e}: RMSE {rmse:.4f}, training patterns right {100 * acc:.2f}%"),
    )
    files = save_memory(path, memory, mlps, {"seed": seed, "quick": quick, "cases": len(memory), "built_by": "team_runtime.apps.experiments.nao_adaptation --memory-only"})
    log(f"  wrote {', '.join(str(f) for f in files)}")
    return files


def geometry(cfg: NaoConfig) -> Geometry:
    pitch = load_pitch(cfg.pitch)
    return Geometry(pitch.half_length, pitch.half_length, 0.0)


def run(seed: int, out: Path, *, quick: bool = False, log: Callable[[str], None] = print) -> dict[str, Any]:
    t0 = time.perf_counter()
    cfg = load_nao_config()
    rules = load_rules(cfg)
    geo = geometry(cfg)
    ex = load_experiment_config()
    n_mem = ex["split"]["quick_memory" if quick else "memory"]
    n_test = ex["split"]["quick_test" if quick else "test"]
    rng = np.random.default_rng(seed)
    streams = rng.spawn(4)  # situations, observation physics, MLP training, spare
    oracle = PhysicsOracle(pitch=cfg.pitch, robot=cfg.robot, seed=seed)
    out.mkdir(parents=True, exist_ok=True)

    log(f"NAO adaptation experiment (paper 2 §4), seed {seed}: {n_mem} memory cases, {n_test} test cases"
        f"{' (quick)' if quick else ''}")
    step = max(1, n_mem // 10)

    def mem_progress(i: int, n: int) -> None:
        if i % step == 0 or i == n:
            log(f"  case memory: {i}/{n} situations labelled by the physics oracle ({oracle.plays} play-outs)")

    mem_labels: list[OracleLabel | None] = []
    memory = build_memory(seed, n_mem, cfg, progress=mem_progress, rng=streams[0], oracle=oracle, labels=mem_labels)
    t_mem = time.perf_counter()
    sit_p = ex["situations"]
    obs = Observer(int(streams[1].integers(2**31)), ex["observation"], cfg)
    observed: list[Observed] = []
    for i in range(n_test):
        observed.append(obs.observe(draw_plan(streams[0], sit_p, geo), cfg, geo, oracle))
        if (i + 1) % max(1, n_test // 4) == 0 or i + 1 == n_test:
            log(f"  test situations: {i + 1}/{n_test} observed in the physics and labelled")
    t_obs = time.perf_counter()

    from robot_agent.nao.neural import train_adapters  # torch from here on

    spec = cfg.mlp if not quick else dataclasses.replace(
        cfg.mlp, max_epochs=min(cfg.mlp.max_epochs, ex["split"]["quick_max_epochs"]), restarts=1
    )
    log(f"  training MLPs on {'the mapped rules' if spec.train_on == 'rules' else 'leave-one-out case pairs'} "
        f"(Table 1: hidden {spec.hidden}, tanh, lr {spec.learning_rate}, momentum {spec.momentum}; inputs {spec.inputs})")
    history: dict[str, list] = {}

    def train_progress(level: str, restart: int, epoch: int, rmse: float, acc: float) -> None:
        history.setdefault(level, []).append([restart, epoch, rmse, acc])
        log(f"    {level:<9} restart {restart} epoch {epoch:>4}: RMSE {rmse:.4f}, training patterns right {100 * acc:6.2f}%")

    mlps = train_adapters(cfg, rules, streams[2], spec=spec, memory=memory, geometry=geo, progress=train_progress,
                          progress_every=20 if quick else 50)
    t_train = time.perf_counter()
    adapter = HierarchicalAdapter(memory, cfg, geo, rules, mlps)
    results = {kind: {mode: evaluate(adapter, observed, kind, mode) for mode in MODES} for kind in KINDS}
    loo = {mode: leave_one_out(adapter, mem_labels, mode) for mode in MODES}
    differ = mlp_vs_rules(adapter, observed, "ekf")
    majority = majority_baseline(observed, memory)
    t_eval = time.perf_counter()
    table = format_table(results, cfg, rules, seed)
    log(table)
    log(format_loo(loo, results, majority, differ, seed))
    plot_table2(loo, results, majority, out / "table2.png", seed)

    track = track_run(int(streams[3].integers(2**31)), ex["track_plot"], cfg)
    plot_track(track, out / "fig4_track.png")
    log(f"\n  Fig. 4a/4b track: RMSE raw {track['rmse_raw_m']:.3f} m, EKF {track['rmse_ekf_m']:.3f} m "
        f"({track['frames_with_ball']}/{track['frames']} frames with the ball) -> {out / 'fig4_track.png'}")
    mem_path = out / "nao_memory.json"
    save_memory(mem_path, memory, mlps, {"seed": seed, "quick": quick, "cases": len(memory)})
    ball_err = {k: [o.ball_error[k] for o in observed] for k in KINDS}
    summary = {
        "experiment": "nao-adaptation",
        "paper": "Elbagoury & Salem, A hybrid CBR-neural adaptation algorithm for humanoid robot control based on Kalman ball tracking",
        "seed": seed,
        "quick": quick,
        "memory_cases": len(memory),
        "test_cases": len(observed),
        "memory_labels": {lv: count_solutions(memory.cases, lv) for lv in LEVELS},
        "test_labels": {lv: count_solutions([o.case for o in observed], lv) for lv in LEVELS},
        "rules": {lv: len(rules[lv]) for lv in LEVELS},
        "mlp": {
            lv: {"topology": list(net.topology), "report": dataclasses.asdict(net.report), "history": history.get(lv, [])}
            for lv, net in mlps.items()
        },
        "table2": results,
        "table2_leave_one_out": loo,
        "majority_baseline": majority,
        "mlp_vs_rules_ekf": differ,
        "paper_table2": {lv: {"classified": c, "adaptation": a, "accuracy": acc} for lv, (c, a, acc) in PAPER_TABLE2.items()},
        "paper_mean_accuracy": PAPER_MEAN_ACCURACY,
        "ball_error_at_decision_m": {
            k: {"mean": float(np.nanmean(v)), "median": float(np.nanmedian(v)), "missing": int(np.sum(np.isnan(v)))}
            for k, v in ball_err.items()
        },
        "track": {k: track[k] for k in ("rmse_raw_m", "rmse_ekf_m", "frames_with_ball", "frames")},
        "oracle_playouts": oracle.plays,
        "seconds": {
            "memory": t_mem - t0, "observation": t_obs - t_mem, "training": t_train - t_obs,
            "evaluation": t_eval - t_train, "total": time.perf_counter() - t0,
        },
        "files": {"memory": str(mem_path), "plot": str(out / "fig4_track.png"), "table2_plot": str(out / "table2.png")},
    }
    (out / "result.json").write_text(json.dumps(summary, indent=1, default=_json_default), encoding="utf-8")
    (out / "track.json").write_text(json.dumps(track), encoding="utf-8")
    be = summary["ball_error_at_decision_m"]
    log(f"  ball error at the decision: raw mean {be['raw']['mean']:.3f} m ({be['raw']['missing']} without a ball), "
        f"EKF mean {be['ekf']['mean']:.3f} m ({be['ekf']['missing']} without)")
    log(f"  wrote {out / 'result.json'}, {mem_path} in {summary['seconds']['total']:.1f} s")
    return summary


def summarize(out: Path, log: Callable[[str], None] = print) -> dict[str, Any]:
    """Paired statistics over the seeds run into ``out/seed-*/result.json``: ``summary.json`` + ``summary.png``."""
    from .common import mean_ci95, paired, pyplot, save_figure

    runs = sorted((json.loads(p.read_text(encoding="utf-8")) for p in out.glob("seed-*/result.json")),
                  key=lambda r: r["seed"])
    if not runs:
        raise SystemExit(f"no {out}/seed-*/result.json to summarize")
    seeds = [r["seed"] for r in runs]

    def acc(r, where, mode, lv):
        return r["table2_leave_one_out"][mode][lv]["accuracy"] if where == "loo" else r["table2"]["ekf"][mode][lv]["accuracy"]

    levels: dict[str, Any] = {}
    for lv in LEVELS:
        levels[lv] = {}
        for where in ("loo", "test"):
            per = {mode: [acc(r, where, mode, lv) for r in runs] for mode in MODES}
            tab = [r["table2_leave_one_out"] if where == "loo" else r["table2"]["ekf"] for r in runs]
            hits = {mode: [h for t in tab for h in t[mode][lv].get("hits", [])] for mode in ("rules", "mlp")}
            levels[lv][where] = {
                **{mode: {"per_seed": v, **mean_ci95(v)} for mode, v in per.items()},
                "mlp_minus_rules": paired(per["rules"], per["mlp"]),
                # the cases of every seed pooled, paired per case (correct 1 / wrong 0), in points
                "mlp_minus_rules_per_case": {k: (100.0 * v if isinstance(v, float) else
                                                 [100.0 * x for x in v] if isinstance(v, list) else v)
                                             for k, v in paired(hits["rules"], hits["mlp"]).items()},
            }
    maj = [r["majority_baseline"]["test_accuracy"] for r in runs]
    summary = {
        "experiment": "nao-adaptation summary",
        "seeds": seeds,
        "levels": levels,
        "majority_test": {"per_seed": maj, **mean_ci95(maj)},
        "skill_minus_majority": {m: paired(maj, levels["skill"]["test"][m]["per_seed"]) for m in ("rules", "mlp")},
        "mlp_differs_share": [r["mlp_vs_rules_ekf"]["share_any_level"] for r in runs],
        "paper_table2": {lv: PAPER_TABLE2[lv][2] for lv in LEVELS},
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=1, default=_json_default), encoding="utf-8")

    def ci(d):
        lo, hi = d["ci95"] or (math.nan, math.nan)
        return f"{d['mean']:6.1f} ({lo:6.1f} .. {hi:6.1f})"

    log(f"\nNAO Table 2 over seeds {seeds}: mean (95% interval over seeds); paper beside")
    log(f"{'LEVEL':<17}{'LOO rules':>24}{'LOO MLP':>24}{'test rules':>24}{'test MLP':>24}{'paper':>8}")
    for lv in LEVELS:
        L = levels[lv]
        log(f"{'Robot_' + lv.capitalize():<17}{ci(L['loo']['rules']):>24}{ci(L['loo']['mlp']):>24}"
            f"{ci(L['test']['rules']):>24}{ci(L['test']['mlp']):>24}{PAPER_TABLE2[lv][2]:>7.1f}%")
    log(f"majority baseline (test): {ci(summary['majority_test'])}; skill - majority: "
        f"rules {ci(summary['skill_minus_majority']['rules'])}, MLP {ci(summary['skill_minus_majority']['mlp'])}")
    log(f"MLP differs from the rules on {', '.join(f'{100 * x:.1f}%' for x in summary['mlp_differs_share'])} of the test cases")
    for lv in ("skill", "behavior", "primitive"):
        for where in ("loo", "test"):
            d = levels[lv][where]["mlp_minus_rules_per_case"]
            if d["n"]:
                log(f"  {lv:<9} MLP - rules, {where:<4} cases of all seeds paired: {ci(d)} points (n {d['n']})")

    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5), sharey=True)
    cols = {"retrieval": "tab:gray", "rules": "tab:blue", "mlp": "tab:red"}
    for ax, where, title in ((axes[0], "loo", "leave-one-out over the memory (paper's protocol)"),
                             (axes[1], "test", "perception test, EKF (80 observed situations)")):
        w = 0.2
        for k, mode in enumerate(MODES):
            for i, lv in enumerate(LEVELS):
                d = levels[lv][where][mode]
                x = i + (k - 1) * w
                ax.bar(x, d["mean"], w, color=cols[mode], alpha=0.6, label=mode if i == 0 else None)
                ax.plot([x] * len(d["per_seed"]), d["per_seed"], "k.", ms=4)
                if d["ci95"]:
                    ax.errorbar(x, d["mean"], yerr=[[d["mean"] - max(0.0, d["ci95"][0])], [min(100.0, d["ci95"][1]) - d["mean"]]],
                                color="k", capsize=2, lw=0.8)
        ax.plot(range(len(LEVELS)), [PAPER_TABLE2[lv][2] for lv in LEVELS], "k*", ms=9, label="paper 2 Table 2")
        if where == "test":
            ax.hlines(summary["majority_test"]["mean"], 0.5, 1.5, colors="k", linestyles="--", label="majority skill (test)")
        ax.set_xticks(range(len(LEVELS)), [lv for lv in LEVELS])
        ax.set_title(title, fontsize=10)
        ax.set_ylim(0, 102)
        ax.grid(axis="y", alpha=0.3)
    axes[0].set_ylabel("accuracy (%)")
    axes[1].legend(fontsize=7, loc="lower left")
    fig.suptitle(f"NAO Table 2 over seeds {seeds}: bars = mean, dots = seeds, whiskers = 95% t interval over seeds "
                 "(cut at 0 / 100)", fontsize=10)
    save_figure(fig, out / "summary.png")
    log(f"  wrote {out / 'summary.json'}, {out / 'summary.png'}")
    return summary


def _json_default(o: Any) -> Any:
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.floating,)):
        return float(o)
    if isinstance(o, set):
        return sorted(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


# ---------------------------------------------------------------- CLI
def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seed", type=int, default=1, help="the one seed of the run (default 1)")
    parser.add_argument("--out", type=Path, default=Path("results/nao-adaptation"), help="output folder")
    parser.add_argument("--quick", action="store_true", help="a small smoke run (100 memory / 20 test cases)")
    parser.add_argument("--seeds", type=int, nargs="+", help="run each seed into OUT/seed-N, then summarize over them")
    parser.add_argument("--summary-only", action="store_true",
                        help="only summarize the runs already in OUT/seed-*/result.json (paired statistics over seeds)")
    parser.add_argument(
        "--memory-only", action="store_true",
        help="only build the case memory and train its MLPs (write OUT/nao_memory.json for the controller)",
    )


def main(args: argparse.Namespace) -> int:
    if args.seed < 0:
        print(f"--seed must be >= 0, got {args.seed}", file=sys.stderr)
        return 2
    log = lambda s: print(s, flush=True)  # noqa: E731
    if getattr(args, "memory_only", False):
        build_memory_file(Path(args.out) / "nao_memory.json", args.seed, quick=bool(args.quick), log=log)
    elif getattr(args, "summary_only", False):
        summarize(Path(args.out), log=log)
    elif getattr(args, "seeds", None):
        if any(s < 0 for s in args.seeds):
            print(f"--seeds must be >= 0, got {args.seeds}", file=sys.stderr)
            return 2
        for s in args.seeds:
            run(s, Path(args.out) / f"seed-{s}", quick=bool(args.quick), log=log)
        summarize(Path(args.out), log=log)
    else:
        run(args.seed, Path(args.out), quick=bool(args.quick), log=log)
    return 0


if __name__ == "__main__":
    ap = argparse.ArgumentParser(prog="python -m team_runtime.apps.experiments.nao_adaptation", description=__doc__.splitlines()[0])
    add_arguments(ap)
    sys.exit(main(ap.parse_args()))
