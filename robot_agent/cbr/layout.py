"""A behaviour's feature layout: which objects its case instance uses (paper 1 §3.1, §4.1).

§3.1: "each behavior may require a different input instance ... The expert
only needs to decide which behavior to implement ..., which features and
outputs are relevant".  A :class:`BehaviourLayout` is that decision, read
from ``config/behaviours.toml`` or built in code:

* ``slots`` — the objects, each a :class:`SlotSpec` (name, kind, optional
  exact ``tag`` or ``role``).  Paper §4.1's seek-ball: a ball and up to 3
  robots, each mate or rival; we give mates and rivals their own slots
  (``mate1..3``, ``rival1..3``) so that the presence index of Eq. 1 tells a
  mate from a rival (paper §4.3: "one rival and one mate" needs more cases
  than "two rivals" because the actions differ), with ``max_robots = 3``
  capping the robots kept.  Slots of one kind fill nearest first (largest
  image area; ties by ``u``, then ``v``).
* per slot, 4 features: ``<slot>.x``, ``<slot>.y``, ``<slot>.area``,
  ``<slot>.clipped``; then ``head.pan``, ``head.nod`` when ``head`` is set;
  then ``scalar.<name>`` for each declared scalar.
* the presence index (Eq. 1): bit ``i`` of the mask is set when slot ``i``
  is present.

:meth:`BehaviourLayout.instance_from_camera` turns a list of
``team_runtime.messages.CameraObject`` plus the measured head angles
(radians) into the behaviour's :class:`~robot_agent.cbr.case.InputInstance`,
normalizing pan and nod over the robot's head range
(``team_runtime.specs.load_robot(...).head``) and each area by the kind's
maximum expected area (§3.1: "All features are normalized with respect to
their maximum expected values").
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from .case import OBJECT_KINDS, CaseError, InputInstance, SceneObject
from team_runtime import config as _config

from .config import BehaviourFile, BehavioursFile, ConfigError, load_cbr_file

SLOT_FEATURES = ("x", "y", "area", "clipped")  #: features per object slot (§3.1)
ROBOT_KINDS = ("mate", "rival")
#: measured head angles may overshoot the joint range by sensor noise; beyond this it is an error, rad
HEAD_RANGE_SLACK_RAD = math.radians(1.0)
OUTPUTS = ("motion", "behaviour")


@dataclass(frozen=True)
class SlotSpec:
    """One object slot of a behaviour's instance."""

    name: str
    kind: str  #: ball, mate, rival, goal, beacon
    tag: str = ""  #: exact camera tag required (goals, beacons), or empty
    role: str = ""  #: a role resolved to a tag when the instance is built (e.g. "opponent")

    def __post_init__(self) -> None:
        if not self.name or "." in self.name:
            raise ConfigError(f"slot name {self.name!r} must be non-empty and contain no '.'")
        if self.kind not in OBJECT_KINDS:
            raise ConfigError(f"slot {self.name!r}: kind {self.kind!r} must be one of {', '.join(OBJECT_KINDS)}")
        if self.tag and self.role:
            raise ConfigError(f"slot {self.name!r}: give a tag or a role, not both")


