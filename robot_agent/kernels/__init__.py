"""Compiled kernels of the agent's pure core, in C (built by ``pip install -e .``, see ``setup.py``).

* ``_fit`` (``_fit.c``): the robot fit of
  :func:`robot_agent.vision.robot_from_image`, bit-identical to its numpy
  reference (``vision._fit_grid_numpy``, ``vision._fit_robot_numpy``).

They use only the C library, the buffer protocol and the numpy ufunc they are
handed (no numpy headers), and import nothing of the project.
"""
