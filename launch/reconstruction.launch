<launch>
  <!-- The online reconstruction pipeline without a planner: simulator, slam_node in
       ground-truth mode, depth_node (REMODE) and the pipeline monitor. Command the vehicle
       on command/trajectory by hand (or a later planner does).
       roslaunch active_mvs reconstruction.launch scene:=church lockstep:=true -->
  <arg name="scene" default="church"/>
  <arg name="real_time_factor" default="1.0"/>
  <arg name="lockstep" default="true"/>
  <include file="$(find active_mvs)/launch/simulator.launch">
    <arg name="scene" value="$(arg scene)"/>
    <arg name="real_time_factor" value="$(arg real_time_factor)"/>
    <arg name="lockstep" value="$(arg lockstep)"/>
  </include>
  <node pkg="active_mvs" type="slam_node" name="slam_node" output="screen" required="true">
    <rosparam command="load" file="$(find active_mvs)/config/slam.yaml"/>
  </node>
  <node pkg="active_mvs" type="depth_node" name="depth_node" output="screen" required="true">
    <rosparam command="load" file="$(find active_mvs)/config/depth.yaml"/>
  </node>
  <node pkg="active_mvs" type="pipeline_monitor_node" name="pipeline_monitor" output="screen">
    <rosparam command="load" file="$(find active_mvs)/config/pipeline_monitor.yaml"/>
  </node>
</launch>
