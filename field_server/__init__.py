"""The simulated pitch: pymunk physics, Aibo ERS-7 and NAO models, camera projection, referee, scenarios.

Pure core (no Zenoh): :class:`field_server.sim.FieldSimulation` with
:func:`field_server.config.load_config` and the scenarios in
``field_server/scenarios/``.  The process edge is :mod:`field_server.process`
(``team-runtime field``).  See the README, section "Field server".
"""

__all__ = ["FieldSimulation", "load_config"]


def __getattr__(name: str):  # lazy: importing the package does not load pymunk
    if name == "FieldSimulation":
        from .sim import FieldSimulation

        return FieldSimulation
    if name == "load_config":
        from .config import load_config

        return load_config
    raise AttributeError(f"module 'field_server' has no attribute {name!r}")