@dataclass(frozen=True)
class BehaviourLayout:
    """The feature layout of one behaviour (see the module docstring)."""

    name: str
    slots: tuple[SlotSpec, ...]
    head: bool = True
    scalars: tuple[str, ...] = ()
    max_robots: int | None = None  #: keep at most this many mates+rivals (nearest first)
    target: str | None = None  #: slot kind or slot name the potential field attracts to (Eq. 2)
    obstacles: tuple[str, ...] = ()  #: kinds that repel in the potential field and count for safety (Eq. 4)
    reactive: bool = True  #: null-motion cases are removable (§3.3)
    output: str = "motion"  #: "motion" or "behaviour"
    discretization: str | None = "coarse"  #: preset name, or None for raw normalized features
    area_max: tuple[tuple[str, float], ...] = ()  #: kind -> max expected image area (default 1)
    weights: tuple[tuple[str, float], ...] = ()  #: feature type or name -> weight (default 1)
    description: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        for attr in ("area_max", "weights"):
            v = getattr(self, attr)
            if isinstance(v, Mapping):
                v = tuple(v.items())
            object.__setattr__(self, attr, tuple(sorted((str(k), float(x)) for k, x in v)))
        object.__setattr__(self, "slots", tuple(self.slots))
        object.__setattr__(self, "scalars", tuple(self.scalars))
        object.__setattr__(self, "obstacles", tuple(self.obstacles))
        if not self.name:
            raise ConfigError("behaviour name must be non-empty")
        names = [s.name for s in self.slots]
        if len(set(names)) != len(names):
            raise ConfigError(f"behaviour {self.name!r}: duplicate slot names")
        if len(self.slots) > 62:
            raise ConfigError(f"behaviour {self.name!r}: at most 62 slots (presence mask is an int64)")
        if self.output not in OUTPUTS:
            raise ConfigError(f"behaviour {self.name!r}: output {self.output!r} must be motion or behaviour")
        if self.max_robots is not None and self.max_robots < 0:
            raise ConfigError(f"behaviour {self.name!r}: max_robots must be >= 0")
        for k, v in self.area_max:
            if k not in OBJECT_KINDS or not (0.0 < v <= 1.0):
                raise ConfigError(f"behaviour {self.name!r}: area_max {k!r} = {v} must be a kind with 0 < value <= 1")
        for k, v in self.weights:
            if not (v >= 0.0 and math.isfinite(v)):
                raise ConfigError(f"behaviour {self.name!r}: weight {k!r} = {v} must be >= 0")
        if self.n_features == 0:
            raise ConfigError(f"behaviour {self.name!r} has no features")
        if not self.weight_vector.sum() > 0:
            raise ConfigError(f"behaviour {self.name!r}: weights sum to zero")
        if self.target is not None and self.target not in names and self.target not in {s.kind for s in self.slots}:
            raise ConfigError(f"behaviour {self.name!r}: target {self.target!r} is neither a slot nor a slot kind")
        for k in self.obstacles:
            if k not in OBJECT_KINDS:
                raise ConfigError(f"behaviour {self.name!r}: obstacle kind {k!r} unknown")

    # -- derived layout -------------------------------------------------------------------

    @cached_property
    def feature_names(self) -> tuple[str, ...]:
        names = [f"{s.name}.{f}" for s in self.slots for f in SLOT_FEATURES]
        if self.head:
            names += ["head.pan", "head.nod"]
        names += [f"scalar.{n}" for n in self.scalars]
        return tuple(names)

    @cached_property
    def feature_types(self) -> tuple[str, ...]:
        types = [f for _ in self.slots for f in SLOT_FEATURES]
        if self.head:
            types += ["pan", "nod"]
        types += ["scalar"] * len(self.scalars)
        return tuple(types)

    @property
    def n_features(self) -> int:
        return len(self.feature_names)

    @property
    def n_slots(self) -> int:
        return len(self.slots)

    @cached_property
    def weight_vector(self) -> np.ndarray:
        """Per-feature weights of the Manhattan distance (by name, else by type, else 1)."""
        w = dict(self.weights)
        v = np.array([w.get(n, w.get(t, 1.0)) for n, t in zip(self.feature_names, self.feature_types)])
        v.setflags(write=False)
        return v

    @cached_property
    def column_slot(self) -> np.ndarray:
        """Slot index per column, -1 for head and scalar columns."""
        v = np.array([i for i in range(len(self.slots)) for _ in SLOT_FEATURES] + [-1] * (self.n_features - 4 * len(self.slots)))
        v.setflags(write=False)
        return v

    def slot_index(self, name: str) -> int:
        for i, s in enumerate(self.slots):
            if s.name == name:
                return i
        raise CaseError(f"behaviour {self.name!r} has no slot {name!r}; slots: {', '.join(s.name for s in self.slots)}")

    def present_columns(self, mask: int) -> np.ndarray:
        """Column indices that carry values for presence ``mask`` (present slots, head, scalars)."""
        cache = self.__dict__.setdefault("_present_cols", {})
        cols = cache.get(mask)
        if cols is None:
            cs = self.column_slot
            keep = cs < 0
            for i in range(len(self.slots)):
                if mask >> i & 1:
                    keep |= cs == i
            cols = np.flatnonzero(keep)
            cols.setflags(write=False)
            cache[mask] = cols
        return cols

    def mask_slots(self, mask: int) -> tuple[str, ...]:
        return tuple(s.name for i, s in enumerate(self.slots) if mask >> i & 1)

    def mask_string(self, mask: int) -> str:
        """The Eq. 1 index string, slot 0 first (e.g. ``1000100`` for ball + rival1)."""
        return "".join("1" if mask >> i & 1 else "0" for i in range(len(self.slots)))

    def area_norm(self, kind: str) -> float:
        return dict(self.area_max).get(kind, 1.0)

    # -- instances <-> vectors ---------------------------------------------------------------

    @cached_property
    def _slot_lookup(self) -> dict[str, tuple[int, str]]:
        return {s.name: (i, s.kind) for i, s in enumerate(self.slots)}

    def vector(self, instance: InputInstance) -> tuple[np.ndarray, int]:
        """Raw normalized feature vector (NaN for absent objects) and presence mask (Eq. 1)."""
        nan = math.nan
        x = [nan] * self.n_features
        mask = 0
        lookup = self._slot_lookup
        for slot, obj in instance.objects:
            hit = lookup.get(slot)
            if hit is None:
                self.slot_index(slot)  # raises with the list of slots
            i, kind = hit
            if obj.kind != kind:
                raise CaseError(f"slot {slot!r} of {self.name!r} holds kind {kind!r}, got {obj.kind!r}")
            j = 4 * i
            x[j] = obj.x
            x[j + 1] = obj.y
            x[j + 2] = obj.area
            x[j + 3] = 1.0 if obj.clipped else 0.0
            mask |= 1 << i
        j = 4 * len(self.slots)
        if self.head:
            x[j] = instance.pan
            x[j + 1] = instance.nod
            j += 2
        if self.scalars or instance.scalars:
            given = dict(instance.scalars)
            for n in self.scalars:
                if n not in given:
                    raise CaseError(f"behaviour {self.name!r} needs scalar {n!r}; instance has {', '.join(given) or 'none'}")
                x[j] = given[n]
                j += 1
            extra = set(given) - set(self.scalars)
            if extra:
                raise CaseError(f"behaviour {self.name!r} has no scalar {sorted(extra)[0]!r}")
        return np.array(x), mask

    def matrix(self, instances: Iterable[InputInstance]) -> tuple[np.ndarray, np.ndarray]:
        rows, masks = [], []
        for inst in instances:
            v, m = self.vector(inst)
            rows.append(v)
            masks.append(m)
        X = np.array(rows, dtype=np.float64).reshape(len(rows), self.n_features)
        return X, np.array(masks, dtype=np.int64)

    def instance_from_vector(self, x: Sequence[float]) -> InputInstance:
        """Inverse of :meth:`vector` (raw values; NaN slots are absent)."""
        x = np.asarray(x, dtype=np.float64)
        objs = []
        for i, s in enumerate(self.slots):
            v = x[4 * i : 4 * i + 4]
            if not np.isnan(v[0]):
                objs.append((s.name, SceneObject(s.kind, float(v[0]), float(v[1]), float(v[2]), bool(v[3] >= 0.5), s.tag)))
        j = 4 * len(self.slots)
        pan = nod = 0.5
        if self.head:
            pan, nod = float(x[j]), float(x[j + 1])
            j += 2
        scal = tuple((n, float(x[j + k])) for k, n in enumerate(self.scalars))
        return InputInstance(tuple(objs), pan, nod, scal)

    def instance_from_camera(
        self,
        objects: Iterable[Any],
        head_pan: float,
        head_nod: float,
        head: Any,
        roles: Mapping[str, str] | None = None,
        scalars: Mapping[str, float] | None = None,
    ) -> InputInstance:
        """Build this behaviour's input instance from one camera frame.

        ``objects``: ``team_runtime.messages.CameraObject`` (or anything with
        ``kind``, ``u``, ``v``, ``area``, ``clipped``, ``tag``); ``head_pan``
        and ``head_nod`` in radians as in ``Perception``; ``head`` a
        ``team_runtime.specs.HeadSpec`` (``pan_min``, ``pan_max``,
        ``nod_min``, ``nod_max`` in rad); ``roles`` resolves slot roles to
        tags (e.g. ``{"opponent": "goal_yellow"}``).  Objects the behaviour
        does not use are ignored; robots beyond ``max_robots`` and objects
        beyond a kind's slot count are dropped, farthest (smallest) first.

        The same as :meth:`instance_from_scene` of :meth:`CameraScene.of` the
        frame: several behaviours of one frame share one scene.
        """
        return self.instance_from_scene(CameraScene.of(objects, head_pan, head_nod, head), roles, scalars)

    def _wanted(self, roles: Mapping[str, str] | None) -> tuple[tuple[SlotSpec, str], ...]:
        """Each slot with the tag it requires, its role resolved by ``roles`` (cached per roles)."""
        last = self.__dict__.get("_wanted_last")
        if last is not None and last[0] is roles and last[1] == roles:  # the caller's constant roles, unchanged
            return last[2]
        key = tuple(sorted(roles.items())) if roles else ()
        cache = self.__dict__.setdefault("_wanted_cache", {})
        want = cache.get(key)
        if want is None:
            roles = dict(roles or {})
            out = []
            for s in self.slots:
                tag = s.tag
                if s.role:
                    if s.role not in roles:
                        raise CaseError(f"behaviour {self.name!r} slot {s.name!r} needs role {s.role!r} in roles")
                    tag = roles[s.role]
                out.append((s, tag))
            want = cache[key] = tuple(out)
        self.__dict__["_wanted_last"] = (roles, dict(roles) if roles is not None else None, want)
        return want

    @cached_property
    def _kinds(self) -> frozenset[str]:
        return frozenset(s.kind for s in self.slots)

    @cached_property
    def _slot_order(self) -> tuple[int, ...]:
        """Indices of :meth:`_wanted`'s slots in slot-name order (an instance's objects are sorted by slot)."""
        return tuple(sorted(range(len(self.slots)), key=lambda i: self.slots[i].name))

    @cached_property
    def _area_norms(self) -> dict[str, float]:
        return {k: self.area_norm(k) for k in OBJECT_KINDS}

    def _groups(self, want: tuple[tuple[SlotSpec, str], ...]) -> tuple[tuple[str, tuple[int, ...], bool], ...]:
        """The slots by kind: (kind, slot indices in slot order, whether none of them needs a tag)."""
        cache = self.__dict__.setdefault("_groups_cache", {})
        g = cache.get(id(want))
        if g is None or g[0] is not want:
            kinds = list(dict.fromkeys(s.kind for s, _ in want))
            groups = tuple(
                (k, tuple(j for j, (s, _) in enumerate(want) if s.kind == k), not any(t for s, t in want if s.kind == k))
                for k in kinds
            )
            g = cache[id(want)] = (want, groups)
        return g[1]

    def instance_from_scene(
        self, scene: "CameraScene", roles: Mapping[str, str] | None = None, scalars: Mapping[str, float] | None = None
    ) -> InputInstance:
        """This behaviour's input instance of one frame's :class:`CameraScene` (see :meth:`instance_from_camera`).

        Each slot, in slot order, takes the nearest object of its kind (and tag) not taken by an
        earlier slot; slots of different kinds never compete, so the slots of one kind are filled
        together, and without tags simply in order.
        """
        want = self._wanted(roles)
        by_kind = scene.by_kind
        allowed = None  # the robots within max_robots (nearest first, of the kinds this behaviour uses)
        if self.max_robots is not None:
            used = self._kinds
            robots = [o for k, o in scene.robots if k in used]
            if len(robots) > self.max_robots:
                allowed = {id(o) for o in robots[: self.max_robots]}
        norm = self._area_norms
        memo = scene.memo
        found: list[tuple[str, SceneObject] | None] = [None] * len(want)
        for kind, idxs, untagged in self._groups(want):
            objs = by_kind.get(kind)
            if not objs:
                continue
            if allowed is not None and kind in ROBOT_KINDS:
                objs = [o for o in objs if id(o) in allowed]
            n = norm[kind]
            if untagged:
                pairs = zip(idxs, objs)
            else:
                pairs = []
                taken: set[int] = set()
                for j in idxs:
                    tag = want[j][1]
                    for o in objs:
                        if id(o) in taken or (tag and getattr(o, "tag", "") != tag):
                            continue
                        taken.add(id(o))
                        pairs.append((j, o))
                        break
            for j, o in pairs:
                key = (id(o), n)
                obj = memo.get(key)
                if obj is None:
                    obj = memo[key] = _scene_object(kind, o, n)
                found[j] = (want[j][0].name, obj)
        objs = tuple(found[i] for i in self._slot_order if found[i] is not None)
        if scalars:
            return InputInstance(objs, scene.pan, scene.nod, tuple(scalars.items()))
        return InputInstance.unchecked(objs, scene.pan, scene.nod)

    # -- persistence --------------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "description": self.description,
            "slots": [{k: v for k, v in (("name", s.name), ("kind", s.kind), ("tag", s.tag), ("role", s.role)) if v} for s in self.slots],
            "head": self.head,
            "scalars": list(self.scalars),
            "max_robots": self.max_robots,
            "target": self.target,
            "obstacles": list(self.obstacles),
            "reactive": self.reactive,
            "output": self.output,
            "discretization": self.discretization,
            "area_max": dict(self.area_max),
            "weights": dict(self.weights),
        }

    @classmethod
    def from_file(cls, name: str, f: BehaviourFile) -> "BehaviourLayout":
        """The layout ``name`` from its checked table (:class:`~robot_agent.cbr.config.BehaviourFile`)."""
        return cls(
            name=name,
            slots=tuple(SlotSpec(s.name, s.kind, s.tag, s.role) for s in f.slots),
            head=f.head,
            scalars=tuple(f.scalars),
            max_robots=f.max_robots,
            target=f.target,
            obstacles=tuple(f.obstacles),
            reactive=f.reactive,
            output=f.output,
            discretization=None if f.discretization in (None, "", "none") else f.discretization,
            area_max=tuple(f.area_max.items()),
            weights=tuple(f.weights.items()),
            description=f.description,
        )

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], source: str = "behaviour") -> "BehaviourLayout":
        """Inverse of :meth:`to_dict`: ``name`` and the keys of a behaviours.toml table, checked by its schema."""
        d = dict(d)
        name = d.pop("name", None)
        if not isinstance(name, str):
            raise ConfigError(f"{source}: missing key 'name' (a string)")
        return cls.from_file(name, _config.check(d, BehaviourFile, source, error=ConfigError))


