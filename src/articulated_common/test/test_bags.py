"""Bag I/O: serialised bytes in and out unchanged, decoded messages by topic, a topic the
bag lacks gives nothing (rosbags itself reads every connection when given none)."""

from __future__ import annotations

from articulated_common.bags import messages, raw_messages, typestore, write_raw_bag
from articulated_common.stamps import split_ns, to_ns

POSE = "geometry_msgs/msg/PoseStamped"
STRING = "std_msgs/msg/String"


def _pose(ns: int) -> bytes:
    t = typestore().types
    sec, nanosec = split_ns(ns)
    msg = t[POSE](
        header=t["std_msgs/msg/Header"](
            stamp=t["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec), frame_id="mocap"
        ),
        pose=t["geometry_msgs/msg/Pose"](
            position=t["geometry_msgs/msg/Point"](x=ns * 1e-9, y=0.0, z=0.0),
            orientation=t["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
        ),
    )
    return bytes(typestore().serialize_cdr(msg, POSE))


def test_a_raw_bag_round_trips_and_decodes_by_topic(tmp_path) -> None:
    poses = [(ns, _pose(ns)) for ns in (1_000, 2_000, 3_000)]
    note = typestore().types[STRING](data="hello")
    notes = [(1_500, bytes(typestore().serialize_cdr(note, STRING)))]
    write_raw_bag(tmp_path / "bag", {"/pose": (POSE, poses), "/note": (STRING, notes)})
    assert raw_messages(tmp_path / "bag", "/pose") == poses
    assert raw_messages(tmp_path / "bag", "/absent") == []
    decoded = list(messages(tmp_path / "bag"))
    assert [(topic, ts) for topic, ts, _ in decoded] == [
        ("/pose", 1_000), ("/note", 1_500), ("/pose", 2_000), ("/pose", 3_000),
    ]  # fmt: skip
    only = list(messages(tmp_path / "bag", ["/pose"]))
    assert [to_ns(m.header.stamp) for _, _, m in only] == [1_000, 2_000, 3_000]
    assert only[2][2].pose.position.x == 3e-6
    assert list(messages(tmp_path / "bag", ["/absent"])) == []
