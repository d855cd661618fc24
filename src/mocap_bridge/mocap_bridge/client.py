"""NatNet reception: sockets, the connect handshake, model definitions, frames, reconnection.

A :class:`NatNetReceiver` owns one background thread that waits on its sockets with
``select`` and hands every decoded frame to a callback, immediately (no polling period adds to
the latency). It sends ``NAT_CONNECT`` until the server answers ``NAT_SERVERINFO``, then asks
for the model definitions (rigid-body names), and in unicast sends ``NAT_KEEPALIVE`` every
second, as Motive expects of unicast clients. If no packet comes from the server for
``server_timeout_s`` it reports the server lost and starts the handshake again, so a restarted
Motive is picked up by itself.

Transport (Motive's Data Streaming settings, "Transmission Type"):

* multicast: frames go to ``multicast_group:data_port``; the data socket joins the group on
  ``local_address`` (the interface that faces Motive; 127.0.0.1 on this machine);
* unicast: the server sends frames to the address the client's commands came from, i.e. the
  command socket, which therefore receives both replies and frames.

Authenticated source. Every datagram's sender is checked before a byte of it is parsed:

* command replies (server info, model definitions, responses) are accepted only on the command
  socket and only from ``(server_address, command_port)``, where our requests went;
* frames of data are accepted from the senders in ``allowed_senders`` (``"a.b.c.d"``: any port,
  ``"a.b.c.d:port"``: that port); empty (the default) means the server's address on the
  multicast data socket (Motive sends multicast from an ephemeral port) and
  ``(server_address, command_port)`` on the command socket (unicast frames);
* everything else is dropped unparsed and counted per sender in
  :attr:`ReceiverStats.rejected_senders` (shown in ``/diagnostics``). Non-frame messages on the
  data socket are dropped too (``unexpected_on_data``): model definitions are re-requested on
  the command channel when a frame says the tracked models changed.

UDP has no authentication: a host that can forge the server's source address and port is not
kept out by this; anything else on the network (or another program on this machine) is.

Bad input (truncated packets, wrong message ids, lengths that lie, unknown versions, garbage)
is counted in :class:`ReceiverStats` and never stops the thread; a frame whose timestamps the
clock estimate rejects (:mod:`mocap_bridge.timing`) is counted and not delivered.
"""

from __future__ import annotations

import contextlib
import logging
import select
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from .errors import NatNetError
from .frames import MocapFrame, parse_frame
from .models import RigidBodyDescription, parse_model_definitions
from .protocol import (
    NAT_DISCONNECT,
    NAT_FRAMEOFDATA,
    NAT_KEEPALIVE,
    NAT_MESSAGESTRING,
    NAT_MODELDEF,
    NAT_REQUEST_MODELDEF,
    NAT_RESPONSE,
    NAT_SERVERINFO,
    NAT_UNRECOGNIZED_REQUEST,
    ServerInfo,
    check_version,
    connect_request,
    encode_packet,
    split_packet,
)
from .timing import CaptureClock, ClockConfig

__all__ = ["FrameEvent", "NatNetReceiver", "ReceiverConfig", "ReceiverStats", "parse_senders"]

_log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ReceiverConfig:
    """Where and how to listen. Defaults are Motive's defaults, on loopback."""

    server_address: str = "127.0.0.1"
    local_address: str = "127.0.0.1"
    multicast: bool = True
    multicast_group: str = "239.255.42.99"
    command_port: int = 1510
    data_port: int = 1511
    server_timeout_s: float = 2.0
    retry_period_s: float = 1.0
    keepalive_period_s: float = 1.0
    receive_buffer_bytes: int = 1 << 20
    allowed_senders: tuple[str, ...] = ()
    clock: ClockConfig = field(default_factory=ClockConfig)


@dataclass(frozen=True)
class FrameEvent:
    """A decoded frame with its times.

    Attributes
    ----------
    frame : MocapFrame
    arrival_ns : int
        Local (ROS) clock at packet arrival.
    arrival_perf_ns : int
        ``time.perf_counter_ns()`` at packet arrival (for latency measurements).
    capture_ns : int
        Estimated mid-exposure time on the local clock (see :mod:`mocap_bridge.timing`).
    names : dict of int to str
        Rigid-body id to name, from the latest model definitions.
    """

    frame: MocapFrame
    arrival_ns: int
    arrival_perf_ns: int
    capture_ns: int
    names: dict[int, str]


