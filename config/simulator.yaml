# mav_simulator_node parameters (docs/simulator.md). `scene` and `urdf` come from the
# launch file. Every value here is checked at start-up; a wrong one stops the node.

# Clock and rates (sim time). camera_rate_hz must divide physics_rate_hz.
physics_rate_hz: 200.0        # rigid body, controller and collisions (>= 200)
camera_rate_hz: 10.0          # stereo pair (+ ground-truth depth)
odometry_rate_hz: 100.0       # ground_truth/odometry and the world -> base_link tf
clock_rate_hz: 100.0          # /clock (also sent before every image)
status_rate_hz: 2.0           # sim/status
real_time_factor: 1.0         # sim s per wall s; <= 0: as fast as possible

# Camera (both cameras; the mounts come from the URDF: 5 deg down, 0.11 m baseline).
image_width_px: 752
image_height_px: 480
hfov_deg: 90.0
rgb: false                    # false: mono8, true: rgb8
publish_depth: true           # ground_truth/depth (32FC1, left camera), when subscribed
image_noise_stddev: 0.0       # Gaussian grey levels (0 = off)
motion_blur:
  exposure_s: 0.0             # exposure centred on the image stamp, sim s (0 = off)
  samples: 8                  # poses averaged over the exposure, [2, 64]
seed: 1                       # image noise and dynamics disturbance

# Motion limits and reference (the paper: 0.5 m/s, 0.25 rad/s).
max_speed_m_s: 0.5
max_yaw_rate_rad_s: 0.25
max_acceleration_m_s2: 0.6
stop_angle_rad: 0.5           # corners sharper than this are flown with a stop
skip_leading_within_m: 0.1    # replans: skip leading points this close to the reference
reference_smoothing_s: 0.2    # critically damped smoothing of the reference

# Dynamics.
disturbance_force_stddev_N: 0.0   # random force per axis and step (seeded)
contact_distance_m: 0.005         # closer than this to the scene counts as a collision
hold_after_collision: true        # after a collision (mission failed) hold position

# Geometric controller (Lee et al. 2010), gains normalised by mass / inertia.
controller:
  position_gain: [8.0, 8.0, 8.0]          # 1/s^2
  velocity_gain: [6.0, 6.0, 6.0]          # 1/s
  attitude_gain: [220.0, 220.0, 30.0]     # 1/s^2
  angular_rate_gain: [28.0, 28.0, 11.0]   # 1/s
  max_tilt_rad: 0.6

# Lockstep with the pipeline: pause sim time while more than max_keyframes_behind
# keyframes (slam/keyframe) are not acknowledged on depth/ack (std_msgs/UInt32, an ack of
# id N releases one keyframe seen with id N, nothing else); optionally also wait for
# slam/pose on every image.
lockstep:
  enabled: false
  max_keyframes_behind: 2
  max_images_ahead: 0         # 0: off; N: render only while < N images await slam/pose
  max_planner_images_behind: 0  # 0: off; N: ... and < N images await the planner's planner/ack;
                              # a command answering the pose of stamp S takes effect at S + N
                              # camera periods (the same tick on any machine)
  timeout_s: 0.0              # wall s before giving up waiting (0: wait forever)
  hold_after_done_s: -1.0     # sim s after the planner's done / failed (planner/status stamp)
                              # at which sim time stops: the same end on any machine (< 0: off)

world_frame: world
body_frame: base_link
left_frame: camera_left_optical
right_frame: camera_right_optical
