"""The compiled camera frame (field_server/kernels/_camera.c) against the numpy reference, bit for bit."""

from __future__ import annotations

import struct

import numpy as np
import pytest

from field_server import camera
from field_server.config import load_config
from field_server.kernels import _camera
from field_server.sim import FieldSimulation
from team_runtime.messages import Command
from team_runtime.specs import load_pitch, load_robot

FIELDS = ("starts", "kind", "u", "v", "area", "clipped", "tag", "distance", "index", "kind_enum")


def _bits(values: list) -> list:
    """Floats as their 8 bytes (so -0.0 and 0.0 differ, and NaN equals itself)."""
    return [struct.pack("<d", v) if isinstance(v, float) else v for v in values]


def _sim(model: str, pitch: str, robots: int, overrides=None) -> FieldSimulation:
    roster = [("blue" if i % 2 == 0 else "red", 1 + i // 2, load_robot(model)) for i in range(robots)]
    return FieldSimulation(load_pitch(pitch), robots=roster, config=load_config(overrides=overrides), seed=1)


def _random_frames(rig, rng: np.random.Generator, frames: int):
    """Poses spread over the pitch or crowded round the ball, heads anywhere, some robots penalized."""
    n = rig.n
    for t in range(frames):
        if t % 2:  # a crowd: the most occlusion
            c = rng.uniform(-1.0, 1.0, 2)
            poses = np.column_stack([c[0] + rng.normal(0, 0.4, n), c[1] + rng.normal(0, 0.4, n), rng.uniform(-4, 4, n)])
            ball = (float(c[0] + rng.normal(0, 0.3)), float(c[1] + rng.normal(0, 0.3)))
        else:
            poses = np.column_stack([rng.uniform(-3, 3, n), rng.uniform(-2, 2, n), rng.uniform(-4, 4, n)])
            ball = (float(rng.uniform(-3, 3)), float(rng.uniform(-2, 2)))
        head = np.column_stack([rng.uniform(-2.0, 2.0, n), rng.uniform(-0.6, 0.8, n)])
        active = rng.random(n) > (0.25 if t % 3 == 0 else 0.0)
        yield poses, head, ball, active, int(rng.integers(1 << 30)), t % 4 != 0


def test_the_compiled_kernel_is_built_and_used():
    """`pip install -e .` builds it; without it the field server would fall back to numpy, 5-10x slower."""
    assert camera.HAVE_KERNEL
    assert _sim("nao", "spl", 2).rig.compiled


@pytest.mark.parametrize(
    "model,pitch,robots,overrides",
    [
        ("nao", "spl", 10, None),
        ("nao", "spl", 1, None),
        ("aibo-ers7", "four-legged", 6, None),
        ("aibo-ers7", "four-legged", 4, {"camera": {"miss_rate": 0.2}}),
        ("nao", "spl", 6, {"camera": {"occluders": ["robot", "goal", "beacon"]}}),
        ("aibo-ers7", "four-legged", 2, {"camera": {"occluders": []}}),
    ],
)
def test_compiled_frames_are_bit_identical_to_the_numpy_reference(model, pitch, robots, overrides):
    rig = _sim(model, pitch, robots, overrides).rig
    rng = np.random.default_rng(robots)
    detections = hidden = 0
    for poses, head, ball, active, seed, noise in _random_frames(rig, rng, 120):
        ref = rig.frame_numpy(poses, head, ball, active, np.random.default_rng(seed) if noise else None)
        fast = rig._frame_compiled(poses, head, ball, active, np.random.default_rng(seed) if noise else None)
        for name in FIELDS:
            assert _bits(getattr(fast, name)) == _bits(getattr(ref, name)), name
        detections += len(ref.u)
        hidden += sum(ref.clipped)
    assert detections > 30  # the frames were not empty ...
    if robots > 2 and overrides is None:
        assert hidden > 0  # ... and the occlusion grid was used


def test_the_same_seeded_match_gives_the_same_perceptions_with_either_frame():
    """A whole seeded simulation (truth feeding back into the cameras' noise stream) with each path."""
    out = []
    for compiled in (True, False):
        sim = _sim("aibo-ers7", "four-legged", 6)
        sim.rig.compiled = compiled
        rng = np.random.default_rng(3)
        frames = []
        for tick in range(60):
            walk = rng.uniform(-1.0, 1.0, (len(sim.ids), 5))
            sim.step({(t, n): Command(tick, t, n, 0.2 * w[0], 0.05 * w[1], w[2], 1.5 * w[3], 0.3 * w[4], None) for (t, n), w in zip(sim.ids, walk)})
            frames.append([(o.kind, o.u, o.v, o.area, o.clipped, o.tag) for p in sim.perceptions().values() for o in p.objects])
        out.append(frames)
    assert out[0] == out[1]


def test_a_wrong_buffer_is_a_named_error():
    rig = _sim("nao", "spl", 2).rig
    with pytest.raises(ValueError, match="buffer poses"):
        _camera.detect(
            rig.n, rig.m, 0.05, 0.05, 0.0, 0.0, rig._vc, rig._oc, np.ones((3, 2)), np.zeros((3, 2)),
            np.zeros(3), np.ones(2, np.uint8), True, rig._bf, rig._bu, rig._bv, rig._ba, rig._bd, rig._bclip,
        )
    with pytest.raises(ValueError, match="n=0"):
        _camera.detect(
            0, rig.m, 0.05, 0.05, 0.0, 0.0, rig._vc, rig._oc, np.ones((3, 2)), np.zeros((3, 2)),
            np.zeros((2, 3)), np.ones(2, np.uint8), True, rig._bf, rig._bu, rig._bv, rig._ba, rig._bd, rig._bclip,
        )
    with pytest.raises(ValueError, match="buffer cos has elements of format 'f', needs float64"):
        _camera.detect(
            rig.n, rig.m, 0.05, 0.05, 0.0, 0.0, rig._vc, rig._oc, np.ones((3, 2), np.float32), np.zeros((3, 2)),
            np.zeros((2, 3)), np.ones(2, np.uint8), True, rig._bf, rig._bu, rig._bv, rig._ba, rig._bd, rig._bclip,
        )
