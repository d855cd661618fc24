"""Every control-table address the package uses, against the numbers of the ROBOTIS e-manual.

Sources (read for these tests):
- AX-12A: https://emanual.robotis.com/docs/en/dxl/ax/ax-12a/ , "Control Table of EEPROM Area"
  and "Control Table of RAM Area" (address, size, access, initial value).
- XL-320: https://emanual.robotis.com/docs/en/dxl/x/xl320/ , same tables with Min/Max. Torque
  Limit is at 35 and Present Position at 37 on the XL-320 (34 and 36 on the AX-12A).
"""

from __future__ import annotations

import math

import pytest

from dynamixel_driver import AX_12A, MODELS, XL_320, DynamixelError, model_by_name, model_by_number
from dynamixel_driver.control_table import Field, ServoModel

# name: (address, size, access, initial value or None for "-")
AX_12A_EMANUAL = {
    "model_number": (0, 2, "R", 12),
    "firmware_version": (2, 1, "R", None),
    "id": (3, 1, "RW", 1),
    "baud_rate": (4, 1, "RW", 1),
    "return_delay_time": (5, 1, "RW", 250),
    "cw_angle_limit": (6, 2, "RW", 0),
    "ccw_angle_limit": (8, 2, "RW", 1023),
    "temperature_limit": (11, 1, "RW", 70),
    "min_voltage_limit": (12, 1, "RW", 60),
    "max_voltage_limit": (13, 1, "RW", 140),
    "max_torque": (14, 2, "RW", 1023),
    "status_return_level": (16, 1, "RW", 2),
    "alarm_led": (17, 1, "RW", 36),
    "shutdown": (18, 1, "RW", 36),
    "torque_enable": (24, 1, "RW", 0),
    "led": (25, 1, "RW", 0),
    "cw_compliance_margin": (26, 1, "RW", 1),
    "ccw_compliance_margin": (27, 1, "RW", 1),
    "cw_compliance_slope": (28, 1, "RW", 32),
    "ccw_compliance_slope": (29, 1, "RW", 32),
    "goal_position": (30, 2, "RW", None),
    "moving_speed": (32, 2, "RW", None),
    "torque_limit": (34, 2, "RW", None),
    "present_position": (36, 2, "R", None),
    "present_speed": (38, 2, "R", None),
    "present_load": (40, 2, "R", None),
    "present_voltage": (42, 1, "R", None),
    "present_temperature": (43, 1, "R", None),
    "registered": (44, 1, "R", 0),
    "moving": (46, 1, "R", 0),
    "lock": (47, 1, "RW", 0),
    "punch": (48, 2, "RW", 32),
}

XL_320_EMANUAL = {
    "model_number": (0, 2, "R", 350),
    "firmware_version": (2, 1, "R", None),
    "id": (3, 1, "RW", 1),
    "baud_rate": (4, 1, "RW", 3),
    "return_delay_time": (5, 1, "RW", 250),
    "cw_angle_limit": (6, 2, "RW", 0),
    "ccw_angle_limit": (8, 2, "RW", 1023),
    "control_mode": (11, 1, "RW", 2),
    "temperature_limit": (12, 1, "RW", 65),
    "min_voltage_limit": (13, 1, "RW", 60),
    "max_voltage_limit": (14, 1, "RW", 90),
    "max_torque": (15, 2, "RW", 1023),
    "status_return_level": (17, 1, "RW", 2),
    "shutdown": (18, 1, "RW", 3),
    "torque_enable": (24, 1, "RW", 0),
    "led": (25, 1, "RW", 0),
    "d_gain": (27, 1, "RW", 0),
    "i_gain": (28, 1, "RW", 0),
    "p_gain": (29, 1, "RW", 32),
    "goal_position": (30, 2, "RW", None),
    "moving_speed": (32, 2, "RW", None),
    "torque_limit": (35, 2, "RW", None),
    "present_position": (37, 2, "R", None),
    "present_speed": (39, 2, "R", None),
    "present_load": (41, 2, "R", None),
    "present_voltage": (45, 1, "R", None),
    "present_temperature": (46, 1, "R", None),
    "registered": (47, 1, "R", 0),
    "moving": (49, 1, "R", 0),
    "hardware_error_status": (50, 1, "R", 0),
    "punch": (51, 2, "RW", 32),
}


@pytest.mark.parametrize(
    ("model", "expected"), [(AX_12A, AX_12A_EMANUAL), (XL_320, XL_320_EMANUAL)]
)
def test_control_table_matches_emanual(model: ServoModel, expected: dict) -> None:
    assert {f.name for f in model.fields} == set(expected)
    for name, (address, size, access, default) in expected.items():
        f = model.field(name)
        assert (f.address, f.size, f.access, f.default) == (address, size, access, default), name
        assert f.area == ("EEPROM" if address < 24 else "RAM"), name


def test_xl320_addresses_that_other_drivers_get_wrong() -> None:
    """The XL-320 is not an AX-12A: torque limit 35, present position 37 (e-manual)."""
    assert XL_320.field("torque_limit").address == 35
    assert XL_320.field("present_position").address == 37
    assert XL_320.field("present_voltage").address == 45
    assert AX_12A.field("torque_limit").address == 34
    assert AX_12A.field("present_position").address == 36


def test_xl320_ranges_from_emanual() -> None:
    assert (XL_320.field("moving_speed").min, XL_320.field("moving_speed").max) == (0, 2047)
    assert (XL_320.field("id").min, XL_320.field("id").max) == (0, 252)
    assert (XL_320.field("shutdown").min, XL_320.field("shutdown").max) == (0, 7)
    assert (AX_12A.field("id").min, AX_12A.field("id").max) == (0, 253)


def test_feedback_block_covers_present_items() -> None:
    assert AX_12A.feedback_block == (36, 8)  # 36..43
    assert XL_320.feedback_block == (37, 10)  # 37..46


def test_model_facts() -> None:
    """0..1023 over 300 degrees (about 0.00511 rad a tick), 0.111 rpm a speed unit."""
    for m in (AX_12A, XL_320):
        assert m.rad_per_tick == pytest.approx(math.radians(300) / 1023)
        assert m.rad_per_tick == pytest.approx(0.00511, abs=1e-5)
        assert m.rpm_per_speed_unit == 0.111
    assert model_by_number(12) is AX_12A and model_by_number(350) is XL_320
    assert XL_320.hardware_error_bits == {1: "overload", 2: "overheating", 4: "input_voltage"}
    assert XL_320.baud_rates[3] == 1_000_000 and AX_12A.baud_rates[1] == 1_000_000


def test_errors() -> None:
    with pytest.raises(DynamixelError, match="unknown servo model 'EX-106'"):
        model_by_name("EX-106")  # a model without a data file (MX-28 has one now)
    with pytest.raises(DynamixelError, match="has no control-table item 'hardware_error_status'"):
        AX_12A.field("hardware_error_status")
    with pytest.raises(DynamixelError, match="overlap"):
        ServoModel("bad", 1, 1.0, (*AX_12A.fields, Field("x", 31, 2, "RW", "RAM", 0)))
    # the set grows with each model file (issue 15): the two first ones stay
    assert {"AX-12A", "XL-320"} <= set(MODELS)