class CameraScene:
    """One camera frame as the behaviours' instances see it, built once per frame (§3.1).

    ``pan`` and ``nod`` are the head angles normalized over the head range;
    ``by_kind`` the frame's camera objects of each kind, nearest first
    (largest image area; ties by ``u``, then ``v``; stable); ``robots`` the
    ``(kind, object)`` mates and rivals in that order.  Every behaviour's
    instance of the frame is a cheap view of it
    (:meth:`BehaviourLayout.instance_from_scene`), its scene objects made
    once per area normalization (``memo``).
    """

    __slots__ = ("pan", "nod", "by_kind", "robots", "memo")

    def __init__(self, pan: float, nod: float, by_kind: dict[str, list[Any]], robots: list[tuple[str, Any]]):
        self.pan, self.nod, self.by_kind, self.robots = pan, nod, by_kind, robots
        self.memo: dict[tuple[int, float], SceneObject] = {}

    @classmethod
    def of(cls, objects: Iterable[Any], head_pan: float, head_nod: float, head: Any) -> "CameraScene":
        """The scene of camera ``objects`` and head angles (rad) of a robot with head range ``head``
        (CaseError for a head angle outside its range or an unknown object kind)."""
        pan_n = _normalize_angle("head pan", head_pan, head.pan_min, head.pan_max)
        nod_n = _normalize_angle("head nod", head_nod, head.nod_min, head.nod_max)
        seen = []
        for k, o in enumerate(objects):
            kind = getattr(o.kind, "value", o.kind)
            if kind not in OBJECT_KINDS:
                raise CaseError(f"camera object {k}: unknown kind {kind!r}")
            seen.append((kind, o))
        seen.sort(key=_nearest_first)
        by_kind: dict[str, list[Any]] = {}
        robots = []
        for kind, o in seen:
            by_kind.setdefault(kind, []).append(o)
            if kind in ROBOT_KINDS:
                robots.append((kind, o))
        return cls(pan_n, nod_n, by_kind, robots)


