"""Hierarchical case memory: Robot_Role / Robot_Skill / Robot_Behaviors / Robot_Primitives (paper 2 Fig. 4).

A case is a :class:`~robot_agent.nao.features.Situation` (the problem) with a
solution per level.  Retrieval at a level is a weighted nearest neighbour over
that level's raw case features (``nao.toml`` ``levels.<name>.retrieval``;
the heading difference is wrapped), restricted top-down to the cases whose
solutions at the levels in ``constrained_by`` equal the ones already adapted
for the new case (Fig. 4: "case adaptation is performed in a top-down
fashion").  A level that does not apply to a case (skills and below for
defenders and goalies: paper 2 tests attacker behaviours only, §4/§5) stores
``None``.

Memories are saved as JSON (format ``nao-case-memory/1``).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Mapping, Sequence

import numpy as np

from team_runtime.geometry import wrap_angle

from ..cbr.protocol import Retrieval, check_k
from .config import LEVELS, NaoConfig, NaoConfigError
from .features import Situation

FORMAT = "nao-case-memory/1"


@dataclass(frozen=True, slots=True)
class NaoCase:
    """One stored case: situation and the solution of every level (None where the level does not apply)."""

    situation: Situation
    role: str | None
    skill: str | None
    behavior: str | None
    primitive: str | None

    def solution(self, level: str) -> str | None:
        if level not in LEVELS:
            raise NaoConfigError(f"no level {level!r} (levels: {LEVELS})")
        return getattr(self, level)

    def as_dict(self) -> dict:
        return {"situation": self.situation.as_dict(), **{lv: getattr(self, lv) for lv in LEVELS}}

    @classmethod
    def from_dict(cls, d: Mapping) -> "NaoCase":
        if "situation" not in d:
            raise NaoConfigError("case lacks 'situation'")
        return cls(Situation.from_dict(d["situation"]), *(d.get(lv) for lv in LEVELS))


@dataclass(frozen=True, slots=True)
class Retrieved:
    """The nearest case at one level, with its weighted distance and index in the memory."""

    case: NaoCase
    index: int
    distance: float


@dataclass(frozen=True, slots=True)
class NaoQuery:
    """A query of the NAO case memory: a level, the situation, the solutions of the levels above."""

    level: str
    situation: Situation
    upper: Mapping[str, str | None] | None = None


class HierarchicalCaseMemory:
    """The case memory with one retrieval index per level."""

    def __init__(self, cases: Iterable[NaoCase], config: NaoConfig):
        self.cases: tuple[NaoCase, ...] = tuple(cases)
        self.config = config
        for i, c in enumerate(self.cases):
            for lv in config.levels:
                sol = c.solution(lv.name)
                if sol is not None and sol not in lv.solutions:
                    raise NaoConfigError(f"case {i}: {lv.name} solution {sol!r} is not one of {lv.solutions}")
        self._raw = {
            name: np.array([getattr(c.situation, name) for c in self.cases], float)
            for name in ("robot_x", "robot_y", "robot_theta", "goalie_x", "goalie_y", "ball_x", "ball_y")
        }
        self._sol = {lv: np.array([c.solution(lv) or "" for c in self.cases], dtype=object) for lv in LEVELS}

    def __len__(self) -> int:
        return len(self.cases)

    def distances(self, level: str, s: Situation) -> np.ndarray:
        """Weighted Euclidean distances from ``s`` to every case over ``level``'s retrieval features."""
        spec = self.config.level(level)
        d2 = np.zeros(len(self.cases))
        for name, w in spec.retrieval:
            diff = self._raw[name] - getattr(s, name)
            if name == "robot_theta":
                diff = wrap_angle(diff)
            d2 += (w * diff) ** 2
        return np.sqrt(d2)

    def retrieve(
        self,
        level: str,
        s: Situation,
        upper: Mapping[str, str | None] | None = None,
        *,
        exclude: int | None = None,
        constrain: bool = True,
    ) -> Retrieved | None:
        """The nearest case at ``level`` among those agreeing with ``upper`` on ``constrained_by``.

        ``exclude`` leaves one case out (leave-one-out on the memory itself).
        Returns None when no stored case has a solution at this level under
        the constraint.  ``constrain=False`` ignores ``constrained_by``.
        """
        spec = self.config.level(level)
        upper = dict(upper or {})
        if not self.cases:
            return None
        mask = self._sol[level] != ""
        for up in spec.constrained_by if constrain else ():
            want = upper.get(up)
            if want is None:
                raise NaoConfigError(f"retrieval at {level!r} is constrained by {up!r}, which has no solution yet")
            mask &= self._sol[up] == want
        if exclude is not None:
            mask[exclude] = False
        if not mask.any():
            return None
        d = self.distances(level, s)
        d = np.where(mask, d, np.inf)
        i = int(np.argmin(d))
        return Retrieved(self.cases[i], i, float(d[i]))

    def nearest(self, query: "NaoQuery", k: int = 1) -> tuple[Retrieval, ...]:
        """:class:`~robot_agent.cbr.protocol.Retriever`: the ``k`` nearest cases at ``query.level``.

        The same candidates as :meth:`retrieve` (agreeing with ``query.upper``);
        each feature's contribution is ``(w_i diff_i)^2 / d``, so they sum to
        the weighted Euclidean distance ``d``.
        """
        check_k(k)
        spec = self.config.level(query.level)
        first = self.retrieve(query.level, query.situation, query.upper)
        if first is None:
            return ()
        mask = self._sol[query.level] != ""
        for up in spec.constrained_by:
            mask &= self._sol[up] == dict(query.upper or {})[up]
        d = np.where(mask, self.distances(query.level, query.situation), np.inf)
        order = [int(i) for i in np.argsort(d, kind="stable")[:k] if np.isfinite(d[i])]
        return tuple(self.explain(query.level, query.situation, i, float(d[i])) for i in order)

    def explain(self, level: str, s: Situation, index: int, distance: float | None = None) -> Retrieval:
        """Stored case ``index`` as a :class:`Retrieval` for situation ``s`` at ``level``: its distance and terms.

        The terms ``(w_i diff_i)^2 / d`` sum to the weighted Euclidean distance
        ``d`` of :meth:`distances` (all zero when ``d`` is 0); ``distance``
        passes ``d`` when the caller has it already.
        """
        spec = self.config.level(level)
        if not 0 <= index < len(self.cases):
            raise NaoConfigError(f"case index {index} is not in the memory of {len(self.cases)} cases")
        terms = []
        for name, w in spec.retrieval:
            diff = self._raw[name][index] - getattr(s, name)
            if name == "robot_theta":
                diff = wrap_angle(diff)
            terms.append((name, float((w * diff) ** 2)))
        d = math.sqrt(sum(t for _, t in terms)) if distance is None else distance
        return Retrieval(int(index), d, tuple((n, t / d if d > 0 else 0.0) for n, t in terms))

    # ------------------------------------------------------------ storage
    def to_json(self) -> dict:
        return {"format": FORMAT, "levels": list(LEVELS), "cases": [c.as_dict() for c in self.cases]}

    def save(self, path: str | Path) -> None:
        Path(path).write_text(json.dumps(self.to_json(), indent=None, separators=(",", ":")), encoding="utf-8")

    @classmethod
    def from_json(cls, data: Mapping, config: NaoConfig, source: str = "<memory>") -> "HierarchicalCaseMemory":
        if data.get("format") != FORMAT:
            raise NaoConfigError(f"{source}: not a NAO case memory (format {data.get('format')!r}, want {FORMAT!r})")
        try:
            cases = [NaoCase.from_dict(c) for c in data["cases"]]
        except (KeyError, TypeError, NaoConfigError) as exc:
            raise NaoConfigError(f"{source}: bad case: {exc}") from None
        return cls(cases, config)

    @classmethod
    def load(cls, path: str | Path, config: NaoConfig) -> "HierarchicalCaseMemory":
        p = Path(path)
        if not p.is_file():
            raise NaoConfigError(f"case memory {p} does not exist")
        try:
            data = json.loads(p.read_text(encoding="utf-8"))
        except json.JSONDecodeError as exc:
            raise NaoConfigError(f"{p}: not valid JSON: {exc}") from None
        return cls.from_json(data, config, str(p))


def count_solutions(cases: Sequence[NaoCase], level: str) -> dict[str, int]:
    out: dict[str, int] = {}
    for c in cases:
        s = c.solution(level)
        if s is not None:
            out[s] = out.get(s, 0) + 1
    return out
