"""Frames, server info and model definitions against the NatNet SDK layout and PyPI ``natnet``.

Two independent checks of the wire format:

1. packets laid out by hand, field by field with ``struct``, from the NatNet SDK's
   PacketClient.cpp / NatNetClient.py unpacking order (see ``mocap_bridge.frames``'s docstring),
   compared with what our parser reads and byte for byte with what our encoder writes;
2. the emulator's packets read by the PyPI ``natnet`` 0.3.0 parser classes, which we did not
   write.
"""

from __future__ import annotations

import struct

import numpy as np
import pytest
from natnet import DataDescriptions, DataFrame
from natnet import ServerInfo as NatNetServerInfo
from natnet.packet_buffer import PacketBuffer
from natnet.version import Version

from mocap_bridge.emulator import NatNetServerEmulator
from mocap_bridge.errors import NatNetError
from mocap_bridge.frames import MocapFrame, RigidBodySample, encode_frame, parse_frame_packet
from mocap_bridge.models import (
    RigidBodyDescription,
    encode_model_definitions,
    parse_model_definitions,
)
from mocap_bridge.protocol import ServerInfo, split_packet

VERSIONS = [(3, 0), (3, 1), (4, 0), (4, 1)]


def hand_frame(version: tuple[int, int]) -> bytes:
    """One frame, laid out by hand: 1 marker set, 1 unlabeled marker, 2 bodies, 2 markers."""
    v41 = version >= (4, 1)

    def section(count: int, body: bytes) -> bytes:
        return struct.pack("<i", count) + (struct.pack("<i", len(body)) if v41 else b"") + body

    p = struct.pack("<i", 4242)  # frame number
    ms = b"all\0" + struct.pack("<i", 1) + struct.pack("<3f", 0.5, 1.5, -0.25)
    p += section(1, ms)
    p += section(1, struct.pack("<3f", 9.0, 8.0, 7.0))  # legacy other markers
    rb = struct.pack("<i3f4ffh", 1, 0.25, 1.0, -2.0, 0.0, 0.0, 0.0, 1.0, 0.001, 1)
    rb += struct.pack("<i3f4ffh", 2, 1.0, 2.0, 3.0, 0.5, 0.5, 0.5, 0.5, 0.002, 0)
    p += section(2, rb)
    p += section(0, b"")  # skeletons
    if v41:
        p += section(0, b"")  # assets
    lm = struct.pack("<i3ffhf", (1 << 16) | 1, 0.3, 1.1, -2.0, 0.014, 0x0C, 0.0001)
    lm += struct.pack("<i3ffhf", (1 << 16) | 2, 0.2, 0.9, -2.1, 0.014, 0x0C, 0.0002)
    p += section(2, lm)
    p += section(0, b"")  # force plates
    p += section(0, b"")  # devices
    p += struct.pack("<II", 0x01020304, 5)  # timecode, subframe
    p += struct.pack("<d", 12.5)  # timestamp
    p += struct.pack("<QQQ", 1_000_000, 1_020_000, 1_040_000)  # mid-exposure, received, transmit
    if v41:
        p += struct.pack("<II", 0, 0)  # precision timestamp
    p += struct.pack("<h", 0x02)  # params: tracked models changed
    p += struct.pack("<i", 0)  # end of data
    return struct.pack("<HH", 7, len(p)) + p


def expected_frame(version: tuple[int, int]) -> MocapFrame:
    return MocapFrame(
        version=version,
        frame_number=4242,
        rigid_bodies=(
            RigidBodySample(1, (0.25, 1.0, -2.0), (0.0, 0.0, 0.0, 1.0), 0.001, True),
            RigidBodySample(2, (1.0, 2.0, 3.0), (0.5, 0.5, 0.5, 0.5), 0.002, False),
        ),
        labeled_marker_ids=np.array([(1 << 16) | 1, (1 << 16) | 2]),
        labeled_marker_positions=np.array([[0.3, 1.1, -2.0], [0.2, 0.9, -2.1]]),
        labeled_marker_sizes=np.array([0.014, 0.014]),
        labeled_marker_params=np.array([0x0C, 0x0C]),
        labeled_marker_residuals=np.array([0.0001, 0.0002]),
        marker_sets=(("all", np.array([[0.5, 1.5, -0.25]])),),
        unlabeled_markers=np.array([[9.0, 8.0, 7.0]]),
        timecode=0x01020304,
        timecode_sub=5,
        timestamp=12.5,
        stamp_camera_mid_exposure=1_000_000,
        stamp_data_received=1_020_000,
        stamp_transmit=1_040_000,
        params=0x02,
    )


