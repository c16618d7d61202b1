"""Errors the agent reports as one line (``team-runtime agent: ...``) before it starts serving."""


class BrainConfigError(ValueError):
    """The agent cannot start with these options (names what is wrong)."""
