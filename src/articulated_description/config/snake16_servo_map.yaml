# Servo map of the 16-DOF snake: one servo per module, all on one bus.
# Model: AX-12A (Protocol 1.0). Chosen for torque: sidewinding and rolling lift several
# modules at once; holding 4 modules (0.6 kg) at ~0.13 m takes ~0.8 N m, over the XL-320's
# 0.39 N m stall torque but within the AX-12A's 1.5 N m (ROBOTIS e-manual). Its cost is the
# per-servo READ (no sync read on Protocol 1.0), which bounds the feedback rate.
# ticks = centre + direction * angle / (rad per tick) + offset_ticks (centre, tick size: the model's).
robot: snake16
ports:
  main: {device: /dev/ttyUSB0, baud_rate: 1000000}
joints:
  joint_01: {port: main, id: 1, model: AX-12A, protocol: 1.0, offset_ticks: 0, direction: 1}
  joint_02: {port: main, id: 2, model: AX-12A, protocol: 1.0, offset_ticks: 0, direction: 1}
  joint_03: {port: main, id: 3, model: AX-12A, protocol: 1.0, offset_ticks: 0, direction: 1}
  joint_04: {port: main, id: 4, model: AX-12A, protocol: 1.0, offset_ticks: 0, direction: 1}
  joint_05: {port: main, id: 5, model: AX-12A, protocol: 1.0, offset_ticks: 0, direction: 1}
  joint_06: {port: main, id: 6, model: AX-12A, protocol: 1.0, offset_ticks: 0, direction: 1}
  joint_07: {port: main, id: 7, model: AX-12A, protocol: 1.0, offset_ticks: 0, direction: 1}
  joint_08: {port: main, id: 8, model: AX-12A, protocol: 1.0, offset_ticks: 0, direction: 1}
  joint_09: {port: main, id: 9, model: AX-12A, protocol: 1.0, offset_ticks: 0, direction: 1}
  joint_10: {port: main, id: 10, model: AX-12A, protocol: 1.0, offset_ticks: 0, direction: 1}
  joint_11: {port: main, id: 11, model: AX-12A, protocol: 1.0, offset_ticks: 0, direction: 1}
  joint_12: {port: main, id: 12, model: AX-12A, protocol: 1.0, offset_ticks: 0, direction: 1}
  joint_13: {port: main, id: 13, model: AX-12A, protocol: 1.0, offset_ticks: 0, direction: 1}
  joint_14: {port: main, id: 14, model: AX-12A, protocol: 1.0, offset_ticks: 0, direction: 1}
  joint_15: {port: main, id: 15, model: AX-12A, protocol: 1.0, offset_ticks: 0, direction: 1}
  joint_16: {port: main, id: 16, model: AX-12A, protocol: 1.0, offset_ticks: 0, direction: 1}
