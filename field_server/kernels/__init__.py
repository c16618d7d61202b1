"""Compiled kernels of the field server's pure core, in C (built by ``pip install -e .``, see ``setup.py``).

* ``_camera`` (``_camera.c``): the camera frame of
  :class:`field_server.camera.CameraRig`, bit-identical to its numpy
  reference ``CameraRig.frame_numpy``.

They use only the C library and the buffer protocol (no numpy headers), and
import nothing of the project.
"""
