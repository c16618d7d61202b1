"""One camera scene per frame, every behaviour's instance a view of it; unchecked constructors for internal callers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robot_agent.cbr import CameraScene, CaseError, InputInstance, MotionVector, load_behaviours
from robot_agent.cbr.case import SceneObject
from team_runtime.messages import CameraObject, ObjectKind
from team_runtime.specs import load_robot

HEAD = load_robot("aibo-ers7").head
ROLES = {"opponent": "goal_yellow", "own": "goal_sky_blue"}


def frame(rng: np.random.Generator) -> tuple[CameraObject, ...]:
    kinds = [ObjectKind.BALL, ObjectKind.MATE, ObjectKind.RIVAL, ObjectKind.GOAL, ObjectKind.BEACON]
    out = []
    for _ in range(int(rng.integers(0, 12))):
        k = kinds[int(rng.integers(0, len(kinds)))]
        tag = {ObjectKind.GOAL: str(rng.choice(["goal_yellow", "goal_sky_blue"])), ObjectKind.BEACON: "beacon_pink_yellow"}.get(k, "")
        area = float(rng.choice([0.01, 0.02, rng.uniform(0.0, 0.3)]))  # equal areas: ties broken by u, v, then order
        out.append(CameraObject(k, float(rng.uniform()), float(rng.uniform()), area, bool(rng.integers(0, 2)), tag))
    return tuple(out)


def reference_instance(lay, objects, head_pan, head_nod, head, roles):
    """The straightforward per-behaviour construction (each behaviour filters and sorts the frame itself)."""
    from robot_agent.cbr.layout import ROBOT_KINDS, _normalize_angle

    pan_n = _normalize_angle("head pan", head_pan, head.pan_min, head.pan_max)
    nod_n = _normalize_angle("head nod", head_nod, head.nod_min, head.nod_max)
    want = [(s, roles[s.role] if s.role else s.tag) for s in lay.slots]
    used = {s.kind for s in lay.slots}
    seen = [(o.kind.value, o) for o in objects if o.kind.value in used]

    def order(item):
        return (-float(item[1].area), float(item[1].u), float(item[1].v))

    if lay.max_robots is not None:
        robots = sorted((it for it in seen if it[0] in ROBOT_KINDS), key=order)
        keep = {id(it[1]) for it in robots[: lay.max_robots]}
        seen = [it for it in seen if it[0] not in ROBOT_KINDS or id(it[1]) in keep]
    seen.sort(key=order)
    taken, objs = set(), []
    for s, tag in want:
        for kind, o in seen:
            if kind != s.kind or id(o) in taken or (tag and o.tag != tag):
                continue
            taken.add(id(o))
            objs.append((s.name, SceneObject(kind, float(o.u), float(o.v), min(1.0, float(o.area) / lay.area_norm(kind)), bool(o.clipped), o.tag)))
            break
    return InputInstance(tuple(objs), pan_n, nod_n)


def test_every_behaviours_view_of_the_scene_equals_its_own_instance():
    layouts = [lay for lay in load_behaviours().values() if not lay.scalars]
    rng = np.random.default_rng(7)
    for _ in range(300):
        objs = frame(rng)
        pan, nod = float(rng.uniform(HEAD.pan_min, HEAD.pan_max)), float(rng.uniform(HEAD.nod_min, HEAD.nod_max))
        scene = CameraScene.of(objs, pan, nod, HEAD)
        for lay in layouts:
            want = reference_instance(lay, objs, pan, nod, HEAD, ROLES)
            got = lay.instance_from_scene(scene, ROLES)
            assert got == want and lay.instance_from_camera(objs, pan, nod, HEAD, ROLES) == want


def test_out_of_range_camera_values_are_still_named():
    lay = next(iter(load_behaviours().values()))
    bad = (CameraObject(ObjectKind.BALL, 1.5, 0.5, 0.01, False, ""),)
    with pytest.raises(CaseError, match="object x"):
        lay.instance_from_scene(CameraScene.of(bad, 0.0, 0.0, HEAD))
    with pytest.raises(CaseError, match="head pan"):
        CameraScene.of((), HEAD.pan_max + 0.5, 0.0, HEAD)


def test_unchecked_constructors_build_what_the_checked_ones_do():
    assert SceneObject.unchecked("ball", 0.25, 0.5, 0.1, True, "") == SceneObject("ball", 0.25, 0.5, 0.1, True)
    objs = (("ball", SceneObject("ball", 0.2, 0.3, 0.4)),)
    assert InputInstance.unchecked(objs, 0.4, 0.6) == InputInstance(objs, 0.4, 0.6)
    assert MotionVector.unchecked(0.1, -0.2, 0.3) == MotionVector(0.1, -0.2, 0.3)
    assert MotionVector.clipped(2.0, -3.0, 0.5) == MotionVector(1.0, -1.0, 0.5)
    with pytest.raises(CaseError, match="translation is NaN"):
        MotionVector.clipped(0.0, math.nan, 0.0)


def test_checked_constructors_still_check_and_convert():
    for bad in (math.nan, 1.5, -1.0000001):
        with pytest.raises(CaseError, match="motion rotation"):
            MotionVector(bad, 0.0, 0.0)
    m = MotionVector(np.float64(0.25), 1, 0.0)
    assert type(m.rotation) is float and type(m.translation) is float and m.as_tuple() == (0.25, 1.0, 0.0)
    with pytest.raises(CaseError, match="object area"):
        SceneObject("ball", 0.5, 0.5, math.nan)
    with pytest.raises(CaseError, match="kind"):
        SceneObject("referee", 0.5, 0.5, 0.1)
    with pytest.raises(CaseError, match="clipped"):
        SceneObject("ball", 0.5, 0.5, 0.1, 1)
    assert type(SceneObject("ball", np.float64(0.5), 1, 0.1).y) is float
