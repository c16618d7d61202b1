"""Top-down hierarchical CBR adaptation: retrieval, then rules or MLPs, level by level (paper 2 Fig. 4).

For each level, from Robot_Role down to Robot_Primitives:

1. skip the level when it does not apply (``applies_to``: below the role,
   attacker situations only, as in paper 2's experiment);
2. retrieve the nearest stored case among those whose solutions at the
   ``constrained_by`` levels equal the ones already adapted for the new case
   (when none does, the nearest case at all; the level then counts as not
   classified, as it does when the nearest case lies beyond
   ``max_distance``: Table 2's "No. of test cases classified");
3. adapt the retrieved solution: ``"retrieval"`` keeps it (no adaptation),
   ``"rules"`` applies the rule-based adapter (§3.2), ``"mlp"`` uses the
   level's trained MLP where its adapter is ``mlp`` and the rules elsewhere
   (§3.3; Table 2 uses rules at Role and Skill, networks at Behaviors and
   Primitives).

The MLP path is duck-typed (anything with ``predict(x) -> int``), so this
module never imports torch.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Protocol

from .config import NaoConfig, NaoConfigError
from .features import Geometry, Situation, qualitative
from .memory import HierarchicalCaseMemory
from .pairs import encode_case
from .rules import RuleAdapter, RuleSet

MODES = ("retrieval", "rules", "mlp")


class Predictor(Protocol):
    def predict(self, x): ...


@dataclass(frozen=True, slots=True)
class LevelDecision:
    """What one level did for one situation."""

    level: str
    applied: bool  #: False: the level does not apply (e.g. skills of a defender)
    classified: bool  #: a case was retrieved under the top-down constraint within max_distance
    retrieved_index: int | None
    distance: float
    retrieved: str | None  #: the retrieved case's solution
    solution: str | None  #: the adapted solution
    adapter: str  #: "none", "rules" or "mlp"
    rule_id: str | None  #: the rule that fired (rules adapter)


@dataclass(frozen=True, slots=True)
class Decision:
    """The adapted solution of every level for one situation."""

    levels: tuple[LevelDecision, ...]

    def level(self, name: str) -> LevelDecision:
        for d in self.levels:
            if d.level == name:
                return d
        raise NaoConfigError(f"no level {name!r} in this decision")

    def solution(self, name: str) -> str | None:
        return self.level(name).solution

    @property
    def role(self) -> str | None:
        return self.solution("role")

    @property
    def skill(self) -> str | None:
        return self.solution("skill")

    @property
    def behavior(self) -> str | None:
        return self.solution("behavior")

    @property
    def primitive(self) -> str | None:
        return self.solution("primitive")


class HierarchicalAdapter:
    """Retrieve-and-adapt over the four levels of a :class:`HierarchicalCaseMemory`."""

    def __init__(
        self,
        memory: HierarchicalCaseMemory,
        config: NaoConfig,
        geometry: Geometry,
        rules: Mapping[str, RuleSet],
        mlps: Mapping[str, Predictor] | None = None,
    ):
        self.memory = memory
        self.config = config
        self.geometry = geometry
        self.rules = dict(rules)
        self.rule_adapter = RuleAdapter(self.rules)
        self.mlps = dict(mlps or {})

    def decide(self, s: Situation, mode: str = "mlp", *, exclude: int | None = None) -> Decision:
        """Adapt every level top-down for situation ``s`` (``exclude``: leave one stored case out)."""
        if mode not in MODES:
            raise NaoConfigError(f"mode must be one of {MODES}, got {mode!r}")
        if len(self.memory) == 0:
            raise NaoConfigError("the case memory is empty")
        upper: dict[str, str | None] = {}
        out: list[LevelDecision] = []
        new_q_all = qualitative(s, self.config, self.geometry)
        for spec in self.config.levels:
            if not spec.applies(upper):
                upper[spec.name] = None
                out.append(LevelDecision(spec.name, False, False, None, float("nan"), None, None, "none", None))
                continue
            constrained = all(upper.get(u) is not None for u in spec.constrained_by)
            got = self.memory.retrieve(spec.name, s, upper, exclude=exclude) if constrained else None
            classified = got is not None
            if got is None:
                got = self.memory.retrieve(spec.name, s, constrain=False, exclude=exclude)
                if got is None:
                    raise NaoConfigError(f"the case memory has no case with a {spec.name!r} solution")
            classified = classified and got.distance <= spec.max_distance
            retrieved = got.case.solution(spec.name)
            assert retrieved is not None
            new_q = {f: new_q_all[f] for f in spec.features}
            ret_q = qualitative(got.case.situation, self.config, self.geometry, spec.features)
            ctx = {c: upper.get(c) for c in spec.context}
            adapter, rule_id = "none", None
            if mode == "retrieval":
                solution = retrieved
            elif mode == "mlp" and spec.adapter == "mlp":
                net = self.mlps.get(spec.name)
                if net is None:
                    raise NaoConfigError(f"mode 'mlp' needs a trained MLP for level {spec.name!r}")
                if any(v is None for v in ctx.values()):
                    solution, rule_id = self.rule_adapter.adapt(spec.name, new_q, ret_q, retrieved, ctx)
                    adapter = "rules"
                else:
                    x = encode_case(spec, self.config, self.geometry, s, got.case.situation, retrieved, ctx,
                                    getattr(net, "inputs", "qualitative"))
                    solution = spec.solutions[int(net.predict(x))]
                    adapter = "mlp"
            else:
                solution, rule_id = self.rule_adapter.adapt(spec.name, new_q, ret_q, retrieved, ctx)
                adapter = "rules"
            upper[spec.name] = solution
            out.append(
                LevelDecision(spec.name, True, classified, got.index, got.distance, retrieved, solution, adapter, rule_id)
            )
        return Decision(tuple(out))
