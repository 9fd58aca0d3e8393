# slam_node parameters. Only the ground-truth mode exists so far (poses from
# ground_truth/odometry and the camera mount tf; covisibility by view overlap).
mode: ground_truth
keyframe_interval: 10      # a keyframe every N camera frames (1 s at 10 Hz)
overlap_depth_m: 12.0      # assumed scene depth of the overlap test
min_overlap: 0.2
max_covisible: 20
