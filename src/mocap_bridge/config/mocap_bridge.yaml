# mocap_bridge_node parameters (Motive's defaults on this machine's loopback).
# Every parameter, its type, range and meaning: README "Parameters" or `mocap_bridge_node --help`.
mocap_bridge:
  ros__parameters:
    server_address: "127.0.0.1"     # Motive's IP (Data Streaming pane, Local Interface)
    local_address: "127.0.0.1"      # this machine's IP on the mocap network
    multicast: true                 # Motive "Transmission Type": Multicast (default) or Unicast
    multicast_group: "239.255.42.99"
    command_port: 1510
    data_port: 1511
    allowed_senders: []             # frames accepted from; empty = server_address only
    up_axis: "y_up"                 # Motive "Up Axis": y_up (Motive's default) or z_up
    rigid_bodies: []                # names to publish; empty = any, up to max_rigid_bodies
    max_rigid_bodies: 32
    topic_prefix: "/mocap"
    frame_id: "mocap"
    tracking_volume_min: [-20.0, -20.0, -2.0]   # Z up, metres: poses outside are dropped
    tracking_volume_max: [20.0, 20.0, 10.0]
    server_timeout_s: 2.0
    diagnostics_period_s: 1.0
    clock_window_s: 2.0
    clock_step_threshold_s: 0.005
    clock_step_frames: 10
    server_clock_is_ros_time: false  # true: a simulator stamps frames on the ROS clock (/clock)
    max_system_latency_s: 0.25
    record_path: ""                 # bag directory for this trial; empty = no recording
    record_topics: ["/joint_states", "/odom"]   # "name" or "name:pkg/msg/Type"
    record_flush_period_s: 0.25
