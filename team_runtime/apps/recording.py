"""MCAP recordings of a field: writing, reading, seeking (pure: no Zenoh).

File layout (written by :class:`RecordingWriter`, ``team-runtime record``):

* profile ``team-runtime``; one **channel per key** (topic = the Zenoh key,
  e.g. ``rc/m1/truth``), message encoding ``team-runtime-msgpack`` (the raw
  payload of :mod:`team_runtime.codec`: version byte, type byte, msgpack);
  the channel's **schema name is the message type** (``Truth``,
  ``Perception``, ...; the type byte of the first payload), schema encoding
  ``team-runtime-msgpack``, schema data a JSON list of the message's fields;
  a payload that is not a codec message gets schema ``raw``;
* ``log_time`` = ``publish_time`` = the receive time in ns since the Unix
  epoch (wall clock of the recorder);
* channel ``/topview`` (schema ``foxglove.SceneUpdate``, encoding ``json``,
  the JSON schema embedded): one scene per :class:`~team_runtime.messages.Truth`
  with the pitch lines, every robot as a cube with a heading arrow in its
  team colour and the ball as a sphere, in frame ``pitch`` (metres, origin at
  the centre spot), so that Foxglove's 3D panel shows the match;
* metadata record ``team-runtime``: field, pitch, start time.

:class:`Recording` opens a file, checks it completely (a truncated or corrupt
file raises :class:`RecordingError` naming the file and the problem) and
iterates it as ``(key, receive_time_ns, payload)``; :meth:`Recording.seek`
finds the first message at or after a time (for a timeline).
"""

from __future__ import annotations

import bisect
import json
import math
import os
from pathlib import Path
from typing import Any, Iterator

from team_runtime import codec
from team_runtime import messages as M

PROFILE = "team-runtime"
MESSAGE_ENCODING = "team-runtime-msgpack"
TOPVIEW_TOPIC = "/topview"
TOPVIEW_SCHEMA = "foxglove.SceneUpdate"
FRAME_ID = "pitch"
METADATA_NAME = "team-runtime"

#: colours (RGBA 0..1) of the teams and the ball in the top view
TEAM_COLOURS = {"blue": (0.12, 0.35, 0.95, 1.0), "red": (0.9, 0.15, 0.15, 1.0)}
BALL_COLOUR = (1.0, 0.45, 0.75, 1.0)  # the four-legged league's pink ball
LINE_COLOUR = (1.0, 1.0, 1.0, 1.0)
ROBOT_BOX_M = (0.30, 0.18, 0.20)  #: drawn robot size (Aibo ERS-7 body, about 30 x 18 cm), m
BALL_DIAMETER_M = 0.08  #: drawn ball (four-legged league ball, 80 mm), m


class RecordingError(ValueError):
    """A recording that cannot be written or read; names the file and the problem."""


def _rgba(c: tuple[float, float, float, float]) -> dict[str, float]:
    return {"r": c[0], "g": c[1], "b": c[2], "a": c[3]}


def _quat_z(theta: float) -> dict[str, float]:
    return {"x": 0.0, "y": 0.0, "z": math.sin(theta / 2.0), "w": math.cos(theta / 2.0)}


