"""The bus emulator driven by ROBOTIS dynamixel_sdk, which we did not write.

Every behaviour is checked through the SDK's own calls (PortHandler on the pty,
PacketHandler(1.0)/(2.0), GroupSyncWrite, GroupSyncRead, GroupBulkRead) against the
ROBOTIS e-manual: control tables, error bits and numbers, status return level, alarm
shutdown, REBOOT, motion toward the goal. No timed assertions: waits poll a condition.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import dynamixel_sdk as sdk
import pytest

from articulated_description import load_servo_map
from dynamixel_driver import DynamixelError, ServoBusEmulator
from dynamixel_driver.emulator import emulator_process, reply_times

P1, P2 = sdk.PacketHandler(1.0), sdk.PacketHandler(2.0)
OK = sdk.COMM_SUCCESS


def wait_for(condition: Callable[[], bool], timeout: float = 10.0) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError("condition not met in time")
        time.sleep(0.005)


def test_ping_both_protocols_on_one_line(sdk_port: sdk.PortHandler) -> None:
    assert P1.ping(sdk_port, 1) == (12, OK, 0)  # AX-12A model number 12
    assert P2.ping(sdk_port, 3) == (350, OK, 0)  # XL-320 model number 350
    assert P1.ping(sdk_port, 3)[1] == sdk.COMM_RX_TIMEOUT  # XL-320s speak 2.0 only
    assert P2.ping(sdk_port, 1)[1] == sdk.COMM_RX_TIMEOUT  # AX-12As speak 1.0 only
    found, result = P2.broadcastPing(sdk_port)
    assert result == OK and sorted(found) == list(range(3, 11))
    assert all(v[0] == 350 for v in found.values())


def test_defaults_read_back_from_the_emanual(sdk_port: sdk.PortHandler) -> None:
    assert P1.read1ByteTxRx(sdk_port, 1, 5) == (250, OK, 0)  # return delay time
    assert P1.read2ByteTxRx(sdk_port, 1, 8) == (1023, OK, 0)  # CCW angle limit
    assert P1.read2ByteTxRx(sdk_port, 1, 34) == (1023, OK, 0)  # torque limit = max torque
    assert P1.read1ByteTxRx(sdk_port, 1, 18) == (36, OK, 0)  # shutdown
    assert P2.read1ByteTxRx(sdk_port, 3, 11) == (2, OK, 0)  # control mode: joint
    assert P2.read2ByteTxRx(sdk_port, 3, 35) == (1023, OK, 0)  # torque limit at 35
    assert P2.read2ByteTxRx(sdk_port, 3, 37) == (512, OK, 0)  # present position at 37
    assert P2.read1ByteTxRx(sdk_port, 3, 45) == (74, OK, 0)  # 7.4 V
    assert P2.read1ByteTxRx(sdk_port, 3, 18) == (3, OK, 0)  # shutdown


def test_write_errors(sdk_port: sdk.PortHandler) -> None:
    """P1: range error bit 3, angle limit bit 1; P2: access 7, data range 4, length 5, limit 6."""
    assert P1.write2ByteTxRx(sdk_port, 1, 30, 2000) == (OK, 0x08)
    assert P1.write2ByteTxRx(sdk_port, 1, 36, 100) == (OK, 0x08)  # read-only
    assert P1.write2ByteTxRx(sdk_port, 1, 6, 200) == (OK, 0)  # CW angle limit 200
    assert P1.write2ByteTxRx(sdk_port, 1, 30, 100) == (OK, 0x02)  # below it
    assert P2.write2ByteTxRx(sdk_port, 3, 37, 100) == (OK, 7)
    assert P2.write2ByteTxRx(sdk_port, 3, 30, 1500) == (OK, 4)
    assert P2.write1ByteTxRx(sdk_port, 3, 30, 10) == (OK, 5)  # half of goal position
    assert P2.write2ByteTxRx(sdk_port, 3, 8, 600) == (OK, 0)  # CCW angle limit 600
    assert P2.write2ByteTxRx(sdk_port, 3, 30, 700) == (OK, 6)
    assert P2.write1ByteTxRx(sdk_port, 3, 24, 1) == (OK, 0)
    assert P2.write1ByteTxRx(sdk_port, 3, 4, 2) == (OK, 7)  # EEPROM locked with torque on
    assert P2.read2ByteTxRx(sdk_port, 3, 1000)[2] == 7


def test_sync_write_both_protocols_and_sync_read(
    sdk_port: sdk.PortHandler, quadruped_bus: ServoBusEmulator
) -> None:
    w1 = sdk.GroupSyncWrite(sdk_port, P1, 30, 2)
    w2 = sdk.GroupSyncWrite(sdk_port, P2, 30, 2)
    for i in (1, 2):
        assert w1.addParam(i, [i * 100 & 0xFF, i * 100 >> 8])
    for i in range(3, 11):
        assert w2.addParam(i, [(i * 50) & 0xFF, (i * 50) >> 8])
    assert w1.txPacket() == OK and w2.txPacket() == OK
    wait_for(lambda: quadruped_bus.servo(10).goal_position_ticks == 500)
    assert [quadruped_bus.servo(i).goal_position_ticks for i in range(1, 11)] == [
        100,
        200,
        150,
        200,
        250,
        300,
        350,
        400,
        450,
        500,
    ]
    for i in range(3, 11):
        quadruped_bus.servo(i).present_position_ticks = 600 + i
    r = sdk.GroupSyncRead(sdk_port, P2, 37, 10)
    for i in range(3, 11):
        r.addParam(i)
    assert r.txRxPacket() == OK
    assert [r.getData(i, 37, 2) for i in range(3, 11)] == [600 + i for i in range(3, 11)]
    assert r.getData(3, 45, 1) == 74
    # Protocol 1.0 has no sync read: the SDK itself refuses (why the driver READs each AX-12A)
    assert sdk.GroupSyncRead(sdk_port, P1, 36, 8).txRxPacket() == sdk.COMM_NOT_AVAILABLE


def test_bulk_read_reg_write_action(
    sdk_port: sdk.PortHandler, quadruped_bus: ServoBusEmulator
) -> None:
    b = sdk.GroupBulkRead(sdk_port, P2)
    assert b.addParam(4, 37, 2) and b.addParam(5, 46, 1)
    assert b.txRxPacket() == OK
    assert (b.getData(4, 37, 2), b.getData(5, 46, 1)) == (512, 32)
    assert P1.regWriteTxRx(sdk_port, 2, 30, 2, [0xF4, 0x01]) == (OK, 0)
    assert quadruped_bus.servo(2).get("registered") == 1
    assert quadruped_bus.servo(2).goal_position_ticks == 512
    P1.action(sdk_port, sdk.BROADCAST_ID)
    wait_for(lambda: quadruped_bus.servo(2).goal_position_ticks == 500)
    assert quadruped_bus.servo(2).get("registered") == 0
    assert P1.action(sdk_port, 2) == OK  # nothing registered: instruction error, status sent


def test_status_return_level(sdk_port: sdk.PortHandler) -> None:
    """0: only PING answers; 1: PING and READ (e-manual, Status Return Level)."""
    assert P1.write1ByteTxRx(sdk_port, 1, 16, 1) == (OK, 0)
    assert P1.write1ByteTxRx(sdk_port, 1, 24, 1)[0] == sdk.COMM_RX_TIMEOUT
    assert P1.read1ByteTxRx(sdk_port, 1, 24) == (1, OK, 0)
    assert P2.write1ByteTxRx(sdk_port, 4, 17, 0) == (OK, 0)
    assert P2.read1ByteTxRx(sdk_port, 4, 17)[1] == sdk.COMM_RX_TIMEOUT
    assert P2.ping(sdk_port, 4)[1] == OK


def test_motion_model_and_external_positions(
    sdk_port: sdk.PortHandler, quadruped_bus: ServoBusEmulator
) -> None:
    assert P2.write1ByteTxRx(sdk_port, 5, 24, 1) == (OK, 0)
    assert P2.write2ByteTxRx(sdk_port, 5, 32, 300) == (OK, 0)  # about 33 rpm
    assert P2.write2ByteTxRx(sdk_port, 5, 30, 700) == (OK, 0)
    wait_for(lambda: P2.read1ByteTxRx(sdk_port, 5, 49)[0] == 1)  # moving
    speed = P2.read2ByteTxRx(sdk_port, 5, 39)[0]
    assert speed == 300  # counter-clockwise, at the moving speed
    wait_for(lambda: P2.read2ByteTxRx(sdk_port, 5, 37)[0] == 700)
    assert P2.read1ByteTxRx(sdk_port, 5, 49)[0] == 0
    quadruped_bus.motion_model = False  # a physics engine takes over
    assert P2.write2ByteTxRx(sdk_port, 5, 30, 300) == (OK, 0)
    quadruped_bus.servo(5).present_position_ticks = 640
    time.sleep(0.05)
    assert P2.read2ByteTxRx(sdk_port, 5, 37)[0] == 640
    assert quadruped_bus.servo(5).goal_position_ticks == 300
    s = quadruped_bus.servo_for_joint("fl_shoulder_joint")
    assert s.id == 5
    s.joint_position_rad = 0.25
    assert abs(s.joint_position_rad - 0.25) < 0.003


def test_alarm_shutdown_and_reboot(
    sdk_port: sdk.PortHandler, quadruped_bus: ServoBusEmulator
) -> None:
    """AX-12A: error bits in every status, Torque Limit -> 0 (shutdown 36 = overheat|overload).
    XL-320: alert bit, Hardware Error Status, Torque Limit -> 0, cleared by REBOOT."""
    quadruped_bus.servo(1).inject("overload")
    data, result, error = P1.read2ByteTxRx(sdk_port, 1, 34)
    assert (data, result, error) == (0, OK, 0x20)
    quadruped_bus.servo(1).inject("input_voltage")  # not in Shutdown: reported only
    assert P1.read1ByteTxRx(sdk_port, 1, 42)[2] == 0x21
    quadruped_bus.servo(1).clear_faults()
    assert P1.read2ByteTxRx(sdk_port, 1, 34) == (0, OK, 0)  # torque limit stays 0
    assert P1.write2ByteTxRx(sdk_port, 1, 34, 1023) == (OK, 0)  # the host restores it

    quadruped_bus.servo(6).inject("overheating")
    temp, result, error = P2.read1ByteTxRx(sdk_port, 6, 46)
    assert result == OK and error == 0x80 and temp > 65
    assert P2.read1ByteTxRx(sdk_port, 6, 50) == (0x02, OK, 0x80)
    assert P2.read2ByteTxRx(sdk_port, 6, 35)[0] == 0
    quadruped_bus.servo(6).clear_faults()
    assert P2.read1ByteTxRx(sdk_port, 6, 50)[0] == 0x02  # kept until REBOOT
    assert P2.reboot(sdk_port, 6) == (OK, 0x80)  # answered before the reboot
    assert P2.read1ByteTxRx(sdk_port, 6, 50) == (0, OK, 0)
    assert P2.read2ByteTxRx(sdk_port, 6, 35) == (1023, OK, 0)


def test_communication_faults(sdk_port: sdk.PortHandler, quadruped_bus: ServoBusEmulator) -> None:
    quadruped_bus.servo(7).responsive = False
    assert P2.read2ByteTxRx(sdk_port, 7, 37)[1] == sdk.COMM_RX_TIMEOUT
    quadruped_bus.servo(1).corrupt_replies = True
    quadruped_bus.servo(8).corrupt_replies = True
    assert P1.read2ByteTxRx(sdk_port, 1, 36)[1] == sdk.COMM_RX_CORRUPT
    assert P2.read2ByteTxRx(sdk_port, 8, 37)[1] == sdk.COMM_RX_CORRUPT
    quadruped_bus.servo(8).clear_faults()
    assert P2.read2ByteTxRx(sdk_port, 8, 37) == (512, OK, 0)


def test_instruction_checksum_and_crc_errors_are_answered(
    quadruped_bus: ServoBusEmulator,
) -> None:
    from dynamixel_driver import protocol as P  # noqa: N812

    from .test_protocol import _exchange

    bad1 = bytearray(P.encode_p1(2, P.INST_READ, bytes([36, 2])))
    bad1[-1] ^= 0x55
    assert _exchange(quadruped_bus, bytes(bad1), 6) == P.encode_p1(2, 0x10)  # checksum error
    bad2 = bytearray(P.encode_p2(9, P.INST_READ, bytes([37, 0, 2, 0])))
    bad2[-1] ^= 0x55
    assert _exchange(quadruped_bus, bytes(bad2), 11) == P.encode_p2_status(9, 0x03)  # CRC error


def test_port_disappears_and_comes_back(tmp_path: Path, patient_sdk: None) -> None:
    link = tmp_path / "ttyDXL"
    with ServoBusEmulator(load_servo_map("quadruped"), link=link) as bus:
        assert bus.port_name == str(link) and link.resolve() == Path(bus.pty_name)
        port = sdk.PortHandler(bus.port_name)
        assert port.openPort()
        assert P2.ping(port, 3)[1] == OK
        bus.disconnect()
        assert not link.exists() and not bus.connected
        with pytest.raises(Exception):  # noqa: B017 (the SDK raises what pyserial raises)
            for _ in range(3):
                P2.ping(port, 3)
        port.is_using = False
        bus.reconnect()
        port = sdk.PortHandler(bus.port_name)
        assert port.openPort()
        assert P2.ping(port, 3)[1] == OK
        port.closePort()


def test_emulator_in_a_process_of_its_own(tmp_path: Path, patient_sdk: None) -> None:
    """``emulator_process``: the command in a child; the SDK reaches it; it ends on exit."""
    link = tmp_path / "ttyDXL"
    with emulator_process(["--robot", "quadruped", "--link", str(link)]) as port:
        assert port == str(link) and link.resolve().parent == Path("/dev/pts")  # link to the pty
        sdk_port = sdk.PortHandler(str(link))
        assert sdk_port.openPort()
        assert P1.ping(sdk_port, 1)[1] == OK and P2.ping(sdk_port, 3)[1] == OK
        sdk_port.closePort()
    assert not link.exists()  # the emulator removed its link as it stopped
    with (
        pytest.raises(DynamixelError, match="did not start"),
        emulator_process(["--robot", "nope"]),
    ):
        pass


def test_reply_times() -> None:
    """10 bits a byte at the baud rate, half duplex, plus 2 us per return-delay unit."""
    times, free = reply_times(1.0, 14, [(0, 21), (250, 21)], baud_rate=1_000_000)
    assert times == pytest.approx([1.0 + 140e-6 + 210e-6, 1.0 + 350e-6 + 500e-6 + 210e-6])
    assert free == times[-1]
    times, _ = reply_times(1.0, 14, [(10, 6)], bus_free=2.0, baud_rate=None)
    assert times == pytest.approx([2.0 + 20e-6])


def test_construction_errors() -> None:
    with pytest.raises(DynamixelError, match=r"speaks Protocol 2\.0, not 1\.0"):
        ServoBusEmulator([(1, "XL-320", 1.0)])
    with pytest.raises(DynamixelError, match="duplicate servo ids"):
        ServoBusEmulator([(1, "XL-320", 2.0), (1, "AX-12A", 1.0)])
    with pytest.raises(DynamixelError, match="no emulated servo has id 42"):
        ServoBusEmulator([(1, "XL-320", 2.0)]).servo(42)
    with pytest.raises(DynamixelError, match="not started"):
        _ = ServoBusEmulator([(1, "XL-320", 2.0)]).port_name
    with pytest.raises(DynamixelError, match="unknown alarm"):
        ServoBusEmulator([(1, "XL-320", 2.0)]).servo(1).inject("fire")


def _read_packet(port: sdk.PortHandler, ph: sdk.PacketHandler, dxl_id: int, address: int, n: int):
    """The SDK's own READ transaction, returning the whole status packet it parsed."""
    if ph is P1:
        tx = [0, 0, dxl_id, 4, sdk.INST_READ, address, n, 0]
    else:
        tx = [0, 0, 0, 0, dxl_id, 7, 0, sdk.INST_READ, address, 0, n, 0, 0, 0]
    rx, result, error = ph.txRxPacket(port, tx)
    return rx, result, error


