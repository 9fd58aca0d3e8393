<launch>
  <!-- Replays a recorded flight (flight.bag, recorded by scripts/mission with its record option) into the
       reconstruction: depth_node (REMODE), surfel_node and volumetric_node, on the bag's
       clock, without the simulator, slam_node and the planner (the bag holds slam_node's
       keyframes: the ground-truth SLAM's output). bag_player (scripts/bag_player.py) checks
       the bag, publishes /clock and the recorded topics in order and waits for each keyframe's
       depth/ack: as fast as the pipeline allows, no keyframe dropped. scripts/replay runs it,
       saves, meshes and evaluates the model as a mission does:
         roslaunch active_mvs replay.launch bag:=/abs/flight.bag scene:=small
       Depth parameters: theta_var_m2:=0.02, or any of config/depth.yaml as YAML:
         depth_params:="{num_sources: 6, 'filter/min_zncc': 0.7}"
       The scene (the box of surfel_node and volumetric_node) is not in the bag: give the
       mission's (scripts/replay reads it from the metrics.json beside the bag). -->
  <!-- Required (the player stops, naming it, without one). -->
  <arg name="bag" default=""/>
  <arg name="scene" default="church"/>
  <arg name="scene_file" default="$(find active_mvs)/scenes/$(arg scene).yaml"/>
  <arg name="theta_var_m2" default="0.04"/>
  <arg name="depth_params" default="{}"/>
  <arg name="headless" default="true"/>
  <!-- Wall seconds one keyframe may take in depth_node before the replay gives up. -->
  <arg name="ack_timeout_s" default="300.0"/>
  <arg name="connect_timeout_s" default="120.0"/>
  <!-- The last keyframe played (the mission's flush_after_keyframe_id: what its model held
       when it was saved; the recorder went on until the launch shut down); -1: all of them. -->
  <arg name="until_keyframe_id" default="-1"/>

  <param name="/use_sim_time" value="true"/>
  <node pkg="active_mvs" type="bag_player.py" name="bag_player" output="screen" required="true">
    <param name="bag" value="$(arg bag)"/>
    <param name="ack_timeout_s" value="$(arg ack_timeout_s)"/>
    <param name="connect_timeout_s" value="$(arg connect_timeout_s)"/>
    <param name="until_keyframe_id" value="$(arg until_keyframe_id)"/>
    <!-- depth_node's maps reach surfel_node, volumetric_node and the player; the surfels
         reach volumetric_node. -->
    <param name="wait_for" value="depth_node:depth/depth_map:3 surfel_node:surfel/surfels:1"/>
  </node>
  <node pkg="active_mvs" type="depth_node" name="depth_node" output="screen" required="true">
    <rosparam command="load" file="$(find active_mvs)/config/depth.yaml"/>
    <param name="filter/theta_var_m2" value="$(arg theta_var_m2)"/>
    <param name="mode" value="remode"/>
    <rosparam subst_value="true">$(arg depth_params)</rosparam>
  </node>
  <node pkg="active_mvs" type="surfel_node" name="surfel_node" output="screen" required="true">
    <rosparam command="load" file="$(find active_mvs)/config/surfel.yaml"/>
    <rosparam command="load" file="$(arg scene_file)" ns="scene"/>
    <param name="theta_var_m2" value="$(arg theta_var_m2)"/>
  </node>
  <node pkg="active_mvs" type="volumetric_node" name="volumetric_node" output="screen"
        required="true">
    <rosparam command="load" file="$(find active_mvs)/config/volumetric.yaml"/>
    <rosparam command="load" file="$(arg scene_file)" ns="scene"/>
  </node>
  <node unless="$(arg headless)" pkg="rviz" type="rviz" name="rviz"
        args="-d $(find active_mvs)/rviz/active_mvs.rviz"/>
</launch>
