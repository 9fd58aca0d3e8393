<launch>
  <!-- The online reconstruction pipeline without a planner: simulator, slam_node in
       ground-truth mode, depth_node (REMODE), surfel_node, volumetric_node and the pipeline
       monitor. Command the vehicle on command/trajectory by hand (mission.launch adds the
       planner).
       roslaunch active_mvs reconstruction.launch scene:=church lockstep:=true -->
  <arg name="scene" default="church"/>
  <arg name="real_time_factor" default="1.0"/>
  <arg name="lockstep" default="true"/>
  <arg name="scene_file" default="$(find active_mvs)/scenes/$(arg scene).yaml"/>
  <!-- depth filter convergence threshold = the surfel weight variance of interpolated pixels -->
  <arg name="theta_var_m2" default="0.04"/>
  <include file="$(find active_mvs)/launch/simulator.launch">
    <arg name="scene_file" value="$(arg scene_file)"/>
    <arg name="real_time_factor" value="$(arg real_time_factor)"/>
    <arg name="lockstep" value="$(arg lockstep)"/>
  </include>
  <node pkg="active_mvs" type="slam_node" name="slam_node" output="screen" required="true">
    <rosparam command="load" file="$(find active_mvs)/config/slam.yaml"/>
  </node>
  <node pkg="active_mvs" type="depth_node" name="depth_node" output="screen" required="true">
    <rosparam command="load" file="$(find active_mvs)/config/depth.yaml"/>
    <param name="filter/theta_var_m2" value="$(arg theta_var_m2)"/>
  </node>
  <node pkg="active_mvs" type="surfel_node" name="surfel_node" output="screen" required="true">
    <rosparam command="load" file="$(find active_mvs)/config/surfel.yaml"/>
    <!-- The box: depth maps taken from outside it (a corrupt pose) are rejected. -->
    <rosparam command="load" file="$(arg scene_file)" ns="scene"/>
    <param name="theta_var_m2" value="$(arg theta_var_m2)"/>
  </node>
  <node pkg="active_mvs" type="volumetric_node" name="volumetric_node" output="screen"
        required="true">
    <rosparam command="load" file="$(find active_mvs)/config/volumetric.yaml"/>
    <rosparam command="load" file="$(arg scene_file)" ns="scene"/>
  </node>
  <node pkg="active_mvs" type="pipeline_monitor_node" name="pipeline_monitor" output="screen">
    <rosparam command="load" file="$(find active_mvs)/config/pipeline_monitor.yaml"/>
  </node>
</launch>
