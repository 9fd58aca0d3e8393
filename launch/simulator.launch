<launch>
  <!-- The simulator alone: Bullet hexacopter, OSMesa stereo camera, sim clock.
       roslaunch active_mvs simulator.launch scene:=church real_time_factor:=1.0 -->
  <arg name="scene" default="church"/>
  <arg name="scene_file" default="$(find active_mvs)/scenes/$(arg scene).yaml"/>
  <arg name="urdf" default="$(find active_mvs)/urdf/hexacopter.urdf"/>
  <arg name="config" default="$(find active_mvs)/config/simulator.yaml"/>
  <arg name="real_time_factor" default="1.0"/>
  <arg name="lockstep" default="false"/>
  <arg name="image_width_px" default="752"/>
  <arg name="image_height_px" default="480"/>
  <arg name="namespace" default="/"/>
  <!-- Lockstep: render only while fewer than this many images await slam/pose (0: off), and
       the topic whose acks open the keyframe gate (the node that finishes a keyframe last). -->
  <arg name="max_images_ahead" default="0"/>
  <!-- ... and fewer than this many images await the planner's answer on planner/ack (0: off;
       a planner that sends it must run, else the clock does not start). -->
  <arg name="max_planner_images_behind" default="0"/>
  <arg name="hold_after_done_s" default="-1.0"/>
  <arg name="ack_topic" default="depth/ack"/>
  <!-- Degrees below the horizon for both cameras, over the URDF's 5 (empty: the URDF's). -->
  <arg name="camera_pitch_deg" default=""/>
  <param name="/use_sim_time" value="true"/>
  <group ns="$(arg namespace)">
    <param name="robot_description" textfile="$(arg urdf)"/>
    <node pkg="active_mvs" type="mav_simulator_node" name="mav_simulator" output="screen"
          required="true">
      <rosparam command="load" file="$(arg config)"/>
      <param name="scene" value="$(arg scene_file)"/>
      <param name="urdf" value="$(arg urdf)"/>
      <param name="real_time_factor" value="$(arg real_time_factor)"/>
      <param name="lockstep/enabled" value="$(arg lockstep)"/>
      <param name="image_width_px" value="$(arg image_width_px)"/>
      <param name="image_height_px" value="$(arg image_height_px)"/>
      <param name="lockstep/max_images_ahead" value="$(arg max_images_ahead)"/>
      <param name="lockstep/max_planner_images_behind" value="$(arg max_planner_images_behind)"/>
      <param name="lockstep/hold_after_done_s" value="$(arg hold_after_done_s)"/>
      <param if="$(eval camera_pitch_deg != '')" name="camera_pitch_down_deg"
             type="double" value="$(arg camera_pitch_deg)"/>
      <remap from="depth/ack" to="$(arg ack_topic)"/>
    </node>
  </group>
</launch>
