"""What the monitor page draws, aggregated from the field's messages (pure: no network).

:class:`MonitorState` takes raw ``(key, payload)`` samples as the bus delivers
them — :class:`~team_runtime.messages.Clock`, :class:`~team_runtime.messages.Truth`,
:class:`~team_runtime.messages.RefereeEvent` and every robot's
:class:`~team_runtime.messages.Telemetry` — keeps the newest of each, and
turns them into two JSON documents for the page:

* :meth:`MonitorState.scene` once per connection: the pitch geometry
  (:mod:`team_runtime.specs`) and the camera and body of each robot model;
* :meth:`MonitorState.frame` for every update: clock, truth (robots, ball,
  score, game state), the newest telemetry per robot and the last referee
  events.

Samples arrive on the bus's threads; every method takes the one lock.
"""

from __future__ import annotations

import threading
from collections import deque
from enum import Enum
from typing import Any

from team_runtime import codec
from team_runtime import messages as M
from team_runtime.keys import KeyExprError, parse
from team_runtime.specs import PitchSpec, RobotSpec, SpecError, load_robot

EVENTS_KEPT = 8  #: referee events shown on the page (the newest)
DEFAULT_MODEL = "aibo-ers7"  #: the model drawn for a robot that has not reported telemetry yet


def to_json(obj: Any) -> Any:
    """A message (nested messages, enums, tuples) as plain JSON values, messages as objects by field name."""
    if isinstance(obj, M.Message):
        return {name: to_json(getattr(obj, name)) for name in obj.__struct_fields__}
    if isinstance(obj, Enum):
        return obj.value
    if isinstance(obj, (tuple, list)):
        return [to_json(x) for x in obj]
    return obj


def pitch_json(p: PitchSpec) -> dict[str, Any]:
    """The pitch geometry the page draws to scale (m)."""
    g = p.goals
    return {
        "name": p.name, "length": p.length, "width": p.width, "walls": p.walls,
        "carpet_length": p.carpet_length, "carpet_width": p.carpet_width, "ball_radius": p.ball_radius,
        "goals": {"width": g.width, "depth": g.depth, "post_radius": g.post_radius, "plus_x_color": g.plus_x_color, "minus_x_color": g.minus_x_color},
        "beacons": [{"tag": b.tag, "x": b.x, "y": b.y, "radius": b.radius} for b in p.beacons],
    }


def model_json(r: RobotSpec) -> dict[str, Any]:
    """Camera (field of view in rad, image size in px) and body (m) of a robot model."""
    c = r.camera
    return {"name": r.name, "hfov": c.hfov, "vfov": c.vfov, "width_px": c.width_px, "height_px": c.height_px,
            "camera_forward": c.forward, "body_length": r.body.length, "body_width": r.body.width}


class MonitorState:
    """The newest clock, truth, telemetry per robot and referee events of one field."""

    def __init__(self, field: str, pitch: PitchSpec):
        self.field = field
        self.pitch = pitch
        self._lock = threading.Lock()
        self._models: dict[str, dict[str, Any]] = {}
        self._model_of: dict[str, str] = {}
        self.clock: M.Clock | None = None
        self.truth: M.Truth | None = None
        self.telemetry: dict[str, M.Telemetry] = {}
        self.events: deque[M.RefereeEvent] = deque(maxlen=EVENTS_KEPT)
        self.version = 0  #: grows with every accepted message
        self.rejected = 0  #: samples that were not a valid message for their key
        self.recording: str | None = None  #: the recording's file name when the page replays one (None: live)
        self.timeline: dict[str, Any] | None = None  #: the replay timeline (:mod:`.timeline`), None when live
        self._model(DEFAULT_MODEL)

    def clear(self) -> None:
        """Forget clock, truth, telemetry and events (a timeline seeks); the models stay known."""
        with self._lock:
            self.clock = self.truth = None
            self.telemetry.clear()
            self.events.clear()
            self.version += 1

    def set_timeline(self, info: dict[str, Any]) -> None:
        """The replay timeline's position, speed and play state, sent with every frame."""
        with self._lock:
            self.timeline = info
            self.version += 1

    def _model(self, name: str) -> dict[str, Any] | None:
        if name not in self._models:
            try:
                self._models[name] = model_json(load_robot(name))
            except SpecError:
                return None
        return self._models[name]

    # ------------------------------------------------------------ input

    def on_sample(self, key: str, payload: bytes) -> bool:
        """Take one sample; False (and counted) when it is not a valid message for its key."""
        try:
            info = parse(key)
        except KeyExprError:
            self.rejected += 1
            return False
        expect = {"clock": M.Clock, "truth": M.Truth, "referee": M.RefereeEvent, "telemetry": M.Telemetry}.get(info.kind)
        if expect is None:
            return False
        try:
            msg = codec.decode(payload, expect)
        except codec.DecodeError:
            self.rejected += 1
            return False
        with self._lock:
            if expect is M.Clock:
                self.clock = msg
            elif expect is M.Truth:
                self.truth = msg
            elif expect is M.RefereeEvent:
                self.events.append(msg)
            else:
                rid = f"{msg.team}/{msg.number}"
                if rid != f"{info.team}/{info.number}":
                    self.rejected += 1
                    return False
                self.telemetry[rid] = msg
                if self._model(msg.model) is not None:
                    self._model_of[rid] = msg.model
            self.version += 1
        return True

    # ------------------------------------------------------------ output

    def scene(self) -> dict[str, Any]:
        with self._lock:
            return {"type": "scene", "field": self.field, "pitch": pitch_json(self.pitch), "models": dict(self._models),
                    "default_model": DEFAULT_MODEL, "recording": self.recording}

    def frame(self) -> dict[str, Any]:
        with self._lock:
            t = self.truth
            truth = None
            if t is not None:
                truth = {
                    "tick": t.tick, "sim_time": t.sim_time, "state": t.state.value,
                    "score": {"blue": t.score_blue, "red": t.score_red},
                    "ball": {"x": t.ball_x, "y": t.ball_y, "vx": t.ball_vx, "vy": t.ball_vy},
                    "robots": [
                        {"id": f"{r.team}/{r.number}", "team": r.team, "number": r.number, "x": r.pose.x, "y": r.pose.y,
                         "theta": r.pose.theta, "head_pan": r.head_pan, "head_nod": r.head_nod, "penalized": r.penalized,
                         "model": self._model_of.get(f"{r.team}/{r.number}", DEFAULT_MODEL)}
                        for r in t.robots
                    ],
                }
            return {
                "type": "frame",
                "version": self.version,
                "clock": to_json(self.clock) if self.clock is not None else None,
                "truth": truth,
                "telemetry": {rid: to_json(m) for rid, m in sorted(self.telemetry.items())},
                "models": dict(self._models),
                "events": [to_json(e) for e in reversed(self.events)],
                "timeline": dict(self.timeline) if self.timeline is not None else None,
            }
