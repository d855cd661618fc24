"""The USB adapter's latency timer: read from a fake sysfs, warned about, and what it costs.

The cycle-rate test runs the driver's bus code (not the node) against the emulator holding
each reply for 16 ms, as an FTDI adapter at its Linux default does. It checks a ratio,
measured over predicted (:meth:`DynamixelBus.predicted_cycle_s`), not a time: the lower
bound is physics (a reply cannot come before the emulator releases it), the upper bound
leaves room for the interpreter's own time per transaction and the VM's stalls (root
conftest.py, ``patient_sdk``), which the prediction does not contain.
"""

from __future__ import annotations

import os
import statistics
import time
from pathlib import Path

import pytest

from articulated_description import load_servo_map
from dynamixel_driver import DynamixelBus, ServoBusEmulator
from dynamixel_driver.latency import (
    UDEV_RULE,
    latency_timer_ms,
    latency_timer_path,
    latency_warning,
    predicted_cycle_s,
)

QUAD = load_servo_map("quadruped")


def fake_sysfs(root: Path, tty: str, text: str) -> Path:
    d = root / "bus" / "usb-serial" / "devices" / tty
    d.mkdir(parents=True)
    (d / "latency_timer").write_text(text)
    return root


def test_the_timer_is_read_through_the_ports_symlink(tmp_path: Path) -> None:
    root = fake_sysfs(tmp_path / "sys", "ttyUSB3", "16\n")
    dev = tmp_path / "dev"
    dev.mkdir()
    (dev / "ttyUSB3").touch()
    (dev / "ttyDXL").symlink_to(dev / "ttyUSB3")  # a udev name
    assert latency_timer_path(str(dev / "ttyDXL"), root).parent.name == "ttyUSB3"
    assert latency_timer_ms(str(dev / "ttyDXL"), root) == 16
    assert latency_timer_ms(str(dev / "ttyUSB0"), root) is None  # not there: no adapter
    (root / "bus/usb-serial/devices/ttyUSB3/latency_timer").write_text("garbage")
    assert latency_timer_ms(str(dev / "ttyDXL"), root) is None  # not a number: not believed
    (root / "bus/usb-serial/devices/ttyUSB3/latency_timer").write_text("9999")
    assert latency_timer_ms(str(dev / "ttyDXL"), root) is None


def test_warning_names_the_fix() -> None:
    assert latency_warning("/dev/ttyUSB0", 1) is None
    assert latency_warning("/dev/ttyUSB0", None) is None
    text = latency_warning("/dev/ttyUSB0", 16)
    assert text is not None and "16 ms" in text and UDEV_RULE in text
    assert "echo 1 | sudo tee /sys/bus/usb-serial/devices/ttyUSB0/latency_timer" in text


def test_the_udev_rule_ships_with_the_package() -> None:
    rule = Path(__file__).resolve().parents[1] / "config" / UDEV_RULE
    text = rule.read_text()
    assert 'ATTR{latency_timer}="1"' in text and 'SUBSYSTEM=="usb-serial"' in text


def test_bus_reads_the_timer_at_open_and_warns(tmp_path: Path) -> None:
    with ServoBusEmulator(QUAD) as em:
        tty = os.path.basename(os.path.realpath(em.port_name))  # the pty's name, e.g. "5"
        root = fake_sysfs(tmp_path, tty, "16")
        bus = DynamixelBus(em.port_name, 1_000_000, QUAD.servos, sysfs_root=str(root))
        bus.open()
        try:
            assert bus.latency_timer_ms == 16
            assert bus.latency_warning is not None and UDEV_RULE in bus.latency_warning
        finally:
            bus.close()
        quiet = DynamixelBus(em.port_name, 1_000_000, QUAD.servos, sysfs_root=str(tmp_path / "x"))
        quiet.open()
        assert quiet.latency_timer_ms is None and quiet.latency_warning is None
        quiet.close()


