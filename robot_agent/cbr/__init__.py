"""CBR engine of paper 1 (Herrero-Reder et al. 2017): cases, discretization,
casebase store, 1- and 2-stage retrieval, adaptation, efficiency, retain and
maintenance.  Pure core: plain dataclasses and numpy, no Zenoh.

Organised by CBR phase (like cbrkit): :mod:`.case` and :mod:`.layout`
(representation), :mod:`.discretize`, :mod:`.store`, :mod:`.retrieve`,
:mod:`.adapt` (reuse), :mod:`.efficiency` (revise), :mod:`.retain`,
:mod:`.maintain`, and :mod:`.cli` for ``team-runtime casebase``.
"""

from .adapt import Adaptation, adapt, adaptation_weight, object_bearing, potential_field
from .case import Case, CaseError, InputInstance, MotionVector, Provenance, SceneObject, Solution
from .config import CbrConfig, ConfigError, default_config, load_config
from .discretize import Discretizer, VoteGroup, VoteResult, vote
from .efficiency import EfficiencyTerms, efficiency_of, eta
from .layout import BehaviourLayout, CameraScene, SlotSpec, behaviour, instance_from_camera, load_behaviours
from .maintain import MaintenanceReport, OscillationMonitor, maintenance_report, remove_null_motion
from .retain import RetainDecision, retain
from .protocol import Retrieval, Retriever
from .retrieve import (
    ABSENT,
    Casebase,
    Query,
    QueryError,
    QueryInfError,
    QueryLengthError,
    QueryMaskError,
    QueryNaNError,
    QueryRangeError,
    RetrievalResult,
    jaccard,
)
from .store import CaseStore, StoreError

__all__ = [
    "ABSENT",
    "Adaptation",
    "BehaviourLayout",
    "Case",
    "CaseError",
    "CaseStore",
    "Casebase",
    "CbrConfig",
    "ConfigError",
    "Discretizer",
    "EfficiencyTerms",
    "InputInstance",
    "MaintenanceReport",
    "MotionVector",
    "OscillationMonitor",
    "Provenance",
    "Query",
    "QueryError",
    "QueryInfError",
    "QueryLengthError",
    "QueryMaskError",
    "QueryNaNError",
    "QueryRangeError",
    "RetainDecision",
    "Retrieval",
    "RetrievalResult",
    "Retriever",
    "SceneObject",
    "SlotSpec",
    "Solution",
    "StoreError",
    "VoteGroup",
    "VoteResult",
    "adapt",
    "adaptation_weight",
    "behaviour",
    "default_config",
    "efficiency_of",
    "eta",
    "instance_from_camera",
    "CameraScene",
    "jaccard",
    "load_behaviours",
    "load_config",
    "maintenance_report",
    "object_bearing",
    "potential_field",
    "remove_null_motion",
    "retain",
    "vote",
]
