"""Per-run message signatures: the field server's own session, checked per message.

The field server of a run and its agents share a secret key (32 random bytes
from :func:`os.urandom`, made anew for every run by the launcher; it is not
part of the simulation and so not seeded).  Every perception, clock, truth,
referee, command and team-world payload is published with a tag in the Zenoh
sample *attachment*::

    tag = HMAC-SHA256(key, key_expr || 0x00 || payload)[:16]      (RFC 2104; 128-bit tag, NIST SP 800-107 §5.3.3)

The key expression is part of the message, so a signed perception of one
robot cannot be replayed on another robot's key.  A receiver with a key drops
(and counts) a sample whose tag is missing or wrong; without a key the check
is off (standalone use: one process started by hand, a monitor).

Threat model: the router's user/password and ACL (``team_runtime.bus``,
``deploy/``) keep other users off the bus; the signature stops a process that
got onto the bus anyway (another program on the same login, a stale process of
an earlier run) from feeding perceptions, clocks or commands to this run.  It
does not stop a replay, within the same run, of a message that run already
sent: the lockstep tick checks bound that.  The key reaches the processes out
of band, as a file readable only by its owner (mode 0600, ``--field-key``).
"""

from __future__ import annotations

import hashlib
import hmac
import os
import stat
from pathlib import Path

KEY_BYTES = 32  #: secret length, bytes (the SHA-256 block-size-safe HMAC key length of RFC 2104 §3: >= the 32-byte output)
TAG_BYTES = 16  #: truncated tag, bytes (128 bits)


class KeyFileError(ValueError):
    """A key file that cannot be used; names the file and what is wrong."""


class Signer:
    """Signs and checks payloads with one run's key."""

    __slots__ = ("_key",)

    def __init__(self, key: bytes):
        if not isinstance(key, (bytes, bytearray)) or len(key) != KEY_BYTES:
            raise KeyFileError(f"a field key must be {KEY_BYTES} bytes, got {len(key) if isinstance(key, (bytes, bytearray)) else type(key).__name__}")
        self._key = bytes(key)

    def tag(self, key_expr: str, payload: bytes) -> bytes:
        return hmac.new(self._key, key_expr.encode() + b"\x00" + payload, hashlib.sha256).digest()[:TAG_BYTES]

    def check(self, key_expr: str, payload: bytes, tag: bytes | None) -> bool:
        """True if ``tag`` is this key's tag of (``key_expr``, ``payload``)."""
        return tag is not None and len(tag) == TAG_BYTES and hmac.compare_digest(self.tag(key_expr, payload), tag)

    def __repr__(self) -> str:  # never show the key
        return "Signer(<key>)"


def new_key_file(path: str | Path) -> Path:
    """Write a new random key to ``path`` (created, mode 0600; an existing file is an error)."""
    p = Path(path)
    fd = os.open(p, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w") as fh:
        fh.write(os.urandom(KEY_BYTES).hex() + "\n")
    return p


def load_key_file(path: str | Path) -> Signer:
    """The :class:`Signer` of a key file written by :func:`new_key_file`; it must be readable by its owner only."""
    p = Path(path)
    try:
        mode = p.stat().st_mode
        text = p.read_text().strip()
    except OSError as exc:
        raise KeyFileError(f"field key {p}: {exc.strerror or exc}") from None
    if mode & (stat.S_IRWXG | stat.S_IRWXO):
        raise KeyFileError(f"field key {p}: readable by others (mode {stat.S_IMODE(mode):o}); it must be 0600")
    try:
        key = bytes.fromhex(text)
    except ValueError:
        raise KeyFileError(f"field key {p}: not {KEY_BYTES} hex-encoded bytes") from None
    if len(key) != KEY_BYTES:
        raise KeyFileError(f"field key {p}: {len(key)} bytes, expected {KEY_BYTES}")
    return Signer(key)


def add_key_argument(parser) -> None:
    parser.add_argument("--field-key", default=None, metavar="FILE",
                        help="the run's signing key (0600 file, written by the launcher): sign what this process publishes "
                             "and drop unsigned or badly signed perceptions, clocks and commands; default: no signatures")


class SignedPublisher:
    """A publisher whose samples carry their tag as the attachment."""

    __slots__ = ("_pub", "_key", "_signer")

    def __init__(self, pub, key_expr: str, signer: Signer):
        self._pub, self._key, self._signer = pub, key_expr, signer

    def put(self, payload: bytes, attachment: bytes | None = None) -> None:
        self._pub.put(payload, attachment=self._signer.tag(self._key, payload))


def signed(pub, key_expr: str, signer: Signer | None):
    """``pub`` signing with ``signer``; ``pub`` itself without one."""
    return pub if signer is None else SignedPublisher(pub, key_expr, signer)


def signer_from_args(args) -> Signer | None:
    path = getattr(args, "field_key", None)
    return None if path is None else load_key_file(path)
