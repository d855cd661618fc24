"""The receiver's sender checks, without sockets: what is accepted from whom (no DDS)."""

from __future__ import annotations

import time

import pytest

from mocap_bridge.client import NatNetReceiver, ReceiverConfig, parse_senders
from mocap_bridge.emulator import NatNetServerEmulator
from mocap_bridge.errors import NatNetError
from mocap_bridge.timing import ClockConfig

#: No start-up wait: these tests feed frames as fast as they can (the start is test_timing's).
FAST = ClockConfig(window_ns=0)

SERVER_CMD = ("127.0.0.1", 1510)
MOTIVE_MCAST = ("127.0.0.1", 50123)  # Motive's multicast source port is ephemeral
HOSTILE = ("127.0.0.1", 40000)  # another program on the same host
ELSEWHERE = ("10.1.2.3", 1510)  # another host, even from "port 1510"


def _now() -> int:
    """Arrival time on the emulator's own time base (its clock ticks follow perf_counter)."""
    return time.perf_counter_ns()


def _connected(
    config: ReceiverConfig | None = None,
) -> tuple[NatNetReceiver, list, NatNetServerEmulator]:
    em = NatNetServerEmulator("4.1")
    em.set_rigid_body("robot", 1, (1.0, 2.0, 0.5), (0, 0, 0, 1))
    got: list = []
    rx = NatNetReceiver(config or ReceiverConfig(clock=FAST), got.append)
    rx.process_packet(em.server_info().encode(), 0, 0, sender=SERVER_CMD)
    rx.process_packet(em.model_packet(), 0, 0, sender=SERVER_CMD)
    for _ in range(rx.clock.config.step_frames):
        rx.process_packet(em.frame_packet(), _now(), 0, sender=MOTIVE_MCAST, channel="data")
    assert rx.connected and got and rx._names == {1: "robot"}
    return rx, got, em


def test_command_replies_only_from_the_server_command_port() -> None:
    rx, _, _ = _connected()
    forged = NatNetServerEmulator("3.0", clock_frequency_hz=1)
    forged.set_rigid_body("evil", 1, (9, 9, 9), (0, 0, 0, 1))
    for sender in (HOSTILE, ELSEWHERE, MOTIVE_MCAST):
        rx.process_packet(forged.server_info().encode(), 0, 0, sender=sender)
        rx.process_packet(forged.model_packet(), 0, 0, sender=sender)
    assert rx.server_info.natnet_version[:2] == (4, 1) and rx.clock.frequency_hz == 10_000_000
    assert rx._names == {1: "robot"}
    assert rx.stats.rejected_packets == 6  # the server's address, but not its command port
    assert rx.stats.rejected_senders == {
        "127.0.0.1:40000": 2,
        "10.1.2.3:1510": 2,
        "127.0.0.1:50123": 2,
    }
    assert rx.stats.model_definitions == 1


def test_frames_only_from_the_server() -> None:
    rx, got, em = _connected()
    n = len(got)
    forged = NatNetServerEmulator("4.1")
    forged.set_rigid_body("robot", 1, (9, 9, 9), (0, 0, 0, 1))
    packet = forged.frame_packet()
    rx.process_packet(packet, _now(), 0, sender=HOSTILE)  # unicast: only server:command_port
    rx.process_packet(packet, _now(), 0, sender=ELSEWHERE, channel="data")
    assert len(got) == n
    assert rx.stats.rejected_senders == {"127.0.0.1:40000": 1, "10.1.2.3:1510": 1}
    # the server's own address on the data channel: accepted (multicast source port varies)
    rx.process_packet(em.frame_packet(), _now(), 0, sender=("127.0.0.1", 50999), channel="data")
    assert len(got) == n + 1
    # non-frame messages on the data channel: dropped, counted
    rx.process_packet(forged.server_info().encode(), 0, 0, sender=MOTIVE_MCAST, channel="data")
    assert rx.stats.unexpected_on_data == 1 and rx.server_info.natnet_version[:2] == (4, 1)


def test_allow_list() -> None:
    cfg = ReceiverConfig(allowed_senders=("127.0.0.1:50123", "10.1.2.3"), clock=FAST)
    rx, got, em = _connected(cfg)
    n = len(got)
    rx.process_packet(em.frame_packet(), _now(), 0, sender=ELSEWHERE, channel="data")
    rx.process_packet(em.frame_packet(), _now(), 0, sender=HOSTILE, channel="data")
    assert len(got) == n + 1 and rx.stats.rejected_senders == {"127.0.0.1:40000": 1}


def test_rejected_senders_are_bounded() -> None:
    rx, _, em = _connected()
    for port in range(30000, 30100):
        rx.process_packet(em.frame_packet(), _now(), 0, sender=("127.0.0.1", port))
    assert len(rx.stats.rejected_senders) == 17  # 16 by name, the rest as "other"
    assert rx.stats.rejected_senders["other"] == 84 and rx.stats.rejected_packets == 100


def test_bad_allow_list_entry() -> None:
    with pytest.raises(NatNetError, match="allowed_senders entry"):
        parse_senders(["127.0.0.1:notaport"])
    assert parse_senders(["127.0.0.1", "127.0.0.2:1511"]) == (
        frozenset({"127.0.0.1"}),
        frozenset({("127.0.0.2", 1511)}),
    )
