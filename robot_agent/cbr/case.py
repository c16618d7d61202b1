"""Cases (paper 1 §3.1, Fig. 4): input instance, solution, efficiency.

A case is "(i) an input instance, including necessary knowledge for behavior
operation; (ii) a solution that defines the response to the input situation
(either a concept or a motor action); and (iii) some measure of efficiency".

* :class:`SceneObject` — one object of the scene as the camera sees it:
  normalized centroid ``x``, ``y`` (image ``u``, ``v``; 0 = left / top edge),
  normalized ``area`` and the boolean ``clipped`` (§3.1: "centroid and area,
  and (boolean) clipping").
* :class:`InputInstance` — the objects that the behaviour uses, by slot name
  (which slots exist is the behaviour's :class:`~robot_agent.cbr.layout.BehaviourLayout`),
  plus the normalized head ``pan`` and ``nod`` (§3.1: "Our case instance also
  includes the normalized PAN and NOD angles of the Aibo head") and optional
  named scalar features in [0, 1] (for higher modules, whose inputs are the
  conceptual outputs of lower ones, §2.1).
* :class:`Solution` — the motion vector (rotation, translation, strafe), each
  normalized to [-1, 1] by the robot's walk limits (§3.1: "a single motion
  vector, expressed by its rotation, translation and strafe components"), or
  for a higher module a behaviour id with weights for the lower modules
  (§3.1: "a behavior identifier is propagated upwards and weighting factors
  may be propagated downwards").
* :class:`Case` — instance, solution, efficiency η in [0, 1] (Eq. 3, ``None``
  when not evaluated), :class:`Provenance` and a timestamp (seconds; the
  caller's clock, sim time or wall time).  ``id`` is assigned by the casebase.

Signs follow the robot frame of ``team_runtime.messages``: translation
forward positive, strafe left positive, rotation counter-clockwise positive.

Validation happens where values enter: the constructors check every field
(cases read from a store or a file, instances and solutions built by
callers).  Internal callers on the per-frame path whose values are valid by
construction (already range-checked camera objects, clipped motions, sorted
slots) use the ``unchecked`` class methods instead, which build the same
frozen object without re-checking; they are not for outside input.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from enum import Enum
from typing import Any, Iterable, Mapping


class CaseError(ValueError):
    """A case, instance or solution that is malformed; the message names the field."""


class Provenance(str, Enum):
    """Where a case came from (§3.3: demonstration, own experience; manual edits)."""

    DEMONSTRATION = "demonstration"
    OWN_EXPERIENCE = "own_experience"
    MANUAL = "manual"


OBJECT_KINDS = ("ball", "mate", "rival", "goal", "beacon")  #: team_runtime.messages.ObjectKind values
_new, _set = object.__new__, object.__setattr__  #: the unchecked constructors' way past the frozen fields


def _unit(name: str, v: float, lo: float = 0.0, hi: float = 1.0) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise CaseError(f"{name} must be a number, got {type(v).__name__}")
    v = float(v)
    if not math.isfinite(v) or not lo <= v <= hi:
        raise CaseError(f"{name} = {v} must be finite and within [{lo}, {hi}]")
    return v


@dataclass(frozen=True, slots=True)
class SceneObject:
    """One object of the scene (§3.1): normalized centroid, area, clipping."""

    kind: str  #: ball, mate, rival, goal, beacon
    x: float  #: normalized horizontal centroid, 0 = left image edge, [0, 1]
    y: float  #: normalized vertical centroid, 0 = top image edge, [0, 1]
    area: float  #: image area normalized by the kind's maximum expected area, [0, 1]
    clipped: bool = False  #: part of the object outside the frame or occluded
    tag: str = ""  #: which goal or beacon (camera tag); empty for balls and robots

    def __post_init__(self) -> None:
        x, y, a = self.x, self.y, self.area
        if (type(x) is float and type(y) is float and type(a) is float and 0.0 <= x <= 1.0 and 0.0 <= y <= 1.0
                and 0.0 <= a <= 1.0 and type(self.clipped) is bool and self.kind in OBJECT_KINDS):
            return  # already valid: what the checks below would store
        if self.kind not in OBJECT_KINDS:
            raise CaseError(f"object kind {self.kind!r} must be one of {', '.join(OBJECT_KINDS)}")
        object.__setattr__(self, "x", _unit("object x", self.x))
        object.__setattr__(self, "y", _unit("object y", self.y))
        object.__setattr__(self, "area", _unit("object area", self.area))
        if not isinstance(self.clipped, bool):
            raise CaseError(f"object clipped must be a bool, got {type(self.clipped).__name__}")

    @classmethod
    def unchecked(cls, kind: str, x: float, y: float, area: float, clipped: bool, tag: str) -> "SceneObject":
        """The object with these fields as given, not validated: for internal callers whose values are
        already Python floats in [0, 1], a known kind and a bool (see the module docstring)."""
        o = _new(cls)
        _set(o, "kind", kind)
        _set(o, "x", x)
        _set(o, "y", y)
        _set(o, "area", area)
        _set(o, "clipped", clipped)
        _set(o, "tag", tag)
        return o

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"kind": self.kind, "x": self.x, "y": self.y, "area": self.area, "clipped": self.clipped}
        if self.tag:
            d["tag"] = self.tag
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "SceneObject":
        try:
            return cls(d["kind"], d["x"], d["y"], d["area"], bool(d.get("clipped", False)), d.get("tag", ""))
        except KeyError as exc:
            raise CaseError(f"scene object is missing {exc.args[0]!r}") from None


@dataclass(frozen=True, slots=True)
class InputInstance:
    """A case input instance (§3.1, Fig. 4).

    ``objects`` holds ``(slot, SceneObject)`` pairs for the slots that are
    present (an absent object is simply not listed); ``pan`` and ``nod`` are
    the head angles normalized to [0, 1] over the robot's head range
    (0.5 pan = straight ahead on a symmetric head); ``scalars`` are extra
    named features in [0, 1].  Build one from camera objects with
    :meth:`robot_agent.cbr.layout.BehaviourLayout.instance_from_camera`.
    """

    objects: tuple[tuple[str, SceneObject], ...] = ()
    pan: float = 0.5
    nod: float = 0.5
    scalars: tuple[tuple[str, float], ...] = ()

    def __post_init__(self) -> None:
        objs = self.objects
        if isinstance(objs, Mapping):
            objs = tuple(objs.items())
        objs = tuple(sorted((str(k), v) for k, v in objs))
        seen = set()
        for k, v in objs:
            if k in seen:
                raise CaseError(f"slot {k!r} appears twice in the instance")
            seen.add(k)
            if not isinstance(v, SceneObject):
                raise CaseError(f"slot {k!r} must hold a SceneObject, got {type(v).__name__}")
        object.__setattr__(self, "objects", objs)
        object.__setattr__(self, "pan", _unit("head pan (normalized)", self.pan))
        object.__setattr__(self, "nod", _unit("head nod (normalized)", self.nod))
        sc = self.scalars
        if isinstance(sc, Mapping):
            sc = tuple(sc.items())
        sc = tuple(sorted((str(k), _unit(f"scalar {k!r}", v)) for k, v in sc))
        object.__setattr__(self, "scalars", sc)

    @classmethod
    def unchecked(
        cls, objects: tuple[tuple[str, SceneObject], ...], pan: float, nod: float, scalars: tuple[tuple[str, float], ...] = ()
    ) -> "InputInstance":
        """The instance with these fields as given, not validated: for internal callers whose ``objects``
        are already sorted by unique slot name, ``pan``/``nod`` floats in [0, 1] and ``scalars`` sorted
        by name with float values in [0, 1] (see the module docstring)."""
        o = _new(cls)
        _set(o, "objects", objects)
        _set(o, "pan", pan)
        _set(o, "nod", nod)
        _set(o, "scalars", scalars)
        return o

    def object(self, slot: str) -> SceneObject | None:
        """The object in ``slot``, or ``None`` when absent."""
        for k, v in self.objects:
            if k == slot:
                return v
        return None

    @property
    def slots(self) -> tuple[str, ...]:
        return tuple(k for k, _ in self.objects)

    def scalar(self, name: str) -> float | None:
        for k, v in self.scalars:
            if k == name:
                return v
        return None

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"objects": {k: v.to_dict() for k, v in self.objects}, "pan": self.pan, "nod": self.nod}
        if self.scalars:
            d["scalars"] = dict(self.scalars)
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "InputInstance":
        objs = d.get("objects", {})
        if not isinstance(objs, Mapping):
            raise CaseError("instance objects must be a mapping slot -> object")
        return cls(
            tuple((k, SceneObject.from_dict(v)) for k, v in objs.items()),
            d.get("pan", 0.5),
            d.get("nod", 0.5),
            tuple(d.get("scalars", {}).items()),
        )


@dataclass(frozen=True, slots=True)
class MotionVector:
    """A motion command normalized by the robot's walk limits, each in [-1, 1].

    ``rotation`` counter-clockwise positive (1 = the robot's maximum turn
    rate), ``translation`` forward positive (1 = maximum forward speed, -1 =
    maximum backward speed), ``strafe`` left positive (1 = maximum strafe).
    """

    rotation: float = 0.0
    translation: float = 0.0
    strafe: float = 0.0

    def __post_init__(self) -> None:
        r, t, s = self.rotation, self.translation, self.strafe
        if type(r) is float and type(t) is float and type(s) is float and -1.0 <= r <= 1.0 and -1.0 <= t <= 1.0 and -1.0 <= s <= 1.0:
            return  # already valid Python floats: what _unit would store (NaN fails the comparisons)
        for n in ("rotation", "translation", "strafe"):
            object.__setattr__(self, n, _unit(f"motion {n}", getattr(self, n), -1.0, 1.0))

    def as_tuple(self) -> tuple[float, float, float]:
        return (self.rotation, self.translation, self.strafe)

    @classmethod
    def clipped(cls, rotation: float, translation: float, strafe: float) -> "MotionVector":
        """A motion with each component clipped to [-1, 1] (NaN is an error)."""
        r, t, s = float(rotation), float(translation), float(strafe)
        for n, v in (("rotation", r), ("translation", t), ("strafe", s)):
            if math.isnan(v):
                raise CaseError(f"motion {n} is NaN")
        return cls.unchecked(min(1.0, max(-1.0, r)), min(1.0, max(-1.0, t)), min(1.0, max(-1.0, s)))

    @classmethod
    def unchecked(cls, rotation: float, translation: float, strafe: float) -> "MotionVector":
        """The motion with these components as given, not validated: for internal callers whose values
        are already Python floats in [-1, 1] (see the module docstring)."""
        o = _new(cls)
        _set(o, "rotation", rotation)
        _set(o, "translation", translation)
        _set(o, "strafe", strafe)
        return o


@dataclass(frozen=True, slots=True)
class Solution:
    """A case output (§3.1): a motion vector, or a behaviour id with weights.

    Exactly one of ``motion`` and ``behaviour`` is set; ``weights`` (lower
    module name -> weight in [0, 1]) only accompany a behaviour id.
    """

    motion: MotionVector | None = None
    behaviour: str | None = None
    weights: tuple[tuple[str, float], ...] = ()

    def __post_init__(self) -> None:
        if (self.motion is None) == (self.behaviour is None):
            raise CaseError("a solution has exactly one of motion and behaviour")
        if self.motion is not None and not isinstance(self.motion, MotionVector):
            raise CaseError(f"solution motion must be a MotionVector, got {type(self.motion).__name__}")
        if self.behaviour is not None and (not isinstance(self.behaviour, str) or not self.behaviour):
            raise CaseError("solution behaviour must be a non-empty string")
        w = self.weights
        if isinstance(w, Mapping):
            w = tuple(w.items())
        if w and self.behaviour is None:
            raise CaseError("solution weights need a behaviour id")
        object.__setattr__(self, "weights", tuple(sorted((str(k), _unit(f"weight {k!r}", v)) for k, v in w)))

    @classmethod
    def move(cls, rotation: float = 0.0, translation: float = 0.0, strafe: float = 0.0) -> "Solution":
        return cls(motion=MotionVector(rotation, translation, strafe))

    @classmethod
    def activate(cls, behaviour: str, weights: Mapping[str, float] | Iterable[tuple[str, float]] = ()) -> "Solution":
        return cls(behaviour=behaviour, weights=tuple(dict(weights).items()))

    def key(self, motion_levels: int) -> tuple:
        """Equality key for the majority vote (§4.1): motion quantized to ``motion_levels``.

        Each component in [-1, 1] is rounded to the nearest of ``motion_levels``
        evenly spaced levels; behaviour solutions compare by id and weights
        rounded to the same grid on [0, 1].
        """
        steps = motion_levels - 1
        if self.motion is not None:
            return ("motion",) + tuple(int(round((c + 1.0) / 2.0 * steps)) for c in self.motion.as_tuple())
        return ("behaviour", self.behaviour) + tuple((k, int(round(v * steps))) for k, v in self.weights)

    def to_dict(self) -> dict[str, Any]:
        if self.motion is not None:
            m = self.motion
            return {"motion": {"rotation": m.rotation, "translation": m.translation, "strafe": m.strafe}}
        return {"behaviour": self.behaviour, "weights": dict(self.weights)}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "Solution":
        if "motion" in d:
            m = d["motion"]
            return cls(motion=MotionVector(m.get("rotation", 0.0), m.get("translation", 0.0), m.get("strafe", 0.0)))
        if "behaviour" in d:
            return cls(behaviour=d["behaviour"], weights=tuple(d.get("weights", {}).items()))
        raise CaseError("solution needs 'motion' or 'behaviour'")


@dataclass(frozen=True, slots=True)
class Case:
    """One case of one behaviour's casebase (§3.1)."""

    behaviour: str
    instance: InputInstance
    solution: Solution
    efficiency: float | None = None  #: η in [0, 1] (Eq. 3), None when not evaluated
    provenance: Provenance = Provenance.DEMONSTRATION
    timestamp: float = 0.0  #: s, the caller's clock
    id: int | None = field(default=None, compare=False)  #: assigned by the casebase / store

    def __post_init__(self) -> None:
        if not isinstance(self.behaviour, str) or not self.behaviour:
            raise CaseError("case behaviour must be a non-empty string")
        if not isinstance(self.instance, InputInstance):
            raise CaseError(f"case instance must be an InputInstance, got {type(self.instance).__name__}")
        if not isinstance(self.solution, Solution):
            raise CaseError(f"case solution must be a Solution, got {type(self.solution).__name__}")
        if self.efficiency is not None:
            object.__setattr__(self, "efficiency", _unit("case efficiency", self.efficiency))
        try:
            object.__setattr__(self, "provenance", Provenance(self.provenance))
        except ValueError:
            raise CaseError(
                f"case provenance {self.provenance!r} must be one of {', '.join(p.value for p in Provenance)}"
            ) from None
        object.__setattr__(self, "timestamp", _unit("case timestamp", self.timestamp, -1e12, 1e12))

    def with_id(self, case_id: int) -> "Case":
        return replace(self, id=case_id)

    def to_dict(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "behaviour": self.behaviour,
            "instance": self.instance.to_dict(),
            "solution": self.solution.to_dict(),
            "efficiency": self.efficiency,
            "provenance": self.provenance.value,
            "timestamp": self.timestamp,
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "Case":
        try:
            return cls(
                behaviour=d["behaviour"],
                instance=InputInstance.from_dict(d["instance"]),
                solution=Solution.from_dict(d["solution"]),
                efficiency=d.get("efficiency"),
                provenance=d.get("provenance", Provenance.DEMONSTRATION.value),
                timestamp=d.get("timestamp", 0.0),
                id=d.get("id"),
            )
        except KeyError as exc:
            raise CaseError(f"case is missing {exc.args[0]!r}") from None
