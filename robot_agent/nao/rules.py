"""Adaptation rules as data and the rule-based adapter (paper 2 §3.2), and their numeric mapping (§3.3).

Paper 2 §3.2 gives the general form::

    IF (N_1 is value1, R_1 is value1 ... N_n is value n; R_n is value m)
       AND Retrieved_Behavior Solution
    THEN New_Behavior Solution

with ``N_i`` a feature of the new case and ``R_i`` the same feature of the
retrieved case.  Our reading, stored in ``rules.toml`` (one array of tables
per level)::

    [[behavior]]
    id = "B03"
    doc = "why"
    new = { ball_dist = "at", ball_bearing = "ahead" }      # N_i conditions
    retrieved_case = { ball_dist = ["near", "far"] }       # R_i conditions
    retrieved = ["approach_ball"]                          # Retrieved solution
    context = { skill = "goal_score" }                     # upper-level solutions (optional)
    then = "align_to_target"                               # New solution

* "N_i is value" is a *qualitative* value (a label of the feature in
  ``nao.toml``), because continuous values never repeat exactly; a list means
  "is one of"; a feature that a rule does not mention is unconstrained (the
  paper lists all n features; a rule that constrains fewer is the same rule
  for every value of the others).
* Rules are tried in file order and the first that matches fires; when none
  matches the retrieved solution is kept (no adaptation).

Mapping to numbers (§3.3, "the adaptation rules at each level must be mapped
into binary or numeric values in order to train the NN"; the mapped form is
``[N_1, R_1 ... N_n, R_n, Retrieved_behavior, Adapted_behavior]``):

* every ``N_i`` and ``R_i`` label becomes its position in the feature's
  ``order`` spread evenly over [-1, 1] (``FeatureSpec.code``);
* the retrieved solution becomes its position in the level's ``solutions``,
  likewise in [-1, 1] (one scalar: Table 1's 7 inputs = 2 x 3 features + 1);
* the context (upper-level solutions that the level's MLP sees, e.g. the
  skill at the primitive level: Table 1's 6 inputs = 2 x 2 + 1 + 1) is coded
  like a retrieved solution of its own level;
* the adapted solution becomes a one-hot target over the level's solutions
  (Table 1's 5 outputs), with tanh targets +-``target_value``.

A rule with unconstrained or list-valued conditions stands for every
concrete combination it matches; :func:`mapped_rules` enumerates them and
labels each with the adapter's own decision (so where two rules overlap the
network learns the one that fires first).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Mapping

import numpy as np
from msgspec import Meta

from team_runtime import config as _config
from team_runtime.config import Schema

from .config import LEVELS, LevelSpec, NaoConfig, NaoConfigError

Conditions = tuple[tuple[str, frozenset[str]], ...]


@dataclass(frozen=True)
class AdaptationRule:
    """One IF-THEN adaptation rule of one level."""

    id: str
    level: str
    new: Conditions  #: N_i conditions
    retrieved_case: Conditions  #: R_i conditions
    retrieved: frozenset[str] | None  #: allowed retrieved solutions (None: any)
    context: Conditions  #: allowed upper-level solutions
    then: str
    doc: str = ""

    def matches(
        self,
        new: Mapping[str, str],
        retrieved_case: Mapping[str, str],
        retrieved: str,
        context: Mapping[str, str | None] | None = None,
    ) -> bool:
        context = context or {}
        if self.retrieved is not None and retrieved not in self.retrieved:
            return False
        for name, allowed in self.new:
            if new[name] not in allowed:
                return False
        for name, allowed in self.retrieved_case:
            if retrieved_case[name] not in allowed:
                return False
        for name, allowed in self.context:
            if context.get(name) not in allowed:
                return False
        return True

    def __str__(self) -> str:
        def fmt(prefix: str, conds: Conditions) -> list[str]:
            return [f"{prefix}{n} is {'|'.join(sorted(v))}" for n, v in conds]

        parts = fmt("N.", self.new) + fmt("R.", self.retrieved_case) + fmt("", self.context)
        ret = "any" if self.retrieved is None else "|".join(sorted(self.retrieved))
        return f"IF ({', '.join(parts)}) AND Retrieved_{self.level} is {ret} THEN New_{self.level} is {self.then}"


@dataclass(frozen=True)
class RuleSet:
    """The ordered rules of one level."""

    level: str
    rules: tuple[AdaptationRule, ...]

    def __len__(self) -> int:
        return len(self.rules)

    def first_match(
        self,
        new: Mapping[str, str],
        retrieved_case: Mapping[str, str],
        retrieved: str,
        context: Mapping[str, str | None] | None = None,
    ) -> AdaptationRule | None:
        for rule in self.rules:
            if rule.matches(new, retrieved_case, retrieved, context):
                return rule
        return None


class RuleAdapter:
    """The rule-based adapter: the first matching rule's solution, else the retrieved one."""

    def __init__(self, rules: Mapping[str, RuleSet]):
        self.rules = dict(rules)

    def adapt(
        self,
        level: str,
        new: Mapping[str, str],
        retrieved_case: Mapping[str, str],
        retrieved: str,
        context: Mapping[str, str | None] | None = None,
    ) -> tuple[str, str | None]:
        """``(new solution, id of the rule that fired or None)``."""
        rs = self.rules.get(level)
        rule = rs.first_match(new, retrieved_case, retrieved, context) if rs is not None else None
        return (rule.then, rule.id) if rule is not None else (retrieved, None)


