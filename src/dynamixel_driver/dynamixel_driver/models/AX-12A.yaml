# AX-12A, Protocol 1.0.
# Source: ROBOTIS e-manual, https://emanual.robotis.com/docs/en/dxl/ax/ax-12a/
# ("Control Table of EEPROM Area", "Control Table of RAM Area"; write ranges from the
# "Control Table Data Range and Length for Writing" of the AX/DX manuals). Addresses 19-23
# and 45 are reserved. Present Speed / Present Load: 0~1023 counter-clockwise, 1024~2047
# clockwise (bit 10 the direction); Moving Speed 0~1023 in joint mode, 0 = no speed control.
name: AX-12A
model_number: 12
protocol: 1.0
source: https://emanual.robotis.com/docs/en/dxl/ax/ax-12a/
position: {range_deg: 300, range_ticks: 1023, min_ticks: 0, max_ticks: 1023, centre_ticks: 512}
no_load_rpm: 59.0  # at 12 V (e-manual specifications)
# Baud Rate (4): bps = 2,000,000 / (value + 1); the e-manual's table of common values.
baud_rates: {1: 1000000, 3: 500000, 4: 400000, 7: 250000, 9: 200000, 16: 117647, 34: 57143, 103: 19231, 207: 9615}
hardware_error_bits: {}  # Protocol 1.0: the conditions are bits of the status packet's error byte
emulator: {present_voltage: 111, present_temperature: 32, firmware_version: 24}  # 11.1 V recommended
items:
  - {name: model_number, address: 0, size: 2, access: R, area: EEPROM, default: 12, role: model_number}
  - {name: firmware_version, address: 2, size: 1, access: R, area: EEPROM, default: null, role: firmware_version}
  - {name: id, address: 3, size: 1, access: RW, area: EEPROM, default: 1, min: 0, max: 253, role: id}
  - {name: baud_rate, address: 4, size: 1, access: RW, area: EEPROM, default: 1, min: 0, max: 254, role: baud_rate}
  - {name: return_delay_time, address: 5, size: 1, access: RW, area: EEPROM, default: 250, min: 0, max: 254, role: return_delay_time, unit: us, unit_value: 2}
  - {name: cw_angle_limit, address: 6, size: 2, access: RW, area: EEPROM, default: 0, min: 0, max: 1023, role: min_position_limit, unit: position}
  - {name: ccw_angle_limit, address: 8, size: 2, access: RW, area: EEPROM, default: 1023, min: 0, max: 1023, role: max_position_limit, unit: position}
  - {name: temperature_limit, address: 11, size: 1, access: RW, area: EEPROM, default: 70, min: 0, max: 150, role: temperature_limit, unit: C, unit_value: 1}
  - {name: min_voltage_limit, address: 12, size: 1, access: RW, area: EEPROM, default: 60, min: 50, max: 250, role: min_voltage_limit, unit: V, unit_value: 0.1}
  - {name: max_voltage_limit, address: 13, size: 1, access: RW, area: EEPROM, default: 140, min: 50, max: 250, role: max_voltage_limit, unit: V, unit_value: 0.1}
  - {name: max_torque, address: 14, size: 2, access: RW, area: EEPROM, default: 1023, min: 0, max: 1023, role: max_torque, unit: fraction, full_scale: 1023}
  - {name: status_return_level, address: 16, size: 1, access: RW, area: EEPROM, default: 2, min: 0, max: 2, role: status_return_level}
  - {name: alarm_led, address: 17, size: 1, access: RW, area: EEPROM, default: 36, min: 0, max: 127}
  - {name: shutdown, address: 18, size: 1, access: RW, area: EEPROM, default: 36, min: 0, max: 127, role: shutdown}
  - {name: torque_enable, address: 24, size: 1, access: RW, area: RAM, default: 0, min: 0, max: 1, role: torque_enable}
  - {name: led, address: 25, size: 1, access: RW, area: RAM, default: 0, min: 0, max: 1, role: led}
  - {name: cw_compliance_margin, address: 26, size: 1, access: RW, area: RAM, default: 1, min: 0, max: 254}
  - {name: ccw_compliance_margin, address: 27, size: 1, access: RW, area: RAM, default: 1, min: 0, max: 254}
  - {name: cw_compliance_slope, address: 28, size: 1, access: RW, area: RAM, default: 32, min: 1, max: 254}
  - {name: ccw_compliance_slope, address: 29, size: 1, access: RW, area: RAM, default: 32, min: 1, max: 254}
  - {name: goal_position, address: 30, size: 2, access: RW, area: RAM, default: null, min: 0, max: 1023, role: goal_position, unit: position}
  - {name: moving_speed, address: 32, size: 2, access: RW, area: RAM, default: null, min: 0, max: 1023, role: speed_limit, encoding: sign_magnitude_bit10, unit: rpm, unit_value: 0.111}
  # initial value: Max Torque (14)
  - {name: torque_limit, address: 34, size: 2, access: RW, area: RAM, default: null, min: 0, max: 1023, role: torque_limit, unit: fraction, full_scale: 1023, initial_from: max_torque}
  - {name: present_position, address: 36, size: 2, access: R, area: RAM, default: null, role: present_position, unit: position}
  - {name: present_speed, address: 38, size: 2, access: R, area: RAM, default: null, role: present_velocity, encoding: sign_magnitude_bit10, unit: rpm, unit_value: 0.111}
  - {name: present_load, address: 40, size: 2, access: R, area: RAM, default: null, role: present_load, encoding: sign_magnitude_bit10, unit: fraction, full_scale: 1023}
  - {name: present_voltage, address: 42, size: 1, access: R, area: RAM, default: null, role: present_voltage, unit: V, unit_value: 0.1}
  - {name: present_temperature, address: 43, size: 1, access: R, area: RAM, default: null, role: present_temperature, unit: C, unit_value: 1}
  - {name: registered, address: 44, size: 1, access: R, area: RAM, default: 0, role: registered}
  - {name: moving, address: 46, size: 1, access: R, area: RAM, default: 0, role: moving}
  - {name: lock, address: 47, size: 1, access: RW, area: RAM, default: 0, min: 0, max: 1, role: lock}
  - {name: punch, address: 48, size: 2, access: RW, area: RAM, default: 32, min: 0, max: 1023}
