"""NatNet frames of mocap data (``NAT_FRAMEOFDATA``, ``sFrameOfMocapData``) for NatNet 3.0 to 4.1.

Layout of the payload, all little-endian, in the order the NatNet SDK's PacketClient.cpp
(``UnpackFrameData``) and the SDK's NatNetClient.py (``__unpack_mocap_data``) read it::

    int32   frame number
    int32   marker set count      [4.1: int32 byte count of the section]
              per set: name\\0, int32 n, n x float[3]
    int32   legacy "other" marker count  [4.1: int32 bytes]   n x float[3]
    int32   rigid body count      [4.1: int32 bytes]
              per body (3.0+, 38 bytes): int32 id, float[3] position, float[4] qx qy qz qw,
              float mean marker error, int16 params (bit 0: tracking valid)
    int32   skeleton count        [4.1: int32 bytes]  per skeleton: int32 id, int32 n, n bodies
    (4.1+)  int32 asset count, int32 bytes
              per asset: int32 id, int32 n, n x (int32 id, float[3], float[4], float err,
              int16 params), int32 m, m x (int32 id, float[3], float size, int16 params,
              float residual)
    int32   labeled marker count  [4.1: int32 bytes]
              per marker (26 bytes): int32 id (model id << 16 | marker id), float[3] position,
              float size, int16 params, float residual
    int32   force plate count     [4.1: int32 bytes]  per plate: int32 id, int32 channels,
              per channel: int32 n, n x float
    int32   device count          [4.1: int32 bytes]  same layout as force plates
    uint32  timecode, uint32 timecode subframe, double timestamp (s),
    uint64  camera mid-exposure, uint64 camera data received, uint64 transmit (clock ticks),
    (4.1+)  uint32 precision timestamp seconds, uint32 precision timestamp fractional seconds
    int16   params (bit 0: recording, bit 1: tracked models changed)
    int32   end-of-data tag (written by Motive, not required when reading)

Why a parser of our own next to PyPI ``natnet`` 0.3.0 (which the tests use as the independent
reader): ``natnet`` does not read the 4.1 precision timestamp, so from 4.1 on its frame-suffix
``param`` holds the precision seconds; it reads uint64 with the platform's native ``L``; it
raises ``struct.error``/``UnicodeDecodeError``/``AssertionError`` on bad input instead of one
error; it does not check the 4.1 per-section byte counts against what it read; and building a
dataclass per field is slower than one numpy view per fixed-size section. This module reads
fixed-size records (rigid bodies, labeled markers) with one ``numpy.frombuffer`` each, checks
every count against the bytes left before looping ("lengths that lie"), checks every 4.1 byte
count, and raises only :class:`~mocap_bridge.errors.NatNetError`.

Work per packet is linear in its size and bounded: the reader keeps offsets into the one
payload buffer (no slice of the remainder is ever copied), every loop iteration consumes at
least 4 bytes, a name is searched for its NUL over at most ``MAX_NAME_BYTES``, and the
sections read item by item are refused beyond NatNet's own per-frame limits (``MAX_MARKERSETS``
1000 marker sets, 100 skeletons, 32 force plates and devices of at most 32 channels, from the
SDK's NatNetTypes.h): at most about 1,000 + 100 + 2,000 + 2 x 32 x 32 Python iterations per
packet, whatever its counts say. The 64 KB packet of 13,000 empty marker sets is refused after
reading its first count.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .errors import NatNetError
from .protocol import NAT_FRAMEOFDATA, check_version, encode_packet, split_packet

__all__ = [
    "LABELED_MARKER_DTYPE",
    "RIGID_BODY_DTYPE",
    "MocapFrame",
    "RigidBodySample",
    "encode_frame",
    "parse_frame",
    "parse_frame_packet",
]

RIGID_BODY_DTYPE = np.dtype(
    [("id", "<i4"), ("pos", "<f4", 3), ("quat", "<f4", 4), ("err", "<f4"), ("params", "<i2")]
)
LABELED_MARKER_DTYPE = np.dtype(
    [("id", "<i4"), ("pos", "<f4", 3), ("size", "<f4"), ("params", "<i2"), ("residual", "<f4")]
)
_ASSET_MARKER_DTYPE = LABELED_MARKER_DTYPE
_VEC3_DTYPE = np.dtype(("<f4", 3))
assert RIGID_BODY_DTYPE.itemsize == 38 and LABELED_MARKER_DTYPE.itemsize == 26

_I32 = struct.Struct("<i")
_SUFFIX_30 = struct.Struct("<IIdQQQ")
_PREC = struct.Struct("<II")
_H16 = struct.Struct("<H")

#: Longest name (marker set) read, NUL included: Motive's names are at most 256 bytes
#: (``MAX_NAMELENGTH``, NatNetTypes.h); the NUL search never looks further.
MAX_NAME_BYTES = 256
#: NatNet's per-frame limits (NatNetTypes.h of the SDK: ``sFrameOfMocapData`` holds fixed
#: arrays of these sizes, so a server cannot send more). Counted sections read item by item
#: in Python are refused beyond them: the work per packet is bounded whatever its counts say.
MAX_MARKERSETS = 1000
MAX_RIGIDBODIES = 1000
MAX_SKELETONS = 100
MAX_SKELRIGIDBODIES = 200
MAX_FORCEPLATES = 32
MAX_DEVICES = 32
MAX_ANALOG_CHANNELS = 32
MAX_ASSETS = 2000  # MAX_MODELS: every asset is a model
_NO_MARKERS = np.zeros((0, 3))
_NO_MARKERS.flags.writeable = False


@dataclass(frozen=True, slots=True)
class RigidBodySample:
    """One rigid body in one frame, in Motive's streamed frame (metres, qx qy qz qw)."""

    id: int
    position: tuple[float, float, float]
    orientation: tuple[float, float, float, float]
    mean_error: float = 0.0
    tracking_valid: bool = True

    @property
    def params(self) -> int:
        """The wire ``params`` field (bit 0: tracking valid)."""
        return 1 if self.tracking_valid else 0


