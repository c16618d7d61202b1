"""Errors the agent reports as one line (``team-runtime agent: ...``) before it starts serving."""


class BrainConfigError(ValueError):
    """The agent cannot start with these options (names what is wrong)."""


def require_spec(value, cls: type, what: str):
    """``value`` if it is a ``cls`` (a RobotSpec or PitchSpec), else a TypeError naming ``what``.

    The agent's parts take specs, not names: a name is resolved once at the
    edge (the agent process, an experiment) with ``team_runtime.specs.load_robot``
    or ``load_pitch``.
    """
    if not isinstance(value, cls):
        raise TypeError(f"{what} must be a {cls.__name__} (resolve a name with team_runtime.specs), got {value!r}")
    return value
