"""Retrieval (paper 1 §3.2, Eq. 1): 1-stage and 2-stage against brute force, ties, explanations."""

from __future__ import annotations

import bisect
import dataclasses

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from robot_agent.cbr import (
    BehaviourLayout,
    Case,
    Casebase,
    Discretizer,
    InputInstance,
    SceneObject,
    SlotSpec,
    Solution,
    default_config,
    jaccard,
)

SLOTS = (("ball", "ball"), ("mate1", "mate"), ("rival1", "rival"), ("rival2", "rival"))
LAYOUT = BehaviourLayout(
    "t",
    tuple(SlotSpec(n, k) for n, k in SLOTS),
    head=True,
    weights={"area": 2.0, "clipped": 0.5, "pan": 1.5},
    discretization="coarse",
)
RAW_LAYOUT = dataclasses.replace(LAYOUT, discretization=None)
VALUES = (0.0, 0.1, 0.3, 0.5, 0.52, 0.9, 1.0)  # few values -> many exact ties

# -- an independent reference implementation ---------------------------------------------------


def ref_features(layout: BehaviourLayout, inst: InputInstance, disc: Discretizer | None) -> list[float | None]:
    """Per-feature values in [0, 1] (None = absent) without numpy or the engine's encoding."""
    out: list[float | None] = []
    for s in layout.slots:
        o = inst.object(s.name)
        vals = [None] * 4 if o is None else [o.x, o.y, o.area, 1.0 if o.clipped else 0.0]
        out += vals
    out += [inst.pan, inst.nod]
    if disc is not None:
        coded = []
        for v, t in zip(out, layout.feature_types):
            if v is None:
                coded.append(None)
            else:
                e = disc.edges(t)
                coded.append(bisect.bisect_right(e, v) / len(e))
        out = coded
    return out


def ref_distance(layout, a, b) -> float:
    num = 0.0
    for w, x, y in zip(layout.weight_vector, a, b):
        if x is None and y is None:
            d = 0.0
        elif x is None or y is None:
            d = 1.0
        else:
            d = abs(x - y)
        num += w * d
    return num / float(sum(layout.weight_vector))


def ref_mask(layout, inst) -> int:
    return sum(1 << i for i, s in enumerate(layout.slots) if inst.object(s.name) is not None)


def ref_best(layout, cases, query, disc, tol=1e-9):
    q = ref_features(layout, query, disc)
    ds = [(ref_distance(layout, q, ref_features(layout, c.instance, disc)), c.id) for c in cases]
    dmin = min(d for d, _ in ds)
    return min(i for d, i in ds if d <= dmin + tol), dmin


def ref_candidates(layout, cases, query):
    qm = ref_mask(layout, query)

    def jac(m):  # Eq. 1 by counting objects
        m11 = sum(1 for i in range(len(layout.slots)) if qm >> i & 1 and m >> i & 1)
        m10 = sum(1 for i in range(len(layout.slots)) if qm >> i & 1 and not m >> i & 1)
        m01 = sum(1 for i in range(len(layout.slots)) if not qm >> i & 1 and m >> i & 1)
        return 1.0 if m11 + m10 + m01 == 0 else m11 / (m11 + m10 + m01)

    js = {c.id: jac(ref_mask(layout, c.instance)) for c in cases}
    best = max(js.values())
    return [c for c in cases if js[c.id] == best], best


# -- strategies ----------------------------------------------------------------------------------

val = st.sampled_from(VALUES)
obj = st.tuples(val, val, val, st.booleans())


@st.composite
def instances(draw):
    objs = []
    for name, kind in SLOTS:
        if draw(st.booleans()):
            x, y, a, c = draw(obj)
            objs.append((name, SceneObject(kind, x, y, a, c)))
    return InputInstance(tuple(objs), draw(val), draw(val))


@st.composite
def casebases(draw, layout=LAYOUT):
    insts = draw(st.lists(instances(), min_size=1, max_size=40))
    cb = Casebase(layout)
    for k, inst in enumerate(insts):
        cb.add(Case(layout.name, inst, Solution.move(0.0, (k % 3) / 2.0, 0.0)))
    # remove some cases: buckets may become empty
    ids = cb.ids()
    drop = draw(st.lists(st.sampled_from(ids), unique=True, max_size=max(0, len(ids) - 1)))
    cb.remove(drop)
    return cb


