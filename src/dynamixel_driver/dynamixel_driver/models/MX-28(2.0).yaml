# MX-28 (MX-28T/R/AT/AR) with Protocol 2.0 firmware (v39 and above): the X-series layout
# without current sensing, with Acceleration Limit.
# Source: ROBOTIS e-manual, https://emanual.robotis.com/docs/en/dxl/mx/mx-28-2/
# (Control Table: Model Number 30; Acceleration Limit (40) 32767; Velocity Limit 230; no
# Current Limit (38), no Goal Current (102); Position P Gain 850; Present Load (126) 0.1 %,
# -1,000 ~ 1,000 ("Present Load(126)"). Specifications as the MX-28's,
# https://emanual.robotis.com/docs/en/dxl/mx/mx-28/: no-load 55 rpm at 12 V, input 10 ~
# 14.8 V, recommended 12 V.)
name: MX-28(2.0)
model_number: 30
protocol: 2.0
source: https://emanual.robotis.com/docs/en/dxl/mx/mx-28-2/
extends: x_series
position: {range_deg: 360, range_ticks: 4096, min_ticks: 0, max_ticks: 4095, centre_ticks: 2048}
no_load_rpm: 55.0  # at 12 V
baud_rates: {0: 9600, 1: 57600, 2: 115200, 3: 1000000, 4: 2000000, 5: 3000000, 6: 4000000, 7: 4500000}
hardware_error_bits: {0: input_voltage, 2: overheating, 3: motor_encoder, 4: electrical_shock, 5: overload}
emulator: {present_voltage: 120, present_temperature: 32, firmware_version: 41}
items:
  model_number: {default: 30}
  current_limit: null
  goal_current: null
  acceleration_limit: {address: 40, size: 4, access: RW, area: EEPROM, default: 32767, min: 0, max: 32767, unit: rev/min2, unit_value: 214.577}
  velocity_limit: {default: 230}
  position_p_gain: {default: 850}
  present_current: null
  present_load: {address: 126, size: 2, access: R, area: RAM, default: 0, role: present_load, encoding: twos_complement, unit: percent, unit_value: 0.1, full_scale: 1000, min: -1000, max: 1000}