def _empty3() -> np.ndarray:
    return np.zeros((0, 3))


def _empty(dtype: Any = float) -> np.ndarray:
    return np.zeros(0, dtype=dtype)


@dataclass(frozen=True)
class MocapFrame:
    """A decoded frame of mocap data.

    Attributes
    ----------
    version : tuple of int
        ``(major, minor)`` NatNet version the frame was read (or is written) with.
    frame_number : int
    rigid_bodies : tuple of RigidBodySample
    labeled_marker_ids : ndarray, shape (N,)
        ``model id << 16 | marker id``.
    labeled_marker_positions : ndarray, shape (N, 3)
        Metres, Motive's frame.
    labeled_marker_sizes, labeled_marker_residuals : ndarray, shape (N,)
    labeled_marker_params : ndarray, shape (N,)
    marker_sets : tuple of (str, ndarray of shape (M, 3))
    unlabeled_markers : ndarray, shape (K, 3)
    timecode, timecode_sub : int
        SMPTE timecode and subframe.
    timestamp : float
        Seconds since the start of Motive's clock.
    stamp_camera_mid_exposure, stamp_data_received, stamp_transmit : int
        High-resolution clock ticks (see ``ServerInfo.clock_frequency_hz``).
    precision_timestamp_secs, precision_timestamp_frac_secs : int
        NatNet 4.1+ precision (PTP) timestamp, 0 when absent.
    params : int
        Bit 0 recording, bit 1 tracked models changed.
    skeleton_count, asset_count, force_plate_count, device_count : int
        Sections parsed and checked but not kept.
    """

    version: tuple[int, int]
    frame_number: int
    rigid_bodies: tuple[RigidBodySample, ...] = ()
    labeled_marker_ids: np.ndarray = field(default_factory=lambda: _empty(np.int64))
    labeled_marker_positions: np.ndarray = field(default_factory=_empty3)
    labeled_marker_sizes: np.ndarray = field(default_factory=_empty)
    labeled_marker_params: np.ndarray = field(default_factory=lambda: _empty(np.int64))
    labeled_marker_residuals: np.ndarray = field(default_factory=_empty)
    marker_sets: tuple[tuple[str, np.ndarray], ...] = ()
    unlabeled_markers: np.ndarray = field(default_factory=_empty3)
    timecode: int = 0
    timecode_sub: int = 0
    timestamp: float = 0.0
    stamp_camera_mid_exposure: int = 0
    stamp_data_received: int = 0
    stamp_transmit: int = 0
    precision_timestamp_secs: int = 0
    precision_timestamp_frac_secs: int = 0
    params: int = 0
    skeleton_count: int = 0
    asset_count: int = 0
    force_plate_count: int = 0
    device_count: int = 0

    @property
    def is_recording(self) -> bool:
        """Motive was recording this frame."""
        return bool(self.params & 0x01)

    @property
    def tracked_models_changed(self) -> bool:
        """The list of tracked models changed: model definitions should be requested again."""
        return bool(self.params & 0x02)


