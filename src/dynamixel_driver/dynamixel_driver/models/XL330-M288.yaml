# XL330-M288-T, Protocol 2.0: the X-series layout at 5 V, current in 1 mA units.
# Source: ROBOTIS e-manual, https://emanual.robotis.com/docs/en/dxl/x/xl330-m288/
# (Specifications: no-load 103 rpm at 5.0 V, input 3.7 ~ 6.0 V, recommended 5.0 V, baud up
# to 4 Mbps. Control Table: Model Number 1,200; Baud Rate 0 ~ 6; Protocol Type 2 ~ 22;
# Temperature Limit 70; Max/Min Voltage Limit 70/35, range 31 ~ 70; Current Limit 1,750
# (0 ~ 1,750) at 1 mA; Velocity Limit 445 (0 ~ 2,047); Startup Configuration (60); PWM Slope
# (62) 140, 1 ~ 255 at 1.977 mV/ms; Shutdown 53; Velocity I/P Gain 1,600/180; Position P Gain
# 400; Backup Ready (147). Indirect Address/Data are at 168-227 on this model: not modelled.)
name: XL330-M288
model_number: 1200
protocol: 2.0
source: https://emanual.robotis.com/docs/en/dxl/x/xl330-m288/
extends: x_series
position: {range_deg: 360, range_ticks: 4096, min_ticks: 0, max_ticks: 4095, centre_ticks: 2048}
no_load_rpm: 103.0  # at 5.0 V
baud_rates: {0: 9600, 1: 57600, 2: 115200, 3: 1000000, 4: 2000000, 5: 3000000, 6: 4000000}
hardware_error_bits: {0: input_voltage, 2: overheating, 3: motor_encoder, 4: electrical_shock, 5: overload}
emulator: {present_voltage: 50, present_temperature: 32, firmware_version: 46}
items:
  model_number: {default: 1200}
  baud_rate: {max: 6}
  protocol_type: {min: 2, max: 22}
  temperature_limit: {default: 70}
  max_voltage_limit: {default: 70, min: 31, max: 70}
  min_voltage_limit: {default: 35, min: 31, max: 70}
  current_limit: {default: 1750, max: 1750, unit: mA, unit_value: 1}
  goal_current: {min: -1750, max: 1750, unit: mA, unit_value: 1}
  present_current: {full_scale: 1750, unit: mA, unit_value: 1}
  velocity_limit: {default: 445, max: 2047}
  goal_velocity: {min: -2047, max: 2047}
  startup_configuration: {address: 60, size: 1, access: RW, area: EEPROM, default: 0, min: 0, max: 3}
  pwm_slope: {address: 62, size: 1, access: RW, area: EEPROM, default: 140, min: 1, max: 255}
  shutdown: {default: 53}
  velocity_i_gain: {default: 1600}
  velocity_p_gain: {default: 180}
  position_p_gain: {default: 400}
  backup_ready: {address: 147, size: 1, access: R, area: RAM, default: 0}
