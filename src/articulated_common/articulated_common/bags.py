"""Bag I/O that every package shares, on ``rosbags`` (rclpy-free): the ROS 2 Jazzy type
store, every message of some topics decoded in recording order, and one topic's serialised
bytes out of a bag and into a new one.

What builds on it: the trial-bag reader with the odometry's input checks
(``virtual_chassis_odom.bags.read_trial``), the motion-capture bridge's crash-safe recorder
(``mocap_bridge.recorder``), the bag comparisons and benchmarks under ``tools/``.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from functools import lru_cache
from pathlib import Path
from typing import Any

__all__ = ["messages", "raw_messages", "typestore", "write_raw_bag"]


@lru_cache(maxsize=1)
def typestore():
    """The ROS 2 Jazzy message types (``rosbags.typesys.Stores.ROS2_JAZZY``), built once."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


def _read(bag: Path | str, topics: set[str] | None) -> Iterator[tuple[Any, int, bytes, Any]]:
    """``(connection, receive time ns, raw bytes, reader)`` of every message on ``topics``
    (None: all), in recording order; nothing for topics the bag lacks."""
    from rosbags.highlevel import AnyReader

    with AnyReader([Path(bag)]) as reader:
        conns = [c for c in reader.connections if topics is None or c.topic in topics]
        if not conns:  # rosbags reads every connection when given an empty list
            return
        for conn, ts, raw in reader.messages(connections=conns):
            yield conn, int(ts), raw, reader


def messages(
    bag: Path | str, topics: Iterable[str] | None = None
) -> Iterator[tuple[str, int, Any]]:
    """``(topic, receive time ns, decoded message)`` of every message on ``topics`` (default:
    all), in recording order; nothing for topics the bag lacks."""
    wanted = None if topics is None else set(topics)
    for conn, ts, raw, reader in _read(bag, wanted):
        yield conn.topic, ts, reader.deserialize(raw, conn.msgtype)


def raw_messages(bag: Path | str, topic: str) -> list[tuple[int, bytes]]:
    """``(receive time ns, serialised CDR bytes)`` of every message on ``topic``, in order
    (for replaying a bag's bytes unchanged, e.g. into a node over DDS); none when the bag
    has no such topic."""
    return [(ts, bytes(raw)) for _, ts, raw, _ in _read(bag, {topic})]


def write_raw_bag(path: Path | str, topics: dict[str, tuple[str, list[tuple[int, bytes]]]]) -> None:
    """A rosbag2 (format 9) of already serialised messages: ``{topic: (type, [(ns, bytes)])}``."""
    from rosbags.rosbag2 import Writer

    store = typestore()
    with Writer(Path(path), version=9) as writer:
        for topic, (msgtype, raw) in topics.items():
            conn = writer.add_connection(topic, msgtype, typestore=store)
            for ts, data in raw:
                writer.write(conn, ts, data)
