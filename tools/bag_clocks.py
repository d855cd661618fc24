"""Which clock stamped each topic of a trial bag, and a bag re-stamped onto one clock.

A trial bag recorded on the lab PC holds messages stamped on two computers: the mocap
poses on the lab's clock (the bridge converts Motive's clock to it), ``/joint_states`` and
``/odom`` on the robot's. The evaluation (``virtual_chassis_odom evaluate``) interpolates
the truth to the joint stamps, so the two clocks must agree to a few milliseconds
(sidewinding at ~10 cm/s: 10 ms of offset is 1 mm of truth); an unsynchronised robot PC is
off by seconds and the errors come out wrong without any warning.

Every message in a bag has two times: its header stamp (the sender's clock, when the data
was taken) and the bag's receive time (the recorder's clock). Their difference, the *lag*
``receive - stamp``, is the transport delay (>= 0, milliseconds on a LAN) plus the offset
between the two clocks. Per topic, the minimum lag over the trial is this estimate of the
recorder-minus-sender clock offset: the one-way form of NTP's offset (RFC 5905, section 8,
with the return path unknown), biased by the smallest transport delay seen in the trial
(>= 0, under a millisecond here; the test bed measured it). A negative minimum lag means the
sender's clock is ahead (a message cannot arrive before it was stamped).

``check``: prints each topic's lag (min, median, max) and refuses (exit 3) when a topic's
minimum lag is outside ``[-max_offset, +max_offset]`` (default 20 ms), naming the topic and
the offset and what to do. ``align``: writes a copy of the bag whose given topics (default
``/joint_states``, ``/odom``, ``/joint_trajectory``: the robot's) have their header stamps
shifted by the first topic's estimate (one clock: one offset for all of them), so that
``evaluate`` can be run on it; the receive times are kept.

    python tools/bag_clocks.py check BAG [--max-offset-ms 20]
    python tools/bag_clocks.py align BAG OUT [--topics /joint_states /odom]

The remedy is time synchronisation (chrony or PTP, ``docs/two_machines.md``); ``align`` is
for bags already recorded without it.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["TopicLag", "align_bag", "check_bag", "topic_lags"]

ROBOT_TOPICS = ("/joint_states", "/odom", "/joint_trajectory")
DEFAULT_MAX_OFFSET_S = 0.020


@dataclass(frozen=True)
class TopicLag:
    """``receive - stamp`` over one topic's messages (s)."""

    topic: str
    count: int
    min_s: float
    median_s: float
    max_s: float

    @property
    def offset_s(self) -> float:
        """Estimated recorder-minus-sender clock offset (the minimum lag)."""
        return self.min_s


def _typestore():
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


def _stamp_ns(msg) -> int | None:
    header = getattr(msg, "header", None)
    if header is None:
        return None
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def topic_lags(bag: str | Path) -> dict[str, TopicLag]:
    """Per topic with a header: its lags. Messages stamped zero (no time given) are skipped."""
    from rosbags.rosbag2 import Reader

    store = _typestore()
    lags: dict[str, list[int]] = {}
    with Reader(Path(bag)) as reader:
        for conn, received_ns, raw in reader.messages():
            stamp = _stamp_ns(store.deserialize_cdr(raw, conn.msgtype))
            if stamp:
                lags.setdefault(conn.topic, []).append(received_ns - stamp)
    out = {}
    for topic, values in lags.items():
        a = np.asarray(values, np.int64) * 1e-9
        out[topic] = TopicLag(topic, len(a), float(a.min()), float(np.median(a)), float(a.max()))
    return out


def check_bag(
    bag: str | Path, max_offset_s: float = DEFAULT_MAX_OFFSET_S
) -> tuple[dict[str, TopicLag], list[str]]:
    """The lags and one message per topic whose clock is off by more than ``max_offset_s``."""
    lags = topic_lags(bag)
    problems = []
    for lag in lags.values():
        if abs(lag.offset_s) > max_offset_s:
            ahead = "ahead of" if lag.offset_s < 0 else "behind"
            problems.append(
                f"{lag.topic}: stamped on a clock {abs(lag.offset_s):.3f} s {ahead} the "
                f"recorder's (minimum receive - stamp over {lag.count} messages = "
                f"{lag.offset_s:+.4f} s, limit {max_offset_s:g} s). The computers' clocks are "
                "not synchronised: run chrony (or PTP) on both and record again, or re-stamp "
                "this bag with `tools/bag_clocks.py align` before evaluating it"
            )
    return lags, problems


def align_bag(
    bag: str | Path,
    out: str | Path,
    topics: Sequence[str] = ROBOT_TOPICS,
    offset_ns: int | None = None,
) -> int:
    """Copy ``bag`` to ``out`` with ``topics``' header stamps moved onto the recorder's clock.

    ``offset_ns``: recorder-minus-sender offset to add (default: the minimum lag of the first
    of ``topics`` present in the bag). Returns the offset applied (ns).
    """
    from rosbags.rosbag2 import Reader, Writer

    store = _typestore()
    if offset_ns is None:
        lags = topic_lags(bag)
        present = [t for t in topics if t in lags]
        if not present:
            raise ValueError(f"{bag} has none of {list(topics)}")
        offset_ns = round(lags[present[0]].offset_s * 1e9)
    time_t = store.types["builtin_interfaces/msg/Time"]
    with Reader(Path(bag)) as reader, Writer(Path(out), version=9) as writer:
        conns = {
            c.id: writer.add_connection(c.topic, c.msgtype, typestore=store)
            for c in reader.connections
        }
        for conn, received_ns, raw in reader.messages():
            if conn.topic in topics:
                msg = store.deserialize_cdr(raw, conn.msgtype)
                stamp = _stamp_ns(msg)
                if stamp:
                    ns = stamp + offset_ns
                    msg.header.stamp = time_t(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
                    raw = store.serialize_cdr(msg, conn.msgtype)
            writer.write(conns[conn.id], received_ns, raw)
    return int(offset_ns)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="action", required=True)
    check = sub.add_parser("check", help="each topic's clock against the recorder's")
    check.add_argument("bag")
    check.add_argument("--max-offset-ms", type=float, default=DEFAULT_MAX_OFFSET_S * 1e3)
    align = sub.add_parser("align", help="copy with the robot's topics re-stamped")
    align.add_argument("bag")
    align.add_argument("out")
    align.add_argument("--topics", nargs="+", default=list(ROBOT_TOPICS))
    args = parser.parse_args(argv)
    if args.action == "check":
        lags, problems = check_bag(args.bag, args.max_offset_ms * 1e-3)
        print(f"{'topic':<28}{'messages':>9}{'min lag (s)':>13}{'median':>10}{'max':>10}")
        for lag in lags.values():
            print(
                f"{lag.topic:<28}{lag.count:9d}{lag.min_s:13.4f}{lag.median_s:10.4f}"
                f"{lag.max_s:10.4f}"
            )
        for p in problems:
            print(f"bag_clocks: {p}", file=sys.stderr)
        return 3 if problems else 0
    applied = align_bag(args.bag, args.out, args.topics)
    print(f"{args.out}: {', '.join(args.topics)} stamps moved by {applied * 1e-9:+.4f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