def test_prediction_counts_one_latency_per_reply_transaction() -> None:
    """Quadruped: 2 AX-12A READs + 1 SYNC_READ of 8 XL-320s = 3 transactions a cycle."""
    servos = [(load_model(s.model), 0) for s in QUAD.servos]
    base = predicted_cycle_s(servos, 1_000_000, 0.0)
    assert predicted_cycle_s(servos, 1_000_000, 16.0) == pytest.approx(base + 3 * 0.016)
    # bytes: goals 8 + 2x3 (P1) and 14 + 8x3 (P2); READs 2x(8 + 6 + 8); SYNC_READ 14 + 8, then
    # 8 replies of 11 + 10
    assert base == pytest.approx((14 + 38 + 44 + 22 + 8 * 21) * 10 / 1_000_000)


def load_model(name: str):  # a model by name (for the prediction)
    from dynamixel_driver import model_by_name

    return model_by_name(name)


def test_cycle_rate_at_16_ms_matches_the_prediction(tmp_path: Path) -> None:
    """Emulator latency 16 ms, baud timing on; the bus learns 16 ms from a fake sysfs."""
    with ServoBusEmulator(QUAD, baud_timing=True, return_delay_time=0, latency_ms=16.0) as em:
        tty = os.path.basename(os.path.realpath(em.port_name))
        # packet_timeout_ms 200, not the production 4: a VM stall must not lose a reply (the
        # root conftest.py's patient_sdk); a reply that does come is not delayed by it
        bus = DynamixelBus(
            em.port_name,
            1_000_000,
            QUAD.servos,
            packet_timeout_ms=200,
            sysfs_root=str(fake_sysfs(tmp_path, tty, "16")),
        )
        bus.open()
        try:
            assert all(h.return_delay_time == 0 for h in bus.health.values())  # read at open
            goals = {s.id: 512 for s in QUAD.servos}
            bus.write_goals(goals)
            bus.read_feedback()
            cycles = []
            for _ in range(12):
                t0 = time.perf_counter()
                bus.write_goals(goals)
                fb = bus.read_feedback()
                cycles.append(time.perf_counter() - t0)
                assert len(fb) == len(QUAD.servos)  # every reply came, none timed out
            predicted = bus.predicted_cycle_s()
            ratio = statistics.median(cycles) / predicted
            # 3 transactions x 16 ms = 48 ms + 286 bytes at 1 Mbps (2.86 ms) predicted;
            # measured: the same plus Python's time per transaction
            assert predicted == pytest.approx(0.048 + 0.00286)
            assert 0.97 <= ratio <= 1.5, (ratio, cycles, predicted)
            assert bus.cycle_rate_hz is not None and bus.cycle_rate_hz < 1.0 / predicted * 1.03
        finally:
            bus.close()


def test_port_diagnostic_levels(tmp_path: Path) -> None:
    """bus_diagnostic: ERROR closed, WARN with the timer at 16 ms (the fix as message), and
    no division by zero when every servo is stale (nothing read, no limit known)."""
    from dynamixel_driver.diagnostics import ERROR, WARN, bus_diagnostic

    with ServoBusEmulator(QUAD) as em:
        tty = os.path.basename(os.path.realpath(em.port_name))
        bus = DynamixelBus(
            em.port_name, 1_000_000, QUAD.servos, sysfs_root=str(fake_sysfs(tmp_path, tty, "16"))
        )
        assert bus_diagnostic(bus).level == ERROR
        bus.open()
        try:
            d = bus_diagnostic(bus)
            assert d.level == WARN and UDEV_RULE in d.message
            values = dict(d.values)
            assert values["latency_timer_ms"] == "16" and values["cycle_rate_hz"] == "unknown"
            for h in bus.health.values():
                h.stale = True
            assert dict(bus_diagnostic(bus).values)["bus_limit_hz"] == "unknown"
        finally:
            bus.close()