def _conditions(node: Mapping[str, "Labels"] | None, where: str, known: Mapping[str, tuple[str, ...]], source: str) -> Conditions:
    """Checked conditions ``feature -> label(s)`` against the labels ``known`` of this level (nao.toml)."""
    out = []
    for name, v in (node or {}).items():
        if name not in known:
            raise NaoConfigError(f"{source}: {where}: unknown feature {name!r} (this level has {sorted(known)})")
        vals = [v] if isinstance(v, str) else v
        bad = [x for x in vals if x not in known[name]]
        if bad:
            raise NaoConfigError(f"{source}: {where}.{name}: unknown labels {bad} (labels: {known[name]})")
        out.append((name, frozenset(vals)))
    return tuple(out)


def parse_rules(data: Mapping[str, Any], config: NaoConfig, source: str = "<rules>") -> dict[str, RuleSet]:
    """Build the rule sets of every level from parsed TOML, checked by :class:`RulesFile`
    and against the features and solutions of ``config``."""
    f = _config.check(dict(data), RulesFile, source, error=NaoConfigError)
    out: dict[str, RuleSet] = {}
    for level in LEVELS:
        spec = config.level(level)
        feats = {name: config.feature(name).labels for name in spec.features}
        ctx = {c: config.level(c).solutions for c in spec.context}
        rules = []
        for i, r in enumerate(getattr(f, level)):
            where = f"[{level} #{i + 1}]"
            if r.then not in spec.solutions:
                raise NaoConfigError(f"{source}: {where}.then = {r.then!r}: must be one of {spec.solutions} (rule {r.id!r})")
            retrieved = None
            if r.retrieved is not None:
                vals = [r.retrieved] if isinstance(r.retrieved, str) else r.retrieved
                if any(v not in spec.solutions for v in vals):
                    raise NaoConfigError(f"{source}: {where}.retrieved = {r.retrieved!r}: must name solutions of {spec.solutions} (rule {r.id!r})")
                retrieved = frozenset(vals)
            rules.append(
                AdaptationRule(
                    id=r.id,
                    level=level,
                    new=_conditions(r.new, f"{where}.new", feats, source),
                    retrieved_case=_conditions(r.retrieved_case, f"{where}.retrieved_case", feats, source),
                    retrieved=retrieved,
                    context=_conditions(r.context, f"{where}.context", ctx, source),
                    then=r.then,
                    doc=r.doc,
                )
            )
        out[level] = RuleSet(level, tuple(rules))
    return out


Labels = str | Annotated[list[str], Meta(min_length=1)]  #: one label or several


class RuleFile(Schema):
    """One ``[[<level>]]`` rule of rules.toml: IF the conditions hold THEN ``then``."""

    id: Annotated[str, Meta(min_length=1)]
    then: str  #: the adapted solution
    doc: str = ""
    new: dict[str, Labels] | None = None  #: feature -> label(s) of the new situation
    retrieved_case: dict[str, Labels] | None = None  #: feature -> label(s) of the retrieved case
    retrieved: Labels | None = None  #: the retrieved solution(s)
    context: dict[str, Labels] | None = None  #: upper level -> its adapted solution(s)


