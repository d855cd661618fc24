"""Issue 10 at the bus (items 1 and 2): validated feedback, arming without a lurch, status.

On the wire-level emulator, whose faults are checked through ROBOTIS dynamixel_sdk in
test_emulator_sdk.py. Motion is measured twice, independently: a thread sampling the
emulator's present positions (``present_positions()``, about 1 kHz), and each emulated
servo's position envelope, which the emulator widens at every 2 ms motion step. The bus
runs with ``packet_timeout_ms=200`` instead of the production 4 ms because these VMs stall
for tens of ms (root conftest.py, ``patient_sdk``); the answers checked do not depend on it.
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Callable, Iterator

import pytest

from articulated_description import load_servo_map
from dynamixel_driver import DynamixelBus, ServoBusEmulator
from dynamixel_driver import protocol as P  # noqa: N812
from dynamixel_driver.diagnostics import STALE, WARN, servo_diagnostic

QUAD = load_servo_map("quadruped")
AX, XL, XL_MID = 1, 3, 5  # an AX-12A (READ), the first XL-320 and one inside the sync read


@pytest.fixture
def bus(quadruped_bus: ServoBusEmulator) -> Iterator[DynamixelBus]:
    b = DynamixelBus(quadruped_bus.port_name, 1_000_000, QUAD.servos, packet_timeout_ms=200)
    b.open()
    yield b
    b.close()


def wait_for(condition: Callable[[], bool], timeout: float = 10.0) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError("condition not met in time")
        time.sleep(0.005)


def goal_writes(em: ServoBusEmulator, dxl_id: int) -> list[int]:
    """Every Goal Position value the emulator received for ``dxl_id`` (WRITE, SYNC_WRITE)."""
    model = em.servo(dxl_id).model
    f = model.field("goal_position")
    out = []
    for pkt in list(em.rx_log):
        if pkt.protocol != model.protocol or not pkt.valid:
            continue
        prm = pkt.params
        if pkt.instruction == P.INST_WRITE and pkt.id == dxl_id:
            address, data = (
                (prm[0], prm[1:]) if pkt.protocol == 1.0 else (prm[0] | prm[1] << 8, prm[2:])
            )
            if address <= f.address and f.end <= address + len(data):
                out.append(int.from_bytes(data[f.address - address : f.end - address], "little"))
        elif pkt.instruction == P.INST_SYNC_WRITE:
            if pkt.protocol == 1.0:
                address, length, body = prm[0], prm[1], prm[2:]
            else:
                address, length, body = prm[0] | prm[1] << 8, prm[2] | prm[3] << 8, prm[4:]
            for k in range(0, len(body) - length, length + 1):
                if body[k] == dxl_id and address <= f.address and f.end <= address + length:
                    d = body[k + 1 + f.address - address : k + 1 + f.end - address]
                    out.append(int.from_bytes(d, "little"))
    return out


FAULTS = {
    "length": lambda s: setattr(s, "short_replies", 0),
    "length_one_byte": lambda s: setattr(s, "short_replies", 1),
    "error_status": lambda s: setattr(s, "error_status", 0x08 if s.model.protocol == 1.0 else 0x01),
    "out_of_range": lambda s: setattr(s, "out_of_range_position", 0xFFFF),
}


@pytest.mark.parametrize("fault", sorted(FAULTS))
def test_rejected_replies_are_counted_and_never_become_goals(
    fault: str, bus: DynamixelBus, quadruped_bus: ServoBusEmulator
) -> None:
    reason = fault.split("_one")[0]
    quadruped_bus.motion_model = False
    for i in (AX, XL, XL_MID):
        quadruped_bus.servo(i).present_position_ticks = 600
    fb = bus.read_feedback()
    assert all(fb[i].valid and fb[i].position_ticks == 600 for i in (AX, XL, XL_MID))
    for i in (AX, XL, XL_MID):
        FAULTS[fault](quadruped_bus.servo(i))
        quadruped_bus.servo(i).present_position_ticks = 650  # what a good reply would say
    for cycle in (1, 2):
        fb = bus.read_feedback()
        for i in (AX, XL, XL_MID):
            assert not fb[i].valid and fb[i].age_cycles == cycle, (i, fb[i])
            assert fb[i].position_ticks == 600  # the last good value, kept
            assert bus.health[i].invalid_replies[reason] == cycle
        assert all(fb[i].valid for i in fb if i not in (AX, XL, XL_MID))  # the others unharmed
        # a node holding "where the servos are" writes only what came from valid replies
        bus.write_goals({i: f.position_ticks for i, f in fb.items()})
    diag = servo_diagnostic(bus.health[XL_MID])
    assert diag.level == WARN and f"{reason} 2" in diag.message
    assert (f"invalid_{reason}", "2") in diag.values
    for i in (AX, XL, XL_MID):
        r = bus.arm([i])[i]
        assert not r.ok and r.reason.startswith(f"present position unreadable ({reason}")
        assert not quadruped_bus.servo(i).torque_enabled
        assert set(goal_writes(quadruped_bus, i)) == {600}, i  # no rejected value, ever
        assert quadruped_bus.servo(i).goal_position_ticks == 600
    for i in (AX, XL, XL_MID):
        quadruped_bus.servo(i).clear_faults()
    fb = bus.read_feedback()
    assert all(fb[i].valid and fb[i].position_ticks == 650 for i in (AX, XL, XL_MID))


def test_a_servo_never_read_validly_is_absent(
    bus: DynamixelBus, quadruped_bus: ServoBusEmulator
) -> None:
    quadruped_bus.servo(2).out_of_range_position = 0xFFFF
    quadruped_bus.servo(7).short_replies = 3
    fb = bus.read_feedback()
    assert 2 not in fb and 7 not in fb and len(fb) == 8
    assert bus.health[2].invalid_replies["out_of_range"] == 1
    assert bus.health[7].invalid_replies["length"] == 1
    for _ in range(2):  # stale_after = 3: no usable reply is like no reply
        bus.read_feedback()
    assert bus.health[7].stale and bus.health[2].stale
    diag = servo_diagnostic(bus.health[7])
    assert diag.level == STALE and diag.message.endswith("(last: length)")


class Sampler:
    """Samples ``present_positions()`` in a thread (about 1 kHz) and keeps the extremes.

    The rate it reached is printed (``pytest -s``), not asserted (no timed tests); the
    emulator's envelope is the measure that cannot miss a motion step.
    """

    def __init__(self, em: ServoBusEmulator) -> None:
        self.em = em
        self.start = em.present_positions()
        self.lo, self.hi = dict(self.start), dict(self.start)
        self.samples = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        while not self._stop.is_set():
            for i, p in self.em.present_positions().items():
                self.lo[i], self.hi[i] = min(self.lo[i], p), max(self.hi[i], p)
            self.samples += 1
            time.sleep(0.0005)

    def __enter__(self) -> Sampler:
        # the bus, the emulator and this thread share one interpreter: hand the interpreter
        # lock over every 0.2 ms instead of 5 ms, or the sampler waits for the bus's Python
        self._switch = sys.getswitchinterval()
        sys.setswitchinterval(0.0002)
        self._t0 = time.perf_counter()
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join()
        sys.setswitchinterval(self._switch)
        self.rate_hz = self.samples / (time.perf_counter() - self._t0)

    def excursion(self, i: int) -> int:
        return max(self.hi[i] - self.start[i], self.start[i] - self.lo[i])


def _stale_goals(em: ServoBusEmulator) -> dict[int, int]:
    """Servos resting off-centre, each with a Goal Position 300 ticks away left in RAM."""
    start = {}
    for s in em.servos:
        s.present_position_ticks = 450 + 7 * s.id
        s.goal_position_ticks = s.present_position_ticks + 300  # torque off: not chased
        s.position_envelope(reset=True)
        start[s.id] = s.present_position_ticks
    return start


def test_arm_with_a_stale_goal_in_ram_does_not_move(
    bus: DynamixelBus, quadruped_bus: ServoBusEmulator
) -> None:
    start = _stale_goals(quadruped_bus)
    with Sampler(quadruped_bus) as sampler:
        results = bus.arm(moving_speed={i: 100 for i in start})
        time.sleep(0.2)  # let any chase of the stale goal show (100 motion steps)
    assert all(r.ok for r in results.values()), results
    for s in quadruped_bus.servos:
        lo, hi = s.position_envelope()
        assert hi - lo <= 1.0, (s.id, lo, hi)  # one tick; the emulator has no noise
        assert sampler.excursion(s.id) <= 1, (s.id, sampler.lo[s.id], sampler.hi[s.id])
        assert s.torque_enabled and s.goal_position_ticks == start[s.id]
        assert results[s.id].position_ticks == start[s.id]
        assert s.get("moving_speed") == 100
    print(f"arm(): sampler {sampler.samples} samples at {sampler.rate_hz:.0f} Hz")
    assert sampler.samples > 50, f"sampler ran at {sampler.rate_hz:.0f} Hz"


def test_torque_on_first_does_lurch(bus: DynamixelBus, quadruped_bus: ServoBusEmulator) -> None:
    """The naive order (the node's before issue 10): the same measurement sees the jump."""
    _stale_goals(quadruped_bus)
    with Sampler(quadruped_bus) as sampler:
        assert all(r.ok for r in bus.set_torque(True).values())
        fb = bus.read_feedback()
        bus.write_goals({i: f.position_ticks for i, f in fb.items()})
        time.sleep(0.2)
    widths = {
        s.id: s.position_envelope()[1] - s.position_envelope()[0] for s in quadruped_bus.servos
    }
    print("torque-on-first envelope widths (ticks):", widths, f"sampler {sampler.rate_hz:.0f} Hz")
    assert max(widths.values()) > 3, widths
    assert max(sampler.excursion(i) for i in widths) > 3


def test_arm_moves_with_a_joint_that_sags_while_limp(
    bus: DynamixelBus, quadruped_bus: ServoBusEmulator
) -> None:
    """Between reading present and the read-back, the joint moved: the goal follows it."""
    quadruped_bus.motion_model = False
    s = quadruped_bus.servo(XL)
    writes = []
    original = bus.write

    def write_and_sag(dxl_id: int, name: str, value: int):
        reply = original(dxl_id, name, value)
        if name == "goal_position" and not writes:
            s.present_position_ticks = value + 20  # carried by hand, or gravity
        writes.append((name, value))
        return reply

    bus.write = write_and_sag  # type: ignore[method-assign]
    r = bus.arm([XL])[XL]
    assert r.ok and r.position_ticks == 532 and s.goal_position_ticks == 532
    assert writes == [("goal_position", 512), ("goal_position", 532), ("torque_enable", 1)]


def test_arm_refuses_a_servo_it_cannot_read(
    bus: DynamixelBus, quadruped_bus: ServoBusEmulator
) -> None:
    quadruped_bus.servo(2).responsive = False
    quadruped_bus.servo(4).error_status = 0x01
    quadruped_bus.servo(6).short_replies = 1
    quadruped_bus.servo(8).out_of_range_position = 0xFFFF
    results = bus.arm()
    assert results[2].reason == "present position unreadable (timeout)"
    assert results[4].reason == "present position unreadable (error_status (result_fail))"
    assert results[6].reason == "present position unreadable (length)"
    assert results[8].reason == "present position unreadable (out_of_range)"
    for i in (2, 4, 6, 8):
        assert not results[i].ok and results[i].position_ticks is None
        assert not quadruped_bus.servo(i).torque_enabled and goal_writes(quadruped_bus, i) == []
    assert all(results[i].ok for i in (1, 3, 5, 7, 9, 10))
    quadruped_bus.servo(3).set("cw_angle_limit", 600)  # present 512 is outside: goal refused
    r = bus.arm([3])[3]
    assert not r.ok and r.reason == "goal 512 not written (error_status (data_limit))"


def test_read_status_sees_a_brownout(bus: DynamixelBus, quadruped_bus: ServoBusEmulator) -> None:
    assert all(r.ok for r in bus.arm().values())
    status = bus.read_status()
    assert all(st.torque_enabled and st.condition_present == () for st in status.values())
    quadruped_bus.brownout(2.5)  # outlasts the two 200 ms timeouts below, with stalls
    during = bus.read_status([AX, XL])
    assert all(st.torque_enabled is None and st.reason == "timeout" for st in during.values())
    assert during[XL].condition_present == ("status unreadable (timeout)",)
    wait_for(lambda: not quadruped_bus.browned_out)
    after = bus.read_status()
    assert all(st.torque_enabled is False for st in after.values()), after  # lost, not told
    assert all(st.condition_present == () for st in after.values())
    assert bus.health[XL].last_status == after[XL]
    assert all(r.ok for r in bus.arm().values())  # re-armed where they are
    assert all(st.torque_enabled for st in bus.read_status().values())


def test_condition_present_with_a_hot_servo(
    bus: DynamixelBus, quadruped_bus: ServoBusEmulator
) -> None:
    quadruped_bus.servo(6).temperature_c = 75  # XL-320 Temperature Limit 65
    quadruped_bus.servo(AX).voltage_v = 5.5  # AX-12A Min Voltage Limit 6.0 V
    quadruped_bus.servo(2).inject("overload")  # AX-12A alarm shutdown
    quadruped_bus.servo(4).inject("overheating")
    status = bus.read_status()
    assert status[6].condition_present == ("temperature 75 C over its limit 65 C",)
    assert status[6].temperature_limit_c == 65.0 and status[6].alarms == ()
    assert status[AX].condition_present == ("voltage 5.5 V outside 6.0..14.0 V",)
    assert status[2].alarms == ("overload",) and status[2].torque_limit == 0
    assert status[2].condition_present == ()  # an overload is not still present once read
    assert status[4].alarms == ("overheating",)
    assert status[4].condition_present == ("temperature 66 C over its limit 65 C",)
    assert status[3].condition_present == () and status[3].voltage_range_v == (6.0, 9.0)
    for i in (6, AX, 2, 4):
        quadruped_bus.servo(i).clear_faults()
    assert all(st.condition_present == () for st in bus.read_status().values())


def test_on_the_production_timeout(quadruped_bus: ServoBusEmulator) -> None:
    """packet_timeout_ms at its production value (4 ms, the default): on these VMs a stall can
    turn any reply into a timeout, so each step is asked again until it got an answer; what
    is checked is that an interrupted arm() never moves a servo and a short reply is still
    rejected, whatever the timing."""
    b = DynamixelBus(quadruped_bus.port_name, 1_000_000, QUAD.servos)
    assert b.packet_timeout_ms == 4.0
    b.open()
    try:
        _stale_goals(quadruped_bus)
        pending = set(b.entries)
        for _ in range(20):
            results = b.arm(sorted(pending))
            pending = {i for i, r in results.items() if not r.ok}
            if not pending:
                break
        assert not pending, results
        time.sleep(0.1)  # let any chase of a stale goal show
        for s in quadruped_bus.servos:
            lo, hi = s.position_envelope()
            assert hi - lo <= 1.0 and s.torque_enabled, (s.id, lo, hi)
        quadruped_bus.servo(XL_MID).short_replies = 0
        for _ in range(20):
            fb = b.read_feedback()
            if b.health[XL_MID].invalid_replies["length"]:
                break
        assert b.health[XL_MID].invalid_replies["length"] >= 1
        assert XL_MID not in fb or not fb[XL_MID].valid
    finally:
        b.close()
