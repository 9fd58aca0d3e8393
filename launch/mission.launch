<launch>
  <!-- A whole mission, headless: the simulator (lockstep, as fast as the pipeline allows),
       slam_node (ground truth), depth_node (REMODE, or the true depth with depth:=ground_truth), surfel_node, volumetric_node,
       planner_node and the pipeline monitor. scripts/mission runs it, saves and evaluates
       the model and writes results/:
         roslaunch active_mvs mission.launch scene:=church planner:=circular
       headless:=false adds rviz; record:=true bag:=/abs/flight.bag records the flight (rosbag,
       lz4) for replaying the reconstruction without simulator and planner. -->
  <arg name="scene" default="church"/>
  <arg name="scene_file" default="$(find active_mvs)/scenes/$(arg scene).yaml"/>
  <!-- The exploration box, "[x, y, z]" each (metres, world), over the scene file's
       bounding_box: scripts/mission passes the box the simulator's loader gives the scene
       (`scene_tool info`), which a scene without a bounding_box has from its target's extent. -->
  <arg name="bbox_min" default=""/>
  <arg name="bbox_max" default=""/>
  <arg name="planner" default="circular"/>
  <!-- Ablations of planner ours (docs/mission.md): no_cmaes flies the inspection paths as
       joined (no CMA-ES), explore is part 1 only (no inspection); empty: the whole planner. -->
  <arg name="ablation" default=""/>
  <!-- The rig's pitch below the horizon, degrees, for the simulator's cameras and the
       planner's camera model alike (empty: the URDF's 5; the baselines nbv and subcov fly at
       20, as in the paper: scripts/mission passes it). -->
  <arg name="camera_pitch_deg" default=""/>
  <!-- Sub-Cov's travel budget, sim s (empty: config/planner.yaml's subcov/budget_s). -->
  <arg name="subcov_budget_s" default=""/>
  <!-- ours: metres of the sideways pass at each reached view (empty: config/planner.yaml's
       ours/view_pass_m; 0: hold still at the view). -->
  <arg name="view_pass_m" default=""/>
  <!-- ours: true/false, fly on toward the tour's next view while a reached view's depth is
       awaited (empty: config/planner.yaml's ours/fly_on_while_waiting). -->
  <arg name="fly_on" default=""/>
  <!-- slam_node's mode (docs/slam.md): ground_truth, visual (stereo visual SLAM on the
       simulator's stereo pair) or noisy_ground_truth (drift and noise models). -->
  <arg name="slam" default="ground_truth"/>
  <arg name="headless" default="true"/>
  <arg name="real_time_factor" default="0.0"/>
  <arg name="lockstep" default="true"/>
  <arg name="image_width_px" default="752"/>
  <arg name="image_height_px" default="480"/>
  <arg name="keyframe_interval" default="10"/>
  <!-- Convergence threshold of the depth filter; also the variance the surfel weights of
       interpolated pixels use (w_const = sigma_max - sqrt(theta_var)): one value for both. -->
  <arg name="theta_var_m2" default="0.04"/>
  <!-- remode: depth_node's online MVS; ground_truth: the simulator's true depth maps go
       where depth_node's would (planning measured apart from MVS errors). -->
  <arg name="depth" default="remode"/>
  <arg name="seed" default="1"/>
  <arg name="record" default="false"/>
  <!-- Default: flight.bag where roslaunch was started (a relative path would be in ROS_HOME). -->
  <arg name="bag" default="$(optenv PWD .)/flight.bag"/>
  <!-- Reliability (issue 15): with an absolute checkpoint_dir, depth_node, surfel_node,
       volumetric_node and planner_node are respawned when they die, and the last three
       restore their checkpoints from there (the surfel model and the map every
       checkpoint_interval_s of sim time, the planner's start once it has looked around);
       depth_node starts afresh (the keyframes it held are released by the simulator).
       Empty: every node is required and a death ends the mission. scripts/mission passes
       RESULTS/checkpoints. -->
  <arg name="checkpoint_dir" default=""/>
  <arg name="checkpoint_interval_s" default="30.0"/>
  <arg name="respawn" value="$(eval checkpoint_dir != '')"/>
  <arg name="required" value="$(eval checkpoint_dir == '')"/>

  <include file="$(find active_mvs)/launch/simulator.launch">
    <arg name="scene_file" value="$(arg scene_file)"/>
    <arg name="real_time_factor" value="$(arg real_time_factor)"/>
    <arg name="lockstep" value="$(arg lockstep)"/>
    <arg name="image_width_px" value="$(arg image_width_px)"/>
    <arg name="image_height_px" value="$(arg image_height_px)"/>
    <!-- slam_node sees every image (else which frames become keyframes depends on the load) -->
    <arg name="max_images_ahead" value="2"/>
    <!-- ... and the planner answers every pose: a command sent in answer to the pose of an
         image takes effect two images later in every run, whatever the load. -->
    <arg name="max_planner_images_behind" value="2"/>
    <!-- The world stops 2 sim s after the planner's done (its slam/pose reaches the simulator
         and the planner together; the status comes within a few images): the model then holds
         the same keyframes however late the supervisor saves it. -->
    <arg name="hold_after_done_s" value="2.0"/>
    <!-- True depth is instant: the volumetric map is the last to finish a keyframe. -->
    <arg name="ack_topic" value="$(eval 'volumetric/ack' if depth == 'ground_truth' else 'depth/ack')"/>
    <arg name="camera_pitch_deg" value="$(arg camera_pitch_deg)"/>
  </include>
  <node pkg="active_mvs" type="slam_node" name="slam_node" output="screen" required="true">
    <rosparam command="load" file="$(find active_mvs)/config/slam.yaml"/>
    <param name="keyframe_interval" value="$(arg keyframe_interval)"/>
    <param name="mode" value="$(arg slam)"/>
  </node>
  <node pkg="active_mvs" type="depth_node" name="depth_node" output="screen"
        required="$(arg required)" respawn="$(arg respawn)" respawn_delay="1">
    <rosparam command="load" file="$(find active_mvs)/config/depth.yaml"/>
    <param name="filter/theta_var_m2" value="$(arg theta_var_m2)"/>
    <param name="mode" value="$(arg depth)"/>
  </node>
  <node pkg="active_mvs" type="surfel_node" name="surfel_node" output="screen"
        required="$(arg required)" respawn="$(arg respawn)" respawn_delay="1">
    <rosparam command="load" file="$(find active_mvs)/config/surfel.yaml"/>
    <!-- The box: depth maps taken from outside it (a corrupt pose) are rejected. -->
    <rosparam command="load" file="$(arg scene_file)" ns="scene"/>
    <rosparam if="$(eval bbox_min != '')" param="bbox/min" subst_value="true">$(arg bbox_min)</rosparam>
    <rosparam if="$(eval bbox_max != '')" param="bbox/max" subst_value="true">$(arg bbox_max)</rosparam>
    <param name="theta_var_m2" value="$(arg theta_var_m2)"/>
    <param if="$(arg respawn)" name="checkpoint/path" value="$(arg checkpoint_dir)/surfels.ckpt"/>
    <param name="checkpoint/interval_s" value="$(arg checkpoint_interval_s)"/>
  </node>
  <node pkg="active_mvs" type="volumetric_node" name="volumetric_node" output="screen"
        required="$(arg required)" respawn="$(arg respawn)" respawn_delay="1">
    <rosparam command="load" file="$(find active_mvs)/config/volumetric.yaml"/>
    <rosparam command="load" file="$(arg scene_file)" ns="scene"/>
    <rosparam if="$(eval bbox_min != '')" param="bbox/min" subst_value="true">$(arg bbox_min)</rosparam>
    <rosparam if="$(eval bbox_max != '')" param="bbox/max" subst_value="true">$(arg bbox_max)</rosparam>
    <!-- True depth maps: a pixel without depth saw nothing within range, so its ray is free. -->
    <param if="$(eval depth == 'ground_truth')" name="free_no_depth_range_m" value="20.0"/>
    <!-- ... and every pixel has depth: every 2nd pixel is still < 0.1 m apart at 20 m. -->
    <param if="$(eval depth == 'ground_truth')" name="pixel_stride" value="2"/>
    <param if="$(arg respawn)" name="checkpoint/path" value="$(arg checkpoint_dir)/octomap.ot"/>
    <param name="checkpoint/interval_s" value="$(arg checkpoint_interval_s)"/>
  </node>
  <node pkg="active_mvs" type="planner_node" name="planner_node" output="screen"
        required="$(arg required)" respawn="$(arg respawn)" respawn_delay="1">
    <rosparam command="load" file="$(find active_mvs)/config/planner.yaml"/>
    <rosparam command="load" file="$(arg scene_file)" ns="scene"/>
    <rosparam if="$(eval bbox_min != '')" param="bounding_box/min" subst_value="true">$(arg bbox_min)</rosparam>
    <rosparam if="$(eval bbox_max != '')" param="bounding_box/max" subst_value="true">$(arg bbox_max)</rosparam>
    <rosparam command="load" file="$(find active_mvs)/config/volumetric.yaml" ns="map"/>
    <param name="mode" value="$(arg planner)"/>
    <param if="$(arg respawn)" name="checkpoint/path" value="$(arg checkpoint_dir)/planner_start.txt"/>
    <param name="ours/camera/width_px" value="$(arg image_width_px)"/>
    <param name="ours/camera/height_px" value="$(arg image_height_px)"/>
    <param name="ours/seed" value="$(arg seed)"/>
    <param if="$(eval camera_pitch_deg != '')" name="ours/camera/pitch_down_deg" type="double"
           value="$(arg camera_pitch_deg)"/>
    <param if="$(eval subcov_budget_s != '')" name="subcov/budget_s" type="double"
           value="$(arg subcov_budget_s)"/>
    <param if="$(eval view_pass_m != '')" name="ours/view_pass_m" type="double"
           value="$(arg view_pass_m)"/>
    <param if="$(eval fly_on != '')" name="ours/fly_on_while_waiting" type="bool"
           value="$(arg fly_on)"/>
    <param if="$(eval ablation == 'no_cmaes')" name="ours/trajectory/optimize" value="false"/>
    <param if="$(eval ablation == 'explore')" name="ours/inspection/enabled" value="false"/>
  </node>
  <node pkg="active_mvs" type="pipeline_monitor_node" name="pipeline_monitor" output="screen">
    <rosparam command="load" file="$(find active_mvs)/config/pipeline_monitor.yaml"/>
  </node>
  <!-- What replays the reconstruction: the keyframes (left image, camera info, pose), every
       pose and keyframe pose update of slam_node, the stereo camera info, the ground truth
       (odometry, tf), the planner's commands, view targets and statuses, the simulator's and
       the monitor's statuses. Not the stereo images (tens of MB per minute more; a replay
       of slam_node would need them), nor the depth maps and models the replay recomputes.
       SIGINT (roslaunch's shutdown) closes the bag; killed, it leaves flight.bag.active. -->
  <node if="$(arg record)" pkg="rosbag" type="record" name="flight_recorder" output="log"
        args="--lz4 --output-name=$(arg bag)
              slam/keyframe slam/keyframe_poses slam/pose
              stereo/left/camera_info stereo/right/camera_info
              ground_truth/odometry /tf /tf_static
              command/trajectory planner/view_targets planner/status sim/status monitor/status"/>
  <node unless="$(arg headless)" pkg="rviz" type="rviz" name="rviz"
        args="-d $(find active_mvs)/rviz/active_mvs.rviz"/>
</launch>
