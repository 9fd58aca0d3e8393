# slam_node parameters (docs/slam.md). Modes: ground_truth (true poses from
# ground_truth/odometry and the camera mount tf; covisibility by view overlap),
# noisy_ground_truth (the same with drift and noise, noise/ below), visual (stereo visual
# SLAM on stereo/{left,right}/image_raw, visual/ below; the map starts at the true pose of
# the first frame).
mode: ground_truth
keyframe_interval: 10      # a keyframe every N camera frames (1 s at 10 Hz); all modes
overlap_depth_m: 12.0      # ground-truth modes: assumed scene depth of the overlap test, m
min_overlap: 0.2           # ground-truth modes: covisible at this overlap fraction (0-1]
max_covisible: 20          # covisible keyframes listed per keyframe; all modes
max_stereo_dt_s: 0.001     # visual: left and right stamps this close (s) make a pair
map_points_period_s: 1.0   # visual: ~map_points (rviz) at most every this many wall s; 0 off

noise:                     # noisy_ground_truth
  drift_m_per_sqrt_m: 0.01        # position random walk: std per axis per sqrt(m flown), m
  yaw_drift_rad_per_sqrt_m: 0.0005  # yaw random walk about the start: rad per sqrt(m flown)
  noise_m: 0.005                  # white position noise per frame, std per axis, m
  noise_rad: 0.001                # white rotation noise per frame, std per axis, rad
  seed: 1                         # random seed (the same flight gives the same poses)

visual:
  backend_thread: true     # local BA and loop closure on their own thread (false: inline)
  features:
    max_features: 1200     # ORB features per image (spread over an 8 x 5 grid)
    fast_threshold: 12     # FAST corner threshold, grey levels
    min_depth_m: 0.5       # stereo matches nearer than this are dropped, m
    max_depth_m: 60.0      # stereo matches farther than this are dropped, m (1 px = 41 m)
  min_inliers: 30          # fewer PnP inliers: the frame is lost (relocalisation follows)
  weak_inliers: 120        # fewer inliers: a keyframe at once (tracking weakens)
  local_keyframes: 8       # local map: the points of this many newest keyframes (+ 8 covisible)
  search_radius_px: 15.0   # matching radius around the constant-velocity prediction, px
  max_new_point_depth_m: 40.0  # a keyframe makes map points of its stereo matches up to this, m
  local_bundle: true       # local bundle adjustment after each keyframe
  ba_window: 10            # local BA: newest keyframes optimised
  ba_max_fixed: 20         # local BA: other keyframes seeing their points, held fixed (at most)
  ba_max_time_s: 0.5       # local BA: wall-time limit per round, s
  loop_closure: true       # detect and close loops (pose graph over all keyframes)
  global_bundle_after_loop: true  # a bundle adjustment over all keyframes after a loop closure
  global_ba_max_time_s: 20.0      # its wall-time limit per round (2 rounds), s
  loop_min_gap: 40         # loop candidates are at least this many keyframes older
  loop_search_radius_m: 12.0   # loop candidates within this distance of the keyframe, m
  loop_min_inliers: 60     # a loop is verified with at least this many PnP inliers
  relocalise_radius_m: 15.0    # after a lost track: keyframes within this of the last pose, m
  reinitialise_after_frames: 30  # lost this many frames: a new map part at the last pose
