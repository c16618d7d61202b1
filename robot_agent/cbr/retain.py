"""Retain: keep an adapted case when its efficiency is high enough (paper 1 §3.3).

§3.3: "Adapted cases in our system are evaluated in terms of efficiency to
decide whether they should be added to the casebase or not ... If η is larger
than an heuristically fixed threshold, the adapted case is added to the
casebase for future use."  The threshold is ``[retain] eta_threshold`` in
``cbr.toml``; the comparison is strict (">").  With a store-backed
:class:`~robot_agent.cbr.retrieve.Casebase` the case is committed (one
transaction) before :func:`retain` returns.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from .case import Case, CaseError
from .retrieve import Casebase


@dataclass(frozen=True)
class RetainDecision:
    retained: bool
    case_id: int | None  #: the new case's id when retained
    eta: float
    threshold: float


def retain(casebase: Casebase, case: Case, eta: float | None = None, *, threshold: float | None = None) -> RetainDecision:
    """Add ``case`` to ``casebase`` when η > threshold; η is ``eta`` or ``case.efficiency``.

    The stored case carries η as its efficiency.
    """
    if eta is None:
        eta = case.efficiency
    if eta is None:
        raise CaseError("retain needs an efficiency: pass eta or set case.efficiency")
    eta = float(eta)
    if not (math.isfinite(eta) and 0.0 <= eta <= 1.0):
        raise CaseError(f"efficiency eta = {eta} must be within [0, 1]")
    thr = casebase.config.eta_threshold if threshold is None else float(threshold)
    if eta > thr:
        cid = casebase.add(replace(case, efficiency=eta, id=None))
        return RetainDecision(True, cid, eta, thr)
    return RetainDecision(False, None, eta, thr)
