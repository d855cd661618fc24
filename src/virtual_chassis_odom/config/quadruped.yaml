# Parameters of virtual_chassis_odom for quadruped (ROS 2 parameter file; the evaluate/tune tools read it too).
# Tuned by the package's own tool on the quadruped twin's trials (granular RFT, the three
# designed gaits): `make demo` runs `tune` on every gait's bag (robot_sim.quadruped_odometry)
# and reports the chosen values under quadruped_odometry.shipped in results/demo/report.json,
# with each gait's errors when it was held out. The tuned values below are those
# (test_quadruped_odometry.py checks it); for your own robot's floor, tune on its trials
# (README, "Tuning on a new robot").
virtual_chassis_odom:
  ros__parameters:
    robot: quadruped
    tau: 0.005  # contact threshold, m (eq. 9)
    delta: -15.0  # contact-weight curvature (eq. 10)
    # The body's motion of least dissipation under anisotropic Coulomb friction (transverse /
    # axial = friction_ratio), not the paper's eq. 12 and 15, its translation scaled by slip:
    # the legs on granular media move the body many times as far as that model has it.
    body_motion: friction
    friction_ratio: 1.5
    slip: 16.574967168668945
    slip_yaw: 1.0
    module_diameter: 0.0  # m; 0 takes the description's contact_diameter_m
    degenerate_gap: 0.05  # relative singular-value gap treated as degenerate (chassis)
    joint_states_topic: /joint_states
    odom_topic: /odom
    # Optional: heading increments from sensor_msgs/Imu orientations of the root link
    # (REP 145) instead of eq. 15; "" = joint angles only.
    imu_topic: ""
    imu_max_age_s: 0.05  # s between an IMU stamp and a joint state's for them to match
    odom_frame: odom
    chassis_frame: virtual_chassis
    pose_topic: /mocap/quadruped/pose  # ground truth, for evaluate/tune
    # Optional live grading (README "Live grading"): drift per metre and heading error of the
    # odometry against this geometry_msgs/PoseStamped truth, e.g. /mocap/quadruped/pose; "" = off.
    truth_topic: ""
    truth_max_age_s: 0.1  # s between an odometry stamp and the truth samples graded against it
    # Covariance model (README): std of x, y grows with distance travelled, std of yaw with
    # distance and with the angle turned; from the paper's Tables 3 and 4, rounded up.
    sigma_translation_per_m: 0.10
    sigma_yaw_per_m: 0.35
    sigma_yaw_per_rad: 0.7
    # While a joint is missing (held), the stds grow by these rates times the time degraded.
    sigma_degraded_m_per_s: 0.1
    sigma_degraded_rad_per_s: 0.2
    # Bad input (README "Faults and bad input"): stamps further ahead of the node's clock are
    # refused; a joint missing from /joint_states keeps its last value this long, then no
    # odometry until it returns; positions beyond the URDF limits by the margin are refused.
    max_clock_skew_s: 1.0
    max_joint_age_s: 1.0
    joint_limit_margin_rad: 0.1
    diagnostics_period_s: 1.0  # /diagnostics status period (also sent on every change)
    warn_period_s: 2.0  # rate limit of repeated warnings