@dataclass
class ReceiverStats:
    """Counters since start (read from any thread; written by the receiver thread)."""

    packets: int = 0
    frames: int = 0
    malformed: int = 0
    frames_before_handshake: int = 0
    model_definitions: int = 0
    reconnects: int = 0
    callback_errors: int = 0
    last_error: str = ""
    system_latency_ns: int = 0
    errors: list[str] = field(default_factory=list)
    rejected_packets: int = 0
    rejected_senders: dict[str, int] = field(default_factory=dict)
    unexpected_on_data: int = 0
    bad_timestamps: int = 0
    frames_at_start: int = 0
    clock_steps: int = 0


#: Distinct rejected senders counted one by one; the rest are summed under "other".
MAX_REJECTED_SENDERS = 16


def parse_senders(
    entries: tuple[str, ...] | list[str],
) -> tuple[frozenset[str], frozenset[tuple[str, int]]]:
    """``(addresses, (address, port) pairs)`` of an allow-list; NatNetError on a bad entry.

    Host names are resolved once, here.
    """
    hosts: set[str] = set()
    pairs: set[tuple[str, int]] = set()
    for entry in entries:
        text = entry.strip()
        host, sep, port = text.rpartition(":") if ":" in text else (text, "", "")
        try:
            ip = socket.gethostbyname(host)
            if sep:
                number = int(port)
                if not 0 < number < 65536:
                    raise ValueError(port)
                pairs.add((ip, number))
            else:
                hosts.add(ip)
        except (OSError, ValueError) as exc:
            raise NatNetError(
                f"allowed_senders entry {entry!r} is not 'address' or 'address:port': {exc}"
            ) from exc
    return frozenset(hosts), frozenset(pairs)


