<!-- The gait planner with config/gait_planner.yaml:
       ros2 launch gait_planner gait_planner.launch.xml robot:=snake16 gait:=sidewinding autostart:=false
     With autostart:=false it holds the gait's first shape until `ros2 service call
     /gait_planner_node/start std_srvs/srv/Trigger`. -->
<launch>
  <arg name="params_file" default="$(find-pkg-share gait_planner)/config/gait_planner.yaml"
       description="planner parameter file (default: the package's config/gait_planner.yaml)"/>
  <arg name="robot" default="quadruped" description="robot the gaits are for (quadruped or snake16)"/>
  <arg name="gait" default="optimal"
       description="quadruped: a gait of the gait file (snake, lizard, optimal); snake16: a preset (rolling, sidewinding, slithering, turn_in_place)"/>
  <arg name="gait_file" default=""
       description="quadruped gait file (empty: the package's config/quadruped_gaits.yaml)"/>
  <arg name="autostart" default="false"
       description="true: walk as soon as the node starts; false: hold the first shape until ~/start"/>
  <arg name="use_sim_time" default="false" description="take time from /clock instead of the system clock"/>
  <node pkg="gait_planner" exec="gait_planner_node" name="gait_planner_node" output="screen">
    <param from="$(var params_file)"/>
    <param name="robot" value="$(var robot)"/>
    <param name="gait" value="$(var gait)"/>
    <param name="gait_file" value="$(var gait_file)"/>
    <param name="autostart" value="$(var autostart)"/>
    <param name="use_sim_time" value="$(var use_sim_time)"/>
  </node>
</launch>