FAST = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@FAST
@given(casebases(), instances())
def test_one_stage_equals_brute_force_over_all_cases(cb, query):
    r = cb.retrieve(query, two_stage=False)
    cases = list(cb)
    want_id, want_d = ref_best(LAYOUT, cases, query, cb.discretizer)
    assert r.case_id == want_id
    assert r.distance == pytest.approx(want_d, abs=1e-12)
    assert r.stage == "1-stage" and r.candidates == len(cases)


@FAST
@given(casebases(), instances())
def test_two_stage_equals_brute_force_over_the_jaccard_best_candidates(cb, query):
    r = cb.retrieve(query)
    cases = list(cb)
    cands, best_j = ref_candidates(LAYOUT, cases, query)
    want_id, want_d = ref_best(LAYOUT, cands, query, cb.discretizer)
    assert r.case_id == want_id
    assert r.distance == pytest.approx(want_d, abs=1e-12)
    assert r.candidates == len(cands)
    assert r.jaccard == pytest.approx(best_j)
    assert set(r.candidate_masks) == {ref_mask(LAYOUT, c.instance) for c in cands}
    assert r.stage == ("stage1" if len(cands) == 1 else "stage2")
    ids, masks, j = cb.candidates(query)
    assert ids.tolist() == sorted(c.id for c in cands)


@FAST
@given(casebases(RAW_LAYOUT), instances())
def test_raw_features_without_discretization_match_brute_force(cb, query):
    assert cb.discretizer is None
    for two in (True, False):
        r = cb.retrieve(query, two_stage=two)
        pool = ref_candidates(RAW_LAYOUT, list(cb), query)[0] if two else list(cb)
        want_id, want_d = ref_best(RAW_LAYOUT, pool, query, None)
        assert (r.case_id, r.distance) == (want_id, pytest.approx(want_d, abs=1e-12))


@FAST
@given(casebases(), instances())
def test_contributions_sum_to_the_distance_and_name_features(cb, query):
    for two in (True, False):
        r = cb.retrieve(query, two_stage=two)
        contrib = dict(r.contributions)
        assert set(contrib) == set(LAYOUT.feature_names)
        assert sum(contrib.values()) == pytest.approx(r.distance, abs=1e-12)
        assert all(v >= 0 for v in contrib.values())
        assert r.case.id == r.case_id


def test_ties_resolve_to_the_lowest_case_id():
    inst = InputInstance((("ball", SceneObject("ball", 0.5, 0.5, 0.2)),), 0.5, 0.5)
    cb = Casebase(LAYOUT)
    ids = [cb.add(Case("t", inst, Solution.move(translation=t))) for t in (1.0, 0.5, 0.0)]
    far = InputInstance((("ball", SceneObject("ball", 0.9, 0.9, 0.9)),), 0.5, 0.5)
    for _ in range(3):
        cb.add(Case("t", far, Solution.move()))
    for two in (True, False):
        assert cb.retrieve(inst, two_stage=two).case_id == ids[0]
    cb.remove([ids[0]])
    assert cb.retrieve(inst).case_id == ids[1]
    # equidistant on either side of the query: still the lower id
    cb2 = Casebase(RAW_LAYOUT)
    lo = cb2.add(Case("t", InputInstance((("ball", SceneObject("ball", 0.7, 0.5, 0.2)),)), Solution.move()))
    hi = cb2.add(Case("t", InputInstance((("ball", SceneObject("ball", 0.3, 0.5, 0.2)),)), Solution.move()))
    q = InputInstance((("ball", SceneObject("ball", 0.5, 0.5, 0.2)),))
    assert lo < hi and cb2.retrieve(q).case_id == lo


def test_jaccard_of_eq1_including_the_empty_set():
    assert jaccard(0, 0) == 1.0  # both scenes empty: they agree
    assert jaccard(0, 0b1) == 0.0
    assert jaccard(0b1011, 0b1011) == 1.0
    assert jaccard(0b0011, 0b0110) == pytest.approx(1 / 3)  # M11 = 1, M10 = 1, M01 = 1
    assert jaccard(0b0001, 0b0111) == pytest.approx(1 / 3)


