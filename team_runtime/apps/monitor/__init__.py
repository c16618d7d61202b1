"""``team-runtime monitor``: a web page of one field (pitch, robots, ball, what each robot decides), live or replayed.

:mod:`.state` aggregates the field's messages into JSON frames (pure, no
network); :mod:`.timeline` feeds it from a recording with play, pause, seek
and speed (pure); :mod:`.server` serves the page in ``static/`` and streams
the frames over a WebSocket on 127.0.0.1.
"""

from .server import add_arguments, main

__all__ = ["add_arguments", "main"]