def _nearest_first(item: tuple[str, Any]) -> tuple[float, float, float]:
    o = item[1]
    return (-float(o.area), float(o.u), float(o.v))


def _scene_object(kind: str, o: Any, area_norm: float) -> SceneObject:
    """A camera object as a slot's scene object: area normalized by the kind's maximum (§3.1)."""
    area = min(1.0, float(o.area) / area_norm)
    x, y = float(o.u), float(o.v)
    tag = getattr(o, "tag", "") or ""
    if 0.0 <= x <= 1.0 and 0.0 <= y <= 1.0 and 0.0 <= area <= 1.0:
        return SceneObject.unchecked(kind, x, y, area, bool(o.clipped), tag)
    return SceneObject(kind, x, y, area, bool(o.clipped), tag)  # out of range or NaN: the checked constructor names the field


def _normalize_angle(what: str, value: float, lo: float, hi: float) -> float:
    v = float(value)
    if not math.isfinite(v):
        raise CaseError(f"{what} = {value} is not finite")
    if v < lo - HEAD_RANGE_SLACK_RAD or v > hi + HEAD_RANGE_SLACK_RAD:
        raise CaseError(
            f"{what} = {math.degrees(v):.1f} deg is outside the head range "
            f"[{math.degrees(lo):.1f}, {math.degrees(hi):.1f}] deg"
        )
    return min(1.0, max(0.0, (v - lo) / (hi - lo)))


def instance_from_camera(
    layout: BehaviourLayout,
    objects: Iterable[Any],
    head_pan: float,
    head_nod: float,
    head: Any,
    roles: Mapping[str, str] | None = None,
    scalars: Mapping[str, float] | None = None,
) -> InputInstance:
    """Camera objects + head angles (rad) -> ``layout``'s input instance; see :meth:`BehaviourLayout.instance_from_camera`."""
    return layout.instance_from_camera(objects, head_pan, head_nod, head, roles, scalars)


def load_behaviours(path: str | Path | None = None) -> dict[str, BehaviourLayout]:
    """All behaviour layouts of ``behaviours.toml`` (the shipped one by default)."""
    tables, _ = load_cbr_file(path, "behaviours.toml", BehavioursFile)
    return {name: BehaviourLayout.from_file(name, f) for name, f in tables.items()}


def behaviour(name: str, path: str | Path | None = None) -> BehaviourLayout:
    """One shipped (or file-defined) behaviour layout by name, e.g. ``seek_ball``."""
    all_ = load_behaviours(path)
    if name not in all_:
        raise ConfigError(f"no behaviour {name!r}; defined: {', '.join(sorted(all_))}")
    return all_[name]
