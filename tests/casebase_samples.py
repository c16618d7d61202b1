"""Small hand-made casebases shared by the maintenance tests and the casebase CLI tests."""

from __future__ import annotations

from robot_agent.cbr import Case, InputInstance, SceneObject, Solution, behaviour

SB = behaviour("seek_ball")


def inst(x, rival=None, pan=0.5):
    objs = [("ball", SceneObject("ball", x, 0.5, 0.2))]
    if rival is not None:
        objs.append(("rival1", SceneObject("rival", rival, 0.5, 0.3)))
    return InputInstance(tuple(objs), pan, 0.5)


def fill(cb):
    ids = {}
    ids["null"] = cb.add(Case("seek_ball", inst(0.1), Solution.move(0.0, 0.01, 0.0)))
    ids["fwd"] = cb.add(Case("seek_ball", inst(0.9), Solution.move(0.0, 1.0, 0.0)))
    # oscillation: two near scenes (ball x one coarse class apart) with opposite turns
    ids["left"] = cb.add(Case("seek_ball", inst(0.45, 0.3), Solution.move(1.0, 0.2, 0.0)))
    ids["right"] = cb.add(Case("seek_ball", inst(0.55, 0.3), Solution.move(-1.0, 0.2, 0.0)))
    # conflicting duplicate: same discretized input, different output
    ids["dup_a"] = cb.add(Case("seek_ball", inst(0.76, 0.9, pan=0.1), Solution.move(0.0, 1.0, 0.0)))
    ids["dup_b"] = cb.add(Case("seek_ball", inst(0.77, 0.9, pan=0.1), Solution.move(0.0, 0.0, 1.0)))
    return ids
