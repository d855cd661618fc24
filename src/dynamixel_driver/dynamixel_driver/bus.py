"""Bus access on top of ROBOTIS ``dynamixel_sdk``: both protocols on one port.

:class:`DynamixelBus` owns one serial port (``dynamixel_sdk.PortHandler``) and a Protocol
1.0 and a Protocol 2.0 packet handler on it. Per control cycle it sends

- the goals of all servos of one protocol in one ``GroupSyncWrite`` (no reply), and
- reads the feedback block (the items of roles present position, velocity, load or current,
  voltage, temperature: :data:`~dynamixel_driver.control_table.FEEDBACK_ROLES`) in as few
  transactions as the models allow (:func:`~dynamixel_driver.read_plan.plan_reads`): one
  Protocol 1.0 BULK_READ for the servos whose model answers it (MX series), one Fast Sync
  Read (X series, firmware 45 and later) or ``GroupSyncRead`` per Protocol 2.0 block layout,
  and one READ per other servo (the AX-12A has no sync or bulk read, and the SDK refuses a
  sync read on Protocol 1.0).

Every item is found by its role in the servo's model (a data file) and decoded by its
encoding; nothing here knows an address. ``open()`` reads each servo's Model Number and
refuses a servo map that names another model (:class:`ModelMismatchError`), and reads the
USB adapter's latency timer (:mod:`dynamixel_driver.latency`).

The SDK's integer results are converted here, once, into :class:`Reply` objects; a lost
port becomes a :class:`~dynamixel_driver.errors.DynamixelError`.

Two things of the SDK are bounded or worked around:

- Its packet timeout is ``bytes x 10 / baud + 2 x 16 ms + 2 ms`` (LATENCY_TIMER = 16), so
  a missing servo stalls the loop for about 34 ms per transaction. :class:`BoundedPortHandler`
  replaces the 34 ms by the configured ``packet_timeout_ms`` plus the servos' return delays,
  uses a monotonic clock instead of wall time, and sleeps in ``select`` instead of spinning.
- ``GroupSyncRead.rxPacket`` gives up at the first missing servo and drops the replies of
  those after it, and it throws away the status error byte (so the alert bit is lost).
  :class:`_SyncRead` keeps the SDK's packet parser but collects replies by ID until all have
  come or the timeout passes, and keeps each servo's error byte. :class:`_BulkReadP1` does
  the same for Protocol 1.0 BULK_READ (the SDK 4.1.0's ``GroupBulkRead`` calls Protocol
  1.0's ``bulkReadTx`` with an argument too many, so the packet handler's ``bulkReadTx`` and
  ``rxPacket`` are called here). :class:`_FastSyncRead` sends the SDK's Fast Sync Read
  (``GroupSyncRead.fastSyncReadTxPacket``) but parses the one reply itself: the SDK's
  ``fastSyncReadRxPacket`` drops the packet whole when it is short (one servo silent) and
  drops the error bytes; here each servo's slot (error, ID, data, CRC of the packet up to
  it) is taken if its CRC holds, and the servos of the group not found in it are read again
  in the same cycle by a SYNC_READ (:class:`_SyncRead`), so a silent servo costs the others
  nothing but that cycle's time.

A servo that fails ``stale_after`` cycles in a row is *stale*: it leaves the sync read (so it
costs the others nothing) and is probed with one READ every ``probe_interval_s``.

Everything read is validated before it is believed (:meth:`DynamixelBus._invalid`): a
status packet with a good checksum/CRC is data only if it carries exactly the bytes asked
for (the SDK's ``readTxRx`` and ``GroupSyncRead`` slice ``length`` bytes from the packet
whatever its length field says, so a short reply hands over its own checksum/CRC as data),
no instruction error (Protocol 1.0 bits checksum, range, angle limit, instruction;
Protocol 2.0 error number), and values inside the model's ranges (position 0..max tick).
Alarm bits (Protocol 1.0 overload / overheating / input voltage, the Protocol 2.0 alert)
describe the servo, not the reply: the data stays valid and the alarm is reported. A
rejected reply is counted by reason in :attr:`ServoHealth.invalid_replies`; feedback keeps
the servo's last valid values, marked ``valid=False`` with their age in cycles.

Torque goes on only through :meth:`DynamixelBus.arm`: present position read and validated,
Goal Position written to it and read back, then Torque Enable, confirmed.
"""

from __future__ import annotations

import contextlib
import enum
import math
import select
import termios
import time
from collections import deque
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import dynamixel_sdk as sdk
import serial

from dynamixel_driver.control_table import (
    ModelMismatchError,
    ServoModel,
    model_by_name,
    model_by_number,
)
from dynamixel_driver.errors import DynamixelError
from dynamixel_driver.feedback_layout import (
    FeedbackDecoder,
    FeedbackLayout,
    RangeCheck,
    direct_layout,
    indirect_layout,
    range_checks,
)
from dynamixel_driver.latency import (
    LATENCY_OK_MS,
    latency_timer_ms,
    latency_warning,
    predicted_cycle_s,
)
from dynamixel_driver.protocol import (
    P2_ALERT,
    decode_hardware_error,
    decode_p1_error,
    decode_p2_error,
)
from dynamixel_driver.read_plan import (
    BULK_READ,
    FAST_SYNC_READ,
    READ,
    ReadGroup,
    plan_reads,
)
from dynamixel_driver.units import (
    volts,
)

#: Operating Mode(11) value of Current-based Position Control Mode (X series e-manual)
CURRENT_BASED_POSITION_MODE = 5
#: READs of a servo's identity (model number .. return delay, firmware) at open() before it is
#: left unknown: a reply lost once would otherwise leave its firmware unknown, and a group of
#: X-series servos then read by SYNC_READ instead of Fast Sync Read until the next open.
OPEN_READ_ATTEMPTS = 3
__all__ = [
    "ALARM_FLAGS",
    "INVALID_REASONS",
    "ArmResult",
    "BoundedPortHandler",
    "Comm",
    "DynamixelBus",
    "Feedback",
    "Reply",
    "ServoHealth",
    "ServoStatus",
]

# Flags that mean the servo itself is in trouble (alarm conditions), as opposed to flags
# about an instruction it received (checksum, range, ...).
# The X series' Hardware Error Status adds motor encoder and electrical shock errors (e-manual
# "Shutdown(63)"): alarms too, with the same shutdown.
ALARM_FLAGS = frozenset(
    {"overload", "overheating", "input_voltage", "motor_encoder", "electrical_shock"}
)
_PORT_ERRORS = (OSError, serial.SerialException, termios.error)

# Why a reply that came back intact (checksum/CRC right) was still not taken as data.
INVALID_REASONS = ("length", "error_status", "out_of_range")
# Protocol 1.0 error bits about the instruction (not the servo's condition): angle limit,
# range, checksum, instruction (e-manual, Protocol 1.0 "Status Packet"). The other bits
# (input voltage 0x01, overheating 0x04, overload 0x20) are alarms: the data is still good.
_P1_INSTRUCTION_ERRORS = 0x02 | 0x08 | 0x10 | 0x40


class Comm(enum.Enum):
    """Outcome of one transaction on the line (the SDK's COMM_* codes)."""

    OK = "ok"
    TIMEOUT = "timeout"
    CORRUPT = "corrupt"
    TX_FAIL = "tx_fail"
    PORT_BUSY = "port_busy"
    NOT_AVAILABLE = "not_available"


