"""Per-run signatures (team_runtime.signing): tags, key files, and a signed FakeBus subscription."""

from __future__ import annotations

import os
import stat

import pytest

from team_runtime.bus import FakeBus, FakeNetwork
from team_runtime.node import Node
from team_runtime.signing import (
    KEY_BYTES,
    TAG_BYTES,
    KeyFileError,
    Signer,
    load_key_file,
    new_key_file,
    signed,
)


def test_a_tag_binds_the_key_expression_and_the_payload():
    s = Signer(os.urandom(KEY_BYTES))
    t = s.tag("rc/f/robot/blue/1/perception", b"abc")
    assert len(t) == TAG_BYTES and s.check("rc/f/robot/blue/1/perception", b"abc", t)
    assert not s.check("rc/f/robot/blue/2/perception", b"abc", t)
    assert not s.check("rc/f/robot/blue/1/perception", b"abd", t)
    assert not s.check("rc/f/robot/blue/1/perception", b"abc", None)
    assert not Signer(os.urandom(KEY_BYTES)).check("rc/f/robot/blue/1/perception", b"abc", t)


def test_key_files_are_0600_and_a_readable_or_malformed_one_is_refused(tmp_path):
    p = new_key_file(tmp_path / "k")
    assert stat.S_IMODE(p.stat().st_mode) == 0o600
    load_key_file(p)
    with pytest.raises(FileExistsError):
        new_key_file(p)
    os.chmod(p, 0o644)
    with pytest.raises(KeyFileError, match="readable by others"):
        load_key_file(p)
    bad = tmp_path / "bad"
    bad.write_text("zz")
    os.chmod(bad, 0o600)
    with pytest.raises(KeyFileError, match="hex"):
        load_key_file(bad)
    with pytest.raises(KeyFileError, match="does-not-exist|No such"):
        load_key_file(tmp_path / "does-not-exist")


def test_a_signed_inbox_takes_signed_samples_and_counts_the_others():
    net = FakeNetwork()
    s = Signer(os.urandom(KEY_BYTES))
    node = Node("n", field="f", role="agent", bus=FakeBus(net), install_signals=False).open()
    node.subscribe_inbox("rc/f/clock", s)
    src = FakeBus(net)
    signed(src.publisher("rc/f/clock", reliable=True), "rc/f/clock", s).put(b"good")
    src.publisher("rc/f/clock", reliable=True).put(b"forged")
    src.publisher("rc/f/clock", reliable=True).put(b"forged", attachment=b"x" * TAG_BYTES)
    assert node.drain() == [("rc/f/clock", b"good")]
    assert node.unsigned == {"rc/f/clock": 2}