class _Cursor:
    """Bounds-checked reading position in a payload: offsets into one buffer, never a copy.

    ``raw`` is the payload as one ``bytes`` object (copied once per packet if it came as a
    view) and ``buf`` a memoryview of it; every read is ``unpack_from`` / ``frombuffer`` at an
    offset, and a string is found with ``bytes.find`` from its offset, so each byte of the
    packet is looked at a bounded number of times (linear time in the packet size).
    """

    __slots__ = ("buf", "end", "pos", "raw")

    def __init__(self, raw: bytes) -> None:
        self.raw = raw
        self.buf = memoryview(raw)
        self.pos = 0
        self.end = len(raw)

    def need(self, n: int, what: str) -> int:
        start = self.pos
        if n < 0 or start + n > self.end:
            raise NatNetError(
                f"frame truncated: {what} needs {n} bytes at offset {start}, "
                f"{self.end - start} left"
            )
        self.pos = start + n
        return start

    def unpack(self, st: struct.Struct, what: str) -> tuple[Any, ...]:
        return st.unpack_from(self.buf, self.need(st.size, what))

    def count(self, item_min: int, what: str, limit: int | None = None) -> int:
        (n,) = _I32.unpack_from(self.buf, self.need(4, what + " count"))
        if limit is not None and n > limit:
            raise NatNetError(
                f"{what} count {n} exceeds NatNet's limit of {limit} per frame (NatNetTypes.h)"
            )
        if n < 0 or n * item_min > self.end - self.pos:
            raise NatNetError(
                f"{what} count {n} does not fit the {self.end - self.pos} bytes left "
                "(length field lies)"
            )
        return n

    def string(self, what: str) -> str:
        i = self.pos
        j = self.raw.find(b"\0", i, min(self.end, i + MAX_NAME_BYTES))
        if j < 0:
            raise NatNetError(
                f"frame truncated: {what} string at offset {i} has no NUL within "
                f"{MAX_NAME_BYTES} bytes"
            )
        self.pos = j + 1
        return self.raw[i:j].decode("utf-8", errors="replace")

    def records(self, dtype: np.dtype, n: int, what: str) -> np.ndarray:
        start = self.need(n * dtype.itemsize, what)
        return np.frombuffer(self.buf, dtype=dtype, count=n, offset=start)


class _Section:
    """Context for a counted section; checks the 4.1 byte count against what was read."""

    __slots__ = ("cur", "declared", "start", "what")

    def __init__(self, cur: _Cursor, sized: bool, what: str) -> None:
        self.cur = cur
        self.what = what
        self.declared = -1
        if sized:
            (self.declared,) = _I32.unpack_from(cur.buf, cur.need(4, what + " byte count"))
            if self.declared < 0 or self.declared > cur.end - cur.pos:
                raise NatNetError(
                    f"{what} byte count {self.declared} does not fit the "
                    f"{cur.end - cur.pos} bytes left (length field lies)"
                )
        self.start = cur.pos

    def close(self) -> None:
        if self.declared >= 0 and self.cur.pos - self.start != self.declared:
            raise NatNetError(
                f"{self.what} section declares {self.declared} bytes but holds "
                f"{self.cur.pos - self.start} (length field lies)"
            )


def _skip_channels(cur: _Cursor, what: str) -> None:
    cur.need(4, what + " id")
    channels = cur.count(4, what + " channel", MAX_ANALOG_CHANNELS)
    for _ in range(channels):
        frames = cur.count(4, what + " channel frame")
        cur.need(4 * frames, what + " channel data")


def _marker_sets(cur: _Cursor, n: int) -> list[tuple[str, np.ndarray]]:
    """``n`` marker sets (name, markers); the loop of ``_Cursor.string``/``count`` inlined.

    A set with no markers shares one read-only empty array, so the cost of a set is a NUL
    search over its name, one ``unpack_from`` and one tuple (the 64 KB packet of 13,000 empty
    sets is read in time proportional to its size, like a normal frame).
    """
    raw, end, pos = cur.raw, cur.end, cur.pos
    find, unpack = raw.find, _I32.unpack_from
    out = []
    for _ in range(n):
        stop = pos + MAX_NAME_BYTES
        j = find(b"\0", pos, stop if stop < end else end)
        if j < 0:
            raise NatNetError(
                f"frame truncated: marker set name at offset {pos} has no NUL within "
                f"{MAX_NAME_BYTES} bytes"
            )
        name = raw[pos:j].decode("utf-8", errors="replace")
        pos = j + 5
        if pos > end:
            raise NatNetError(f"frame truncated: marker set {name!r} has no marker count")
        (m,) = unpack(raw, j + 1)
        if m == 0:
            out.append((name, _NO_MARKERS))
            continue
        if m < 0 or 12 * m > end - pos:
            raise NatNetError(
                f"marker set marker count {m} does not fit the {end - pos} bytes left "
                "(length field lies)"
            )
        pts = np.frombuffer(cur.buf, dtype=_VEC3_DTYPE, count=m, offset=pos).astype(float)
        pos += 12 * m
        out.append((name, pts))
    cur.pos = pos
    return out