_COMM_FROM_SDK = {
    sdk.COMM_SUCCESS: Comm.OK,
    sdk.COMM_RX_TIMEOUT: Comm.TIMEOUT,
    sdk.COMM_RX_FAIL: Comm.TIMEOUT,
    sdk.COMM_RX_CORRUPT: Comm.CORRUPT,
    sdk.COMM_TX_FAIL: Comm.TX_FAIL,
    sdk.COMM_TX_ERROR: Comm.TX_FAIL,
    sdk.COMM_PORT_BUSY: Comm.PORT_BUSY,
    sdk.COMM_NOT_AVAILABLE: Comm.NOT_AVAILABLE,
}


def _comm(result: int) -> Comm:
    return _COMM_FROM_SDK.get(result, Comm.TX_FAIL)


@dataclass(frozen=True)
class Reply:
    """One servo's answer: how the transaction went, the data, and its decoded errors.

    ``flags`` are the names of the Protocol 1.0 error bits set, or the Protocol 2.0 error
    number and, after an alert, the bits of Hardware Error Status.
    """

    comm: Comm
    data: bytes = b""
    error: int = 0
    flags: tuple[str, ...] = ()
    invalid: str = ""  # "" or one of INVALID_REASONS: the servo answered, the answer is unusable

    @property
    def ok(self) -> bool:
        """The servo answered and its answer passed validation."""
        return self.comm is Comm.OK and not self.invalid

    @property
    def reason(self) -> str:
        """Why the reply is not ``ok`` ("" when it is)."""
        if self.comm is not Comm.OK:
            return self.comm.value
        if self.invalid:
            detail = ",".join(self.flags) if self.invalid == "error_status" else ""
            return self.invalid + (f" ({detail})" if detail else "")
        return ""

    @property
    def value(self) -> int:
        """The data as a little-endian unsigned integer."""
        return int.from_bytes(self.data, "little")


@dataclass(frozen=True)
class Feedback:
    """What one servo reported in one cycle, raw and in joint units (SI, radians)."""

    id: int
    joint: str
    stamp_ns: int  # monotonic clock, when the reply was decoded
    position_ticks: int
    speed_raw: int
    load_raw: int
    voltage_raw: int
    temperature_c: int
    position_rad: float
    velocity_rad_s: float
    effort: float  # signed fraction of the maximum torque
    voltage_v: float
    flags: tuple[str, ...] = ()
    valid: bool = True  # this cycle's reply passed validation; False: older values, see age
    age_cycles: int = 0  # 0 when fresh, else the servo's failed reads since these values


@dataclass(frozen=True)
class ArmResult:
    """Outcome of :meth:`DynamixelBus.arm` for one servo."""

    ok: bool
    reason: str  # "" when ok, else what failed, e.g. "present position unreadable (timeout)"
    position_ticks: int | None  # the goal written (= present position), None if not read


@dataclass(frozen=True)
class ServoStatus:
    """What :meth:`DynamixelBus.read_status` found: torque, alarms, temperature, voltage."""

    torque_enabled: bool | None  # None: could not be read
    alarms: tuple[str, ...]  # from the error byte / Hardware Error Status, e.g. ("overload",)
    temperature_c: float | None
    temperature_limit_c: float | None
    voltage_v: float | None
    voltage_range_v: tuple[float, float] | None
    torque_limit: int | None = None  # 0 after an AX-12A alarm shutdown; None: no such item
    reason: str = ""  # why the status could not be read ("" when it was)
    watchdog_tripped: bool = False  # Bus Watchdog reads -1: stopped, goals refused

    @property
    def condition_present(self) -> tuple[str, ...]:
        """Reasons a reboot must be refused: the condition behind an alarm is still there.

        Temperature over its limit (e-manual "Temperature Limit": the overheating alarm
        condition) or voltage outside Min/Max Voltage Limit (the input-voltage condition);
        a status that could not be read is a reason too (nothing says the condition is gone).
        """
        if self.reason:
            return (f"status unreadable ({self.reason})",)
        out = []
        t, t_max = self.temperature_c, self.temperature_limit_c
        if t is not None and t_max is not None and t > t_max:
            out.append(f"temperature {t:g} C over its limit {t_max:g} C")
        v, v_range = self.voltage_v, self.voltage_range_v
        if v is not None and v_range is not None and not v_range[0] <= v <= v_range[1]:
            out.append(f"voltage {v:.1f} V outside {v_range[0]:.1f}..{v_range[1]:.1f} V")
        return tuple(out)


@dataclass
class ServoHealth:
    """Communication and status record of one servo, for diagnostics."""

    entry: Any
    model: ServoModel
    attempts: int = 0
    replies: int = 0
    timeouts: int = 0
    corrupt: int = 0
    status_errors: int = 0
    invalid_replies: dict[str, int] = field(
        default_factory=lambda: dict.fromkeys(INVALID_REASONS, 0)
    )  # replies that came back intact but were rejected, by reason (INVALID_REASONS)
    reads_since_valid: int = 0  # failed feedback reads since the last valid one
    last_failure: str = ""  # why the last failed feedback read failed (Comm value or reason)
    consecutive_failures: int = 0
    stale: bool = False
    flags: tuple[str, ...] = ()
    hardware_error: int = 0
    alarms_seen: set[str] = field(default_factory=set)  # since the last reboot (latched)
    return_delay_time: int = 254  # until read from the servo: the worst case
    firmware_version: int | None = None  # read at open(); None: not (yet) read
    last_feedback: Feedback | None = None
    next_probe: float = 0.0
    recent: deque[bool] = field(default_factory=lambda: deque(maxlen=100))
    last_status: ServoStatus | None = None
    #: where the cycle reads this servo's feedback: the model's own addresses, or the Indirect
    #: Data the bus mapped them to (:mod:`dynamixel_driver.feedback_layout`; set at open()
    #: and arming, back to direct when the indirect block's check byte says the map is gone)
    layout: FeedbackLayout = None  # type: ignore[assignment]

    def __post_init__(self) -> None:
        if self.layout is None:
            self.layout = direct_layout(self.model)

    @property
    def invalid(self) -> int:
        """All rejected replies (the sum of :attr:`invalid_replies`)."""
        return sum(self.invalid_replies.values())

    @property
    def reply_ratio(self) -> float:
        """Fraction of the last (up to) 100 transactions that got a good reply."""
        return sum(self.recent) / len(self.recent) if self.recent else 0.0


class BoundedPortHandler(sdk.PortHandler):
    """``dynamixel_sdk.PortHandler`` with a bounded packet timeout and a monotonic clock.

    Parameters
    ----------
    port_name : str
        Serial device (``/dev/ttyUSB0``, a udev name, or an emulator's pty).
    margin_ms : float
        Timeout beyond the packet's own transfer time and the expected return delays: the
        USB adapter's latency (1 ms with the FTDI latency timer at 1) plus scheduling slack.
    """

    def __init__(self, port_name: str, margin_ms: float) -> None:
        super().__init__(port_name)
        self.margin_ms = float(margin_ms)
        self.reply_delay_ms = 0.0  # return delays expected before the reply; set per call

    def getCurrentTime(self) -> float:  # noqa: N802 (the SDK's name)
        return time.monotonic() * 1000.0

    def setPacketTimeout(self, packet_length: int) -> None:  # noqa: N802
        self.packet_start_time = self.getCurrentTime()
        self.packet_timeout = (
            self.tx_time_per_byte * packet_length + self.reply_delay_ms + self.margin_ms
        )

    def readPort(self, length: int) -> bytes:  # noqa: N802
        if self.ser.in_waiting == 0:
            remaining = (self.packet_timeout - self.getTimeSinceStart()) / 1000.0
            if remaining > 0:
                select.select([self.ser.fileno()], [], [], remaining)
        return self.ser.read(length)


