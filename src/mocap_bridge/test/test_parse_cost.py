"""Parsing is linear in the packet size and its work bounded: the 64 KB frame of 13,000 empty
marker sets (it took 274 ms when every marker-set name copied the rest of the buffer) is
refused at its first count (NatNet's MAX_MARKERSETS is 1000), and the largest legal marker-set
section, and random ones, cost per byte a small factor of what a normal frame costs.

Measured as a ratio of per-byte parse times in the same run, each the best of a few repeats
(so a loaded machine slows both sides alike and a stall is not counted); the factor allowed
is 10, where a quadratic parser is at 100 or more on the 64 KB packet.
"""

from __future__ import annotations

import contextlib
import time

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mocap_bridge.emulator import NatNetServerEmulator
from mocap_bridge.errors import NatNetError
from mocap_bridge.frames import MocapFrame, encode_frame, parse_frame_packet
from mocap_bridge.protocol import MAX_PAYLOAD

FACTOR = 10.0


def _normal() -> bytes:
    em = NatNetServerEmulator("4.1")
    for i in range(10):
        em.set_rigid_body(f"body_{i}", i + 1, (i, 0, 0), (0, 0, 0, 1), markers=[(i, 0.1, 0)] * 4)
    return em.frame_packet()


NORMAL = _normal()


def _marker_set_frame(names: list[str], markers: list[int], version=(4, 1)) -> bytes:
    sets = tuple((name, np.zeros((m, 3))) for name, m in zip(names, markers, strict=True))
    frame = MocapFrame(version=version, frame_number=7, marker_sets=sets, stamp_transmit=1)
    return encode_frame(frame)


def _per_byte_s(packet: bytes, loops: int, version=(4, 1), fn=None) -> float:
    best = float("inf")
    for _ in range(5):
        t = time.perf_counter()
        for _ in range(loops):
            if fn is None:
                parse_frame_packet(packet, version)
            else:
                fn()
        best = min(best, (time.perf_counter() - t) / loops)
    return best / len(packet)


def test_pathological_64kb_packet_is_refused_at_once() -> None:
    """13,000 marker sets: more than NatNet's MAX_MARKERSETS (1000), refused after one count."""
    packet = _marker_set_frame([""] * 13_000, [0] * 13_000)
    assert 64_000 < len(packet) <= MAX_PAYLOAD + 4
    with pytest.raises(NatNetError, match="exceeds NatNet's limit of 1000"):
        parse_frame_packet(packet, (4, 1))

    def refuse() -> None:
        with contextlib.suppress(NatNetError):
            parse_frame_packet(packet, (4, 1))

    normal = _per_byte_s(NORMAL, 40)
    bad = _per_byte_s(packet, 20, fn=refuse)
    print(f"per byte: normal {normal * 1e9:.1f} ns, 13,000 empty marker sets {bad * 1e9:.1f} ns")
    assert bad < FACTOR * normal


def test_largest_legal_marker_set_section_is_linear() -> None:
    """1000 marker sets with 59-byte names fill 64 KB: read in time linear in the bytes."""
    packet = _marker_set_frame(["m" * 59] * 1000, [0] * 1000)
    assert len(packet) > 64_000
    assert len(parse_frame_packet(packet, (4, 1)).marker_sets) == 1000
    normal = _per_byte_s(NORMAL, 40)
    big = _per_byte_s(packet, 10)
    print(f"per byte: normal {normal * 1e9:.1f} ns, 1000 named marker sets {big * 1e9:.1f} ns")
    assert big < FACTOR * normal


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    count=st.integers(1, 1000),
    name_len=st.integers(0, 60),
    markers=st.integers(0, 2),
    version=st.sampled_from([(3, 0), (4, 1)]),
)
def test_parse_time_per_byte_is_bounded(
    count: int, name_len: int, markers: int, version: tuple[int, int]
) -> None:
    per_set = name_len + 1 + 4 + 12 * markers
    count = min(count, (MAX_PAYLOAD - 200) // per_set)
    packet = _marker_set_frame(["m" * name_len] * count, [markers] * count, version)
    normal = _per_byte_s(NORMAL, 40)
    cost = _per_byte_s(packet, 5, version)
    assert cost < FACTOR * normal, (count, name_len, markers, cost / normal)
