<!-- The Dynamixel driver for one port of a robot's servo map, with the package's parameter file.
     On the robot:    ros2 launch dynamixel_driver dynamixel_driver.launch.xml robot:=snake16 port:=/dev/ttyUSB0
     On its twin:     ros2 launch dynamixel_driver dynamixel_driver.launch.xml robot:=snake16 sim:=true
     (the twin, `ros2 run robot_sim robot_sim_twin`, prints the full command with its pty path).
     A servo map with a second port (ports: {main: ..., legs: ...}) takes one driver per port:
     include this file twice with servo_map_port:=legs, port:=<its device> and node_name:=<unique>. -->
<launch>
  <arg name="robot" default="quadruped"
       description="robot whose servo map the driver loads (snake16 or quadruped); also picks config/ROBOT.yaml"/>
  <arg name="sim" default="false"
       description="true: the twin's parameter file config/ROBOT_sim.yaml (packet timeout for emulated servos) and its pty link"/>
  <arg name="params_file" default="$(find-pkg-share dynamixel_driver)/config/$(var robot)$(if $(var sim) _sim).yaml"
       description="driver parameter file, loaded over config/ROBOT.yaml (default: that file, or config/ROBOT_sim.yaml with sim:=true)"/>
  <arg name="port" default="$(if $(var sim) /tmp/robot_sim/ttyDXL_$(var robot) /dev/ttyUSB0)"
       description="serial device of the servo bus (robot: /dev/ttyUSB0 or the udev name /dev/ttyDXL; twin: its pty link)"/>
  <arg name="baud_rate" default="1000000" description="serial baud rate in bit/s (the servos' configured rate)"/>
  <arg name="servo_map_port" default="main" description="which port of the servo map this driver drives"/>
  <arg name="node_name" default="dynamixel_driver" description="name of the driver node (one per servo bus)"/>
  <arg name="use_sim_time" default="false" description="take time from /clock instead of the system clock"/>
  <node pkg="dynamixel_driver" exec="dynamixel_driver_node" name="$(var node_name)" output="screen">
    <!-- The robot's values, then params_file over them (the same file by default; with
         sim:=true the twin's; a file of a few overrides works too). -->
    <param from="$(find-pkg-share dynamixel_driver)/config/$(var robot).yaml"/>
    <param from="$(var params_file)"/>
    <param name="port" value="$(var port)"/>
    <param name="baud_rate" value="$(var baud_rate)"/>
    <param name="servo_map_port" value="$(var servo_map_port)"/>
    <param name="use_sim_time" value="$(var use_sim_time)"/>
  </node>
</launch>
