# surfel_node parameters (docs/surfel.md). Every value is checked at start-up; a wrong one
# stops the node with the field's name. Omitted values keep the defaults shown here.
world_frame: world
publish_period_s: 1.0      # wall-clock throttle of surfel/surfels (0: after every change)
publish_min_weight: 0.0    # lighter surfels are not published
warn_period_s: 5.0
# Initialisation (PAPER.md section IV.C)
sigma_max_m: 1.0           # w = sigma_max - sigma for converged pixels
theta_var_m2: 0.04         # interpolated pixels: w_const = sigma_max - sqrt(theta_var) = 0.8
                           # (depth.yaml filter/theta_var_m2)
stride_px: 2               # one measurement per 2x2 pixels
normal_step_px: 3          # depth differences at +-3 px ...
normal_smooth_px: 3        # ... of the 7x7 box-averaged depth
max_depth_jump_rel: 0.05   # neighbours farther (relative) are a discontinuity
min_depth_m: 0.1
max_depth_m: 80.0
max_incidence_deg: 80.0    # grazing measurements are not used
radius_max_angle_deg: 75.0 # radius = stride * sqrt(2) * d / f / max(cos(angle), cos(75 deg))
# Fusion
fuse_depth_rel: 0.03       # |z_surfel - z| < 3 % of the depth ...
fuse_depth_min_m: 0.02     # ... and at least 2 cm
fuse_normal_deg: 30.0
max_weight: 30.0
# Clean-up and memory
inactive_frames: 10        # not fused for more depth maps than this: inactive
min_weight: 1.0            # inactive surfels lighter than this are removed (seen once)
max_surfels: 3000000       # cap; inactive lightest surfels are evicted first
num_threads: 2