def test_short_replies_pass_the_checksum(
    sdk_port: sdk.PortHandler, quadruped_bus: ServoBusEmulator
) -> None:
    """``short_replies = n``: intact packets (the SDK accepts checksum/CRC) with n data bytes.

    The SDK's ``readTxRx`` then slices the asked length anyway, so its "data" is the
    packet's own checksum/CRC: what made the issue read an XL-320 at 182 rad."""
    quadruped_bus.servo(1).short_replies = 1
    quadruped_bus.servo(3).short_replies = 1
    rx, result, error = _read_packet(sdk_port, P1, 1, 36, 2)
    assert result == OK and error == 0 and rx[3] == 1 + 2  # LENGTH = 1 param + 2
    value, result, _ = P1.read2ByteTxRx(sdk_port, 1, 36)
    assert result == OK and value == 512 & 0xFF | rx[6] << 8  # high byte: the checksum
    assert value > 1023  # outside the AX-12A's ticks
    quadruped_bus.servo(1).short_replies = 0
    rx, result, _ = _read_packet(sdk_port, P1, 1, 36, 2)
    assert result == OK and rx[3] == 2 and len(rx) == 6  # no data at all, still intact
    rx, result, _ = _read_packet(sdk_port, P2, 3, 37, 2)
    assert result == OK and sdk.DXL_MAKEWORD(rx[5], rx[6]) == 1 + 4  # 1 param + inst/err/CRC
    data, result, _ = P2.readTxRx(sdk_port, 3, 37, 2)
    assert result == OK and data == [512 & 0xFF, rx[10]]  # low byte, then a CRC byte
    sync = sdk.GroupSyncRead(sdk_port, P2, 37, 2)
    for i in (3, 4):
        sync.addParam(i)
    assert sync.txRxPacket() == OK  # the SDK's sync read takes the short reply too
    assert sync.getData(4, 37, 2) == 512
    quadruped_bus.servo(3).clear_faults()
    assert P2.read2ByteTxRx(sdk_port, 3, 37) == (512, OK, 0)


