"""The referee: game states, kick-off, goals and score, out of bounds, match clock (issue item 5).

A pure state machine.  The simulation calls :meth:`Referee.on_step` after
every physics step (ball position: goals, ball out) and :meth:`on_tick` after
every control tick (state timers, match clock, robots leaving the field); the
referee answers with :class:`Action` s that the simulation carries out
(placing the ball, the kick-off formation, penalizing robots) and queues
:class:`team_runtime.messages.RefereeEvent` s.

Match flow (SPL rules; the 2005 four-legged rules have the same states)::

    INITIAL --initial_s--> READY --ready_s--> SET --set_s--> PLAYING --goal--> READY ...
                                               (kick-off formation placed)    (kick-off for the conceding team)
    PLAYING --match_duration_s of playing time--> FINISHED

The referee places the robots in their kick-off formation when SET begins
(the SPL "manual placement"), because simulated agents are not required to
walk to their positions during READY.  Only READY and PLAYING allow walking.

Rules implemented (SPL rules 2023; the four-legged field has walls, so the
ball is never out there):

* **goal**: the ball wholly over the goal line between the posts; the team
  attacking that goal scores (blue attacks +x);
* **kick-in**: ball wholly over a touch line: placed on the touch line where
  it left, for the opponents of the team that touched it last;
* **goal kick / corner kick**: ball wholly over a goal line outside the goal:
  touched last by the attackers of that goal -> goal kick, ball at the corner
  of the goal area on that side; touched last by the defenders -> corner
  kick for the attackers, ball at the corner of the field on that side
  (unknown last touch counts as the attackers);
* **leaving the field** (SPL, when ``penalties`` is on): a robot whose centre
  is more than ``leave_field_margin`` beyond the lines is penalized for
  ``penalty_s``, taken off the pitch, then put back on its own touch line.

In a training scenario (``mode = "scenario"``) a goal or an out either
finishes the episode (``on_goal`` / ``on_out = "finish"``) or is handled as
in a match (``"kickoff"`` / ``"place"``); ``duration_s`` ends it on time.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from team_runtime.messages import GameState, RefereeEvent

from .config import RefereeConfig
from .pitch import FieldGeometry

WALKING_STATES = frozenset({GameState.READY, GameState.PLAYING})


@dataclass(frozen=True)
class Rules:
    """How a scenario lets the referee behave."""

    start_state: GameState = GameState.PLAYING
    on_goal: str = "finish"  #: "finish" or "kickoff"
    on_out: str = "finish"  #: "finish" or "place"
    duration_s: float | None = None
    penalties: bool = False
    kickoff_team: str = "blue"

    def __post_init__(self) -> None:
        if self.on_goal not in ("finish", "kickoff"):
            raise ValueError(f"on_goal must be 'finish' or 'kickoff', got {self.on_goal!r}")
        if self.on_out not in ("finish", "place"):
            raise ValueError(f"on_out must be 'finish' or 'place', got {self.on_out!r}")
        if self.kickoff_team not in ("blue", "red"):
            raise ValueError(f"kickoff_team must be blue or red, got {self.kickoff_team!r}")
        if self.duration_s is not None and not self.duration_s > 0:
            raise ValueError(f"duration_s must be > 0, got {self.duration_s!r}")


@dataclass(frozen=True)
class Action:
    """Something the referee wants done on the pitch."""

    kind: str  #: "kickoff_placement", "place_ball", "penalize", "unpenalize"
    team: str = ""
    x: float = 0.0
    y: float = 0.0
    robot: int = -1


def _other(team: str) -> str:
    return "red" if team == "blue" else "blue"


class Referee:
    """Game controller of one simulation."""

    def __init__(self, geometry: FieldGeometry, cfg: RefereeConfig, ids: list[tuple[str, int]], rules: Rules, full_time: bool = False):
        self.geo = geometry
        self.full_time = full_time  #: a match: FINISHED after ``match_duration_s`` of playing time
        self.cfg = cfg
        self.ids = list(ids)  #: (team, number) of each robot index
        self.teams = [team for team, _ in self.ids]
        self.rules = rules
        self.events: list[RefereeEvent] = []
        self.reset(0, 0.0)

    # ------------------------------------------------------------ state

    def reset(self, tick: int, sim_time: float) -> None:
        self.state = self.rules.start_state
        self.score = {"blue": 0, "red": 0}
        self.kickoff_team = self.rules.kickoff_team
        self.state_since = sim_time
        self.started = sim_time
        self.playing_time = 0.0
        self.penalty_until: dict[int, float] = {}
        self.goals: list[tuple[int, str]] = []  #: (tick, scoring team)

    def _event(self, tick: int, t: float, kind: str, team: str = "", detail: str = "") -> None:
        self.events.append(
            RefereeEvent(tick, t, kind, self.state, team, detail, self.score["blue"], self.score["red"])
        )

    def _set_state(self, tick: int, t: float, new: GameState, detail: str = "") -> None:
        old, self.state = self.state, new
        self.state_since = t
        self._event(tick, t, "state", "", detail or f"{old.value} -> {new.value}")

    def drain(self) -> list[RefereeEvent]:
        out, self.events = self.events, []
        return out

    @property
    def may_walk(self) -> bool:
        return self.state in WALKING_STATES

    # ------------------------------------------------------------ ball

    def on_step(self, tick: int, t: float, bx: float, by: float, last_touch: int | None) -> list[Action]:
        """After a physics step: goals and the ball leaving the field (PLAYING only)."""
        if self.state is not GameState.PLAYING:
            return []
        side = self.geo.goal_side(bx, by)
        if side:
            scorer = "blue" if side > 0 else "red"
            self.score[scorer] += 1
            self.goals.append((tick, scorer))
            self._event(tick, t, "goal", scorer, f"{scorer} scores at {'+x' if side > 0 else '-x'}")
            if self.rules.on_goal == "finish":
                self._set_state(tick, t, GameState.FINISHED, "playing -> finished (goal)")
            else:
                self.kickoff_team = _other(scorer)
                self._set_state(tick, t, GameState.READY, f"playing -> ready (kick-off {self.kickoff_team})")
            return []
        where = self.geo.ball_out(bx, by)
        if not where:
            return []
        toucher = self.teams[last_touch] if last_touch is not None else ""
        p = self.geo.pitch
        L2, W2 = p.half_length, p.half_width
        if where == "touch":
            team = _other(toucher) if toucher else ""
            x = float(np.clip(bx, -L2, L2))
            y = float(np.sign(by)) * (W2 - self.cfg.kick_in_offset)
            kind = "kick_in"
        else:
            sx, sy = float(np.sign(bx)), float(np.sign(by)) or 1.0
            attackers = "blue" if sx > 0 else "red"  # the team attacking the goal at this end
            defenders = _other(attackers)
            if toucher == defenders:
                team, kind = attackers, "corner_kick"
                x, y = sx * L2, sy * W2
            else:
                team, kind = defenders, "goal_kick"
                x, y = sx * (L2 - self.cfg.goal_area_length), sy * self.cfg.goal_area_width / 2.0
        self._event(tick, t, "out", team, f"{kind} for {team or 'nobody'} at ({x:.2f}, {y:.2f}); last touch {toucher or 'nobody'}")
        if self.rules.on_out == "finish":
            self._set_state(tick, t, GameState.FINISHED, "playing -> finished (ball out)")
            return []
        return [Action("place_ball", team, x, y)]

    # ------------------------------------------------------------ timers

    def on_tick(self, tick: int, t: float, dt: float, robot_xy: np.ndarray, penalized: np.ndarray) -> list[Action]:
        """After a control tick of ``dt`` seconds: state timers, match clock, penalties."""
        acts: list[Action] = []
        cfg, st = self.cfg, self.state
        since = t - self.state_since
        if st is GameState.PLAYING:
            self.playing_time += dt
        if self.rules.duration_s is not None and st is not GameState.FINISHED and t - self.started >= self.rules.duration_s - 1e-9:
            self._set_state(tick, t, GameState.FINISHED, f"{st.value} -> finished (time up)")
            return acts
        if st is GameState.INITIAL and since >= cfg.initial_s - 1e-9:
            self._set_state(tick, t, GameState.READY)
        elif st is GameState.READY and since >= cfg.ready_s - 1e-9:
            self._set_state(tick, t, GameState.SET)
            acts.append(Action("kickoff_placement", self.kickoff_team))
        elif st is GameState.SET and since >= cfg.set_s - 1e-9:
            self._set_state(tick, t, GameState.PLAYING)
            self._event(tick, t, "kickoff", self.kickoff_team, f"kick-off {self.kickoff_team}")
        elif st is GameState.PLAYING and self.full_time and self.playing_time >= cfg.match_duration_s - 1e-9:
            self._set_state(tick, t, GameState.FINISHED, "playing -> finished (full time)")
        # penalties: expiry, then robots leaving the field
        for i, until in sorted(self.penalty_until.items()):
            if t >= until - 1e-9:
                del self.penalty_until[i]
                acts.append(Action("unpenalize", self.teams[i], robot=i))
        if self.rules.penalties and not self.geo.pitch.walls and self.state is GameState.PLAYING:
            m = cfg.leave_field_margin
            out = (np.abs(robot_xy[:, 0]) > self.geo.pitch.half_length + m) | (np.abs(robot_xy[:, 1]) > self.geo.pitch.half_width + m)
            for i in np.nonzero(out & ~penalized)[0].tolist():
                if i in self.penalty_until:
                    continue
                self.penalty_until[i] = t + cfg.penalty_s
                self._event(tick, t, "out", self.teams[i], f"penalty leaving_field {self.ids[i][0]}/{self.ids[i][1]} for {cfg.penalty_s:g} s")
                acts.append(Action("penalize", self.teams[i], robot=i))
        return acts