class RulesFile(Schema):
    """``robot_agent/nao/rules.toml``: the adaptation rules of each level."""

    role: list[RuleFile] = []
    skill: list[RuleFile] = []
    behavior: list[RuleFile] = []
    primitive: list[RuleFile] = []

    def __post_init__(self) -> None:
        seen: set[str] = set()
        for level in LEVELS:
            for i, r in enumerate(getattr(self, level)):
                if r.id in seen:
                    raise ValueError(f"[{level} #{i + 1}].id = {r.id!r}: duplicate rule id")
                seen.add(r.id)


def load_rules(config: NaoConfig, path: str | Path | None = None) -> dict[str, RuleSet]:
    """Load the shipped ``rules.toml`` or a user file."""
    data, source = (_config.read_resource("robot_agent.nao", "rules.toml", error=NaoConfigError) if path is None
                    else _config.read(Path(path), error=NaoConfigError))
    return parse_rules(data, config, source)


# ---------------------------------------------------------------- §3.3 mapping
def encode(
    spec: LevelSpec,
    config: NaoConfig,
    new: Mapping[str, str],
    retrieved_case: Mapping[str, str],
    retrieved: str,
    context: Mapping[str, str | None] | None = None,
) -> np.ndarray:
    """The mapped input vector ``[N_1, R_1, ..., N_n, R_n, Retrieved, context...]`` of one adaptation."""
    context = context or {}
    x = []
    for f in spec.features:
        fs = config.feature(f)
        x.append(fs.code(new[f]))
        x.append(fs.code(retrieved_case[f]))
    x.append(spec.solution_code(retrieved))
    for c in spec.context:
        sol = context.get(c)
        if sol is None:
            raise NaoConfigError(f"level {spec.name!r} needs the adapted {c!r} as context")
        x.append(config.level(c).solution_code(sol))
    return np.array(x, dtype=np.float64)


@dataclass(frozen=True)
class MappedRules:
    """The numeric training set of one level's rules (§3.3)."""

    level: str
    x: np.ndarray  #: (n, n_inputs)
    y: np.ndarray  #: (n,) index of the adapted solution
    rule_ids: tuple[str, ...]  #: the rule that fires for each row
    n_rules: int


def mapped_rules(rules: RuleSet, config: NaoConfig) -> MappedRules:
    """Every concrete combination each rule matches, mapped to numbers and labelled by the adapter."""
    spec = config.level(rules.level)
    feats = spec.features
    labels = {f: config.feature(f).labels for f in feats}
    rows: dict[tuple, tuple[int, str]] = {}
    for rule in rules.rules:
        nd = dict(rule.new)
        rd = dict(rule.retrieved_case)
        cd = dict(rule.context)
        slots: list[tuple[str, ...]] = []
        for f in feats:
            slots.append(tuple(sorted(nd.get(f, labels[f]))))
            slots.append(tuple(sorted(rd.get(f, labels[f]))))
        slots.append(tuple(sorted(rule.retrieved)) if rule.retrieved is not None else spec.solutions)
        for c in spec.context:
            slots.append(tuple(sorted(cd.get(c, config.level(c).solutions))))
        for combo in itertools.product(*slots):
            if combo in rows:
                continue
            new = {f: combo[2 * i] for i, f in enumerate(feats)}
            rc = {f: combo[2 * i + 1] for i, f in enumerate(feats)}
            retrieved = combo[2 * len(feats)]
            ctx = {c: combo[2 * len(feats) + 1 + j] for j, c in enumerate(spec.context)}
            fired = rules.first_match(new, rc, retrieved, ctx)
            assert fired is not None  # the rule itself matches
            rows[combo] = (spec.solutions.index(fired.then), fired.id)
    xs, ys, ids = [], [], []
    for combo, (y, rid) in rows.items():
        new = {f: combo[2 * i] for i, f in enumerate(feats)}
        rc = {f: combo[2 * i + 1] for i, f in enumerate(feats)}
        retrieved = combo[2 * len(feats)]
        ctx = {c: combo[2 * len(feats) + 1 + j] for j, c in enumerate(spec.context)}
        xs.append(encode(spec, config, new, rc, retrieved, ctx))
        ys.append(y)
        ids.append(rid)
    x = np.array(xs, dtype=np.float64).reshape(len(xs), spec.n_inputs)
    return MappedRules(rules.level, x, np.array(ys, dtype=np.int64), tuple(ids), len(rules))