def test_error_status_and_out_of_range_replies(
    sdk_port: sdk.PortHandler, quadruped_bus: ServoBusEmulator
) -> None:
    quadruped_bus.servo(2).error_status = 0x08  # Protocol 1.0 range error bit
    quadruped_bus.servo(4).error_status = 0x01  # Protocol 2.0 result fail
    assert P1.read2ByteTxRx(sdk_port, 2, 36) == (512, OK, 0x08)
    assert P2.read2ByteTxRx(sdk_port, 4, 37) == (512, OK, 0x01)
    assert P2.write1ByteTxRx(sdk_port, 4, 25, 1) == (OK, 0)  # writes are answered as usual
    quadruped_bus.servo(2).out_of_range_position = 0xFFFF
    quadruped_bus.servo(5).out_of_range_position = 0xFFFF
    assert P1.read2ByteTxRx(sdk_port, 2, 36) == (0xFFFF, OK, 0x08)
    assert P2.read2ByteTxRx(sdk_port, 5, 37) == (0xFFFF, OK, 0)
    assert P2.read2ByteTxRx(sdk_port, 5, 39) == (0, OK, 0)  # only Present Position is wrong
    assert quadruped_bus.servo(5).present_position_ticks == 512  # the servo itself is fine
    for i in (2, 4, 5):
        quadruped_bus.servo(i).clear_faults()
    assert P1.read2ByteTxRx(sdk_port, 2, 36) == (512, OK, 0)


