"""The hand-written codec and dataclass messages that msgspec Structs replaced, kept verbatim.

Only ``bench/codec.py`` imports this package: it measures the replaced codec
in the same run as :mod:`team_runtime.codec`, so the speed-up it prints is a
ratio of two figures from one machine at one moment.  Nothing in the runtime
uses it.
"""
