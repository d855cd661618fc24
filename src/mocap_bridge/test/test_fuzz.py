"""Fuzzing the frame parser and the receiver's packet path with hypothesis.

Whatever the bytes, parsing either returns a frame or raises NatNetError, and the receiver
counts the packet as malformed and still delivers the next good frame.
"""

from __future__ import annotations

import contextlib
import struct

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mocap_bridge.client import NatNetReceiver, ReceiverConfig
from mocap_bridge.emulator import NatNetServerEmulator
from mocap_bridge.errors import NatNetError
from mocap_bridge.frames import parse_frame, parse_frame_packet
from mocap_bridge.protocol import ServerInfo
from mocap_bridge.timing import ClockConfig

VERSIONS = [(3, 0), (3, 1), (4, 0), (4, 1)]


def _good(version: tuple[int, int]) -> bytes:
    em = NatNetServerEmulator(version)
    for i in range(3):
        em.set_rigid_body(f"b{i}", i + 1, (i, 0, 0), (0, 0, 0, 1), markers=[(i, 0.1, 0)] * 2)
    return em.frame_packet()


GOOD = {v: _good(v) for v in VERSIONS}
FUZZ = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@FUZZ
@given(data=st.binary(max_size=600), version=st.sampled_from(VERSIONS))
def test_random_bytes(data: bytes, version: tuple[int, int]) -> None:
    with contextlib.suppress(NatNetError):
        parse_frame(data, version)


@FUZZ
@given(
    version=st.sampled_from(VERSIONS),
    edits=st.lists(st.tuples(st.integers(0, 10_000), st.integers(0, 255)), max_size=8),
    cut=st.integers(0, 10_000),
)
def test_mutated_good_frames(
    version: tuple[int, int], edits: list[tuple[int, int]], cut: int
) -> None:
    packet = bytearray(GOOD[version])
    for pos, value in edits:
        packet[pos % len(packet)] = value
    packet = packet[: max(0, len(packet) - cut % (len(packet) + 1))]
    with contextlib.suppress(NatNetError):
        parse_frame_packet(bytes(packet), version)


@FUZZ
@given(packets=st.lists(st.binary(max_size=300), max_size=5), version=st.sampled_from(VERSIONS))
def test_receiver_survives_garbage_and_keeps_good_frames(
    packets: list[bytes], version: tuple[int, int]
) -> None:
    got = []
    rx = NatNetReceiver(ReceiverConfig(clock=ClockConfig(window_ns=0)), got.append)
    info = ServerInfo("Motive", (3, 1, 0, 0), (*version, 0, 0), 10_000_000, 1511, True)
    rx.process_packet(info.encode(), 0, 0)
    for _ in range(rx.clock.config.step_frames):  # establishes the clock offset
        rx.process_packet(GOOD[version], 0, 0)
    before = len(got)
    rx.process_packet(struct.pack("<HH", 999, 0), 0, 0)  # wrong message id
    for p in packets:
        rx.process_packet(p, 0, 0)
    rx.process_packet(GOOD[version], 0, 0)
    assert before >= 1 and len(got) > before and got[-1].frame.frame_number == 1
    assert rx.stats.malformed >= 1
