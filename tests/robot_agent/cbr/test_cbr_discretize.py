"""Discretization presets (Fig. 7, Fig. 8) and the majority vote (§4.1)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robot_agent.cbr import Case, Casebase, ConfigError, Discretizer, InputInstance, SceneObject, Solution, behaviour, vote
from robot_agent.cbr.discretize import FEATURE_TYPES

COARSE, FINE = Discretizer.preset("coarse"), Discretizer.preset("fine")


def widths(edges):
    e = (0.0,) + tuple(edges) + (1.0,)
    return np.diff(e)


def test_coarse_has_eight_classes_and_fine_doubles_them():
    for t in FEATURE_TYPES:
        if t == "clipped":
            assert COARSE.levels(t) == FINE.levels(t) == 2  # a boolean cannot be doubled
        else:
            assert COARSE.levels(t) == 8 and FINE.levels(t) == 16
            # fine refines coarse: every coarse edge is a fine edge
            assert set(COARSE.edges(t)) <= set(FINE.edges(t))


@pytest.mark.parametrize("disc", [COARSE, FINE])
def test_pan_classes_are_symmetric_and_denser_in_front(disc):
    w = widths(disc.edges("pan"))
    half = len(w) // 2
    assert w[:half][::-1] == pytest.approx(w[half:])  # symmetric about the front (0.5)
    right = w[half:]
    assert all(b > a for a, b in zip(right, right[1:]))  # widths grow away from the front
    assert 0.5 in disc.edges("pan")


@pytest.mark.parametrize("disc", [COARSE, FINE])
def test_area_intervals_grow_quadratically(disc):
    e = np.array((0.0,) + disc.edges("area") + (1.0,))
    n = len(e) - 1
    assert e == pytest.approx((np.arange(n + 1) / n) ** 2)
    w = np.diff(e)
    assert w / w[0] == pytest.approx(2 * np.arange(1, n + 1) - 1)  # widths 1, 3, 5, ... (quadratic edges)


@pytest.mark.parametrize("disc", [COARSE, FINE])
def test_xy_nod_are_equally_spaced(disc):
    for t in ("x", "y", "nod", "scalar"):
        w = widths(disc.edges(t))
        assert w == pytest.approx(np.full(len(w), 1 / len(w)))


def test_codes_at_the_boundaries_and_absent_features():
    lay = behaviour("seek_ball")
    comp = COARSE.compile(lay.feature_types)
    x = np.full(lay.n_features, np.nan)
    x[0:4] = (0.0, 0.125, 1.0, 1.0)  # ball.x on an edge goes to the upper class
    x[-2:] = (0.5, 0.49)
    c = comp.codes(x)
    assert c[:4].tolist() == [0, 1, 7, 1]
    assert c[-2] == 4 and c[-1] == 3  # pan 0.5 is the first class right of the front edge
    assert (c[4:28] == -1).all()
    o = comp.ordinal(x)
    assert o[:4] == pytest.approx([0.0, 1 / 7, 1.0, 1.0]) and np.isnan(o[4:28]).all()


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_single_and_bulk_discretization_agree(seed):
    rng = np.random.default_rng(seed)
    lay = behaviour("seek_ball")
    comp = FINE.compile(lay.feature_types)
    X = rng.uniform(size=(200, lay.n_features))
    X[rng.uniform(size=X.shape) < 0.2] = np.nan
    X[:5] = np.array(FINE.edges("x")[:5])[:, None]  # exact edge values
    bulk = comp.codes(X)
    small = comp.codes(X[:10])
    one = np.array([comp.codes(r) for r in X])
    assert (bulk == one).all() and (small == one[:10]).all()
    coded = np.array([comp.coded(r, -1.0) for r in X])
    ords = comp.ordinal(X)
    assert np.array_equal(np.where(np.isnan(ords), -1.0, ords), coded)


def test_preset_errors(tmp_path):
    with pytest.raises(ConfigError, match="no discretization preset 'medium'"):
        Discretizer.preset("medium")
    p = tmp_path / "d.toml"
    p.write_text("[p]\nx = [0.5, 0.2]\n")
    with pytest.raises(ConfigError, match=r"d\.toml: missing key \[p\]\.y"):
        Discretizer.preset("p", p)
    rest = "".join(f"{t} = [0.5]\n" for t in ("y", "area", "clipped", "pan", "nod", "scalar"))
    p.write_text("[p]\nx = [0.5, 0.2]\n" + rest)
    with pytest.raises(ConfigError, match="strictly increasing"):
        Discretizer.preset("p", p)
    assert Discretizer.from_dict(FINE.to_dict()) == FINE
    assert COARSE.labels("clipped") == ["[0.000, 0.500)", "[0.500, 1.000]"]


def _case(x, motion, k):
    inst = InputInstance((("ball", SceneObject("ball", x, 0.5, 0.2)),), 0.5, 0.5)
    return Case("seek_ball", inst, Solution.move(*motion), timestamp=float(k))


def test_majority_vote_keeps_the_most_frequent_output():
    cb = Casebase(behaviour("seek_ball"))
    # same coarse class for x in [0.5, 0.625): four cases, outputs 2x forward, 1x left turn, 1x forward-ish
    ids = [cb.add(_case(x, m, k)) for k, (x, m) in enumerate([
        (0.51, (0.8, 0.0, 0.0)),
        (0.55, (0.0, 1.0, 0.0)),
        (0.60, (0.0, 0.9, 0.05)),  # quantizes to the same output as (0, 1, 0) at 5 levels
        (0.62, (0.0, 1.0, 0.0)),
    ])]
    other = cb.add(_case(0.1, (0.0, 1.0, 0.0), 9))
    res = cb.vote()
    (g,) = res.groups
    assert g.case_ids == tuple(ids) and g.conflicting and g.winner_id == ids[1]
    assert g.output_counts[0][1] == 3 and g.output_counts[1][1] == 1
    assert set(res.removed_ids) == {ids[0], ids[2], ids[3]}
    assert [c.id for c in res.kept] == [ids[1], other]
    assert len(cb) == 5  # reporting deletes nothing
    cb.vote(apply=True)
    assert cb.ids() == [ids[1], other]


def test_vote_tie_goes_to_the_output_with_the_lowest_case_id():
    cb = Casebase(behaviour("seek_ball"))
    a = cb.add(_case(0.51, (0.0, -1.0, 0.0), 0))
    b = cb.add(_case(0.52, (0.0, 1.0, 0.0), 1))
    cb.add(_case(0.53, (0.0, 1.0, 0.0), 2))
    cb.add(_case(0.54, (0.0, -1.0, 0.0), 3))
    (g,) = cb.vote().groups
    assert g.winner_id == a and b in g.case_ids
    cases = list(cb)
    rev = vote(cases[::-1], [cb.discretize(c.instance) for c in cases[::-1]], 5)
    assert rev.groups[0].winner_id == a  # independent of input order


def test_discretize_helper():
    cb = Casebase(behaviour("seek_ball"))
    codes = cb.discretize(InputInstance((("ball", SceneObject("ball", 0.99, 0.0, 0.25)),), 0.5, 1.0))
    assert codes[:4] == (7, 0, 4, 0) and codes[4] == -1 and codes[-1] == 7
    raw = Casebase(behaviour("seek_ball"), discretizer=False)
    with pytest.raises(ValueError, match="no discretization"):
        raw.discretize(InputInstance())
    assert math.isclose(COARSE.edges("area")[0], 1 / 64)


def _near_edges(draw_edges):
    """Values on, just below and just above the interval edges, plus any value in [0, 1]."""
    near = [v for e in draw_edges for v in (np.nextafter(e, 0.0), e, np.nextafter(e, 1.0))]
    return st.one_of(st.sampled_from(near + [0.0, 1.0]), st.floats(0.0, 1.0))


_ALL_EDGES = sorted({e for d in (COARSE, FINE) for _, es in d.tables for e in es})


@settings(max_examples=150, deadline=None)
@given(st.sampled_from([COARSE, FINE]), st.data())
def test_every_value_lands_in_the_class_its_interval_table_says(disc, data):
    """Intervals are [a, b) (the last [a, 1]): the class is the number of edges <= x, column by column."""
    lay = behaviour("seek_ball")
    comp = disc.compile(lay.feature_types)
    x = np.array([data.draw(_near_edges(_ALL_EDGES)) for _ in range(lay.n_features)])
    want = [sum(1 for e in disc.edges(t) if e <= v) for t, v in zip(lay.feature_types, x)]
    assert comp.codes(x).tolist() == want
    assert comp.codes(x[None, :]).tolist() == [want]
    assert comp.coded(x, -1.0).tolist() == pytest.approx([k / comp.n_edges[j] for j, k in enumerate(want)])


@settings(max_examples=100, deadline=None)
@given(st.sampled_from([COARSE, FINE]), st.data())
def test_a_case_retrieved_with_its_own_input_is_at_distance_zero(disc, data):
    v = _near_edges(_ALL_EDGES)
    cb = Casebase(behaviour("seek_ball"), discretizer=disc)
    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1)))
    for k in range(5):  # other cases around it
        cb.add(_case(float(rng.uniform()), (0.0, 1.0, 0.0), k))
    inst = InputInstance(
        (("ball", SceneObject("ball", data.draw(v), data.draw(v), data.draw(v))),), data.draw(v), data.draw(v)
    )
    own = cb.add(Case("seek_ball", inst, Solution.move(0.5, 0.5, 0.0), timestamp=9.0))
    res = cb.retrieve(inst)
    assert res is not None and res.distance == 0.0
    assert res.case_id == own or cb.discretize(cb.get(res.case_id).instance) == cb.discretize(inst)
