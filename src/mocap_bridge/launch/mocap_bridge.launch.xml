<!-- The OptiTrack NatNet bridge, with config/mocap_bridge.yaml and its network settings as arguments.
     On the robot (Motive on 192.168.1.10, this computer 192.168.1.20 on the mocap network):
       ros2 launch mocap_bridge mocap_bridge.launch.xml server_address:=192.168.1.10 local_address:=192.168.1.20
     The defaults are Motive's (multicast 239.255.42.99, ports 1510/1511); the quadruped's twin
     streams on 1520/1521 (its start-up message prints the command). -->
<launch>
  <arg name="params_file" default="$(find-pkg-share mocap_bridge)/config/mocap_bridge.yaml"
       description="bridge parameter file (default: the package's config/mocap_bridge.yaml)"/>
  <arg name="server_address" default="127.0.0.1" description="Motive's IP address (Data Streaming pane, Local Interface)"/>
  <arg name="local_address" default="127.0.0.1" description="this computer's IP address on the mocap network"/>
  <arg name="multicast" default="true" description="true: Motive's Transmission Type is Multicast; false: Unicast"/>
  <arg name="multicast_group" default="239.255.42.99" description="NatNet multicast group (Motive's Multicast Interface)"/>
  <arg name="command_port" default="1510" description="NatNet command port (Motive's default 1510)"/>
  <arg name="data_port" default="1511" description="NatNet data port (Motive's default 1511)"/>
  <arg name="rigid_body" default="" description="the one rigid body to publish, by its Motive name, on /mocap/NAME/pose (empty: every tracked body)"/>
  <arg name="record_path" default="" description="bag directory to record this trial into (empty: no recording)"/>
  <arg name="use_sim_time" default="false" description="take time from /clock instead of the system clock"/>
  <arg name="server_clock_is_ros_time" default="false" description="true: the NatNet server stamps frames on the ROS clock (a simulator publishing /clock); false: Motive's clock, offset estimated"/>
  <!-- An empty list cannot be a launch parameter value: with no rigid_body the file's rigid_bodies stays. -->
  <group if="$(equals x$(var rigid_body) x)">
    <node pkg="mocap_bridge" exec="mocap_bridge_node" name="mocap_bridge" output="screen">
      <param from="$(var params_file)"/>
      <param name="server_address" value="$(var server_address)"/>
      <param name="local_address" value="$(var local_address)"/>
      <param name="multicast" value="$(var multicast)"/>
      <param name="multicast_group" value="$(var multicast_group)"/>
      <param name="command_port" value="$(var command_port)"/>
      <param name="data_port" value="$(var data_port)"/>
      <param name="record_path" value="$(var record_path)"/>
      <param name="use_sim_time" value="$(var use_sim_time)"/>
      <param name="server_clock_is_ros_time" value="$(var server_clock_is_ros_time)"/>
    </node>
  </group>
  <group unless="$(equals x$(var rigid_body) x)">
    <node pkg="mocap_bridge" exec="mocap_bridge_node" name="mocap_bridge" output="screen">
      <param from="$(var params_file)"/>
      <param name="server_address" value="$(var server_address)"/>
      <param name="local_address" value="$(var local_address)"/>
      <param name="multicast" value="$(var multicast)"/>
      <param name="multicast_group" value="$(var multicast_group)"/>
      <param name="command_port" value="$(var command_port)"/>
      <param name="data_port" value="$(var data_port)"/>
      <param name="rigid_bodies" value="[$(var rigid_body)]"/>
      <param name="record_path" value="$(var record_path)"/>
      <param name="use_sim_time" value="$(var use_sim_time)"/>
      <param name="server_clock_is_ros_time" value="$(var server_clock_is_ros_time)"/>
    </node>
  </group>
</launch>
