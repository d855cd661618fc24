# Servo map of the quadruped of the hierarchical gait paper: two AX-12A in the back
# (Protocol 1.0) and eight XL-320 in the legs (Protocol 2.0) share one bus, as on the paper's
# robot. A second bus is one more entry under ports (e.g. legs: {device: /dev/ttyUSB1, ...})
# and `port: legs` on the joints that hang on it.
# ticks = centre + direction * angle / (rad per tick) + offset_ticks. The right legs' servos are mounted
# mirrored, hence direction -1.
robot: quadruped
ports:
  main: {device: /dev/ttyUSB0, baud_rate: 1000000}
joints:
  upper_back_joint: {port: main, id: 1, model: AX-12A, protocol: 1.0, offset_ticks: 0, direction: 1}
  lower_back_joint: {port: main, id: 2, model: AX-12A, protocol: 1.0, offset_ticks: 0, direction: 1}
  fr_shoulder_joint: {port: main, id: 3, model: XL-320, protocol: 2.0, offset_ticks: 0, direction: -1}
  fr_lift_joint: {port: main, id: 4, model: XL-320, protocol: 2.0, offset_ticks: 0, direction: -1}
  fl_shoulder_joint: {port: main, id: 5, model: XL-320, protocol: 2.0, offset_ticks: 0, direction: 1}
  fl_lift_joint: {port: main, id: 6, model: XL-320, protocol: 2.0, offset_ticks: 0, direction: 1}
  hr_shoulder_joint: {port: main, id: 7, model: XL-320, protocol: 2.0, offset_ticks: 0, direction: -1}
  hr_lift_joint: {port: main, id: 8, model: XL-320, protocol: 2.0, offset_ticks: 0, direction: -1}
  hl_shoulder_joint: {port: main, id: 9, model: XL-320, protocol: 2.0, offset_ticks: 0, direction: 1}
  hl_lift_joint: {port: main, id: 10, model: XL-320, protocol: 2.0, offset_ticks: 0, direction: 1}
