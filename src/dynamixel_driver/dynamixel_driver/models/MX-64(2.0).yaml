# MX-64(2.0), Protocol 2.0 firmware: the X-series layout with Acceleration Limit and current in
# 3.36 mA units.
# Source: ROBOTIS e-manual, https://emanual.robotis.com/docs/en/dxl/mx/mx-64-2/
# (MX-64(2.0): Model Number 311; Current Limit 1941 (0 ~ 1,941) at about 3.36 mA;
# Acceleration Limit (40) 32767; Velocity Limit 435; Position P Gain 850. Specifications:
# no-load 63 rpm at 12 V, input 10 ~ 14.8 V, recommended 12 V.)
name: MX-64(2.0)
model_number: 311
protocol: 2.0
source: https://emanual.robotis.com/docs/en/dxl/mx/mx-64-2/
extends: x_series
position: {range_deg: 360, range_ticks: 4096, min_ticks: 0, max_ticks: 4095, centre_ticks: 2048}
no_load_rpm: 63.0  # at 12 V
baud_rates: {0: 9600, 1: 57600, 2: 115200, 3: 1000000, 4: 2000000, 5: 3000000, 6: 4000000, 7: 4500000}
hardware_error_bits: {0: input_voltage, 2: overheating, 3: motor_encoder, 4: electrical_shock, 5: overload}
emulator: {present_voltage: 120, present_temperature: 32, firmware_version: 41}
items:
  model_number: {default: 311}
  current_limit: {default: 1941, max: 1941, unit_value: 3.36}
  acceleration_limit: {address: 40, size: 4, access: RW, area: EEPROM, default: 32767, min: 0, max: 32767, unit: rev/min2, unit_value: 214.577}
  velocity_limit: {default: 435}
  position_p_gain: {default: 850}
  goal_current: {min: -1941, max: 1941, unit_value: 3.36}
  present_current: {full_scale: 1941, unit_value: 3.36}