@dataclass(frozen=True)
class _StatusLayout:
    """Where a status packet holds its fields (e-manual, Protocol 1.0 and 2.0, "Status
    Packet"): the ID at ``id_at`` once the packet has more than ``id_seen`` bytes, the error
    byte, the data from ``data_at`` for as many bytes as the length field says it carries; a
    corrupt packet of at least ``whole_header`` bytes still names its servo."""

    id_at: int
    id_seen: int
    error_at: int
    data_at: int
    whole_header: int
    carried: Callable[[list[int]], int]


#: FF FF ID LEN ERR data CK: LEN = data + 2
_STATUS_P1 = _StatusLayout(2, 5, 4, 5, 6, lambda rx: rx[3] - 2)
#: FF FF FD 00 ID LEN_L LEN_H INST ERR data CRC_L CRC_H: LEN = data + 4
_STATUS_P2 = _StatusLayout(4, 8, 8, 9, 11, lambda rx: sdk.DXL_MAKEWORD(rx[5], rx[6]) - 4)


def _receive_each(
    ph: Any, port: BoundedPortHandler, ids: Iterable[int], layout: _StatusLayout, *rx_args: Any
) -> tuple[dict[int, list[int]], dict[int, int], dict[int, int], bool]:
    """One status packet per servo of ``ids``, each kept as it comes, until all came or the
    packet timeout: ``(data, errors, results, complete)``. A reply is taken for the bytes it
    carries (its length field), not for the bytes asked, so a short one is seen as short; a
    corrupt one that names a servo asked marks that servo ``COMM_RX_CORRUPT``; the others
    are ``COMM_RX_TIMEOUT``. ``complete``: every servo has a reply, intact or not."""
    data: dict[int, list[int]] = {}
    errors: dict[int, int] = {}
    results: dict[int, int] = {}
    pending = set(ids)
    while pending:
        rx, result = ph.rxPacket(port, *rx_args)
        dxl_id = rx[layout.id_at] if len(rx) > layout.id_seen else None
        if result == sdk.COMM_SUCCESS and dxl_id in pending:
            start = layout.data_at
            data[dxl_id] = list(rx[start : start + max(layout.carried(rx), 0)])
            errors[dxl_id] = rx[layout.error_at]
            results[dxl_id] = result
            pending.discard(dxl_id)
        elif result == sdk.COMM_RX_CORRUPT and dxl_id in pending and len(rx) >= layout.whole_header:
            results[dxl_id] = result
            pending.discard(dxl_id)
        elif (result != sdk.COMM_SUCCESS and result != sdk.COMM_RX_CORRUPT) or (
            result == sdk.COMM_RX_CORRUPT and port.isPacketTimeout()
        ):
            break
    for dxl_id in pending:
        results[dxl_id] = sdk.COMM_RX_TIMEOUT
    return data, errors, results, not pending


class _SyncRead(sdk.GroupSyncRead):
    """GroupSyncRead that keeps every reply it gets and each servo's error byte."""

    def __init__(self, port: BoundedPortHandler, ph: Any, start: int, length: int) -> None:
        super().__init__(port, ph, start, length)
        self.errors: dict[int, int] = {}
        self.results: dict[int, int] = {}

    def rxPacket(self) -> int:  # noqa: N802
        self.last_result = False
        data, self.errors, self.results, complete = _receive_each(
            self.ph, self.port, list(self.data_dict), _STATUS_P2, False
        )
        self.data_dict.update(data)
        self.last_result = complete
        return sdk.COMM_SUCCESS if complete else sdk.COMM_RX_TIMEOUT


class _FastSyncRead(_SyncRead):
    """Fast Sync Read (Protocol 2.0, 0x8A): the SDK sends it, the one reply is parsed here.

    e-manual, Protocol 2.0 "Fast Sync Read": one status packet (ID 0xFE, instruction 0x55) whose
    parameters are, per servo asked and in that order, error, ID, ``length`` data bytes and a
    CRC; the last CRC is the packet's. A packet complete and whole (its CRC checked by the SDK's
    ``rxPacket``) gives every slot in it. Of a packet short of its length or failing its CRC,
    the slots are taken from the start as long as each one's CRC is the CRC-16 of the packet up
    to its last data byte (what the emulator sends, each servo ending its slot as the last one
    ends the packet). A servo whose slot is missing or not taken is left out of ``results`` for
    the caller to read again. The SDK's ``fastSyncReadRxPacket`` is not used: it throws the
    error bytes away and gives nothing at all when one servo is silent (the packet is then short
    of its length).
    """

    def txPacket(self) -> int:  # noqa: N802
        return int(self.fastSyncReadTxPacket())

    def rxPacket(self) -> int:  # noqa: N802
        self.last_result = False
        self.errors, self.results = {}, {}
        rx, result = self.ph.rxPacket(self.port, True)
        rx = list(rx)
        pending = set(self.data_dict)
        slot = self.data_length + 4  # error, ID, data, CRC 2
        whole = result == sdk.COMM_SUCCESS
        if len(rx) > 8 and rx[4] == sdk.BROADCAST_ID and rx[7] == 0x55:
            idx = 8
            while idx + slot <= len(rx) and pending:
                end = idx + 2 + self.data_length
                crc = sdk.DXL_MAKEWORD(rx[end], rx[end + 1])
                if not whole and self.ph.updateCRC(0, rx, end) != crc:
                    break
                dxl_id = rx[idx + 1]
                if dxl_id in pending:
                    self.data_dict[dxl_id] = rx[idx + 2 : end]
                    self.errors[dxl_id] = rx[idx]
                    self.results[dxl_id] = sdk.COMM_SUCCESS
                    pending.discard(dxl_id)
                idx += slot
        self.last_result = not pending
        return sdk.COMM_SUCCESS if not pending else (result or sdk.COMM_RX_TIMEOUT)


class _BulkReadP1:
    """Protocol 1.0 BULK_READ (0x92, MX series): each servo its block, replies kept by ID.

    e-manual, Protocol 1.0 "Bulk Read": instruction ``0x00`` then (length, ID, address) per
    servo; each servo answers with its own status packet, in the order listed. Sent with the
    SDK's ``Protocol1PacketHandler.bulkReadTx`` (which also sets the packet timeout for all
    the replies) and received with its ``rxPacket``, like :class:`_SyncRead`: every reply that
    comes is kept (with its error byte and the length it carries), whatever came before it.
    """

    def __init__(self, port: BoundedPortHandler, ph: Any) -> None:
        self.port, self.ph = port, ph
        self.blocks: dict[int, tuple[int, int]] = {}
        self.data: dict[int, bytes] = {}
        self.errors: dict[int, int] = {}
        self.results: dict[int, int] = {}

    def add(self, dxl_id: int, start: int, length: int) -> None:
        self.blocks[dxl_id] = (start, length)

    def txPacket(self) -> int:  # noqa: N802
        param = []
        for dxl_id, (start, length) in self.blocks.items():
            param += [length, dxl_id, start]
        return int(self.ph.bulkReadTx(self.port, param, len(param)))

    def rxPacket(self) -> int:  # noqa: N802
        data, self.errors, self.results, complete = _receive_each(
            self.ph, self.port, list(self.blocks), _STATUS_P1
        )
        self.data = {dxl_id: bytes(d) for dxl_id, d in data.items()}
        return sdk.COMM_SUCCESS if complete else sdk.COMM_RX_TIMEOUT