def test_stage_one_ranks_distinct_masks_and_is_cached():
    rng = np.random.default_rng(7)
    cb = Casebase(LAYOUT)
    for _ in range(300):
        objs = [(n, SceneObject(k, *rng.uniform(size=3))) for n, k in SLOTS if n == "ball" or rng.uniform() < 0.5]
        cb.add(Case("t", InputInstance(tuple(objs), rng.uniform(), rng.uniform()), Solution.move()))
    assert 0 not in cb.masks() and len(cb.masks()) == 8
    q = InputInstance((("ball", SceneObject("ball", 0.5, 0.5, 0.5)), ("rival1", SceneObject("rival", 0.2, 0.2, 0.2))))
    r = cb.retrieve(q)
    assert r.candidate_masks == (0b0101,) and r.candidates == cb.masks()[0b0101]
    plan = cb._plans[0b0101]
    assert cb.retrieve(q) is not None and cb._plans[0b0101] is plan  # cached per query mask
    # a new mask invalidates the ranking; adding to an existing bucket does not
    cb.add(Case("t", q, Solution.move()))
    assert cb._plans.get(0b0101) is plan
    cb.add(Case("t", InputInstance(), Solution.move()))
    assert 0b0101 not in cb._plans


def test_query_mask_absent_from_the_casebase_uses_the_next_jaccard_level():
    cb = Casebase(LAYOUT)
    ball = ("ball", SceneObject("ball", 0.5, 0.5, 0.5))
    r1 = ("rival1", SceneObject("rival", 0.5, 0.5, 0.5))
    m1 = ("mate1", SceneObject("mate", 0.5, 0.5, 0.5))
    a = cb.add(Case("t", InputInstance((ball,)), Solution.move()))
    b = cb.add(Case("t", InputInstance((ball, r1, m1)), Solution.move()))
    cb.add(Case("t", InputInstance((m1,)), Solution.move()))
    res = cb.retrieve(InputInstance((ball, r1)))  # J(ball) = 1/2, J(ball+r1+m1) = 2/3, J(m1) = 0
    assert res.case_id == b and res.jaccard == pytest.approx(2 / 3) and res.stage == "stage1"
    # the empty query matches the empty bucket only when one exists; otherwise every mask has J = 0
    res = cb.retrieve(InputInstance())
    assert res.jaccard == 0.0 and res.candidates == 3
    e = cb.add(Case("t", InputInstance(), Solution.move()))
    res = cb.retrieve(InputInstance())
    assert (res.case_id, res.jaccard, res.candidates) == (e, 1.0, 1)
    assert a  # used


def test_min_candidates_widens_stage_one():
    cfg = default_config()
    cfg = dataclasses.replace(cfg, retrieval=dataclasses.replace(cfg.retrieval, min_candidates=3))
    cb = Casebase(LAYOUT, config=cfg)
    ball = ("ball", SceneObject("ball", 0.5, 0.5, 0.5))
    r1 = ("rival1", SceneObject("rival", 0.5, 0.5, 0.5))
    cb.add(Case("t", InputInstance((ball, r1)), Solution.move()))
    cb.add(Case("t", InputInstance((ball,)), Solution.move()))
    cb.add(Case("t", InputInstance((ball,)), Solution.move()))
    res = cb.retrieve(InputInstance((ball, r1)))
    assert res.candidates == 3 and set(res.candidate_masks) == {0b0001, 0b0101}


def test_empty_casebase_returns_none_and_bad_queries_raise():
    cb = Casebase(LAYOUT)
    assert cb.retrieve(InputInstance()) is None and len(cb) == 0
    cb.add(Case("t", InputInstance(), Solution.move()))
    with pytest.raises(TypeError, match="InputInstance"):
        cb.retrieve([0.1, 0.2])
    with pytest.raises(ValueError, match="no slot 'goal'"):
        cb.retrieve(InputInstance((("goal", SceneObject("goal", 0.5, 0.5, 0.5)),)))
    with pytest.raises(ValueError, match="behaviour 'other'"):
        cb.add(Case("other", InputInstance(), Solution.move()))


