<!-- The stack for the quadruped (2 AX-12A on Protocol 1.0 and 8 XL-320 on Protocol 2.0, one bus): driver, odometry, OptiTrack bridge, gait planner.
     On the robot:  ros2 launch robot_sim quadruped_robot.launch.xml port:=/dev/ttyUSB0 server_address:=MOTIVE_IP local_address:=THIS_IP
     On its twin:   ros2 run robot_sim robot_sim_twin &#45;&#45;robot quadruped   (it prints the command to use, e.g.)
                    ros2 launch robot_sim quadruped_robot.launch.xml sim:=true port:=/tmp/robot_sim/ttyDXL_quadruped ...
     Each node with its package's parameter file; every network and bus setting is an argument
     (`ros2 launch -s robot_sim quadruped_robot.launch.xml` lists them). The planner holds the gait's
     first shape until `ros2 service call /gait_planner_node/start std_srvs/srv/Trigger`
     (autostart:=true walks at once). Its servo map has one bus (port "main"); a map with a second
     port takes a second driver include with servo_map_port:=NAME, port:=DEVICE, node_name:=NAME. -->
<launch>
  <arg name="robot" default="quadruped" description="robot name: servo map, parameter files, planner gaits"/>
  <arg name="sim" default="false"
       description="true: run against the twin (the driver's config/ROBOT_sim.yaml: its pty link and the packet timeout for emulated servos)"/>
  <arg name="params_file" default="$(find-pkg-share dynamixel_driver)/config/$(var robot)$(if $(var sim) _sim).yaml"
       description="the driver's parameter file (default: dynamixel_driver config/ROBOT.yaml, or ROBOT_sim.yaml with sim:=true)"/>
  <arg name="odom_params_file" default="$(find-pkg-share virtual_chassis_odom)/config/$(var robot).yaml"
       description="the odometry's parameter file (default: virtual_chassis_odom config/ROBOT.yaml)"/>
  <arg name="mocap_params_file" default="$(find-pkg-share mocap_bridge)/config/mocap_bridge.yaml"
       description="the mocap bridge's parameter file (default: mocap_bridge config/mocap_bridge.yaml)"/>
  <arg name="planner_params_file" default="$(find-pkg-share gait_planner)/config/gait_planner.yaml"
       description="the gait planner's parameter file (default: gait_planner config/gait_planner.yaml)"/>
  <arg name="port" default="$(if $(var sim) /tmp/robot_sim/ttyDXL_$(var robot) /dev/ttyUSB0)"
       description="serial device of the servo bus (robot: /dev/ttyUSB0 or /dev/ttyDXL; twin: its pty link)"/>
  <arg name="baud_rate" default="1000000" description="servo bus baud rate in bit/s"/>
  <arg name="server_address" default="127.0.0.1" description="Motive's IP address (NatNet server)"/>
  <arg name="local_address" default="127.0.0.1" description="this computer's IP address on the mocap network"/>
  <arg name="multicast" default="true" description="true: NatNet multicast (Motive's default); false: unicast"/>
  <arg name="multicast_group" default="239.255.42.99" description="NatNet multicast group"/>
  <arg name="command_port" default="1510" description="NatNet command port (Motive: 1510)"/>
  <arg name="data_port" default="1511" description="NatNet data port (Motive: 1511)"/>
  <arg name="rigid_body" default="$(var robot)" description="the robot's rigid body name in Motive; pose on /mocap/NAME/pose"/>
  <arg name="gait" default="optimal" description="a gait of gait_planner's config/quadruped_gaits.yaml: snake, lizard or optimal"/>
  <arg name="autostart" default="false" description="true: the planner walks at once; false: it holds the first shape until ~/start"/>
  <arg name="record_path" default="" description="bag directory the mocap bridge records the trial into (empty: no recording)"/>
  <arg name="use_sim_time" default="false" description="every node takes time from /clock instead of the system clock"/>
  <arg name="mocap_clock_is_ros_time" default="$(var use_sim_time)" description="true: the NatNet server stamps frames on the ROS clock (the twin in lockstep); default: as use_sim_time"/>
  <include file="$(find-pkg-share dynamixel_driver)/launch/dynamixel_driver.launch.xml">
    <arg name="robot" value="$(var robot)"/>
    <arg name="sim" value="$(var sim)"/>
    <arg name="params_file" value="$(var params_file)"/>
    <arg name="port" value="$(var port)"/>
    <arg name="baud_rate" value="$(var baud_rate)"/>
    <arg name="use_sim_time" value="$(var use_sim_time)"/>
  </include>
  <include file="$(find-pkg-share virtual_chassis_odom)/launch/virtual_chassis_odom.launch.xml">
    <arg name="robot" value="$(var robot)"/>
    <arg name="params_file" value="$(var odom_params_file)"/>
    <arg name="use_sim_time" value="$(var use_sim_time)"/>
  </include>
  <include file="$(find-pkg-share mocap_bridge)/launch/mocap_bridge.launch.xml">
    <arg name="params_file" value="$(var mocap_params_file)"/>
    <arg name="server_address" value="$(var server_address)"/>
    <arg name="local_address" value="$(var local_address)"/>
    <arg name="multicast" value="$(var multicast)"/>
    <arg name="multicast_group" value="$(var multicast_group)"/>
    <arg name="command_port" value="$(var command_port)"/>
    <arg name="data_port" value="$(var data_port)"/>
    <arg name="rigid_body" value="$(var rigid_body)"/>
    <arg name="record_path" value="$(var record_path)"/>
    <arg name="use_sim_time" value="$(var use_sim_time)"/>
    <arg name="server_clock_is_ros_time" value="$(var mocap_clock_is_ros_time)"/>
  </include>
  <include file="$(find-pkg-share gait_planner)/launch/gait_planner.launch.xml">
    <arg name="params_file" value="$(var planner_params_file)"/>
    <arg name="robot" value="$(var robot)"/>
    <arg name="gait" value="$(var gait)"/>
    <arg name="autostart" value="$(var autostart)"/>
    <arg name="use_sim_time" value="$(var use_sim_time)"/>
  </include>
</launch>