class DynamixelBus:
    """The servos of one port, driven through ``dynamixel_sdk``.

    Parameters
    ----------
    device : str
        Serial device.
    baud_rate : int
        Bits per second (1,000,000 on the quadruped and the snake).
    servos : sequence of articulated_description.ServoEntry
        The servos on this port (their ids, models and protocols).
    packet_timeout_ms : float
        Timeout margin per transaction beyond transfer time and return delays.
    stale_after : int
        Consecutive failed cycles after which a servo is stale.
    probe_interval_s : float
        How often a stale servo is probed.
    clock : callable
        Clock of the probing schedule, in seconds, never going back (the node passes its
        ROS clock on simulated time; tests may pass a fake one).
    sysfs_root : str
        Where sysfs is mounted; the USB adapter's latency timer is read from
        ``<sysfs_root>/bus/usb-serial/devices/<tty>/latency_timer`` at :meth:`open` (tests
        pass a fake tree).
    watchdog_ms : float
        Bus Watchdog time written at arming to the servos whose model has one (the X series,
        MX with Protocol 2.0; 20 ms units, rounded up, 20..2540 ms): such a servo stops by
        itself when no instruction packet reaches it for that long while its torque is on
        (the driver died, the cable came off). 0: off (written as 0, which also clears a
        Bus Watchdog Error).
    """

    def __init__(
        self,
        device: str,
        baud_rate: int,
        servos: Sequence[Any],
        *,
        packet_timeout_ms: float = 4.0,
        stale_after: int = 3,
        probe_interval_s: float = 1.0,
        clock: Callable[[], float] = time.monotonic,
        sysfs_root: str = "/sys",
        watchdog_ms: float = 0.0,
    ) -> None:
        if not servos:
            raise DynamixelError(f"no servos given for {device}")
        if not (math.isfinite(watchdog_ms) and 0.0 <= watchdog_ms <= 2540.0):
            raise DynamixelError(f"watchdog_ms {watchdog_ms} is outside 0..2540 (127 x 20 ms)")
        self.watchdog_ms = float(watchdog_ms)
        self.device = device
        self.baud_rate = int(baud_rate)
        self.packet_timeout_ms = float(packet_timeout_ms)
        self.stale_after = int(stale_after)
        self.probe_interval_s = float(probe_interval_s)
        self._clock = clock
        self.entries = {s.id: s for s in servos}
        if len(self.entries) != len(servos):
            raise DynamixelError(f"duplicate servo ids on {device}")
        self.health: dict[int, ServoHealth] = {}
        for s in servos:
            model = model_by_name(s.model)
            if model.protocol != float(s.protocol):
                raise DynamixelError(
                    f"{s.joint}: the {model.name} speaks Protocol {model.protocol}, "
                    f"not {s.protocol}"
                )
            self.health[s.id] = ServoHealth(entry=s, model=model)
        self._port: BoundedPortHandler | None = None
        self._ph = {1.0: sdk.PacketHandler(1.0), 2.0: sdk.PacketHandler(2.0)}
        self._range_checks: dict[tuple[str, int, int], tuple[RangeCheck, ...]] = {}
        # Per-cycle work done once (the cycle's Python cost is the driver's, on top of the
        # bytes: measured in benchmarks/bench_control_cycle.py): the read plan of each set
        # of servos in the cycle, the sync writers of the goals (per port: rebuilt when it
        # is reopened); the feedback items' offsets are in each servo's layout.
        self._plans: dict[tuple, list[ReadGroup]] = {}
        self._decoders: dict[int, FeedbackDecoder] = {}  # per servo, for its layout
        self._goal_writers: dict[tuple[float, int, int], sdk.GroupSyncWrite] = {}
        self.port_error: str | None = None
        self.sysfs_root = sysfs_root
        self.latency_timer_ms: int | None = None  # read at open(); None: not a USB serial
        self.latency_warning: str | None = None  # set at open() when the timer is above 1 ms
        self._cycle_starts: deque[float] = deque(maxlen=51)  # read_feedback() start times

    # ------------------------------------------------------------------ port
    @property
    def is_open(self) -> bool:
        return self._port is not None

    def open(self) -> None:
        """Open the port and read each servo's return delay; DynamixelError if it cannot."""
        if self._port is not None:
            return
        self.latency_timer_ms = latency_timer_ms(self.device, self.sysfs_root)
        self.latency_warning = latency_warning(self.device, self.latency_timer_ms)
        # the adapter holds each reply this long: wait for it beyond the packet timeout
        extra = max((self.latency_timer_ms or 0) - LATENCY_OK_MS, 0)
        port = BoundedPortHandler(self.device, self.packet_timeout_ms + extra)
        try:
            if port.getCFlagBaud(self.baud_rate) <= 0:
                raise DynamixelError(
                    f"baud rate {self.baud_rate} is not one dynamixel_sdk supports"
                )
            port.baudrate = self.baud_rate
            port.openPort()
        except _PORT_ERRORS as exc:
            self.port_error = f"cannot open {self.device}: {exc}"
            raise DynamixelError(
                f"{self.port_error}. Check the cable, the device name and that your user is in "
                "the dialout group"
            ) from exc
        self._port = port
        self.port_error = None
        mismatches = []
        for dxl_id, h in self.health.items():
            # one READ from Model Number to Return Delay Time: what the servo is, and how
            # long it waits before it answers (0..5 on the AX-12A, 0..9 on the X series)
            number_f, delay_f = h.model.item("model_number"), h.model.item("return_delay_time")
            start, length = number_f.address, delay_f.end - number_f.address
            for _ in range(OPEN_READ_ATTEMPTS):
                reply = self.read_block(dxl_id, start, length)
                if reply.ok:
                    break
            if not reply.ok:
                continue  # silent or garbled: checked again at the next open
            number = int.from_bytes(reply.data[: number_f.size], "little")
            if number != h.model.model_number:
                mismatches.append(self._mismatch(dxl_id, number))
                continue
            h.return_delay_time = reply.data[delay_f.address - start]
            if h.model.has_role("firmware_version"):
                fw = h.model.item("firmware_version")
                if start <= fw.address and fw.end <= start + length:
                    h.firmware_version = reply.data[fw.address - start]
        if mismatches:
            self.port_error = "; ".join(mismatches)
            self.close()
            raise ModelMismatchError(self.port_error + ": fix the servo map or the servo")
        self.map_feedback()

    def map_feedback(self, ids: Iterable[int] | None = None) -> dict[int, bool]:
        """Map each servo's feedback to its Indirect Data, where its model has them.

        Per servo whose model has an Indirect Address bank
        (:func:`~dynamixel_driver.feedback_layout.indirect_layout`): one WRITE of the mapped
        addresses to Indirect Address 1.., then a READ of them back; only when they read back
        as written does the cycle read the servo's indirect block. Otherwise (no reply, a
        refusal) it is read at its own addresses. A servo already mapped is mapped again (after
        a power loss its map is gone before any reply has said so). Indirect Address is in the
        RAM area: it can be written with torque on, and is lost with power (the indirect
        block's check byte sees that; :meth:`_record`). Returns, per servo tried, whether it
        is mapped.
        """
        done = {}
        for dxl_id in self.entries if ids is None else ids:
            h = self.health[dxl_id]
            layout = indirect_layout(h.model)
            if layout is None:
                continue
            bank = h.model.indirect
            assert bank is not None  # indirect_layout gives a layout only with a bank
            data = b"".join(a.to_bytes(2, "little") for a in layout.mapped)
            ok = self.write_block(dxl_id, bank.address, data).ok
            if ok:
                back = self.read_block(dxl_id, bank.address, len(data))
                ok = back.ok and back.data == data
            h.layout = layout if ok else direct_layout(h.model)
            done[dxl_id] = ok
        return done

    def _mismatch(self, dxl_id: int, number: int) -> str:
        h = self.health[dxl_id]
        try:
            found = f"{model_by_number(number).name} (model number {number})"
        except DynamixelError:
            found = f"model number {number}, a model without a data file"
        return (
            f"servo {dxl_id} ({h.entry.joint}): the servo map says {h.model.name} "
            f"(model number {h.model.model_number}), the servo reports {found}"
        )

    def close(self) -> None:
        if self._port is not None:
            with contextlib.suppress(*_PORT_ERRORS):
                self._port.closePort()
        self._port = None
        self._goal_writers.clear()  # they hold the port

    def _lost(self, exc: BaseException) -> DynamixelError:
        self.port_error = f"port {self.device} lost: {exc}"
        self.close()
        return DynamixelError(f"{self.port_error}; reopen it when it is back (open())")

    def _require_port(self) -> BoundedPortHandler:
        if self._port is None:
            raise DynamixelError(f"port {self.device} is not open: call open() first")
        return self._port

    def _call(self, fn: Callable[..., Any], *args: Any, reply_delay_ms: float = 0.0) -> Any:
        port = self._require_port()
        port.reply_delay_ms = reply_delay_ms
        try:
            return fn(*args)
        except _PORT_ERRORS as exc:
            raise self._lost(exc) from exc
        finally:
            port.is_using = False

    def _delay_ms(self, dxl_id: int) -> float:
        return self.health[dxl_id].return_delay_time * 0.002

    # ------------------------------------------------------------------ single transactions
    def _flags(self, h: ServoHealth, error: int) -> tuple[str, ...]:
        if h.model.protocol == 1.0:
            return decode_p1_error(error)
        return tuple(f for f in decode_p2_error(error) if f != "alert")

    def _reply(self, dxl_id: int, data: Iterable[int], result: int, error: int) -> Reply:
        h = self.health[dxl_id]
        comm = _comm(result)
        flags: tuple[str, ...] = ()
        if comm is Comm.OK:
            flags = self._flags(h, error)
            if h.model.protocol == 2.0 and error & P2_ALERT:
                flags += self._hardware_error(dxl_id)
        return Reply(comm, bytes(data) if comm is Comm.OK else b"", error, flags)

    @staticmethod
    def _instruction_error(model: ServoModel, error: int) -> bool:
        """The status error byte says the instruction failed (not merely an alarm)."""
        if model.protocol == 1.0:
            return bool(error & _P1_INSTRUCTION_ERRORS)
        return bool(error & 0x7F)  # the error number; bit 7 is the alert

    def _raw_read(self, dxl_id: int, address: int, length: int) -> tuple[bytes, int, int]:
        """READ instruction through the SDK's packet handler; the data the reply *carries*.

        ``PacketHandler.readTxRx`` slices ``length`` bytes from the status packet whatever
        its length field says, so the data of a short reply ends with its own checksum/CRC.
        Here the packet's length field decides: a short reply gives short data.
        """
        h = self.health[dxl_id]
        ph = self._ph[h.model.protocol]
        if h.model.protocol == 1.0:  # FF FF ID LEN=4 READ ADDR N CK (e-manual, Protocol 1.0)
            tx = [0, 0, dxl_id, 4, sdk.INST_READ, address & 0xFF, length & 0xFF, 0]
        else:  # FF FF FD 00 ID LEN=7 0 READ A_L A_H N_L N_H CRC CRC (Protocol 2.0)
            tx = [0, 0, 0, 0, dxl_id, 7, 0, sdk.INST_READ]
            tx += [address & 0xFF, address >> 8, length & 0xFF, length >> 8, 0, 0]
        rx, result, _ = self._call(
            ph.txRxPacket, self._port, tx, reply_delay_ms=self._delay_ms(dxl_id)
        )
        if result != sdk.COMM_SUCCESS or not rx:
            return b"", result, 0
        if h.model.protocol == 1.0:  # FF FF ID LEN ERR P.. CK: LEN = params + 2
            return bytes(rx[5 : 5 + max(rx[3] - 2, 0)]), result, rx[4]
        carried = max(sdk.DXL_MAKEWORD(rx[5], rx[6]) - 4, 0)  # LEN = params + 4
        return bytes(rx[9 : 9 + carried]), result, rx[8]

    def _hardware_error(self, dxl_id: int) -> tuple[str, ...]:
        h = self.health[dxl_id]
        if not h.model.has_role("hardware_error"):
            return ("alert",)
        f = h.model.item("hardware_error")
        data, result, error = self._raw_read(dxl_id, f.address, 1)
        if result != sdk.COMM_SUCCESS or len(data) != 1 or self._instruction_error(h.model, error):
            return ("alert",)
        h.hardware_error = data[0]
        return decode_hardware_error(h.model.hardware_error_bits, data[0]) or ("alert",)

    def _invalid(
        self,
        dxl_id: int,
        reply: Reply,
        start: int,
        length: int,
        checks: tuple[RangeCheck, ...] | None = None,
    ) -> str:
        """Why a READ reply of ``length`` bytes from ``start`` is not data ("" if it is).

        Checked: the length the packet carries, the instruction error of its status byte,
        and each whole control-table item in it against its range
        (:func:`~dynamixel_driver.feedback_layout.item_bounds`), or ``checks`` where given
        (a feedback layout's: an indirect block's bytes are not at their items' addresses).
        """
        if reply.comm is not Comm.OK:
            return ""
        model = self.health[dxl_id].model
        if len(reply.data) != length:
            return "length"
        if self._instruction_error(model, reply.error):
            return "error_status"
        if checks is None:
            key = (model.name, start, length)
            checks = self._range_checks.get(key)
            if checks is None:  # each whole item of the block, once
                whole = [
                    (f.address - start, f)
                    for f in model.fields
                    if start <= f.address and f.end <= start + length
                ]
                checks = self._range_checks[key] = range_checks(model, whole)
        d = reply.data
        for a, b, lo, hi, f in checks:
            v = int.from_bytes(d[a:b], "little")
            if not lo <= (v if f is None else f.decode(v)) <= hi:
                return "out_of_range"
        return ""

    def read_block(self, dxl_id: int, start: int, length: int) -> Reply:
        """READ of ``length`` bytes from address ``start``, validated (:meth:`_invalid`).

        A reply that is intact but not usable comes back with ``invalid`` set (``ok`` is
        False, its data kept for inspection) and is counted in ``invalid_replies``.
        """
        data, result, error = self._raw_read(dxl_id, start, length)
        reply = self._reply(dxl_id, data, result, error)
        reason = self._invalid(dxl_id, reply, start, length)
        if reason:
            self.health[dxl_id].invalid_replies[reason] += 1
            reply = replace(reply, invalid=reason)
        return reply

    def ping(self, dxl_id: int) -> Reply:
        """PING; ``value`` of the reply is the model number."""
        h = self.health[dxl_id]
        ph = self._ph[h.model.protocol]
        model_number, result, error = self._call(
            ph.ping, self._port, dxl_id, reply_delay_ms=2 * self._delay_ms(dxl_id)
        )
        return self._reply(dxl_id, model_number.to_bytes(2, "little"), result, error)

    def read(self, dxl_id: int, name: str) -> Reply:
        """READ of one control-table item (by name, from the servo's model), validated.

        ``Reply.value`` is the raw unsigned value: decode a signed item with
        ``model.field(name).decode(reply.value)``.
        """
        f = self.health[dxl_id].model.field(name)
        return self.read_block(dxl_id, f.address, f.size)

    def read_role(self, dxl_id: int, role: str) -> Reply:
        """:meth:`read` of the item playing ``role`` in the servo's model."""
        return self.read(dxl_id, self.health[dxl_id].model.item(role).name)

    def write_role(self, dxl_id: int, role: str, value: int) -> Reply:
        """:meth:`write` of the item playing ``role`` in the servo's model."""
        return self.write(dxl_id, self.health[dxl_id].model.item(role).name, value)

    def write(self, dxl_id: int, name: str, value: int) -> Reply:
        """WRITE of one control-table item, waiting for the status packet."""
        h = self.health[dxl_id]
        f = h.model.field(name)
        if not f.writable:
            raise DynamixelError(f"{h.model.name} item {name} is read-only")
        if f.min is not None and f.max is not None and not f.min <= int(value) <= f.max:
            raise DynamixelError(f"{h.model.name} {name} takes {f.min}..{f.max}, not {value}")
        return self.write_block(dxl_id, f.address, f.raw_of(int(value)).to_bytes(f.size, "little"))

    def write_block(self, dxl_id: int, address: int, data: bytes) -> Reply:
        """WRITE of ``data`` from ``address`` (whole items: the servo refuses a part of one),
        waiting for the status packet; a refusal comes back with ``invalid="error_status"``."""
        h = self.health[dxl_id]
        result, error = self._call(
            self._ph[h.model.protocol].writeTxRx,
            self._port,
            dxl_id,
            address,
            len(data),
            list(data),
            reply_delay_ms=self._delay_ms(dxl_id),
        )
        reply = self._reply(dxl_id, b"", result, error)
        if reply.comm is Comm.OK and self._instruction_error(h.model, error):
            reply = replace(reply, invalid="error_status")  # not done: range, angle limit, ...
        return reply

    def set_torque(self, enabled: bool, ids: Iterable[int] | None = None) -> dict[int, Reply]:
        """Torque Enable on (or off) for ``ids`` (default all); one WRITE each.

        Torque *on* this way makes each servo chase whatever Goal Position its RAM holds
        (left by an earlier run or another program): use :meth:`arm` to turn torque on.
        """
        ids = list(self.entries) if ids is None else list(ids)
        return {i: self.write_role(i, "torque_enable", int(bool(enabled))) for i in ids}

    def reboot(self, dxl_id: int) -> Reply:
        """Recover a servo from an alarm shutdown.

        Protocol 2.0: the REBOOT instruction (RAM back to defaults, Hardware Error Status
        cleared if the condition is gone; torque is off afterwards). Protocol 1.0 has no
        REBOOT: the AX-12A's alarm shutdown sets Torque Limit (34) to 0, so restore it from
        Max Torque (14), as the e-manual describes (items by role: ``torque_limit``,
        ``max_torque``).
        """
        h = self.health[dxl_id]
        if h.model.protocol == 2.0:
            result, error = self._call(
                self._ph[2.0].reboot, self._port, dxl_id, reply_delay_ms=self._delay_ms(dxl_id)
            )
            reply = self._reply(dxl_id, b"", result, error)
        else:
            if not (h.model.has_role("max_torque") and h.model.has_role("torque_limit")):
                return Reply(Comm.OK, invalid="error_status", flags=("no reboot on this model",))
            max_torque = self.read(dxl_id, h.model.item("max_torque").name)
            if not max_torque.ok:
                return max_torque
            reply = self.write(dxl_id, h.model.item("torque_limit").name, max_torque.value)
        if reply.ok:
            h.hardware_error = 0
            h.alarms_seen.clear()
            if h.model.protocol == 2.0:  # RAM back to defaults: the Indirect Address map too
                h.layout = direct_layout(h.model)
        return reply

    # ------------------------------------------------------------------ the control cycle
    def write_goals(self, ticks: Mapping[int, int]) -> None:
        """Goal positions, one ``GroupSyncWrite`` per protocol (and goal address)."""
        groups: dict[tuple[float, int, int], dict[int, int]] = {}
        for dxl_id, value in ticks.items():
            h = self.health[dxl_id]
            f = h.model.item("goal_position")
            if not f.min <= int(value) <= f.max:  # type: ignore[operator]
                raise DynamixelError(f"goal {value} for servo {dxl_id} is outside {f.min}..{f.max}")
            groups.setdefault((h.model.protocol, f.address, f.size), {})[dxl_id] = f.raw_of(
                int(value)
            )
        for key, values in groups.items():
            proto, address, size = key
            group = self._goal_writers.get(key)
            if group is None:
                group = sdk.GroupSyncWrite(self._require_port(), self._ph[proto], address, size)
                self._goal_writers[key] = group
            group.clearParam()
            for dxl_id, value in values.items():
                group.addParam(dxl_id, list(value.to_bytes(size, "little")))
            result = self._call(group.txPacket)
            if _comm(result) is not Comm.OK:
                raise DynamixelError(f"sync write on {self.device} failed: {_comm(result).value}")

    def read_feedback(self) -> dict[int, Feedback]:
        """Feedback of every servo that answered this cycle (stale ones only when probed).

        Only replies that pass validation (:meth:`_invalid`: length, instruction error, value
        ranges) give fresh feedback (``valid=True``, ``age_cycles=0``). A servo whose reply
        came back intact but was rejected is counted in ``invalid_replies`` and appears with
        its last valid feedback, ``valid=False`` and ``age_cycles`` the failed reads since
        (a servo never read validly is absent); a servo that did not answer is absent.
        """
        now = self._clock()
        self._cycle_starts.append(time.monotonic())
        out: dict[int, Feedback] = {}
        cycle: list[tuple[int, ServoModel, int | None, tuple[int, int]]] = []
        for dxl_id, h in self.health.items():
            if h.stale:
                if now >= h.next_probe:
                    h.next_probe = now + self.probe_interval_s
                    self._single_feedback(dxl_id, out)
                continue
            cycle.append((dxl_id, h.model, h.firmware_version, h.layout.block))
        key = tuple((i, m.name, fw, block) for i, m, fw, block in cycle)
        plan = self._plans.get(key)
        if plan is None:  # a new set of servos in the cycle (one went stale or came back)
            if len(self._plans) > 64:
                self._plans.clear()
            plan = self._plans[key] = plan_reads(cycle)
        for group in plan:
            if group.kind == READ:
                self._single_feedback(group.ids[0], out)
            elif group.kind == BULK_READ:
                self._bulk_read(group, out)
            elif group.kind == FAST_SYNC_READ:
                missed = self._group_read(_FastSyncRead, group.ids, group.start, group.length, out)
                if missed:  # not in the fast reply: a plain SYNC_READ of those, this cycle
                    self._group_read(_SyncRead, missed, group.start, group.length, out)
            else:
                self._group_read(_SyncRead, group.ids, group.start, group.length, out)
        return out

    def _group_read(
        self,
        kind: type[_SyncRead],
        ids: Sequence[int],
        start: int,
        length: int,
        out: dict[int, Feedback],
    ) -> list[int]:
        """One SYNC_READ (or Fast Sync Read) of ``ids``; the replies recorded.

        A Fast Sync Read returns the servos it did not get (not recorded: the caller reads
        them again); a SYNC_READ records every servo, answered or not, and returns [].
        """
        if len(ids) == 1 and kind is _SyncRead:
            self._single_feedback(ids[0], out)
            return []
        keep_missing = kind is _SyncRead
        group = kind(self._require_port(), self._ph[2.0], start, length)
        for dxl_id in ids:
            group.addParam(dxl_id)
        delay = sum(self._delay_ms(i) for i in ids)
        result = self._call(group.txPacket, reply_delay_ms=delay)
        if result == sdk.COMM_SUCCESS:
            self._call(group.rxPacket, reply_delay_ms=delay)
        missed = []
        for dxl_id in ids:
            r = group.results.get(
                dxl_id, result if result != sdk.COMM_SUCCESS else sdk.COMM_RX_TIMEOUT
            )
            if r != sdk.COMM_SUCCESS and not keep_missing:
                missed.append(dxl_id)
                continue
            reply = self._reply(
                dxl_id, group.data_dict.get(dxl_id, []), r, group.errors.get(dxl_id, 0)
            )
            self._record(dxl_id, reply, out)
        return missed

    def _bulk_read(self, group: ReadGroup, out: dict[int, Feedback]) -> None:
        """One Protocol 1.0 BULK_READ of the group's servos, each its own block."""
        bulk = _BulkReadP1(self._require_port(), self._ph[1.0])
        for dxl_id, (start, length) in zip(group.ids, group.blocks, strict=True):
            bulk.add(dxl_id, start, length)
        delay = sum(self._delay_ms(i) for i in group.ids)
        result = self._call(bulk.txPacket, reply_delay_ms=delay)
        if result == sdk.COMM_SUCCESS:
            self._call(bulk.rxPacket, reply_delay_ms=delay)
        for dxl_id in group.ids:
            r = bulk.results.get(
                dxl_id, result if result != sdk.COMM_SUCCESS else sdk.COMM_RX_TIMEOUT
            )
            reply = self._reply(dxl_id, bulk.data.get(dxl_id, b""), r, bulk.errors.get(dxl_id, 0))
            self._record(dxl_id, reply, out)

    @property
    def cycle_rate_hz(self) -> float | None:
        """Achieved control cycles a second: the reads of feedback over the last (up to) 50
        cycles, start to start (None before two cycles)."""
        t = self._cycle_starts
        if len(t) < 2 or t[-1] <= t[0]:
            return None
        return (len(t) - 1) / (t[-1] - t[0])

    def predicted_cycle_s(self, latency_ms: float | None = None) -> float:
        """What one cycle (goals written, feedback read) costs on this bus at best.

        Bytes on the line at the baud rate, the servos' return delays, and the USB adapter's
        latency timer once per transaction that waits for a reply
        (:func:`dynamixel_driver.latency.predicted_cycle_s`); ``latency_ms`` defaults to the
        timer read at :meth:`open` (0 where none was found).
        """
        lat = self.latency_timer_ms if latency_ms is None else latency_ms
        return predicted_cycle_s(
            [
                (h.model, h.return_delay_time, h.firmware_version, h.layout.block)
                for h in self.health.values()
                if not h.stale
            ],
            self.baud_rate,
            float(lat or 0.0),
        )

    def _single_feedback(self, dxl_id: int, out: dict[int, Feedback]) -> None:
        layout = self.health[dxl_id].layout
        data, result, error = self._raw_read(dxl_id, layout.start, layout.length)
        self._record(dxl_id, self._reply(dxl_id, data, result, error), out)

    def _failed(self, h: ServoHealth, why: str) -> None:
        h.last_failure = why
        h.recent.append(False)
        h.reads_since_valid += 1
        h.consecutive_failures += 1
        if h.consecutive_failures >= self.stale_after and not h.stale:
            h.stale = True
            h.next_probe = self._clock() + self.probe_interval_s

    def _record(self, dxl_id: int, reply: Reply, out: dict[int, Feedback]) -> None:
        """One feedback reply, read from the servo's layout (:attr:`ServoHealth.layout`):
        counted, validated, decoded. An indirect block whose check byte says the map is gone
        (a power loss or a reboot resets it) puts the servo back on its direct block; arming
        maps it again (:meth:`map_feedback`)."""
        h = self.health[dxl_id]
        layout = h.layout
        h.attempts += 1
        if reply.comm is not Comm.OK:
            h.timeouts += reply.comm is Comm.TIMEOUT
            h.corrupt += reply.comm is Comm.CORRUPT
            self._failed(h, reply.comm.value)
            return
        h.replies += 1
        h.flags = reply.flags
        if reply.flags:
            h.alarms_seen |= set(reply.flags) & ALARM_FLAGS
            h.status_errors += 1
        if h.model.protocol == 2.0 and not reply.error & P2_ALERT:
            h.hardware_error = 0
        reason = self._invalid(dxl_id, reply, layout.start, layout.length, layout.checks)
        if reason:  # intact, but not data: keep the last valid values, marked old
            h.invalid_replies[reason] += 1
            self._failed(h, reason)
            if layout.map_lost(reply.data):
                h.layout = direct_layout(h.model)
            if h.last_feedback is not None:
                out[dxl_id] = replace(h.last_feedback, valid=False, age_cycles=h.reads_since_valid)
            return
        h.recent.append(True)
        h.reads_since_valid = 0
        h.consecutive_failures = 0
        h.stale = False
        decode = self._decoders.get(dxl_id)
        if decode is None or decode.layout is not layout:
            decode = self._decoders[dxl_id] = FeedbackDecoder(layout, h.entry, h.model)
        pos, spd, load, volt, temp, rad, rad_s, effort, volt_v = decode(reply.data)
        fb = Feedback(
            dxl_id,
            h.entry.joint,
            time.monotonic_ns(),
            pos,
            spd,
            load,
            volt,
            temp,
            rad,
            rad_s,
            effort,
            volt_v,
            reply.flags,
        )
        h.last_feedback = fb
        out[dxl_id] = fb

    # ------------------------------------------------------------------ arming, supervision
    def arm(
        self,
        ids: Iterable[int] | None = None,
        moving_speed: Mapping[int, int] | None = None,
        *,
        tolerance_ticks: int = 2,
        attempts: int = 3,
        profile_acceleration: Mapping[int, int] | None = None,
        goal_current: Mapping[int, int] | None = None,
    ) -> dict[int, ArmResult]:
        """Torque on without a jump: per servo, goal = present position first, verified.

        For each servo, in order (each step a WRITE/READ with its status packet):

        1. WRITE the speed limit item (role ``speed_limit``: Moving Speed on the AX-12A and
           XL-320, Profile Velocity on the X series) from ``moving_speed`` (raw register
           value, e.g. :func:`~dynamixel_driver.units.moving_speed_from_rad_s`) where given
           and the model has the role, so the servo's own speed limit is in force before it
           can move; likewise Profile Acceleration (role ``profile_acceleration``) from
           ``profile_acceleration`` (raw, e.g.
           :func:`~dynamixel_driver.units.profile_acceleration_from_rad_s2`); and for the
           servos in ``goal_current`` (raw Goal Current, e.g.
           :func:`~dynamixel_driver.units.goal_current_from_fraction`): Operating Mode 5,
           Current-based Position Control (EEPROM: written only while Torque Enable reads 0,
           else the servo is not armed), then Goal Current: the torque it holds its goal with;
        2. READ Present Position, validated (length, no instruction error, 0..max tick);
        3. WRITE Goal Position = that present position;
        4. READ Goal Position .. Present Position in one block (validated): the goal must be
           what was written and the present position still within ``tolerance_ticks`` of it
           (a joint moved by hand or sagging while limp is read again, up to ``attempts``
           times);
        5. WRITE Torque Enable = 1, then READ it back;
        6. where the model has a Bus Watchdog and ``watchdog_ms`` > 0: WRITE it (its units).
           Before step 3 it is written 0, which clears a Bus Watchdog Error left by a driver
           that died (goal writes are refused until then, e-manual "Bus Watchdog(98)").

        A servo is armed (``ok``) only when every step succeeded; otherwise torque is not
        enabled by this call (step 5 not reached) or, if step 5's confirmation failed, the
        goal it would hold is its present position. ``reason`` says which step failed.
        Cost: 5-6 transactions a servo (2-6 ms a servo in all on the shared test machine,
        more under heavy load; ``make bench`` prints it); meant for start, torque-on
        requests and recovery, not for the control cycle.
        """
        ids = list(self.entries) if ids is None else list(ids)
        return {
            i: self._arm_one(
                i,
                (moving_speed or {}).get(i),
                tolerance_ticks,
                attempts,
                (profile_acceleration or {}).get(i),
                (goal_current or {}).get(i),
            )
            for i in ids
        }

    def _arm_one(
        self,
        dxl_id: int,
        speed: int | None,
        tolerance_ticks: int,
        attempts: int,
        acceleration: int | None = None,
        current: int | None = None,
    ) -> ArmResult:
        m = self.health[dxl_id].model
        self.map_feedback([dxl_id])  # after a power loss or a reboot the map is gone
        if speed is not None and m.has_role("speed_limit"):
            reply = self.write(dxl_id, m.item("speed_limit").name, int(speed))
            if not reply.ok:
                return ArmResult(False, f"moving speed not written ({reply.reason})", None)
        if acceleration is not None and m.has_role("profile_acceleration"):
            reply = self.write(dxl_id, m.item("profile_acceleration").name, int(acceleration))
            if not reply.ok:
                return ArmResult(False, f"profile acceleration not written ({reply.reason})", None)
        if current is not None:
            why = self._current_based_position(dxl_id, int(current))
            if why:
                return ArmResult(False, why, None)
        watchdog_f = m.item("watchdog") if m.has_role("watchdog") else None
        if watchdog_f is not None:
            reply = self.write(dxl_id, watchdog_f.name, 0)
            if not reply.ok:
                return ArmResult(False, f"bus watchdog not cleared ({reply.reason})", None)
        goal_f, present_f = m.item("goal_position"), m.item("present_position")
        start = min(goal_f.address, present_f.address)
        length = max(goal_f.end, present_f.end) - start
        present = self.read(dxl_id, present_f.name)
        if not present.ok:
            return ArmResult(False, f"present position unreadable ({present.reason})", None)
        target = present_f.decode(present.value)
        for _ in range(max(int(attempts), 1)):
            reply = self.write(dxl_id, goal_f.name, target)
            if not reply.ok:
                return ArmResult(False, f"goal {target} not written ({reply.reason})", target)
            back = self.read_block(dxl_id, start, length)
            if not back.ok:
                return ArmResult(False, f"goal not read back ({back.reason})", target)
            goal = goal_f.decode(
                int.from_bytes(back.data[goal_f.address - start : goal_f.end - start], "little")
            )
            now = present_f.decode(
                int.from_bytes(
                    back.data[present_f.address - start : present_f.end - start], "little"
                )
            )
            if goal != target:
                return ArmResult(False, f"goal read back {goal}, written {target}", target)
            if abs(now - target) <= tolerance_ticks:
                break
            target = now  # it moved while limp: follow it and verify again
        else:
            return ArmResult(False, f"position still moving ({now} vs goal {target})", target)
        torque_f = m.item("torque_enable")
        reply = self.write(dxl_id, torque_f.name, 1)
        if not reply.ok:
            return ArmResult(False, f"torque enable not confirmed ({reply.reason})", target)
        torque = self.read(dxl_id, torque_f.name)
        if not torque.ok or torque.value != 1:
            why = torque.reason if not torque.ok else f"reads {torque.value}"
            return ArmResult(False, f"torque enable not confirmed ({why})", target)
        if watchdog_f is not None and self.watchdog_ms > 0:
            units = self.watchdog_units(self.watchdog_ms)
            reply = self.write(dxl_id, watchdog_f.name, units)
            if not reply.ok:
                return ArmResult(
                    False, f"bus watchdog {units} not written ({reply.reason})", target
                )
        return ArmResult(True, "", target)

    def _current_based_position(self, dxl_id: int, current: int) -> str:
        """Operating Mode 5 (with torque off) and Goal Current; "" when done, else why not."""
        m = self.health[dxl_id].model
        if not (m.has_role("operating_mode") and m.has_role("goal_current")):
            return f"{m.name} has no current-based position mode (no Goal Current)"
        mode = self.read(dxl_id, m.item("operating_mode").name)
        if not mode.ok:
            return f"operating mode unreadable ({mode.reason})"
        if mode.value != CURRENT_BASED_POSITION_MODE:
            torque = self.read(dxl_id, m.item("torque_enable").name)
            if not torque.ok or torque.value != 0:
                why = torque.reason if not torque.ok else "Torque Enable reads 1"
                return f"operating mode not changed: it needs torque off ({why})"
            reply = self.write(dxl_id, m.item("operating_mode").name, CURRENT_BASED_POSITION_MODE)
            if not reply.ok:
                return f"operating mode 5 not written ({reply.reason})"
        reply = self.write(dxl_id, m.item("goal_current").name, current)
        if not reply.ok:
            return f"goal current {current} not written ({reply.reason})"
        return ""

    @staticmethod
    def watchdog_units(watchdog_ms: float) -> int:
        """Bus Watchdog value for ``watchdog_ms``: 20 ms units, rounded up, 1..127."""
        return min(max(math.ceil(float(watchdog_ms) / 20.0 - 1e-9), 1), 127)

    def read_status(self, ids: Iterable[int] | None = None) -> dict[int, ServoStatus]:
        """Torque Enable, alarms, temperature and voltage with their limits, per servo.

        One READ per servo of the block from Temperature Limit to Present Temperature (and
        Hardware Error Status on models that have it): 33 bytes on the AX-12A (address
        11-43), 39 on the XL-320 (12-50), validated like feedback. On the line that is
        8 + 6 + 33 = 47 bytes (0.47 ms at 1 Mbps) for an AX-12A and 14 + 11 + 39 = 64 bytes
        (0.64 ms) for an XL-320, plus the servo's return delay and the Python of one SDK
        transaction: 1-7 ms a servo in all on the shared test machine, depending on its
        load (``make bench`` prints it, also in control cycles). Call it at a low rate, a
        few servos at a time (round robin), not every control cycle. Alarms come from the
        status error byte (Protocol 1.0) and Hardware Error Status (Protocol 2.0); limits are
        read each time (EEPROM, so they may have been changed by another tool).
        """
        ids = list(self.entries) if ids is None else list(ids)
        out = {}
        for dxl_id in ids:
            status = self._status_one(dxl_id)
            self.health[dxl_id].last_status = status
            out[dxl_id] = status
        return out

    def _status_one(self, dxl_id: int) -> ServoStatus:
        m = self.health[dxl_id].model
        roles = [
            "temperature_limit",
            "min_voltage_limit",
            "max_voltage_limit",
            "torque_enable",
            "present_voltage",
            "present_temperature",
        ]
        roles += [r for r in ("torque_limit", "hardware_error", "watchdog") if m.has_role(r)]
        fs = {r: m.item(r) for r in roles}
        start = min(f.address for f in fs.values())
        length = max(f.end for f in fs.values()) - start
        reply = self.read_block(dxl_id, start, length)
        if not reply.ok:
            return ServoStatus(None, (), None, None, None, None, None, reply.reason)
        v = {
            r: f.decode(int.from_bytes(reply.data[f.address - start : f.end - start], "little"))
            for r, f in fs.items()
        }
        alarms = set(reply.flags) & ALARM_FLAGS
        if "hardware_error" in v:
            alarms |= set(decode_hardware_error(m.hardware_error_bits, v["hardware_error"]))
        return ServoStatus(
            torque_enabled=bool(v["torque_enable"]),
            alarms=tuple(sorted(alarms)),
            temperature_c=float(v["present_temperature"]),
            temperature_limit_c=float(v["temperature_limit"]),
            voltage_v=volts(v["present_voltage"], m),
            voltage_range_v=(
                volts(v["min_voltage_limit"], m),
                volts(v["max_voltage_limit"], m),
            ),
            torque_limit=v.get("torque_limit"),
            watchdog_tripped=v.get("watchdog") == -1,
        )