@pytest.mark.parametrize("version", VERSIONS)
def test_parse_hand_laid_frame(version: tuple[int, int]) -> None:
    f = parse_frame_packet(hand_frame(version), version)
    assert f.frame_number == 4242
    assert [b.id for b in f.rigid_bodies] == [1, 2]
    np.testing.assert_allclose(f.rigid_bodies[0].position, (0.25, 1.0, -2.0))
    np.testing.assert_allclose(f.rigid_bodies[1].orientation, (0.5, 0.5, 0.5, 0.5))
    assert f.rigid_bodies[0].tracking_valid and not f.rigid_bodies[1].tracking_valid
    assert f.rigid_bodies[1].mean_error == pytest.approx(0.002)
    assert (f.labeled_marker_ids >> 16).tolist() == [1, 1]
    np.testing.assert_allclose(f.labeled_marker_positions[1], (0.2, 0.9, -2.1), rtol=1e-6)
    assert f.marker_sets[0][0] == "all"
    np.testing.assert_allclose(f.unlabeled_markers, [[9, 8, 7]])
    assert (f.timecode, f.timecode_sub, f.timestamp) == (0x01020304, 5, 12.5)
    assert (f.stamp_camera_mid_exposure, f.stamp_data_received, f.stamp_transmit) == (
        1_000_000,
        1_020_000,
        1_040_000,
    )
    assert f.tracked_models_changed and not f.is_recording


@pytest.mark.parametrize("version", VERSIONS)
def test_encoder_writes_the_sdk_layout_byte_for_byte(version: tuple[int, int]) -> None:
    assert encode_frame(expected_frame(version)) == hand_frame(version)


@pytest.mark.parametrize("version", VERSIONS)
def test_natnet_library_reads_the_emulator_frames(version: tuple[int, int]) -> None:
    """PyPI natnet (not ours) decodes the emulator's frames to the poses it was fed."""
    em = NatNetServerEmulator(version, up_axis="y")
    em.set_rigid_body(
        "robot",
        3,
        (1.0, 2.0, 0.5),
        (0.0, 0.0, np.sin(0.4), np.cos(0.4)),
        markers=[(1.1, 2.0, 0.5), (0.9, 2.0, 0.6)],
    )
    em.set_rigid_body("box", 4, (0.0, -1.0, 0.0), (0, 0, 0, 1), tracking_valid=False)
    packet = em.frame_packet()
    buf = PacketBuffer(packet)
    assert buf.read_uint16() == 7 and buf.read_uint16() == len(packet) - 4
    df = DataFrame.read_from_buffer(buf, Version(*version))
    ours = parse_frame_packet(packet, version)
    assert df.prefix.frame_number == ours.frame_number == 1
    assert [rb.id_num for rb in df.rigid_bodies] == [3, 4]
    # Motive Y-up: ROS (x, y, z) streams as (x, z, -y)
    np.testing.assert_allclose(df.rigid_bodies[0].pos, (1.0, 0.5, -2.0), rtol=1e-6)
    np.testing.assert_allclose(
        df.rigid_bodies[0].rot, (0.0, np.sin(0.4), 0.0, np.cos(0.4)), atol=1e-7
    )
    assert df.rigid_bodies[0].tracking_valid and not df.rigid_bodies[1].tracking_valid
    assert [m.model_id for m in df.labeled_markers] == [3, 3]
    assert [m.marker_id for m in df.labeled_markers] == [1, 2]
    np.testing.assert_allclose(df.labeled_markers[1].pos, (0.9, 0.6, -2.0), rtol=1e-6)
    for a, b in zip(df.rigid_bodies, ours.rigid_bodies, strict=True):
        np.testing.assert_allclose(a.pos, b.position)
        np.testing.assert_allclose(a.rot, b.orientation)
    s = df.suffix
    assert s.timestamp == ours.timestamp
    assert s.stamp_camera_mid_exposure == ours.stamp_camera_mid_exposure
    assert s.stamp_transmit == ours.stamp_transmit
    assert s.stamp_camera_mid_exposure < s.stamp_data_received < s.stamp_transmit
    if version < (4, 1):  # natnet 0.3.0 does not read the 4.1 precision timestamp
        assert s.tracked_models_changed == ours.tracked_models_changed is True