_VEC3 = {"type": "object", "properties": {k: {"type": "number"} for k in "xyz"}}
_QUAT = {"type": "object", "properties": {k: {"type": "number"} for k in "xyzw"}}
_POSE = {"type": "object", "properties": {"position": _VEC3, "orientation": _QUAT}}
_COLOR = {"type": "object", "properties": {k: {"type": "number"} for k in "rgba"}}
_TIME = {"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}}

#: JSON schema of foxglove.SceneUpdate (the fields this recorder writes; Foxglove's schemas repository, SceneUpdate.json)
SCENE_UPDATE_JSON_SCHEMA: dict[str, Any] = {
    "title": "foxglove.SceneUpdate",
    "description": "An update to the entities displayed in a 3D scene",
    "$comment": "Subset of https://github.com/foxglove/schemas (jsonschema/SceneUpdate.json)",
    "type": "object",
    "properties": {
        "deletions": {"type": "array", "items": {"type": "object", "properties": {
            "timestamp": _TIME, "type": {"type": "integer"}, "id": {"type": "string"}}}},
        "entities": {"type": "array", "items": {"type": "object", "properties": {
            "timestamp": _TIME,
            "frame_id": {"type": "string"},
            "id": {"type": "string"},
            "lifetime": {"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}},
            "frame_locked": {"type": "boolean"},
            "metadata": {"type": "array", "items": {"type": "object", "properties": {
                "key": {"type": "string"}, "value": {"type": "string"}}}},
            "arrows": {"type": "array", "items": {"type": "object", "properties": {
                "pose": _POSE, "shaft_length": {"type": "number"}, "shaft_diameter": {"type": "number"},
                "head_length": {"type": "number"}, "head_diameter": {"type": "number"}, "color": _COLOR}}},
            "cubes": {"type": "array", "items": {"type": "object", "properties": {
                "pose": _POSE, "size": _VEC3, "color": _COLOR}}},
            "spheres": {"type": "array", "items": {"type": "object", "properties": {
                "pose": _POSE, "size": _VEC3, "color": _COLOR}}},
            "lines": {"type": "array", "items": {"type": "object", "properties": {
                "type": {"type": "integer"}, "pose": _POSE, "thickness": {"type": "number"},
                "scale_invariant": {"type": "boolean"}, "points": {"type": "array", "items": _VEC3},
                "color": _COLOR, "colors": {"type": "array", "items": _COLOR},
                "indices": {"type": "array", "items": {"type": "integer"}}}}},
            "texts": {"type": "array", "items": {"type": "object", "properties": {
                "pose": _POSE, "billboard": {"type": "boolean"}, "font_size": {"type": "number"},
                "scale_invariant": {"type": "boolean"}, "color": _COLOR, "text": {"type": "string"}}}},
        }}},
    },
}

_LINE_LIST = 2  #: foxglove LineType LINE_LIST


def _pose(x: float, y: float, z: float, theta: float = 0.0) -> dict[str, Any]:
    return {"position": {"x": x, "y": y, "z": z}, "orientation": _quat_z(theta)}


def pitch_lines(half_length: float, half_width: float, goal_half_width: float, goal_depth: float) -> list[tuple[float, float, float, float]]:
    """Line segments (x0, y0, x1, y1) of the pitch: boundary, halfway line and both goals, m."""
    L, W, g, d = half_length, half_width, goal_half_width, goal_depth
    segs = [(-L, -W, L, -W), (L, -W, L, W), (L, W, -L, W), (-L, W, -L, -W), (0.0, -W, 0.0, W)]
    for sx in (-1.0, 1.0):
        x0, x1 = sx * L, sx * (L + d)
        segs += [(x0, -g, x1, -g), (x1, -g, x1, g), (x1, g, x0, g)]
    return segs


def pitch_geometry(name_or_path: str) -> tuple[float, float, float, float]:
    """(half length, half width, goal half width, goal depth) of a shipped pitch or pitch TOML, m."""
    from team_runtime.specs import load_pitch

    p = load_pitch(name_or_path)
    return p.half_length, p.half_width, p.goals.width / 2.0, p.goals.depth


def scene_update(truth: M.Truth, stamp_ns: int, lines: list[tuple[float, float, float, float]]) -> dict[str, Any]:
    """A foxglove.SceneUpdate (as a JSON-ready dict) of one :class:`Truth`."""
    ts = {"sec": stamp_ns // 1_000_000_000, "nsec": stamp_ns % 1_000_000_000}
    base = {"timestamp": ts, "frame_id": FRAME_ID, "lifetime": {"sec": 0, "nsec": 0}, "frame_locked": False}
    pts = []
    for x0, y0, x1, y1 in lines:
        pts += [{"x": x0, "y": y0, "z": 0.0}, {"x": x1, "y": y1, "z": 0.0}]
    entities = [{
        **base, "id": "pitch",
        "metadata": [{"key": "score", "value": f"blue {truth.score_blue} : {truth.score_red} red"},
                     {"key": "state", "value": truth.state.value}, {"key": "tick", "value": str(truth.tick)}],
        "lines": [{"type": _LINE_LIST, "pose": _pose(0, 0, 0), "thickness": 0.02, "scale_invariant": False,
                   "points": pts, "color": _rgba(LINE_COLOUR), "colors": [], "indices": []}],
        "texts": [{"pose": _pose(0.0, 0.0, 0.6), "billboard": True, "font_size": 0.25, "scale_invariant": False,
                   "color": _rgba(LINE_COLOUR),
                   "text": f"blue {truth.score_blue} : {truth.score_red} red  {truth.sim_time:.1f} s"}],
    }]
    bx, by, bz = ROBOT_BOX_M
    for r in truth.robots:
        c = TEAM_COLOURS.get(r.team, (0.6, 0.6, 0.6, 1.0))
        entities.append({
            **base, "id": f"robot/{r.team}/{r.number}", "metadata": [{"key": "penalized", "value": str(r.penalized)}],
            "cubes": [{"pose": _pose(r.pose.x, r.pose.y, bz / 2, r.pose.theta), "size": {"x": bx, "y": by, "z": bz}, "color": _rgba(c)}],
            "arrows": [{"pose": _pose(r.pose.x, r.pose.y, bz + 0.02, r.pose.theta), "shaft_length": 0.25, "shaft_diameter": 0.03,
                        "head_length": 0.08, "head_diameter": 0.07, "color": _rgba(c)}],
            "texts": [{"pose": _pose(r.pose.x, r.pose.y, bz + 0.15), "billboard": True, "font_size": 0.15,
                       "scale_invariant": False, "color": _rgba(c), "text": str(r.number)}],
        })
    d = BALL_DIAMETER_M
    entities.append({**base, "id": "ball", "metadata": [],
                     "spheres": [{"pose": _pose(truth.ball_x, truth.ball_y, d / 2), "size": {"x": d, "y": d, "z": d}, "color": _rgba(BALL_COLOUR)}]})
    return {"deletions": [], "entities": entities}


def message_type(payload: bytes) -> str:
    """The message type named by a payload's header (``Truth``...), or ``raw``."""
    if len(payload) >= 2 and payload[0] in codec.READ_VERSIONS:
        cls = M.MESSAGE_TYPES.get(payload[1])
        if cls is not None:
            return cls.__name__
    return "raw"


def _schema_data(name: str) -> bytes:
    cls = next((c for c in M.MESSAGE_TYPES.values() if c.__name__ == name), None)
    fields = list(cls.__struct_fields__) if cls is not None else []
    return json.dumps({"type": name, "wire": "codec v%d: version byte, type byte, msgpack array" % codec.SCHEMA_VERSION, "fields": fields}).encode()


class RecordingWriter:
    """Writes one MCAP file; refuses to overwrite an existing file.

    ``pitch`` (:func:`pitch_geometry`) draws the lines of
    the top view; ``None`` writes the top view without lines.
    """

    def __init__(self, path: str | Path, *, field: str, pitch: tuple[float, float, float, float] | None, pitch_name: str = "", start_ns: int = 0):
        from mcap.writer import CompressionType, Writer

        self.path = Path(path)
        try:
            self._fh = open(self.path, "xb")  # never overwrite
        except FileExistsError:
            raise RecordingError(f"{self.path} exists; not overwriting it (choose another -o)") from None
        except OSError as exc:
            raise RecordingError(f"cannot create {self.path}: {exc.strerror}") from None
        self._w = Writer(self._fh, compression=CompressionType.ZSTD, enable_data_crcs=True)
        self._w.start(profile=PROFILE, library="team-runtime record")
        self._w.add_metadata(METADATA_NAME, {"field": field, "pitch": pitch_name, "start_ns": str(start_ns)})
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._seq: dict[int, int] = {}
        self._lines = pitch_lines(*pitch) if pitch else []
        sid = self._w.register_schema(TOPVIEW_SCHEMA, "jsonschema", json.dumps(SCENE_UPDATE_JSON_SCHEMA).encode())
        self._topview = self._w.register_channel(TOPVIEW_TOPIC, "json", sid)
        self.count = 0
        self.closed = False

    def _channel(self, key: str, payload: bytes) -> int:
        ch = self._channels.get(key)
        if ch is None:
            name = message_type(payload)
            sid = self._schemas.get(name)
            if sid is None:
                sid = self._schemas[name] = self._w.register_schema(name, MESSAGE_ENCODING, _schema_data(name))
            ch = self._channels[key] = self._w.register_channel(key, MESSAGE_ENCODING, sid, {"type": name})
        return ch

    def _add(self, ch: int, t_ns: int, data: bytes) -> None:
        seq = self._seq.get(ch, 0)
        self._seq[ch] = seq + 1
        self._w.add_message(ch, log_time=t_ns, data=data, publish_time=t_ns, sequence=seq)

    def write(self, key: str, t_ns: int, payload: bytes) -> None:
        """One received sample; a Truth also adds a top-view scene."""
        self._add(self._channel(key, payload), t_ns, payload)
        self.count += 1
        if len(payload) >= 2 and payload[1:2] == b"\x05" and message_type(payload) == "Truth":
            try:
                truth = codec.decode(payload, M.Truth)
            except codec.DecodeError:
                return  # recorded raw; no scene for a malformed truth
            self._add(self._topview, t_ns, json.dumps(scene_update(truth, t_ns, self._lines)).encode())

    def close(self) -> None:
        """Finish the file (summary, index, footer) so that it is valid."""
        if self.closed:
            return
        self.closed = True
        try:
            self._w.finish()
        finally:
            self._fh.flush()
            os.fsync(self._fh.fileno())
            self._fh.close()


class Recording:
    """A recording read completely at open: ``(key, receive_time_ns, payload)`` in time order."""

    def __init__(self, path: str | Path):
        from mcap.reader import NonSeekingReader, make_reader

        self.path = Path(path)
        if not self.path.is_file():
            raise RecordingError(f"{self.path} does not exist")
        self.keys: set[str] = set()
        self.types: dict[str, str] = {}
        self.metadata: dict[str, str] = {}
        items: list[tuple[str, int, bytes]] = []
        try:
            with open(self.path, "rb") as fh:
                summary = make_reader(fh).get_summary()
                if summary is None:
                    raise RecordingError(f"{self.path}: no summary section (the file is truncated or was not finished)")
            with open(self.path, "rb") as fh:
                # one linear pass checking the chunk and data-section CRCs, to the footer
                reader = NonSeekingReader(fh, validate_crcs=True)
                for schema, channel, msg in reader.iter_messages(log_time_order=False):
                    if channel.message_encoding != MESSAGE_ENCODING:
                        continue  # the top view and other derived channels
                    items.append((channel.topic, msg.log_time, bytes(msg.data)))
                    if channel.topic not in self.types:
                        self.types[channel.topic] = schema.name if schema is not None else "raw"
            with open(self.path, "rb") as fh:
                for m in make_reader(fh).iter_metadata():
                    if m.name == METADATA_NAME:
                        self.metadata = dict(m.metadata)
            expected = sum(n for cid, n in summary.statistics.channel_message_counts.items()
                           if summary.channels[cid].message_encoding == MESSAGE_ENCODING) if summary.statistics else len(items)
        except RecordingError:
            raise
        except Exception as exc:  # mcap raises many unrelated classes on damaged input
            raise RecordingError(f"{self.path}: not a readable MCAP file (truncated or corrupt): {type(exc).__name__}: {exc}") from None
        if expected != len(items):
            raise RecordingError(f"{self.path}: {len(items)} messages readable, the summary says {expected} (corrupt)")
        items.sort(key=lambda it: it[1])  # receive-time order (stable: file order among equal times)
        self._items = items
        self._times = [t for _, t, _ in items]
        self.keys = {k for k, _, _ in items}

    def __len__(self) -> int:
        return len(self._items)

    def __iter__(self) -> Iterator[tuple[str, int, bytes]]:
        return iter(self._items)

    def __getitem__(self, i: int) -> tuple[str, int, bytes]:
        return self._items[i]

    @property
    def start_ns(self) -> int:
        return self._times[0] if self._times else 0

    @property
    def end_ns(self) -> int:
        return self._times[-1] if self._times else 0

    @property
    def duration_s(self) -> float:
        return (self.end_ns - self.start_ns) / 1e9

    def seek(self, t_ns: int) -> int:
        """Index of the first message received at or after ``t_ns`` (``len(self)`` past the end)."""
        return bisect.bisect_left(self._times, t_ns)

    def iter_from(self, t_ns: int) -> Iterator[tuple[str, int, bytes]]:
        """Messages from ``t_ns`` on (a timeline's seek)."""
        for i in range(self.seek(t_ns), len(self._items)):
            yield self._items[i]

    def truths(self) -> Iterator[tuple[int, M.Truth]]:
        """``(receive_time_ns, Truth)`` of every valid Truth (for pictures of the match)."""
        for key, t, payload in self._items:
            if message_type(payload) == "Truth":
                try:
                    yield t, codec.decode(payload, M.Truth)
                except codec.DecodeError:
                    continue
