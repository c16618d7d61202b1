"""One retrieval protocol: the Aibo casebase and the NAO case memory driven through ``Retriever``."""

import math

import pytest

from robot_agent.cbr import Case, Casebase, InputInstance, Retrieval, Retriever, SceneObject, Solution
from robot_agent.cbr.layout import BehaviourLayout, SlotSpec
from robot_agent.nao.config import load_nao_config
from robot_agent.nao.features import Situation
from robot_agent.nao.memory import HierarchicalCaseMemory, NaoCase, NaoQuery

LAYOUT = BehaviourLayout("t", (SlotSpec("ball", "ball"),), head=True, discretization=None)


def _ball(u, v, a):
    return InputInstance((("ball", SceneObject("ball", u, v, a)),), 0.5, 0.5)


def _aibo():
    cb = Casebase(LAYOUT)
    near = cb.add(Case("t", _ball(0.5, 0.5, 0.2), Solution.move(translation=1.0)))
    cb.add(Case("t", _ball(0.9, 0.9, 0.9), Solution.move()))
    return cb, _ball(0.55, 0.5, 0.2), near


def _nao():
    def S(rx, ry, bx, by):
        return Situation(rx, ry, 0.0, 4.2, 0.0, bx, by)

    mem = HierarchicalCaseMemory(
        [NaoCase(S(3.0, 1.0, 3.2, 1.0), "attacker", None, None, None),
         NaoCase(S(1.0, 0.0, 1.2, 0.0), "defender", None, None, None)],
        load_nao_config(),
    )
    return mem, NaoQuery("role", S(1.0, 0.1, 1.2, 0.1)), 1


@pytest.mark.parametrize("build", [_aibo, _nao], ids=["aibo-casebase", "nao-memory"])
def test_both_memories_retrieve_and_explain_through_the_protocol(build):
    memory, query, expected = build()
    assert isinstance(memory, Retriever)
    (best,) = memory.nearest(query)
    assert isinstance(best, Retrieval) and best.case_id == expected
    assert best.distance > 0
    # the explanation names features and its shares add up to the distance
    assert math.fsum(v for _, v in best.contributions) == pytest.approx(best.distance)
    assert any(v > 0 for _, v in best.contributions)
    assert f"case {expected}" in best.explain()
    with pytest.raises(ValueError, match="k must be"):
        memory.nearest(query, k=0)


def test_nao_memory_returns_k_nearest_in_order():
    mem, q, _ = _nao()
    got = mem.nearest(q, k=5)
    assert [r.case_id for r in got] == [1, 0]
    assert got[0].distance < got[1].distance
    assert got[0].distance == pytest.approx(mem.retrieve("role", q.situation).distance)
