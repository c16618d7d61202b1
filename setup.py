"""The compiled camera kernel (field_server/kernels/_camera.c); everything else is in pyproject.toml.

``-ffp-contract=off``: no fused multiply-add, so that the kernel's arithmetic
is numpy's, operation by operation (the kernel is checked bit for bit against
the numpy reference in field_server/camera.py).
"""

from setuptools import Extension, setup

setup(
    ext_modules=[
        Extension(
            "field_server.kernels._camera",
            ["field_server/kernels/_camera.c"],
            extra_compile_args=["-O2", "-ffp-contract=off", "-fno-fast-math", "-std=c99"],
        )
    ]
)
