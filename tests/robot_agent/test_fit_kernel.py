"""The compiled robot fit (robot_agent/kernels/_fit.c) against the numpy reference, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from robot_agent import vision
from robot_agent.kernels import _fit
from team_runtime.messages import CameraObject, ObjectKind
from team_runtime.specs import load_robot


def test_the_compiled_fit_is_built_and_used():
    """`pip install -e .` builds it; without it robot_from_image falls back to the numpy reference."""
    assert vision.HAVE_KERNEL


@pytest.mark.parametrize("model", ["aibo-ers7", "nao"])
def test_compiled_fits_are_bit_identical_to_the_numpy_reference(model):
    robot, cfg = load_robot(model), vision.load_vision_config()
    rng = np.random.default_rng(7)
    found = edge = 0
    for t in range(600):
        pan, nod = float(rng.uniform(-2.0, 2.0)), float(rng.uniform(-1.2, 1.0))
        for _ in range(3):  # several blobs of one frame share the nod's table
            # every fifth frame: blobs at the middle column, where both edge hypotheses are tried
            u = float(rng.uniform()) if t % 5 else 0.5 + float(rng.normal(0.0, 1e-9))
            area = float(10.0 ** rng.uniform(-5.0, -0.2))
            o = CameraObject(ObjectKind.RIVAL, u, float(rng.uniform()), area, bool(rng.integers(0, 2)), "")
            want = vision._fit_robot_numpy(o, pan, nod, robot, cfg)
            got = vision._fit_robot(o, pan, nod, robot, cfg)
            assert got == want, (o, pan, nod)
            if want is not None:
                assert np.float64(got[0]).tobytes() == np.float64(want[0]).tobytes()
            found += want is not None
            edge += want is not None and o.clipped and t % 5 == 0
    assert found > 600  # most blobs are explained ...
    assert edge > 10  # ... the edge hypotheses among them


def test_the_kernel_names_a_wrong_buffer():
    with pytest.raises(ValueError, match="buffer tab"):
        _fit.grid(np.ones(10), np.empty((3, 10)), 0.3, 0.3, 0.1, 1.0, 0.0, 1.0, 1.0, np.log)
    tab = np.zeros((8, 10))
    with pytest.raises(ValueError, match="scratch"):
        _fit.fit(tab, 0.5, 0.5, -3.0, True, 0.1, 0.3, 1e-9, np.log, np.empty(5), np.empty(20))
    with pytest.raises(ValueError, match="buffer a has elements of format 'f', needs float64"):
        _fit.grid(np.ones(10, np.float32), np.empty((8, 10)), 0.3, 0.3, 0.1, 1.0, 0.0, 1.0, 1.0, np.log)