def parse_frame(payload: bytes | memoryview, version: tuple[int, int]) -> MocapFrame:
    """Decode the payload of a ``NAT_FRAMEOFDATA`` packet (without its 4-byte header).

    Parameters
    ----------
    payload : bytes
    version : tuple of int
        ``(major, minor)`` from the server info (3.0, 3.1, 4.0 or 4.1).

    Returns
    -------
    MocapFrame

    Raises
    ------
    NatNetError
        On any truncation, count or byte count that does not fit, or unsupported version.
    """
    version = check_version(version)
    v41 = version >= (4, 1)
    cur = _Cursor(payload if isinstance(payload, bytes) else bytes(payload))
    (frame_number,) = cur.unpack(_I32, "frame number")

    sec = _Section  # local alias
    # marker sets
    n = cur.count(5, "marker set", MAX_MARKERSETS)
    s = sec(cur, v41, "marker set")
    marker_sets = _marker_sets(cur, n)
    s.close()
    # legacy other markers
    n = cur.count(12, "unlabeled marker")
    s = sec(cur, v41, "unlabeled marker")
    unlabeled = cur.records(_VEC3_DTYPE, n, "unlabeled markers").astype(float)
    s.close()
    # rigid bodies
    n = cur.count(RIGID_BODY_DTYPE.itemsize, "rigid body", MAX_RIGIDBODIES)
    s = sec(cur, v41, "rigid body")
    rb = cur.records(RIGID_BODY_DTYPE, n, "rigid bodies")
    s.close()
    bodies = tuple(
        RigidBodySample(int(i), tuple(p), tuple(q), float(e), bool(f & 1))
        for i, p, q, e, f in zip(
            rb["id"].tolist(),
            rb["pos"].tolist(),
            rb["quat"].tolist(),
            rb["err"].tolist(),
            rb["params"].tolist(),
            strict=True,
        )
    )
    # skeletons
    skeletons = cur.count(8, "skeleton", MAX_SKELETONS)
    s = sec(cur, v41, "skeleton")
    for _ in range(skeletons):
        cur.need(4, "skeleton id")
        k = cur.count(RIGID_BODY_DTYPE.itemsize, "skeleton bone", MAX_SKELRIGIDBODIES)
        cur.need(k * RIGID_BODY_DTYPE.itemsize, "skeleton bones")
    s.close()
    # assets (4.1+)
    assets = 0
    if v41:
        assets = cur.count(12, "asset", MAX_ASSETS)
        s = sec(cur, True, "asset")
        for _ in range(assets):
            cur.need(4, "asset id")
            k = cur.count(RIGID_BODY_DTYPE.itemsize, "asset rigid body")
            cur.need(k * RIGID_BODY_DTYPE.itemsize, "asset rigid bodies")
            k = cur.count(_ASSET_MARKER_DTYPE.itemsize, "asset marker")
            cur.need(k * _ASSET_MARKER_DTYPE.itemsize, "asset markers")
        s.close()
    # labeled markers
    n = cur.count(LABELED_MARKER_DTYPE.itemsize, "labeled marker")
    s = sec(cur, v41, "labeled marker")
    lm = cur.records(LABELED_MARKER_DTYPE, n, "labeled markers")
    s.close()
    # force plates, devices
    plates = cur.count(8, "force plate", MAX_FORCEPLATES)
    s = sec(cur, v41, "force plate")
    for _ in range(plates):
        _skip_channels(cur, "force plate")
    s.close()
    devices = cur.count(8, "device", MAX_DEVICES)
    s = sec(cur, v41, "device")
    for _ in range(devices):
        _skip_channels(cur, "device")
    s.close()
    # suffix
    timecode, timecode_sub, timestamp, mid, received, transmit = cur.unpack(
        _SUFFIX_30, "frame suffix"
    )
    prec_s = prec_f = 0
    if v41:
        prec_s, prec_f = cur.unpack(_PREC, "precision timestamp")
    (params,) = cur.unpack(_H16, "frame params")

    return MocapFrame(
        version=version,
        frame_number=frame_number,
        rigid_bodies=bodies,
        labeled_marker_ids=lm["id"].astype(np.int64),
        labeled_marker_positions=lm["pos"].astype(float),
        labeled_marker_sizes=lm["size"].astype(float),
        labeled_marker_params=lm["params"].astype(np.int64),
        labeled_marker_residuals=lm["residual"].astype(float),
        marker_sets=tuple(marker_sets),
        unlabeled_markers=unlabeled,
        timecode=timecode,
        timecode_sub=timecode_sub,
        timestamp=timestamp,
        stamp_camera_mid_exposure=mid,
        stamp_data_received=received,
        stamp_transmit=transmit,
        precision_timestamp_secs=prec_s,
        precision_timestamp_frac_secs=prec_f,
        params=params & 0xFFFF,
        skeleton_count=skeletons,
        asset_count=assets,
        force_plate_count=plates,
        device_count=devices,
    )