def test_brownout_silences_then_resets_ram(
    sdk_port: sdk.PortHandler, quadruped_bus: ServoBusEmulator
) -> None:
    """All servos silent for T; then RAM at power-on values: torque off, goal = present."""
    assert P1.write1ByteTxRx(sdk_port, 1, 24, 1) == (OK, 0)
    assert P2.write1ByteTxRx(sdk_port, 3, 24, 1) == (OK, 0)
    assert P2.write2ByteTxRx(sdk_port, 3, 32, 200) == (OK, 0)  # Moving Speed
    assert P2.write1ByteTxRx(sdk_port, 3, 12, 60)[1] == 7  # EEPROM locked with torque on
    assert P2.write1ByteTxRx(sdk_port, 4, 12, 60) == (OK, 0)  # Temperature Limit (EEPROM)
    quadruped_bus.brownout(2.5)  # longer than the two patient SDK timeouts below
    assert quadruped_bus.browned_out
    assert P1.ping(sdk_port, 1)[1] == sdk.COMM_RX_TIMEOUT
    assert P2.ping(sdk_port, 3)[1] == sdk.COMM_RX_TIMEOUT
    assert not quadruped_bus.servo(1).torque_enabled  # limp at once
    wait_for(lambda: not quadruped_bus.browned_out)
    assert P1.read1ByteTxRx(sdk_port, 1, 24) == (0, OK, 0)
    assert P2.read1ByteTxRx(sdk_port, 3, 24) == (0, OK, 0)
    assert P2.read2ByteTxRx(sdk_port, 3, 32) == (0, OK, 0)  # RAM default
    assert P2.read2ByteTxRx(sdk_port, 3, 30) == P2.read2ByteTxRx(sdk_port, 3, 37)
    assert P2.read1ByteTxRx(sdk_port, 4, 12) == (60, OK, 0)  # EEPROM kept


def test_stale_goal_temperature_voltage_and_position_snapshot(
    sdk_port: sdk.PortHandler, quadruped_bus: ServoBusEmulator
) -> None:
    s = quadruped_bus.servo(6)
    s.goal_position_ticks = 800  # left in RAM by "an earlier run", torque off
    s.temperature_c = 75
    s.voltage_v = 5.5
    assert P2.read2ByteTxRx(sdk_port, 6, 30) == (800, OK, 0)
    assert P2.read1ByteTxRx(sdk_port, 6, 46) == (75, OK, 0)
    assert P2.read1ByteTxRx(sdk_port, 6, 45) == (55, OK, 0)
    assert quadruped_bus.present_positions()[6] == 512  # limp: it does not chase the goal
    assert s.position_envelope(reset=True) == (512.0, 512.0)
    assert P2.write1ByteTxRx(sdk_port, 6, 24, 1) == (OK, 0)  # torque on: it goes there
    wait_for(lambda: quadruped_bus.present_positions()[6] == 800)
    assert s.position_envelope() == (512.0, 800.0)