def test_from_arrays_matches_incremental_adds_and_float32_keeps_the_answer():
    rng = np.random.default_rng(3)
    n = 500
    X = rng.uniform(size=(n, LAYOUT.n_features))
    for i in range(len(SLOTS)):
        X[rng.uniform(size=n) < 0.4, 4 * i : 4 * i + 4] = np.nan
    X[:, 3::4][~np.isnan(X[:, 3::4])] = np.round(X[:, 3::4][~np.isnan(X[:, 3::4])])
    M = rng.uniform(-1, 1, size=(n, 3))
    bulk = Casebase.from_arrays(LAYOUT, X, M)
    inc = Casebase(LAYOUT)
    for k in range(n):
        inc.add(Case("t", LAYOUT.instance_from_vector(X[k]), Solution.move(*M[k])))
    cfg = default_config()
    f32 = Casebase.from_arrays(LAYOUT, X, M, config=dataclasses.replace(cfg, retrieval=dataclasses.replace(cfg.retrieval, dtype="float32")))
    for k in range(50):
        q = LAYOUT.instance_from_vector(X[rng.integers(n)] * 0.97)
        for two in (True, False):
            a, b = bulk.retrieve(q, two), inc.retrieve(q, two)
            assert (a.case_id, a.distance) == (b.case_id, pytest.approx(b.distance))
            c = f32.retrieve(q, two)
            assert c.distance == pytest.approx(a.distance, abs=1e-5)
    assert bulk.get(7).solution.motion.as_tuple() == pytest.approx(tuple(M[6]))
    with pytest.raises(ValueError, match="all NaN or all set"):
        bad = X[:2].copy()
        bad[0, 0] = np.nan if not np.isnan(bad[0, 1]) else 0.5
        Casebase.from_arrays(LAYOUT, bad)


def test_result_explains_itself():
    cb = Casebase(LAYOUT)
    ball = ("ball", SceneObject("ball", 0.5, 0.5, 0.5))
    cb.add(Case("t", InputInstance((ball,), 0.5, 0.5), Solution.move()))
    r = cb.retrieve(InputInstance((ball, ("rival1", SceneObject("rival", 0.1, 0.1, 0.1))), 0.5, 0.5))
    d = r.to_dict()
    assert d["query_mask"] == "1010" and d["candidate_masks"] == ["1000"] and d["stage"] == "stage1"
    # the rival present in the query only: each of its 4 features costs its full weight
    W = LAYOUT.weight_vector.sum()
    assert d["contributions"] == pytest.approx({"rival1.x": 1 / W, "rival1.y": 1 / W, "rival1.area": 2 / W, "rival1.clipped": 0.5 / W})
    assert "case 1 at distance" in r.explain() and "rival1.area" in r.explain()


@pytest.fixture
def large_bucket_paths(monkeypatch):
    """Force the large-bucket code paths (joint-code tables, blockwise scans) on small casebases."""
    from robot_agent.cbr import retrieve as R

    monkeypatch.setattr(R, "LUT_MIN_ROWS", 0)
    monkeypatch.setattr(R, "BLOCK_ELEMENTS", 7)
    yield


@FAST
@given(casebases(), instances())
def test_lookup_table_path_equals_brute_force(cb, query):
    from robot_agent.cbr import retrieve as R

    old = R.LUT_MIN_ROWS
    R.LUT_MIN_ROWS = 0
    try:
        r = cb.retrieve(query)
    finally:
        R.LUT_MIN_ROWS = old
    cands, _ = ref_candidates(LAYOUT, list(cb), query)
    want_id, want_d = ref_best(LAYOUT, cands, query, cb.discretizer)
    assert (r.case_id, r.distance) == (want_id, pytest.approx(want_d, abs=1e-12))