def parse_frame_packet(packet: bytes | memoryview, version: tuple[int, int]) -> MocapFrame:
    """Decode a whole ``NAT_FRAMEOFDATA`` packet (header included); NatNetError otherwise."""
    message_id, payload = split_packet(packet)
    if message_id != NAT_FRAMEOFDATA:
        raise NatNetError(f"message id {message_id} is not a frame of data ({NAT_FRAMEOFDATA})")
    return parse_frame(payload, version)


def _section(v41: bool, count: int, body: bytes) -> bytes:
    head = _I32.pack(count)
    if v41:
        head += _I32.pack(len(body))
    return head + body


def encode_frame(frame: MocapFrame) -> bytes:
    """The ``NAT_FRAMEOFDATA`` packet (header included) for ``frame`` at ``frame.version``.

    Skeletons, assets, force plates and devices are written as empty sections. An end-of-data
    tag (int32 0) follows the params, as Motive sends it.
    """
    version = check_version(frame.version)
    v41 = version >= (4, 1)
    out = [_I32.pack(frame.frame_number)]
    ms = b"".join(
        name.encode("utf-8")
        + b"\0"
        + _I32.pack(len(pts))
        + np.ascontiguousarray(pts, dtype="<f4").reshape(-1, 3).tobytes()
        for name, pts in frame.marker_sets
    )
    out.append(_section(v41, len(frame.marker_sets), ms))
    unl = np.ascontiguousarray(frame.unlabeled_markers, dtype="<f4").reshape(-1, 3)
    out.append(_section(v41, len(unl), unl.tobytes()))
    rb = np.zeros(len(frame.rigid_bodies), dtype=RIGID_BODY_DTYPE)
    for k, body in enumerate(frame.rigid_bodies):
        rb[k] = (body.id, body.position, body.orientation, body.mean_error, body.params)
    out.append(_section(v41, len(rb), rb.tobytes()))
    out.append(_section(v41, 0, b""))  # skeletons
    if v41:
        out.append(_section(True, 0, b""))  # assets
    n = len(frame.labeled_marker_ids)
    lm = np.zeros(n, dtype=LABELED_MARKER_DTYPE)
    if n:
        lm["id"] = np.asarray(frame.labeled_marker_ids)
        lm["pos"] = np.asarray(frame.labeled_marker_positions).reshape(n, 3)
        sizes = np.asarray(frame.labeled_marker_sizes, dtype=float)
        lm["size"] = sizes if len(sizes) else 0.014
        if len(frame.labeled_marker_params):
            lm["params"] = np.asarray(frame.labeled_marker_params)
        if len(frame.labeled_marker_residuals):
            lm["residual"] = np.asarray(frame.labeled_marker_residuals)
    out.append(_section(v41, n, lm.tobytes()))
    out.append(_section(v41, 0, b""))  # force plates
    out.append(_section(v41, 0, b""))  # devices
    out.append(
        _SUFFIX_30.pack(
            frame.timecode,
            frame.timecode_sub,
            frame.timestamp,
            frame.stamp_camera_mid_exposure,
            frame.stamp_data_received,
            frame.stamp_transmit,
        )
    )
    if v41:
        out.append(_PREC.pack(frame.precision_timestamp_secs, frame.precision_timestamp_frac_secs))
    out.append(_H16.pack(frame.params & 0xFFFF))
    out.append(_I32.pack(0))
    return encode_packet(NAT_FRAMEOFDATA, b"".join(out))