class NatNetReceiver:
    """Receives NatNet from a Motive server (or the emulator) and calls back per frame.

    Parameters
    ----------
    config : ReceiverConfig
    on_frame : callable(FrameEvent)
        Called from the receiver thread for every good frame.
    clock_ns : callable() -> int
        The local clock the stamps are expressed on (the node passes its ROS clock).
    on_status : callable(bool, str), optional
        Called when the connection is made or lost, with a sentence saying so.
    on_models : callable(tuple of RigidBodyDescription), optional
        Called when model definitions arrive.
    """

    def __init__(
        self,
        config: ReceiverConfig,
        on_frame: Callable[[FrameEvent], None],
        *,
        clock_ns: Callable[[], int] = time.time_ns,
        on_status: Callable[[bool, str], None] | None = None,
        on_models: Callable[[tuple[RigidBodyDescription, ...]], None] | None = None,
        on_warning: Callable[[str], None] | None = None,
    ) -> None:
        self.config = config
        self.on_frame = on_frame
        self.clock_ns = clock_ns
        self.on_status = on_status
        self.on_models = on_models
        self.on_warning = on_warning
        self.stats = ReceiverStats()
        self.server_info: ServerInfo | None = None
        self.bodies: dict[int, RigidBodyDescription] = {}
        self._names: dict[int, str] = {}
        self._clock = CaptureClock(0, config=config.clock)
        try:
            self._server_ip = socket.gethostbyname(config.server_address)
        except OSError as exc:
            raise NatNetError(
                f"server_address {config.server_address!r} does not resolve: {exc}"
            ) from exc
        self._allowed_hosts, self._allowed_pairs = parse_senders(config.allowed_senders)
        self._version: tuple[int, int] | None = None
        self._cmd: socket.socket | None = None
        self._data: socket.socket | None = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._last_server_packet = 0.0
        self._next_connect = 0.0
        self._next_keepalive = 0.0
        self._next_models = 0.0
        self._models_wanted = False

    # -- life cycle ------------------------------------------------------------------------
    @property
    def connected(self) -> bool:
        """True between a server info and the server timeout."""
        return self._version is not None

    def start(self) -> None:
        """Open the sockets and start the receiver thread (NatNetError if a socket fails)."""
        if self._thread is not None:
            return
        self._open_sockets()
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="natnet-receiver", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop the thread, tell a unicast server we leave, close the sockets."""
        thread, self._thread = self._thread, None
        if thread is not None:
            self._stop.set()
            thread.join(timeout=5.0)
        if self._cmd is not None and self._version is not None and not self.config.multicast:
            with contextlib.suppress(OSError):
                self._send(encode_packet(NAT_DISCONNECT))
        for sock in (self._cmd, self._data):
            if sock is not None:
                sock.close()
        self._cmd = self._data = None
        self._version = None

    def __enter__(self) -> NatNetReceiver:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _open_sockets(self) -> None:
        cfg = self.config
        try:
            cmd = socket.socket(socket.AF_INET, socket.SOCK_DGRAM, socket.IPPROTO_UDP)
            cmd.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, cfg.receive_buffer_bytes)
            cmd.bind((cfg.local_address, 0))
            self._cmd = cmd
            if cfg.multicast:
                data = socket.socket(socket.AF_INET, socket.SOCK_DGRAM, socket.IPPROTO_UDP)
                data.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
                data.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, cfg.receive_buffer_bytes)
                # bound to the group address: only this group's datagrams reach the socket
                data.bind((cfg.multicast_group, cfg.data_port))
                data.setsockopt(
                    socket.IPPROTO_IP,
                    socket.IP_ADD_MEMBERSHIP,
                    socket.inet_aton(cfg.multicast_group) + socket.inet_aton(cfg.local_address),
                )
                self._data = data
        except OSError as exc:
            for sock in (self._cmd, self._data):
                if sock is not None:
                    sock.close()
            self._cmd = self._data = None
            raise NatNetError(
                f"cannot open NatNet sockets on {cfg.local_address} "
                f"({'multicast ' + cfg.multicast_group if cfg.multicast else 'unicast'}, "
                f"data port {cfg.data_port}): {exc}; check local_address is this machine's "
                "interface towards Motive"
            ) from exc

    # -- thread ----------------------------------------------------------------------------
    def _send(self, packet: bytes) -> None:
        assert self._cmd is not None
        self._cmd.sendto(packet, (self.config.server_address, self.config.command_port))

    def _run(self) -> None:
        socks = [s for s in (self._cmd, self._data) if s is not None]
        while not self._stop.is_set():
            try:
                self._timers(time.monotonic())
                ready, _, _ = select.select(socks, [], [], 0.05)
            except (OSError, ValueError) as exc:  # socket closed under us, or a send failed
                self.stats.last_error = f"socket error: {exc}"
                if self._stop.wait(0.05):
                    break
                continue
            for sock in ready:
                try:
                    data, sender = sock.recvfrom(65536)
                except OSError:
                    continue
                perf = time.perf_counter_ns()
                channel = "data" if sock is self._data else "command"
                self.process_packet(data, self.clock_ns(), perf, sender=sender, channel=channel)

    def _timers(self, now: float) -> None:
        cfg = self.config
        if self._version is None:
            if now >= self._next_connect:
                self._next_connect = now + cfg.retry_period_s
                self._send(connect_request())
            return
        if now - self._last_server_packet > cfg.server_timeout_s:
            self._version = None
            self.stats.reconnects += 1
            self._next_connect = now
            self._status(
                False,
                f"no packet from the NatNet server {cfg.server_address}:{cfg.command_port} for "
                f"{cfg.server_timeout_s:g} s: Motive stopped streaming; reconnecting",
            )
            return
        if not cfg.multicast and now >= self._next_keepalive:
            self._next_keepalive = now + cfg.keepalive_period_s
            self._send(encode_packet(NAT_KEEPALIVE))
        if self._models_wanted and now >= self._next_models:
            self._next_models = now + cfg.retry_period_s
            self._send(encode_packet(NAT_REQUEST_MODELDEF))

    def _status(self, connected: bool, text: str) -> None:
        if self.on_status is not None:
            try:
                self.on_status(connected, text)
            except Exception:  # a broken status callback must not stop reception
                _log.exception("status callback failed")

    def _warn(self, text: str) -> None:
        if self.on_warning is None:
            _log.warning(text)
            return
        try:
            self.on_warning(text)
        except Exception:
            _log.exception("warning callback failed")

    @property
    def clock(self) -> CaptureClock:
        """The server-to-local clock offset estimate (read-only use)."""
        return self._clock

    def _malformed(self, text: str) -> None:
        self.stats.malformed += 1
        self.stats.last_error = text
        if len(self.stats.errors) < 20:
            self.stats.errors.append(text)

    # -- packets ---------------------------------------------------------------------------
    def request_models(self) -> None:
        """Ask for model definitions again (rate-limited to one request per retry period)."""
        self._models_wanted = True

    def _reject(self, sender: tuple[str, int]) -> None:
        stats = self.stats
        stats.rejected_packets += 1
        key = f"{sender[0]}:{sender[1]}"
        senders = stats.rejected_senders
        if key not in senders and len(senders) >= MAX_REJECTED_SENDERS:
            key = "other"
        senders[key] = senders.get(key, 0) + 1

    def _frame_sender_ok(self, sender: tuple[str, int], channel: str) -> bool:
        if self._allowed_hosts or self._allowed_pairs:
            return sender[0] in self._allowed_hosts or sender in self._allowed_pairs
        if channel == "data":
            return sender[0] == self._server_ip
        return sender == (self._server_ip, self.config.command_port)

    def process_packet(
        self,
        data: bytes,
        arrival_ns: int,
        arrival_perf_ns: int,
        *,
        sender: tuple[str, int] | None = None,
        channel: str = "command",
    ) -> None:
        """Handle one received datagram (public so benchmarks and tests can inject packets).

        ``sender`` is the datagram's source ``(address, port)``; None (injected by a test or a
        benchmark, not received) skips the sender check. ``channel``: ``"command"`` or
        ``"data"``, the socket it came on.
        """
        self.stats.packets += 1
        if sender is not None:
            command_peer = sender == (self._server_ip, self.config.command_port)
            if len(data) >= 2 and data[0] | (data[1] << 8) == NAT_FRAMEOFDATA:
                if not self._frame_sender_ok(sender, channel):
                    self._reject(sender)
                    return
            elif channel == "data":
                if sender[0] == self._server_ip or self._frame_sender_ok(sender, channel):
                    self.stats.unexpected_on_data += 1
                else:
                    self._reject(sender)
                return
            elif not command_peer:
                self._reject(sender)
                return
        try:
            message_id, payload = split_packet(data)
        except NatNetError as exc:
            self._malformed(str(exc))
            return
        if message_id == NAT_FRAMEOFDATA:
            version = self._version
            if version is None:
                self.stats.frames_before_handshake += 1
                return
            try:
                frame = parse_frame(payload, version)
            except NatNetError as exc:
                self._malformed(str(exc))
                return
            self._last_server_packet = time.monotonic()
            self.stats.frames += 1
            clock = self._clock
            steps = clock.steps
            capture = clock.capture_time_ns(
                arrival_ns, frame.stamp_camera_mid_exposure, frame.stamp_transmit
            )
            if clock.steps != steps:
                self.stats.clock_steps = clock.steps
                self._warn(
                    f"server clock offset stepped by {clock.last_step_ns / 1e9:+.6f} s "
                    f"({clock.config.step_frames} consistent frames); stamps follow the new offset"
                )
            if capture is None:
                if clock.offset_ns is None:  # still establishing the offset
                    self.stats.frames_at_start += 1
                else:
                    self.stats.bad_timestamps += 1
                    self.stats.last_error = f"frame {frame.frame_number}: {clock.last_rejection}"
                return
            self.stats.system_latency_ns = clock.system_latency_ns(
                frame.stamp_camera_mid_exposure, frame.stamp_transmit
            )
            names = self._names
            if frame.tracked_models_changed or any(b.id not in names for b in frame.rigid_bodies):
                self._models_wanted = True
            try:
                self.on_frame(FrameEvent(frame, arrival_ns, arrival_perf_ns, capture, names))
            except Exception as exc:  # never let a callback kill reception
                self.stats.callback_errors += 1
                self.stats.last_error = f"frame callback failed: {exc!r}"
                _log.exception("frame callback failed")
        elif message_id == NAT_SERVERINFO:
            try:
                info = ServerInfo.decode(payload)
                version = check_version(info.version)
            except NatNetError as exc:
                self._malformed(str(exc))
                return
            was = self._version
            self.server_info = info
            if was is None or info.clock_frequency_hz != self._clock.frequency_hz:
                self._clock.reset(info.clock_frequency_hz)
            self._version = version
            self._last_server_packet = time.monotonic()
            self._models_wanted = True
            self._next_models = 0.0
            self._next_keepalive = 0.0
            if was is None:
                self._status(
                    True,
                    f"connected to {info.application_name} "
                    f"{'.'.join(map(str, info.application_version))}, NatNet "
                    f"{version[0]}.{version[1]}",
                )
        elif message_id == NAT_MODELDEF:
            if self._version is None:
                return
            try:
                bodies = parse_model_definitions(payload, self._version)
            except NatNetError as exc:
                self._malformed(str(exc))
                return
            self._last_server_packet = time.monotonic()
            self.bodies = {b.id: b for b in bodies}
            self._names = {b.id: b.name for b in bodies}
            self._models_wanted = False
            self.stats.model_definitions += 1
            if self.on_models is not None:
                try:
                    self.on_models(bodies)
                except Exception:
                    _log.exception("models callback failed")
        elif message_id in (NAT_RESPONSE, NAT_MESSAGESTRING, NAT_UNRECOGNIZED_REQUEST):
            self._last_server_packet = time.monotonic()
        else:
            self._malformed(f"unexpected NatNet message id {message_id}")