def test_large_bucket_paths_match_the_small_ones(large_bucket_paths):
    from robot_agent.cbr import retrieve as R

    rng = np.random.default_rng(5)
    small = Casebase(LAYOUT)
    raw = Casebase(RAW_LAYOUT)
    for _ in range(400):
        objs = [(n, SceneObject(k, *rng.uniform(size=3), bool(rng.uniform() < 0.3))) for n, k in SLOTS if rng.uniform() < 0.6]
        inst = InputInstance(tuple(objs), rng.uniform(), rng.uniform())
        small.add(Case("t", inst, Solution.move()))
        raw.add(Case("t", inst, Solution.move()))
    assert any(b.lut is None for b in small._buckets.values())  # built lazily
    for _ in range(60):
        objs = [(n, SceneObject(k, *rng.uniform(size=3))) for n, k in SLOTS if rng.uniform() < 0.6]
        q = InputInstance(tuple(objs), rng.uniform(), rng.uniform())
        for cb, lay in ((small, LAYOUT), (raw, RAW_LAYOUT)):
            r = cb.retrieve(q)
            cands, _ = ref_candidates(lay, list(cb), q)
            assert (r.case_id, r.distance) == pytest.approx(ref_best(lay, cands, q, cb.discretizer), abs=1e-12)
    # the joint-code index follows additions and removals
    b = max(small._buckets.values(), key=lambda b: b.n)
    assert b.lut_n == b.n
    small.remove(b.ids[: b.n : 2].tolist())
    small.add(Case("t", small.get(int(b.ids[0])).instance, Solution.move()))
    q = small.get(int(b.ids[1])).instance
    r = small.retrieve(q)
    assert r.distance == 0.0 and r.case_id == int(b.ids[1])
    assert R.LUT_MIN_ROWS == 0


# -- query validation at the retrieval boundary ------------------------------------------------


def _checked_query_parts():
    from robot_agent.cbr import behaviour as _b

    cb = Casebase(_b("seek_ball"))
    inst = InputInstance((("ball", SceneObject("ball", 0.4, 0.5, 0.2)),), 0.5, 0.5)
    cb.add(Case("seek_ball", inst, Solution.move(0.0, 1.0, 0.0), timestamp=0.0))
    good = cb.query(inst)
    return cb, good


@pytest.mark.parametrize(
    "mutate, error, words",
    [
        (lambda v, m: (v[:-1], m), "QueryLengthError", "expected"),
        (lambda v, m: (np.concatenate([v, [0.5]]), m), "QueryLengthError", "expected"),
        (lambda v, m: (np.where(np.arange(len(v)) == 0, np.nan, v), m), "QueryNaNError", "NaN in ball.x"),
        (lambda v, m: (np.where(np.arange(len(v)) == 1, np.inf, v), m), "QueryInfError", "infinite ball.y"),
        (lambda v, m: (np.where(np.arange(len(v)) == 2, 1.5, v), m), "QueryRangeError", "ball.area = 1.5"),
        (lambda v, m: (np.where(np.arange(len(v)) == 0, -0.2, v), m), "QueryRangeError", "outside"),
        (lambda v, m: (v, m | 1 << 40), "QueryMaskError", "bits [40]"),
        (lambda v, m: (v, -1), "QueryMaskError", "negative"),
        (lambda v, m: (np.where(np.arange(len(v)) == 4, 0.5, v), m), "QueryRangeError", "absent"),
    ],
)
def test_hand_built_queries_are_validated_with_named_errors(mutate, error, words):
    import robot_agent.cbr as cbr

    cb, good = _checked_query_parts()
    v, m = mutate(good.vector.copy(), good.mask)
    q = cbr.Query(v, m)
    with pytest.raises(getattr(cbr, error), match=words.replace("[", r"\[").replace("]", r"\]")):
        cb.retrieve(q)
    with pytest.raises(cbr.QueryError):
        cb.candidates(cbr.Query(v, m))
    with pytest.raises(cbr.QueryError):  # also on an empty casebase
        Casebase(cb.layout).retrieve(cbr.Query(v, m))


def test_a_valid_hand_built_query_equals_the_prepared_one_and_the_unchecked_path_skips_checks():
    import robot_agent.cbr as cbr

    cb, good = _checked_query_parts()
    assert good.checked
    q = cbr.Query(good.vector.copy(), good.mask)
    assert not q.checked
    r = cb.retrieve(q)
    assert q.checked and r.distance == cb.retrieve(good).distance == 0.0
    # the documented unchecked path: no validation (the caller vouches for the vector)
    bad = cbr.Query(np.full(len(good.vector), 0.5), good.mask, checked=True)
    assert cb.retrieve(bad) is not None
