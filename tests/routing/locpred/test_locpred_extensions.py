"""LocPred extension payload codecs."""

from __future__ import annotations

import math
import struct

import pytest

from ugvnet.routing.locpred.extensions import (
    EMPTY_PATH,
    ExtensionDecodeError,
    KinematicState,
    PathMetric,
    decode_tlvs,
    encode_tlv,
)


def test_path_metric_roundtrip_and_layout():
    m = PathMetric(17, 12.5)
    data = m.encode()
    assert data == struct.pack("!If", 17, 12.5)
    assert PathMetric.decode(data) == m
    assert PathMetric.decode(PathMetric(3).encode()).lifetime_s == math.inf


def test_path_metric_extend_is_bottleneck():
    m = EMPTY_PATH.extend(9, 30.0).extend(4, 50.0).extend(12, 7.0)
    assert m == PathMetric(4, 7.0)


def test_kinematic_roundtrip():
    k = KinematicState(123.456789, 1000.5, -20.25, 44.0, -3.5, 12.0, 1.5)
    assert KinematicState.decode(k.encode()) == k
    assert len(k.encode()) == 32


@pytest.mark.parametrize("n", [0, 7, 9])
def test_path_metric_rejects_wrong_length(n):
    with pytest.raises(ExtensionDecodeError, match="8 bytes"):
        PathMetric.decode(b"\0" * n)


def test_kinematic_rejects_bad_values():
    with pytest.raises(ExtensionDecodeError, match="32 bytes"):
        KinematicState.decode(b"\0" * 24)
    with pytest.raises(ExtensionDecodeError, match="finite"):
        KinematicState.decode(struct.pack("!d6f", 0, 0, 0, math.nan, 0, 0, 0))
    with pytest.raises(ExtensionDecodeError, match=">= 0"):
        KinematicState.decode(struct.pack("!d6f", 0, 0, 0, 0, 0, -1, 0))


def test_tlv_framing():
    blob = encode_tlv(100, PathMetric(5).encode()) + encode_tlv(101, b"\x01" * 24)
    assert blob[0] == 100 and blob[1] == 8 and blob[10] == 101 and blob[11] == 24
    assert decode_tlvs(blob) == [(100, PathMetric(5).encode()), (101, b"\x01" * 24)]
    with pytest.raises(ExtensionDecodeError):
        decode_tlvs(blob[:-1])
    with pytest.raises(ExtensionDecodeError):
        decode_tlvs(b"\x64")
    with pytest.raises(ValueError):
        encode_tlv(100, b"")


def test_extend_rounds_lifetime_to_wire_precision():
    m = EMPTY_PATH.extend(5, 12.345678901234)
    assert PathMetric.decode(m.encode()) == m  # what comes back equals what was computed
    assert m.lifetime_s != 12.345678901234


@pytest.mark.parametrize("link", [3, 7, 8, 2**32 - 1])
def test_extend_without_lifetimes_keeps_the_bottleneck_contact(link):
    """Protocol ``locpred`` (no lifetimes): the contact is the smaller of the path's and the
    link's, the lifetime stays unknown (inf), and the result is what the wire carries."""
    path = PathMetric.decode(PathMetric(7).encode())
    m = path.extend(link)
    assert m == PathMetric(min(7, link), math.inf)
    assert PathMetric.decode(m.encode()) == m