def test_server_info_hand_laid_and_natnet() -> None:
    payload = b"Motive".ljust(256, b"\0") + bytes([3, 1, 0, 0]) + bytes([4, 1, 0, 0])
    payload += struct.pack("<QHB4B", 10_000_000, 1511, 1, 239, 255, 42, 99)
    assert len(payload) == 279
    info = ServerInfo.decode(payload)
    assert info.application_name == "Motive" and info.version == (4, 1)
    assert info.clock_frequency_hz == 10_000_000 and info.data_port == 1511
    assert info.is_multicast and info.multicast_group == "239.255.42.99"
    message_id, body = split_packet(info.encode())
    assert message_id == 1 and bytes(body) == payload
    theirs = NatNetServerInfo.read_from_buffer(PacketBuffer(payload), None)
    assert theirs.application_name == "Motive"
    assert theirs.nat_net_protocol_version == Version(4, 1, 0, 0)
    assert ServerInfo.decode(payload[:264]).clock_frequency_hz == 0  # old servers


def test_model_definitions_hand_laid_41() -> None:
    rb = b"robot\0" + struct.pack("<ii3f", 3, -1, 0.0, 0.0, 0.0)
    rb += struct.pack("<i", 1) + struct.pack("<3f", 0.1, 0.0, 0.0) + struct.pack("<i", 0)
    rb += b"robot_1\0"
    payload = struct.pack("<i", 1) + struct.pack("<ii", 1, len(rb)) + rb
    (body,) = parse_model_definitions(payload, (4, 1))
    assert (body.name, body.id, body.parent_id) == ("robot", 3, -1)
    np.testing.assert_allclose(body.marker_offsets, [[0.1, 0.0, 0.0]], rtol=1e-6)
    ours = encode_model_definitions(
        [RigidBodyDescription("robot", 3, -1, (0, 0, 0), [[0.1, 0, 0]])], (4, 1)
    )
    assert bytes(split_packet(ours)[1]) == payload
    theirs = DataDescriptions.read_from_buffer(PacketBuffer(payload), Version(4, 1))
    assert theirs.rigid_bodies[0].name == "robot"


@pytest.mark.parametrize("version", VERSIONS)
def test_emulator_model_definitions_name_the_bodies(version: tuple[int, int]) -> None:
    em = NatNetServerEmulator(version)
    em.set_rigid_body("robot", 3, (0, 0, 0), (0, 0, 0, 1), markers=[(0.1, 0, 0)])
    em.set_rigid_body("box 2", 9, (1, 0, 0), (0, 0, 0, 1))
    bodies = parse_model_definitions(split_packet(em.model_packet())[1], version)
    assert [(b.name, b.id) for b in bodies] == [("robot", 3), ("box 2", 9)]
    # Y-up body frame: ROS +x marker offset stays +x
    np.testing.assert_allclose(bodies[0].marker_offsets, [[0.1, 0.0, 0.0]], atol=1e-6)


def test_bad_input_raises_natnet_error() -> None:
    good = hand_frame((4, 1))
    with pytest.raises(NatNetError, match="truncated"):
        parse_frame_packet(good[:-20], (4, 1))
    with pytest.raises(NatNetError, match="not a frame of data"):
        parse_frame_packet(struct.pack("<HH", 5, len(good) - 4) + good[4:], (4, 1))
    with pytest.raises(NatNetError, match="not supported"):
        parse_frame_packet(good, (5, 0))
    with pytest.raises(NatNetError, match="shorter than the 4-byte"):
        parse_frame_packet(b"\x07", (4, 1))
    lying_count = bytearray(good)
    # the rigid body section: count 2, byte count 76 (2 x 38)
    pos = good.index(struct.pack("<i", 2) + struct.pack("<i", 76))
    lying_count[pos : pos + 4] = struct.pack("<i", 500)  # within NatNet's limit, too many
    with pytest.raises(NatNetError, match="length field lies"):
        parse_frame_packet(bytes(lying_count), (4, 1))
    lying_count[pos : pos + 4] = struct.pack("<i", 1_000_000)  # beyond MAX_RIGIDBODIES
    with pytest.raises(NatNetError, match="exceeds NatNet's limit of 1000"):
        parse_frame_packet(bytes(lying_count), (4, 1))
    lying_size = bytearray(good)
    lying_size[pos + 4 : pos + 8] = struct.pack("<i", 70)
    with pytest.raises(NatNetError, match="length field lies"):
        parse_frame_packet(bytes(lying_size), (4, 1))
    with pytest.raises(NatNetError, match="malformed model definitions"):
        parse_model_definitions(struct.pack("<iii", 1, 77, 0), (4, 1))
