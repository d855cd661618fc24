# XL-320, Protocol 2.0.
# Source: ROBOTIS e-manual, https://emanual.robotis.com/docs/en/dxl/x/xl320/
# ("Control Table of EEPROM Area", "Control Table of RAM Area", with Min/Max). On the XL-320
# Torque Limit is at 35 and Present Position at 37 (34 and 36 are not used), unlike the
# AX-12A (34 and 36); several published drivers copy the AX-12A addresses by mistake.
# Hardware Error Status (50) uses the bits of Shutdown (18): bit 0 overload, bit 1
# overheating, bit 2 input voltage. Moving Speed: 0~1023 in joint mode, 0~2047 in wheel mode
# (bit 10 the direction); Present Speed / Present Load as on the AX-12A.
name: XL-320
model_number: 350
protocol: 2.0
source: https://emanual.robotis.com/docs/en/dxl/x/xl320/
position: {range_deg: 300, range_ticks: 1023, min_ticks: 0, max_ticks: 1023, centre_ticks: 512}
no_load_rpm: 114.0  # at 7.4 V (e-manual specifications)
baud_rates: {0: 9600, 1: 57600, 2: 115200, 3: 1000000}
hardware_error_bits: {0: overload, 1: overheating, 2: input_voltage}
emulator: {present_voltage: 74, present_temperature: 32, firmware_version: 29}  # 7.4 V recommended
items:
  - {name: model_number, address: 0, size: 2, access: R, area: EEPROM, default: 350, role: model_number}
  - {name: firmware_version, address: 2, size: 1, access: R, area: EEPROM, default: null, role: firmware_version}
  - {name: id, address: 3, size: 1, access: RW, area: EEPROM, default: 1, min: 0, max: 252, role: id}
  - {name: baud_rate, address: 4, size: 1, access: RW, area: EEPROM, default: 3, min: 0, max: 3, role: baud_rate}
  - {name: return_delay_time, address: 5, size: 1, access: RW, area: EEPROM, default: 250, min: 0, max: 254, role: return_delay_time, unit: us, unit_value: 2}
  - {name: cw_angle_limit, address: 6, size: 2, access: RW, area: EEPROM, default: 0, min: 0, max: 1023, role: min_position_limit, unit: position}
  - {name: ccw_angle_limit, address: 8, size: 2, access: RW, area: EEPROM, default: 1023, min: 0, max: 1023, role: max_position_limit, unit: position}
  - {name: control_mode, address: 11, size: 1, access: RW, area: EEPROM, default: 2, min: 1, max: 2, role: operating_mode}
  - {name: temperature_limit, address: 12, size: 1, access: RW, area: EEPROM, default: 65, min: 0, max: 150, role: temperature_limit, unit: C, unit_value: 1}
  - {name: min_voltage_limit, address: 13, size: 1, access: RW, area: EEPROM, default: 60, min: 50, max: 250, role: min_voltage_limit, unit: V, unit_value: 0.1}
  - {name: max_voltage_limit, address: 14, size: 1, access: RW, area: EEPROM, default: 90, min: 50, max: 250, role: max_voltage_limit, unit: V, unit_value: 0.1}
  - {name: max_torque, address: 15, size: 2, access: RW, area: EEPROM, default: 1023, min: 0, max: 1023, role: max_torque, unit: fraction, full_scale: 1023}
  - {name: status_return_level, address: 17, size: 1, access: RW, area: EEPROM, default: 2, min: 0, max: 2, role: status_return_level}
  - {name: shutdown, address: 18, size: 1, access: RW, area: EEPROM, default: 3, min: 0, max: 7, role: shutdown}
  - {name: torque_enable, address: 24, size: 1, access: RW, area: RAM, default: 0, min: 0, max: 1, role: torque_enable}
  - {name: led, address: 25, size: 1, access: RW, area: RAM, default: 0, min: 0, max: 7, role: led}
  - {name: d_gain, address: 27, size: 1, access: RW, area: RAM, default: 0, min: 0, max: 254}
  - {name: i_gain, address: 28, size: 1, access: RW, area: RAM, default: 0, min: 0, max: 254}
  - {name: p_gain, address: 29, size: 1, access: RW, area: RAM, default: 32, min: 0, max: 254}
  - {name: goal_position, address: 30, size: 2, access: RW, area: RAM, default: null, min: 0, max: 1023, role: goal_position, unit: position}
  - {name: moving_speed, address: 32, size: 2, access: RW, area: RAM, default: null, min: 0, max: 2047, role: speed_limit, encoding: sign_magnitude_bit10, unit: rpm, unit_value: 0.111}
  # initial value: Max Torque (15)
  - {name: torque_limit, address: 35, size: 2, access: RW, area: RAM, default: null, min: 0, max: 1023, role: torque_limit, unit: fraction, full_scale: 1023, initial_from: max_torque}
  - {name: present_position, address: 37, size: 2, access: R, area: RAM, default: null, role: present_position, unit: position}
  - {name: present_speed, address: 39, size: 2, access: R, area: RAM, default: null, role: present_velocity, encoding: sign_magnitude_bit10, unit: rpm, unit_value: 0.111}
  - {name: present_load, address: 41, size: 2, access: R, area: RAM, default: null, role: present_load, encoding: sign_magnitude_bit10, unit: fraction, full_scale: 1023}
  - {name: present_voltage, address: 45, size: 1, access: R, area: RAM, default: null, role: present_voltage, unit: V, unit_value: 0.1}
  - {name: present_temperature, address: 46, size: 1, access: R, area: RAM, default: null, role: present_temperature, unit: C, unit_value: 1}
  - {name: registered, address: 47, size: 1, access: R, area: RAM, default: 0, role: registered}
  - {name: moving, address: 49, size: 1, access: R, area: RAM, default: 0, role: moving}
  - {name: hardware_error_status, address: 50, size: 1, access: R, area: RAM, default: 0, role: hardware_error}
  - {name: punch, address: 51, size: 2, access: RW, area: RAM, default: 32, min: 0, max: 1023}
