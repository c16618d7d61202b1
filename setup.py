"""The compiled kernels; everything else is in pyproject.toml.

* ``field_server/kernels/_camera.c``: the camera frame (field_server/camera.py);
* ``robot_agent/kernels/_fit.c``: the robot fit (robot_agent/vision.py).

``-ffp-contract=off``: no fused multiply-add, so that a kernel's arithmetic
is numpy's, operation by operation (each is checked bit for bit against its
numpy reference).
"""

from setuptools import Extension, setup

FLAGS = ["-O2", "-ffp-contract=off", "-fno-fast-math", "-std=c99"]

setup(
    ext_modules=[
        Extension("field_server.kernels._camera", ["field_server/kernels/_camera.c"], extra_compile_args=FLAGS),
        Extension("robot_agent.kernels._fit", ["robot_agent/kernels/_fit.c"], extra_compile_args=FLAGS),
    ]
)
