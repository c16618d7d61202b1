"""Training pairs for the MLP adapters from the case memory itself (leave-one-out), torch-free.

Paper 2 §3.3 trains each level's network on its mapped IF-THEN rules; a
network trained on the rules' own truth table can only reproduce them.  Our
design (not the paper's): the network learns adaptation from the stored
cases, whose solutions come from the physics oracle and the team's
conventions.  For every stored case ``c`` with a solution at the level, its
nearest *other* case ``n`` is retrieved exactly as at run time (same
retrieval features, top-down constraint on ``c``'s own upper-level
solutions, ``c`` left out), and one training pattern is::

    input  = [N_1, R_1, ..., N_n, R_n, Retrieved, context...]   (Table 1's 7 / 6 inputs)
             N_i: feature i of c, R_i: of n, Retrieved: n's solution, context: c's upper solutions
    target = c's own solution (the oracle's best primitive, the true behaviour)

so the network learns, from outcomes, which solution a new case needs given
the retrieved one; it can differ from (and beat) the rules where their
qualitative edges are wrong.

Inputs: ``"qualitative"`` codes each feature by its label (the §3.3 mapping
of :func:`robot_agent.nao.rules.encode`); ``"numeric"`` keeps the feature's
value, mapped piecewise-linearly onto the same [-1, 1] scale (each edge
halfway between the codes of the two labels it separates, clipped at
+-1), so a network can place its own edges between the configured ones.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np

from .config import FeatureSpec, LevelSpec, NaoConfig, NaoConfigError
from .features import Geometry, Situation, numeric_features, qualitative
from .memory import HierarchicalCaseMemory
from .rules import encode

INPUTS = ("qualitative", "numeric")


def numeric_code(fs: FeatureSpec, value: float) -> float:
    """``value`` of a numeric feature on its label codes' [-1, 1] scale (piecewise linear, clipped).

    Needs ``order == labels`` (codes monotone in the value); otherwise the
    label's code (the qualitative mapping).
    """
    if fs.edges is None:
        raise NaoConfigError(f"feature {fs.name!r} is categorical, not numeric")
    if fs.order != fs.labels:
        return fs.code(fs.label_of(value))
    codes = [fs.code(lb) for lb in fs.labels]
    xs = list(fs.edges)
    ys = [(codes[i] + codes[i + 1]) / 2.0 for i in range(len(xs))]
    if len(xs) == 1:
        w = 1.0
        slope = (ys[0] - codes[0]) / w
    else:
        slope = (ys[1] - ys[0]) / (xs[1] - xs[0])
    lo_x = xs[0] - (ys[0] - codes[0]) / slope
    slope_hi = slope if len(xs) == 1 else (ys[-1] - ys[-2]) / (xs[-1] - xs[-2])
    hi_x = xs[-1] + (codes[-1] - ys[-1]) / slope_hi
    return float(np.interp(value, [lo_x, *xs, hi_x], [codes[0], *ys, codes[-1]]))


def encode_case(
    spec: LevelSpec,
    config: NaoConfig,
    geometry: Geometry,
    new: Situation,
    retrieved_case: Situation,
    retrieved: str,
    context: Mapping[str, str | None],
    inputs: str = "qualitative",
) -> np.ndarray:
    """The MLP input of one adaptation (new situation, retrieved case and solution, upper solutions)."""
    if inputs not in INPUTS:
        raise NaoConfigError(f"MLP inputs must be one of {INPUTS}, got {inputs!r}")
    nq = qualitative(new, config, geometry, spec.features)
    rq = qualitative(retrieved_case, config, geometry, spec.features)
    x = encode(spec, config, nq, rq, retrieved, context)
    if inputs == "numeric":
        nn, rn = numeric_features(new, geometry), numeric_features(retrieved_case, geometry)
        for i, f in enumerate(spec.features):
            fs = config.feature(f)
            if fs.edges is not None:
                x[2 * i] = numeric_code(fs, nn[f])
                x[2 * i + 1] = numeric_code(fs, rn[f])
    return x


@dataclass(frozen=True)
class CasePairs:
    """Leave-one-out training patterns of one level."""

    level: str
    x: np.ndarray  #: (n, n_inputs)
    y: np.ndarray  #: (n,) index of the case's own solution
    case: np.ndarray  #: (n,) index of the case in the memory
    neighbour: np.ndarray  #: (n,) index of its retrieved neighbour


def case_pairs(
    memory: HierarchicalCaseMemory, config: NaoConfig, geometry: Geometry, level: str, inputs: str = "qualitative"
) -> CasePairs:
    """One pattern per stored case with a solution at ``level`` (see the module docstring)."""
    spec = config.level(level)
    xs, ys, ci, ni = [], [], [], []
    for i, c in enumerate(memory.cases):
        sol = c.solution(level)
        if sol is None:
            continue
        upper = {u: c.solution(u) for u in spec.constrained_by}
        got = memory.retrieve(level, c.situation, upper, exclude=i)
        if got is None:
            continue
        ctx = {u: c.solution(u) for u in spec.context}
        ret = got.case.solution(level)
        assert ret is not None
        xs.append(encode_case(spec, config, geometry, c.situation, got.case.situation, ret, ctx, inputs))
        ys.append(spec.solutions.index(sol))
        ci.append(i)
        ni.append(got.index)
    if not xs:
        raise NaoConfigError(f"the case memory has no pair of cases with a {level!r} solution")
    return CasePairs(level, np.array(xs), np.array(ys, dtype=np.int64), np.array(ci), np.array(ni))
